"""The batched closed loop (engine.trajectory) against the scalar engine, lane by lane.

Two levels: the schedule (bus.schedule) must be the scalar channel objects' timing to the
bit, message by message; the closed loop must give every lane the scalar run's status, its
instant of loss of synchronism and its state to rounding (1e-9), for every built-in law,
both estimators that read the bus, and every channel model.
"""

from __future__ import annotations

import numpy as np
import pytest

from bus.channel import Channel, CommandQueue, Uplink
from bus.errors import ParameterError
from bus.messages import Frame
from bus.schedule import channel_seed, schedule, transits
from engine.inprocess import run
from engine.trajectory import compatible, run_lanes, unbatchable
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


# (devices, changes, tolerance on the state): 1e-9, rounding, except for the paper's q1/q2
# estimator, whose loops amplify rounding: it ignores the SMES's own current, so with the
# SMES the loop is unstable at the operating point (a 1e-16 difference in P_A grows 1e7
# times in 0.12 s, in the scalar run as much as in a lane: not tested here); with the SSSC
# a 1e-16 omega switches a first command that exact zero would not (the scalar's own max
# excursion moves by 3e-5 rad when the clearing time moves by 1e-13 s): the same status
# only (None), and its arithmetic is compared frame by frame below.
LAWS = [("smes", {}, 1e-9), ("sssc", {}, 1e-9), ("smes", dict(control__smes="damping"), 1e-9),
        ("sssc", dict(control__sssc="bangbang"), 1e-9), ("smes,sssc", {}, 1e-9),
        ("sssc", dict(control__estimator="paper"), None),
        ("smes", dict(control__estimator="ideal"), 1e-9)]


@pytest.mark.slow
@pytest.mark.parametrize("case", list(CHANNELS))
@pytest.mark.parametrize("devices,kw,tol", LAWS)
def test_every_lane_follows_the_scalar_run(case, devices, kw, tol):
    scns = _lanes(case, devices, **kw)
    clears = [0.25, 0.33, 0.36]
    duration = scns[0].fault.t_fault + 1.2
    r = run_lanes(scns, clears=clears, duration=duration)
    for i, (scn, c) in enumerate(zip(scns, clears, strict=True)):
        rows: list = []
        s = run(scn, clear=c, duration=duration, stop_unstable=True, on_row=rows.append)
        assert r.status[i] == s.status
        if tol is None:
            continue
        assert r.steps[i] == s.steps and r.t_unstable[i] == s.t_unstable
        assert r.max_excursion[i] == pytest.approx(s.max_excursion, abs=tol)
        if s.stable:  # the last row is the final state (a failed run stops before its row)
            assert np.max(np.abs(np.array([a[i] for a in r.x]) - rows[-1][1:7])) < tol
        for d in scn.control.device_list:
            assert r.counters[d]["applied"][i] == s.counters["applied"][d]
            assert r.counters[d]["stale"][i] == s.counters["stale"][d]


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


def test_a_law_without_a_batched_form_is_named():
    assert unbatchable(resolve("paper_smes")) is None
    why = unbatchable(resolve("wams_smes"))
    assert why is not None and "fuzzy" in why and "smes" in why


@pytest.mark.parametrize("kind", ["paper", "phasor"])
def test_the_estimators_over_lanes_are_the_scalar_arithmetic(kind):
    """Frame by frame on random frames and random tracker states (every branch: first
    sample, blanked with and without the predictor, jumps, re-seeding, following)."""
    from measurement.local import LocalFrame
    from measurement.reconstruct import (
        TrackerConfig,
        Trackers,
        TrackerState,
        estimate,
        estimate_many,
        line_model,
    )

    rng = np.random.default_rng(7)
    n = 4000
    line = line_model(xd_prime=0.3, X_t=0.1, x_A=0.4, x_B=0.6)
    f = LocalFrame(*(rng.uniform(-1.5, 1.5, n) for _ in range(6)), rng.uniform(0.3, 1.2, n))
    s = Trackers(np.where(rng.random(n) < 0.1, np.nan, rng.uniform(-3, 3, n)),
                 rng.normal(0, 3, n), rng.integers(0, 4, n), rng.integers(0, 3, n),
                 rng.random(n) < 0.3)
    dt, u = rng.choice([0.001, 0.002, 0.02], n), rng.uniform(0, 0.2, n)
    for cfg in (TrackerConfig(E_s=1.1), TrackerConfig(M=0.03, P_m=0.6, E_s=1.1)):
        got = estimate_many(kind, s, f, dt, line, cfg, u)
        for i in range(n):
            one = estimate(kind, TrackerState(*(float(a[i]) if a.dtype.kind == "f" else
                                                a[i].item() for a in s)),
                           LocalFrame(*(float(a[i]) for a in f)), float(dt[i]), line, cfg,
                           float(u[i]))
            lane = tuple(a[i].item() for a in got)
            assert lane[2:] == tuple(one[2:])  # counters and the predictor flag exactly
            np.testing.assert_allclose(lane[:2], one[:2], rtol=1e-12, atol=1e-12)


def test_a_lane_does_not_depend_on_the_others():
    """The same lane alone and among others: the same bits (so a campaign's results do not
    depend on how its runs are split into passes)."""
    scns = _lanes("reorder", "smes,sssc", n=5)
    duration = scns[0].fault.t_fault + 0.8
    many = run_lanes(scns, clears=[0.2, 0.3, 0.33, 0.36, 0.4], duration=duration)
    one = run_lanes(scns[2:3], clears=[0.33], duration=duration)
    assert [a[2] for a in many.x] == [a[0] for a in one.x]
    assert many.status[2] == one.status[0]
