"""Memory stays bounded whatever a run's length: every node (plant, both controllers, the
recorder) runs in lockstep under Python's allocation tracing for two run lengths, and the
bytes each holds after its early mark grow by no more than a bound that a list kept per step
would break many times over. No wall-clock assertion (the hour-long figures are
``bench/soak.py``'s)."""

from __future__ import annotations

import subprocess
import sys

import pytest

from recordings.legacy import read as read_message
from recordings.mcapio import iter_records
from swingloop.bus.memory import EARLY
from swingloop.bus.messages import Timing
from swingloop.bus.stats import Histogram, percentiles
from swingloop.scenario import resolve
from tests.busutil import ROOT, Run, running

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


MAPPED = r'''
import ctypes, sys
from swingloop.bus.rt import configure
from swingloop.bus.scenario import BusParams
role, kb, N = sys.argv[1], float(sys.argv[2]), 200
g = configure(role, BusParams.from_mapping({"mmap_threshold": kb}))
libc = ctypes.CDLL(None)
libc.malloc.restype = ctypes.c_void_p
libc.malloc.argtypes = [ctypes.c_size_t]
libc.free.argtypes = [ctypes.c_void_p]
# a burst of the blocks Zenoh's receive threads take per message (52 kB, 53248 bytes
# mapped), held at once; the first ones may come from free space the arena already has
ps = [libc.malloc(52000) for _ in range(N)]
word = ctypes.sizeof(ctypes.c_size_t)
mapped = sum(ctypes.c_size_t.from_address(p - word).value & 2 != 0 for p in ps)  # IS_MMAPPED
print(g.mmap_threshold_kb, mapped)
for p in ps:
    libc.free(p)
'''


@pytest.mark.parametrize(("role", "kb", "granted", "least", "most"), [
    ("controller", 32.0, "32.0", 150, 200), ("recorder", 32.0, "32.0", 150, 200),
    ("plant", 32.0, "None", 0, 0), ("controller", 0.0, "None", 0, 0)])
def test_the_mmap_threshold_maps_a_burst_of_receive_blocks(role, kb, granted, least, most):
    """``bus.mmap_threshold``: in a controller (and the recorder) a burst of 200 blocks of
    52 kB, the size Zenoh's receive threads take per message, gets pages of its own
    (glibc's IS_MMAPPED bit in each chunk's size field; all but those the arena's free
    space already held), so they go back to the system when freed; the plant and a
    threshold of 0 keep glibc's default (every block from the arena, which keeps it)."""
    r = subprocess.run([sys.executable, "-c", MAPPED, role, str(kb)], cwd=ROOT,
                       capture_output=True, text=True, timeout=60)
    assert r.returncode == 0, r.stderr
    got, mapped = r.stdout.split()
    assert got == granted and least <= int(mapped) <= most, r.stdout
