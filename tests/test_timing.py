"""Timing bookkeeping, realtime settings and ingress limits: counts and attribution from
synthetic instants (no wall-clock assertion; timing figures are in bench/)."""

from __future__ import annotations

import json
import os
import queue
import random
import subprocess
import sys
import threading
from pathlib import Path

import pytest

from plant_node.ingress import DROPPED, Ingress
from plant_node.node import Published
from plant_node.timing import BATCH, EDGES_MS, EDGES_NS, StepTiming, histogram
from swingloop.bus.errors import ParameterError
from swingloop.bus.keys import Keys
from swingloop.bus.messages import (
    MAX_PAYLOAD,
    Measurement,
    Timing,
    command_type,
    decode,
    encode,
    make,
)
from swingloop.bus.rt import parse_cpus
from swingloop.bus.scenario import BusParams, Scenario
from swingloop.bus.session import publisher
from swingloop.bus.stats import Histogram, percentiles
from swingloop.scenario import resolve
from tests.busutil import Run, bus_client, first, running, subscribe

ROOT = Path(__file__).resolve().parent.parent
MS = 1_000_000  # ns


def _step(tm: StepTiming, k: int, *, entered: int, woke: int, bus: int = 100_000) -> None:
    """Step k of a 1 ms grid: entered the clock at ``entered``, woke at ``woke``, then an
    exchange of ``bus`` ns."""
    tm.woke(k * MS, woke, entered)
    tm.exchanged(woke + 10_000, woke + 10_000 + bus)


def test_overruns_are_attributed_to_their_cause():
    tm = StepTiming(threshold_ns=1 * MS)
    _step(tm, 0, entered=0, woke=0)
    _step(tm, 1, entered=300_000, woke=1 * MS + 20_000)  # on time
    # step 1 ended at 1.4 ms, in time; the OS woke step 2 1.5 ms late
    _step(tm, 2, entered=1_400_000, woke=3_500_000)
    # step 2 computed until 4.8 ms, past step 3's deadline (3 ms): a long step
    _step(tm, 3, entered=4_800_000, woke=4_800_000)
    assert tm.overruns == 2 and tm.causes == {"late_wakeup": 1, "long_step": 1}
    tm.finish(5 * MS)
    k0, late_us, _, _ = tm.rest()
    assert k0 == 0 and late_us == [0, 20, 1500, 1800]
    assert tm.late.n == 4 and tm.late.hi == 1_800_000
    # an exchange that ends past the next deadline: the bus
    tm2 = StepTiming(threshold_ns=1 * MS)
    _step(tm2, 0, entered=0, woke=0, bus=2_500_000)  # ends at 2.51 ms
    _step(tm2, 1, entered=2_600_000, woke=2_600_000)
    assert tm2.causes == {"bus": 1} and tm2.overruns == 1
    _, _, work_us, bus_us = tm2.rest()
    assert bus_us[0] == 2500 and work_us[0] == 10 + 90


def test_every_step_is_timed_once_and_batched_in_order():
    tm = StepTiming(threshold_ns=MS)
    n = 3 * BATCH + 7
    got = []
    for k in range(n):
        _step(tm, k, entered=k * MS, woke=k * MS + 5_000)
        b = tm.batch()
        if b is not None:
            got.append(b)
    tm.finish(n * MS)
    rest = tm.rest()
    assert rest is not None
    got.append(rest)
    assert [b[0] for b in got] == [0, BATCH, 2 * BATCH, 3 * BATCH]
    assert sum(len(b[1]) for b in got) == n == tm.work.n == tm.bus.n == tm.late.n
    assert all(len(b[1]) == len(b[2]) == len(b[3]) for b in got)
    assert tm.rest() is None  # nothing is published twice


def test_histogram_has_every_bucket_and_counts_each_value():
    xs = [0, 50_000, 50_001, 3 * MS, 60 * MS, 10**12]
    h = histogram(xs)
    assert len(h) == len(EDGES_MS) + 1 and sum(h.values()) == len(xs)
    assert h["<=0.05 ms"] == 2 and h["<=0.1 ms"] == 1 and h["<=5 ms"] == 1
    assert h[">50 ms"] == 2


def test_windows_say_which_part_of_the_run_held():
    """A run of 3,500 steps (3,501 instants, as the loop times them): three 1,000-step
    windows and a short fourth; a stall in the second: the summary names that stretch, with
    its worst step, and counts the rest as trustworthy."""
    tm = StepTiming(threshold_ns=MS, window_steps=1000, trust_max_late_ns=10 * MS)
    n = 3500
    for k in range(n + 1):
        late = 243 * MS if k == 1500 else (2 * MS if 1500 < k < 1510 else 0)
        _step(tm, k, entered=k * MS + late, woke=k * MS + late)
        tm.batch()
    tm.finish(n * MS)
    w = tm.window_summary(0.001)
    assert (w["count"], w["trustworthy"], w["untrustworthy"]) == (4, 3, 1)
    assert w["stretches"] == [{"from_s": 1.0, "to_s": 2.0, "windows": 1, "steps": 1000,
                               "overruns": 10, "worst_late_ms": 243.0}]
    assert w["text"] == ("untrustworthy: 1-2 s, worst step 243 ms late; the other 3 windows "
                         "within thresholds")
    closed = tm.new_windows()
    assert [(c.k_start, c.k_end, c.steps, c.trustworthy) for c in closed] == [
        (0, 1000, 1001, True), (1000, 2000, 1000, False), (2000, 3000, 1000, True),
        (3000, 3500, 500, True)]
    # a run a whole number of windows long has exactly that many windows (no stub)
    tm = StepTiming(threshold_ns=MS, window_steps=1000)
    for k in range(3001):
        _step(tm, k, entered=k * MS, woke=k * MS)
        tm.batch()
    tm.finish(3001 * MS)
    assert [(c.k_start, c.k_end) for c in tm.new_windows()] == [(0, 1000), (1000, 2000),
                                                                 (2000, 3000)]
    assert tm.new_windows() == []  # each window handed out once


def test_bad_windows_next_to_each_other_merge_and_are_bounded():
    from plant_node.timing import MAX_BAD_WINDOWS

    tm = StepTiming(threshold_ns=MS, window_steps=10)
    steps = 10 * (MAX_BAD_WINDOWS + 50)
    for k in range(steps):
        _step(tm, k, entered=k * MS, woke=k * MS + 20 * MS)  # every step late
        tm.batch()
        tm.new_windows()
    tm.finish(steps * MS)
    w = tm.window_summary(0.001)
    assert w["untrustworthy"] == MAX_BAD_WINDOWS + 50 and w["not_listed"] == 50
    assert len(tm.bad) == MAX_BAD_WINDOWS and len(w["stretches"]) == 1
    assert w["stretches"][0]["windows"] == MAX_BAD_WINDOWS


def test_trust_names_what_failed():
    bus = BusParams()
    tm = StepTiming(threshold_ns=MS)
    for k in range(1000):
        late = 20 * MS if k == 500 else 0
        _step(tm, k, entered=k * MS, woke=k * MS + late)
    ok, why = tm.trust(bus, "realtime")
    assert not ok and "20.0 ms late" in why and "trust_max_late" in why
    assert tm.trust(bus, "lockstep")[0]


def test_cpu_lists_parse_and_bad_ones_name_the_key():
    assert parse_cpus("") == set() and parse_cpus("0-2,5") == {0, 1, 2, 5}
    with pytest.raises(ParameterError, match="bus.cpus_plant"):
        Scenario().replace(bus__cpus_plant="1-x")


def _in_child(code: str) -> dict:
    r = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True,
                       timeout=60, cwd=ROOT)
    assert r.returncode == 0, r.stderr
    return json.loads(r.stdout)


def test_refused_settings_are_reported_and_the_node_runs_on():
    """A CPU that does not exist is refused with the reason; the rest still applies."""
    g = _in_child("import json; from swingloop.bus.rt import configure; "
                  "from swingloop.bus.scenario import "
                  "BusParams; import dataclasses; b = dataclasses.replace(BusParams(), "
                  "cpus_plant='999'); print(json.dumps(configure('plant', b).as_dict()))")
    assert g["cpus"] == "any" and any("999" in r for r in g["refused"])


@pytest.mark.skipif(os.geteuid() != 0 or not Path("/usr/bin/setpriv").exists(),
                    reason="needs root and setpriv to drop the capability")
def test_realtime_scheduling_refused_without_the_capability():
    code = ("import json, dataclasses; from swingloop.bus.rt import configure; "
            "from swingloop.bus.scenario "
            "import BusParams; b = dataclasses.replace(BusParams(), sched='fifo', "
            "mlock=True); print(json.dumps(configure('plant', b).as_dict()))")
    # root without any capability (the uid stays, so the checkout stays readable wherever
    # it was cloned): no CAP_SYS_NICE, RLIMIT_RTPRIO 0 here
    r = subprocess.run(["/usr/bin/setpriv", "--inh-caps=-all", "--bounding-set=-all",
                        sys.executable, "-c", code], capture_output=True, text=True,
                       timeout=60, cwd=ROOT, env={**os.environ, "PYTHONPATH": str(ROOT)})
    assert r.returncode == 0, r.stderr
    g = json.loads(r.stdout)
    assert g["sched"] == "other"
    assert any("SCHED_FIFO" in x for x in g["refused"])


def test_granted_settings_are_what_the_kernel_reports():
    """Where realtime scheduling is permitted, every thread of the process has it."""
    code = ("import json, os, dataclasses, threading; from swingloop.bus.rt import configure; "
            "from swingloop.bus.scenario import BusParams; t = threading.Thread(target=lambda: "
            "__import__('time').sleep(2)); t.start(); b = dataclasses.replace(BusParams(), "
            "sched='fifo'); g = configure('controller', b).as_dict(); g['policies'] = "
            "sorted({os.sched_getscheduler(int(x)) for x in os.listdir('/proc/self/task')}); "
            "print(json.dumps(g))")
    g = _in_child(code)
    if g["refused"]:
        pytest.skip(f"realtime scheduling not permitted here: {g['refused']}")
    assert g["sched"] == "fifo 70" and g["policies"] == [os.SCHED_FIFO]


def test_doctor_reports_every_role(run_cli):
    r = run_cli("doctor", "--rt", "--no-probe", "--json")
    assert r.returncode in (0, 1), r.stderr
    d = json.loads(r.stdout)
    assert set(d["roles"]) == {"plant", "controller", "pmu", "recorder", "viewer"}
    assert d["all_granted"] == (r.returncode == 0)
    assert d["system"]["cpus"] == os.cpu_count()


def test_ingress_refuses_oversized_unread_and_rate_limits():
    ing = Ingress(rate=100.0, burst=5)
    assert isinstance(ing.admit(MAX_PAYLOAD + 1, 0.0), Exception)  # it takes a token too
    got = [ing.admit(10, 0.0) for _ in range(10)]  # a burst at one instant
    assert got.count(None) == 4 and got.count(DROPPED) == 6
    assert ing.admit(10, 0.05) is None  # 50 ms later: 5 more tokens
    d = ing.as_dict()
    assert d == {"payloads": 12, "bytes": MAX_PAYLOAD + 1 + 110, "too_large": 1,
                 "rate_limited": 6, "inbox_full": 0}


def test_configure_without_settings_changes_nothing():
    g = _in_child("import json; from swingloop.bus.rt import configure; "
                  "from swingloop.bus.scenario import "
                  "BusParams; print(json.dumps(configure('recorder', BusParams()).as_dict()))")
    assert g["sched"] == "other" and not g["refused"] and g["gc"] == "auto" and not g["mlock"]


def test_a_timing_message_with_ragged_lists_is_rejected_not_drawn():
    from recordings.viewer import Converter
    from swingloop.bus.messages import MessageError, Timing, decode, encode, make

    good = make(Timing, seq=0, t=0.0, k0=0, step=0.001, late_us=[1.0, 2.0],
                work_us=[3.0, 4.0], bus_us=[5.0, 6.0], overruns=0)
    ragged = encode(good).replace(b'"bus_us":[5.0,6.0]', b'"bus_us":[5.0]')
    with pytest.raises(MessageError, match="one per step"):
        decode(Timing, ragged)
    conv = Converter()
    conv.feed("swingloop/r/plant/timing", ragged, 0)
    conv.feed("swingloop/r/plant/timing", encode(good), 0)
    assert conv.skipped == 1 and conv.cols["/timing/bus_ms"][1] == [0.005, 0.006]


def test_published_ring_is_bounded_and_keeps_the_first_instant():
    r = Published(size=8)
    r.put(3, 100)
    r.put(3, 999)  # a lockstep re-publish: the first instant stays
    assert r.get(3) == 100 and r.get(4) is None
    for k in range(4, 20):
        r.put(k, k * 10)
    assert r.get(3) is None  # overwritten: too old to tell (counted as forged)
    assert r.get(19) == 190 and len(r.seq) == 8


def test_forged_commands_cannot_move_the_round_trip(tmp_path):
    """A client that answers every measurement with valid commands carrying arbitrary
    stamps beside the real controller: stale and future ``answers``, and answers to the
    frame just taken, before the controller's 14 ms uplink has delivered it (so to a frame
    the device never received: forged). The plant's round trip is its own clock's, so the
    forged stamps enter nothing (under wire v1 the plant took the stamps of every valid
    command); every command is counted once, as a first answer (timed) or apart."""
    scn = resolve("paper_smes").replace(sim__duration=3.0, uplink__delay=0.014)
    run = Run(tmp_path, scn, clock="realtime")
    keys, rng = Keys("t"), random.Random(5)
    sent = {"stale": 0, "future": 0, "forged": 0}
    with running(run), bus_client(run.port) as s:
        q = subscribe(s, keys.measurement)
        first(q)
        pub = publisher(s, keys.command("smes"))
        stop = threading.Event()

        def forge() -> None:
            while not stop.is_set() and sum(sent.values()) < 6000:  # bounded
                try:
                    m = decode(Measurement, q.get(timeout=0.5))
                except queue.Empty:  # the run is over
                    continue
                for kind, answers in (("stale", max(0, m.seq - 50)),
                                      ("future", m.seq + 10**6), ("forged", m.seq)):
                    pub.put(encode(make(command_type("smes"), seq=rng.randrange(10**9),
                                        t=rng.uniform(0, 1e6), wall_ns=rng.randrange(2**62),
                                        answers=answers, u_P=0.0, u_Q=0.0)))
                    sent[kind] += 1

        th = threading.Thread(target=forge, daemon=True)
        th.start()
        assert run.wait("plant", timeout=120) == 0
        stop.set()
        th.join(timeout=10)
        assert run.wait("smes", timeout=30) == 0
    p, c = run.summary("plant"), run.summary("smes")
    rtt = p["rtt_ms"]["smes"]
    assert sent["stale"] > 1000 and p["ingress"]["smes"]["rate_limited"] == 0
    # every command accounted for exactly once; only first valid answers are timed
    assert p["rejected"].get("smes:future", 0) == sent["future"]
    stale, forged = p["stale"].get("smes", 0), p["forged"].get("smes", 0)
    # most arrive before the uplink delivers their frame (a forger that fell behind on a
    # loaded machine sends some after the controller answered: those are stale)
    assert forged > sent["forged"] // 2
    taken = rtt["n"] + stale + forged  # what the plant took in before its last step
    sent_all = c["commands_sent"] + sent["stale"] + sent["forged"]
    in_flight = sent_all - taken  # answers to its last frames
    assert 0 <= in_flight <= 25, (taken, c["commands_sent"], sent)
    assert rtt["n"] <= p["measurements_published"]
    # a forged stamp of up to 2**62 ns would put years into the figure: it is the plant's
    # own publication-to-arrival time, bounded by the run's wall time
    assert 0 <= rtt["p50"] <= rtt["max"] <= 1e3 * p["wall_s"]


def _recorded_timing() -> list[list[float]]:
    """The per-step late, work and bus times (us) of the golden recording's plant/timing."""
    from recordings.legacy import read as read_message
    from recordings.mcapio import iter_records

    cols: list[list[float]] = [[], [], []]
    for r in iter_records(ROOT / "tests/data/golden.mcap"):
        if r.topic.endswith("plant/timing"):
            m = read_message(Timing, r.data)
            for col, xs in zip(cols, (m.late_us, m.work_us, m.bus_us), strict=True):
                col.extend(xs)
    return cols


def test_histogram_percentiles_are_within_its_resolution_of_the_exact_ones():
    """On a recorded run's step timing (and a synthetic heavy tail): every percentile the
    fixed-size histogram reports is within its stated resolution of the exact nearest-rank
    value; n, mean and max are exact."""
    rng = random.Random(7)
    tail = [int(rng.paretovariate(1.2) * 20_000) for _ in range(50_000)]
    series = [[int(x * 1000) for x in col] for col in _recorded_timing()] + [tail]
    assert all(len(s) >= 20 for s in series)
    for xs in series:
        exact, got = percentiles(xs), Histogram().extend(xs).percentiles()
        assert got["n"] == exact["n"] and got["max"] == exact["max"]
        assert got["mean"] == pytest.approx(exact["mean"], rel=1e-12)
        for k in ("p50", "p90", "p99"):
            assert abs(got[k] - exact[k]) <= max(Histogram.RELATIVE * exact[k], 1.0), k


def test_histogram_buckets_tile_the_range_and_merge_adds():
    prev = -1
    for i in range(len(Histogram().counts) - 1):
        lo, hi = Histogram.bucket(i)
        assert lo == prev + 1 and Histogram.index(lo) == Histogram.index(hi) == i
        assert hi - lo <= max(lo * 2 * Histogram.RELATIVE, 0)  # width <= 1/128 of its edge
        prev = hi
    a, b = Histogram(EDGES_NS).extend(range(0, 10**7, 997)), Histogram(EDGES_NS).extend(
        [5, 10**9, 3 * 10**12])
    both = Histogram(EDGES_NS).extend([*range(0, 10**7, 997), 5, 10**9, 3 * 10**12])
    a.merge(b)
    assert (a.counts, a.coarse, a.n, a.total, a.lo, a.hi) == (
        both.counts, both.coarse, both.n, both.total, both.lo, both.hi)
    assert histogram(both) == histogram([*range(0, 10**7, 997), 5, 10**9, 3 * 10**12])
