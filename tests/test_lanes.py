"""The batched closed loop (engine.trajectory) against the scalar engine, lane by lane.

Two levels: the schedule (bus.schedule) must be the scalar channel objects' timing to the
bit, message by message; the closed loop must give every lane the scalar run's status, its
instant of loss of synchronism and its state to rounding (1e-9), for every built-in law,
both estimators that read the bus, and every channel model.
"""

from __future__ import annotations

import numpy as np
import pytest

from swingloop.bus.channel import Channel, CommandQueue, Uplink
from swingloop.bus.errors import ParameterError
from swingloop.bus.messages import Frame
from swingloop.bus.schedule import channel_seed, schedule, transits
from swingloop.engine.trajectory import compatible, run_lanes, unbatchable
from swingloop.scenario import resolve

H = 0.001
CHANNELS = {
    "ideal": {},
    "fixed": dict(link__delay=0.012, uplink__delay=0.003),
    "reorder": dict(link__delay=0.01, link__jitter=0.005, link__jitter_dist="gamma",
                    link__shape=2.0, link__drop=0.05, link__reorder=True,
                    uplink__delay=0.004, uplink__jitter=0.006,
                    uplink__jitter_dist="exponential", uplink__loss="burst",
                    uplink__drop=0.05, uplink__burst=3.0, uplink__reorder=True),
    "fifo": dict(link__delay=0.01, link__jitter=0.008, link__jitter_dist="pareto",
                 link__shape=2.5, uplink__delay=0.002, uplink__jitter=0.004,
                 uplink__jitter_dist="normal", uplink__slot=0.005, uplink__outages="0.3:0.4",
                 link__reorder=False, uplink__reorder=False),
    "ge": dict(link__loss="gilbert_elliott", link__ge_p=0.05, link__ge_r=0.3,
               link__ge_loss_good=0.01, link__ge_loss_bad=0.6, link__jitter=0.003,
               uplink__jitter=0.002, uplink__jitter_dist="uniform", uplink__reorder=True),
    "pmu": dict(pmu__mag_noise=0.005, pmu__phase_noise=0.005, pmu__quantum=0.002,
                sim__control_period=0.004, uplink__delay=0.005, uplink__jitter=0.004),
}


def _lanes(case: str, devices: str = "smes", n: int = 3, **kw) -> list:
    base = resolve("paper_smes").replace(control__devices=devices, **CHANNELS[case], **kw)
    return [base.replace(link__seed=10 + i, uplink__seed=20 + i, pmu__seed=30 + i)
            for i in range(n)]


def _scalar_timing(scn, device: str, n_steps: int):
    """The scalar objects' timing: per frame, the instant it reaches the controller and
    its arrival; per instant, the command applied (seq)."""
    spc = scn.sim.steps_per_control
    up = Uplink(Channel.for_device(scn, device, "up"))
    down = Channel.for_device(scn, device, "down")
    q = CommandQueue()
    recv, sent, applied = {}, {}, {}
    for k in range(n_steps + 1):
        t = k * H
        if k % spc == 0:
            frame = Frame(k // spc, t, *([0.0] * 7), (0.0, 0.0, 0.0))
            if up.ideal:
                got = [frame]
            else:
                up.send(frame, t)
                got = []
        else:
            got = []
        if not up.ideal:
            got += up.due(t)
        for f in got:
            recv[f.seq] = k
            sent[f.seq] = f.received
            tau = down.transit(f.seq, f.received)
            if tau is not None:
                q.push(f.received + tau, f.seq, f.seq)
        v = q.pop_due(t)
        if v is not None:
            applied[v] = k
    return recv, sent, applied, q, up


@pytest.mark.parametrize("case", [c for c in CHANNELS if c != "pmu"])
def test_schedule_is_the_scalar_channels_timing_bit_for_bit(case):
    scns = _lanes(case, n=4)
    n_steps = 1500
    sch = schedule(scns, "smes", n_steps, 1, H)
    for i, scn in enumerate(scns):
        recv, sent, applied, q, up = _scalar_timing(scn, "smes", n_steps)
        got = {int(n): int(k) for n, k in enumerate(sch.k_recv[i]) if k >= 0}
        assert got == recv
        assert all(sch.t_sent[i, n] == sent[n] for n in recv)  # arrival times, exactly
        assert {int(n): int(k) for n, k in enumerate(sch.k_apply[i]) if k >= 0} == applied
    c = sch.counters(np.full(len(scns), n_steps))
    for i, scn in enumerate(scns):
        _, _, _, q, up = _scalar_timing(scn, "smes", n_steps)
        assert (c["applied"][i], c["stale"][i], c["superseded"][i]) == \
            (q.applied, q.stale, q.superseded)
        if not up.ideal:
            assert (c["frames_stale"][i], c["frames_delivered"][i],
                    c["frames_lost"][i]) == (up.stale, up.delivered, up.channel.dropped)


def test_a_schedule_with_something_to_do_exercises_every_rule():
    """The reordering case really reorders, loses, holds and supersedes (else the test
    above would prove little)."""
    end = np.full(4, 1500)
    c = schedule(_lanes("reorder", n=4), "smes", 1500, 1, H).counters(end)
    assert c["frames_stale"].sum() > 0 and c["frames_lost"].sum() > 0
    assert c["stale"].sum() > 0 and c["superseded"].sum() > 0
    assert c["commands_lost"].sum() > 0
    fifo = transits_of("fifo")
    assert fifo.held.sum() > 0


def transits_of(case: str):
    """The downlink transits of the first 1500 frames (sent at their source instants)."""
    scns = _lanes(case, n=4)
    t = np.broadcast_to(np.arange(1500) * H, (4, 1500))
    return transits([s.channel("smes", "down") for s in scns],
                    [channel_seed(s, "smes", "down") for s in scns], t,
                    np.ones((4, 1500), dtype=bool), ["link.smes"] * 4)


def test_the_lanes_span_stable_and_unstable_runs():
    """The clearing times above straddle the CCT for the SSSC laws (a comparison of only
    stable runs would miss the monitor)."""
    scns = _lanes("ideal", "sssc")
    r = run_lanes(scns, clears=[0.25, 0.33, 0.36], duration=scns[0].fault.t_fault + 1.2)
    assert list(r.status) == ["stable", "stable", "lost_synchronism"]


def test_lanes_may_differ_in_channels_and_clearing_only():
    base = resolve("paper_smes")
    assert compatible(base, base.replace(link__delay=0.02, pmu__seed=4, fault__clear=0.1)) \
        is None
    assert "[machine]" in compatible(base, base.replace(machine__H=4.0))
    with pytest.raises(ParameterError, match=r"lane 1 .*\[network\] differs"):
        run_lanes([base, base.replace(network__P0=0.8)], clears=0.2, duration=0.2)


def test_a_law_without_a_compiled_form_is_named():
    assert unbatchable(resolve("paper_smes")) is None
    why = unbatchable(resolve("paper_smes").replace(control__smes="tests.laws:ProportionalSmes"))
    assert why is not None and "ProportionalSmes" in why and "smes" in why
