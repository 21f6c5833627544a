"""Memory stays bounded whatever a run's length: every node (plant, both controllers, the
recorder) runs in lockstep under Python's allocation tracing for two run lengths, and the
bytes each holds after its early mark grow by no more than a bound that a list kept per step
would break many times over. No wall-clock assertion (the hour-long figures are
``bench/soak.py``'s)."""

from __future__ import annotations

import pytest

from bus.memory import EARLY
from bus.messages import Timing
from bus.stats import Histogram, percentiles
from recordings.legacy import read as read_message
from recordings.mcapio import iter_records
from swingloop.scenario import resolve
from tests.busutil import Run, running

SHORT, LONG = 4000, 10000  # steps (1 ms each): both well past the early mark
PER_STEP_BOUND = 8  # bytes a node may gain per extra step (one int per step is ~36)
PER_CHUNK_BOUND = 256  # the recorder: bytes per chunk of the file's index (one per flush)
NODES = ("plant", "smes", "sssc", "recorder")


def _run(tmp, steps: int) -> dict[str, dict]:
    scn = resolve("both").replace(sim__duration=steps * 1e-3)
    run = Run(tmp, scn, clock="lockstep", record=True)
    with running(run):
        for name in ("plant", "smes", "sssc", "recorder"):
            assert run.wait(name, timeout=900) == 0, run.log(name)
    return {n: run.summary(n) for n in NODES}


def _growth_kb(summary: dict) -> float:
    mem = summary["memory"]
    assert mem["python_traced_kb"] is not None and "early" in mem, mem
    return mem["python_traced_kb"] - mem["early"]["python_traced_kb"]


@pytest.mark.slow
def test_no_node_grows_with_the_run_length(tmp_path, monkeypatch):
    monkeypatch.setenv("PYTHONTRACEMALLOC", "1")  # every node traces its allocations
    (tmp_path / "short").mkdir()
    (tmp_path / "long").mkdir()
    short, long = _run(tmp_path / "short", SHORT), _run(tmp_path / "long", LONG)
    assert short["plant"]["steps"] == SHORT and long["plant"]["steps"] == LONG
    assert long["plant"]["memory"]["early"]["at"] == EARLY
    bound_kb = PER_STEP_BOUND * (LONG - SHORT) / 1e3
    extra = {n: _growth_kb(long[n]) - _growth_kb(short[n]) for n in NODES}
    # the recorder also holds the file's chunk index, which grows per flush (wall time),
    # packed; the bytearray holding it grows by over-allocation: up to 1/8 more
    chunks = long["recorder"]["memory"]["index_chunks"]
    assert long["recorder"]["memory"]["index_kb"] <= PER_CHUNK_BOUND * chunks / 1e3
    bounds = {n: bound_kb + (1.125 * PER_CHUNK_BOUND * chunks / 1e3 if n == "recorder"
                             else 0.0) for n in NODES}
    print(f"growth beyond the early mark, long minus short run (kB): {extra}; bounds "
          f"{bounds}; recorder index {chunks} chunks")
    sites = {n: long[n]["memory"]["growth_sites"] for n in NODES}  # where to look if not
    for n in NODES:  # whole, in the captured output (an assertion's repr is cut short)
        print(f"{n} growth sites, long run: {sites[n]}")
        print(f"{n} growth sites, short run: {short[n]['memory']['growth_sites']}")
    assert all(isinstance(v, list) and len(v) <= 5 for v in sites.values()), sites
    assert all(extra[n] <= bounds[n] for n in NODES), (extra, bounds, sites)

    # the long run's recording holds every step's timing: the summary's percentiles (from
    # fixed-size histograms) are within the stated resolution of the exact ones
    cols: dict[str, list[int]] = {"late_ms": [], "work_ms": [], "bus_ms": []}
    for r in iter_records(tmp_path / "long" / "r.mcap"):
        if r.topic.endswith("plant/timing"):
            m = read_message(Timing, r.data)
            for key, xs in zip(cols, (m.late_us, m.work_us, m.bus_us), strict=True):
                cols[key].extend(round(x * 1000) for x in xs)
    tm = long["plant"]["timing"]
    for key, xs in cols.items():
        assert len(xs) == tm[key]["n"] >= LONG  # every instant the clock timed (n + 1)
        exact, got = percentiles(xs, 1e-6), tm[key]
        assert got["n"] == exact["n"] and got["max"] == pytest.approx(exact["max"])
        for q in ("p50", "p90", "p99"):
            assert abs(got[q] - exact[q]) <= max(Histogram.RELATIVE * exact[q], 1e-6) + 1e-9
