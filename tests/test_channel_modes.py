"""The channel model gives the same draws in every mode: in-process, lockstep and realtime
runs of one impaired scenario (both directions, gamma jitter, bursty loss, an outage) carry
exactly the transit times a fresh channel draws for each measurement's seq. The plant owns
both directions: the uplink's arrivals are in the frames it publishes, and the downlink's
are seen in the commands in force that every later frame carries."""

from __future__ import annotations

import json
import subprocess
import sys
from pathlib import Path

import pytest

from recordings.mcapio import iter_raw, iter_records
from recordings.replay import rerun_controller
from recordings.viewer import Converter
from swingloop.bus.channel import Channel
from swingloop.bus.messages import Measurement, command_type, decode
from swingloop.controllers import law_responder
from swingloop.engine.inprocess import run
from swingloop.scenario import resolve
from tests.busutil import ROOT, Run, running

SmesCommand = command_type("smes")
SETS = {"uplink.jitter": 0.004, "uplink.jitter_dist": '"gamma"', "uplink.shape": 2.0,
        "uplink.loss": '"burst"', "uplink.drop": 0.05, "uplink.burst": 3.0,
        "uplink.seed": 21, "link.jitter": 0.003, "link.jitter_dist": '"exponential"',
        "link.drop": 0.05, "link.seed": 5, "link.outages": '"0.9:0.95"',
        "sim.duration": 1.5}


def _scenario():
    from swingloop.bus.scenario import apply_sets

    return apply_sets(resolve("wams_smes"), [f"{k}={v}" for k, v in SETS.items()])


def _set_args() -> list[str]:
    return [a for k, v in SETS.items() for a in ("--set", f"{k}={v}")]


def _check_recording(path: Path, scn, *, applied: bool) -> dict[str, int]:
    """Every delivered frame's arrival is the uplink's draw; with ``applied`` (lockstep),
    every command is in force from the first grid instant at or after its frame's arrival
    plus the downlink's draw (newest answer wins), as the commands in force that every
    frame carries show."""
    up, down = Channel.for_device(scn, "smes", "up"), Channel.for_device(scn, "smes", "down")
    source: dict[int, float] = {}
    status: dict[int, tuple[float, float]] = {}
    recv: dict[int, float] = {}
    cmds: dict[int, object] = {}
    for r in iter_records(path):
        suffix = r.topic.split("/", 2)[2]
        if suffix == "plant/measurement":
            m = decode(Measurement, r.data)
            source[m.seq] = m.t
            status[m.seq] = (m.u_P, m.u_Q)
        elif suffix == "smes/measurement":
            m = decode(Measurement, r.data)
            recv[m.seq] = m.t_recv
        elif suffix == "smes/command":
            c = decode(SmesCommand, r.data)
            cmds[c.answers] = c
    n = max(source) + 1
    checked = {"frames": 0, "commands": 0, "lost_up": 0, "lost_down": 0, "stale": 0,
               "applied_checked": 0}
    arrival = {}
    for seq in range(n):
        tau = up.transit(seq, source[seq])
        if tau is None:
            checked["lost_up"] += 1
        else:
            arrival[seq] = source[seq] + tau
    # the receiver's rule: arrival order, a frame older than one already used is stale
    expect, last = set(), -1
    for seq in sorted(arrival, key=lambda s: (arrival[s], s)):
        if arrival[seq] > source[n - 1] + 1e-9:
            continue  # still in flight when the run ended
        if seq < last:
            checked["stale"] += 1
            continue
        last = seq
        expect.add(seq)
    assert set(recv) == expect
    due: list[tuple[float, int]] = []
    for seq in sorted(expect):
        assert recv[seq] == pytest.approx(arrival[seq], abs=1e-12)
        checked["frames"] += 1
        if seq not in cmds:
            continue
        checked["commands"] += 1
        d = down.transit(seq, recv[seq])
        if d is None:
            checked["lost_down"] += 1
        else:
            due.append((recv[seq] + d, seq))
    if applied:  # the zero-order hold, replayed from the draws: newest answer due wins
        h, spc = scn.sim.step, scn.sim.steps_per_control
        in_force, best, pending = (0.0, 0.0), -1, sorted(due)
        for k in range(1, n):
            t_k = k * spc * h
            while pending and pending[0][0] <= t_k - h + 1e-9:  # applied before t_k
                _, j = pending.pop(0)
                if j > best:
                    best, in_force = j, (cmds[j].u_P, cmds[j].u_Q)
            assert status[k] == pytest.approx(in_force, abs=1e-12), f"frame {k}"
            checked["applied_checked"] += 1
    return checked


def test_inprocess_counts_match_fresh_draws():
    scn = _scenario()
    res = run(scn, clear=scn.fault.clear)
    up = res.counters["uplink"]["smes"]
    ch = Channel.for_device(scn, "smes", "up")
    lost = sum(ch.transit(k, k * 0.001) is None for k in range(up["sent"]))
    assert up["dropped"] == lost > 30
    assert up["delivered"] + up["stale"] + up["in_flight"] + up["dropped"] == up["sent"]
    down = res.counters["downlink"]["smes"]
    assert down["sent"] == up["delivered"]  # every delivered frame is answered
    assert 0 < down["outage"] <= 50  # commands sent within 0.9-0.95 s (at most one per ms)


def test_lockstep_equals_inprocess_and_its_recording_carries_the_draws(tmp_path):
    a, b = tmp_path / "inproc.csv", tmp_path / "lockstep.csv"
    base = [sys.executable, "-m", "swingloop.cli"]
    r = subprocess.run([*base, "simulate", "wams_smes", *_set_args(), "--csv", str(a)],
                       cwd=ROOT, capture_output=True, text=True, timeout=300)
    assert r.returncode == 0, r.stderr
    r = subprocess.run([*base, "launch", "wams_smes", *_set_args(), "--clock", "lockstep",
                        "--csv", str(b), "--runs-dir", str(tmp_path / "runs")],
                       cwd=ROOT, capture_output=True, text=True, timeout=300)
    assert r.returncode == 0, r.stdout + r.stderr
    assert a.read_text() == b.read_text(), "lockstep CSV differs from the in-process CSV"
    (run_dir,) = (tmp_path / "runs").iterdir()
    got = _check_recording(run_dir / "run.mcap", _scenario(), applied=True)
    assert got["frames"] > 300 and got["lost_up"] > 30 and got["lost_down"] > 10
    assert got["applied_checked"] == 1500
    assert got["stale"] > 100  # gamma jitter reorders, the receiver drops the older ones
    plant = json.loads((run_dir / "plant.json").read_text())
    assert plant["uplink"]["smes"]["dropped"] == got["lost_up"]
    assert plant["downlink"]["smes"]["sent"] == got["commands"]
    # the viewer draws each delivered frame's age, and the measurement once (at its source)
    conv = Converter()
    for topic, log_time, data in iter_raw(run_dir / "run.mcap"):
        conv.feed(topic, data, log_time)
    ages = conv.cols["/latency/smes_uplink_sim_ms"][1]
    assert len(ages) == got["frames"] and min(ages) >= 0
    assert len(conv.cols["/line/V_M"][1]) == 1501
    # replay feeds the frames the controller received (its uplink's key): identical answers
    r = rerun_controller(run_dir / "run.mcap", "smes", law_responder("smes"))
    assert r["measurements"] == got["frames"] and r["different"] == 0
    assert r["identical"] == r["compared"] == got["frames"]


def test_realtime_draws_the_same(tmp_path):
    scn = _scenario()
    run_ = Run(tmp_path, scn, clock="realtime", record=True)
    with running(run_):
        assert run_.wait("plant", timeout=120) == 0
        assert run_.wait("smes", timeout=30) == 0
        assert run_.wait("recorder", timeout=30) == 0
    got = _check_recording(tmp_path / "r.mcap", scn, applied=False)
    # what the transport delivered in time: on a loaded machine a few may be missing, but
    # every one there carries exactly the drawn transit
    assert got["frames"] > 300 and got["commands"] > 250
    # the plant drew the downlink for each answer it took in: the random losses (which do
    # not depend on the instant sent) are the fresh channel's for those seqs
    plant = json.loads((tmp_path / "plant.json").read_text())
    fresh = Channel.for_device(scn.replace(link__outages=""), "smes", "down")
    taken = sorted(decode(SmesCommand, r.data).answers for r in iter_records(tmp_path / "r.mcap")
                   if r.topic.endswith("smes/command"))
    sent = plant["downlink"]["smes"]["sent"]
    # the recorder may also have the answers to the last frames, which reached the plant
    # after its last step (not taken in): the newest ones
    assert 0 <= len(taken) - sent <= 5
    lost = sum(fresh.transit(j, 0.0) is None for j in taken[:sent])
    # a draw lost inside the outage window is counted as an outage there, not a loss
    down = plant["downlink"]["smes"]
    assert down["lost"] <= lost <= down["lost"] + down["outage"] and lost > 5
