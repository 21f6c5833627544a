"""Monte Carlo campaigns: Wilson intervals, seeds independent of the split, resuming a
killed campaign, and the same results on a Dask cluster (a scheduler and two workers as
processes on 127.0.0.1)."""

from __future__ import annotations

import json
import os
import signal
import sqlite3
import subprocess
import sys
import time
from pathlib import Path

import pytest

from swingloop.montecarlo import draw, parse_vary, wilson
from tests.busutil import ROOT

CAMPAIGN = ["montecarlo", "wams_smes", "--vary", "link.delay=0.01:0.045", "--clears",
            "0.35,0.373", "--set", "study.window=2.0", "--no-progress", "--json"]

BATCHED = ["montecarlo", "paper_smes", "--vary", "link.delay=0:0.03", "--set",
           "link.jitter=0.004", "--set", "uplink.loss=burst", "--set", "uplink.drop=0.05",
           "--set", "uplink.burst=3", "--clears", "0.36,0.376", "--set", "study.window=1.5",
           "--no-progress", "--json"]


def _mc(tmp: Path, runs: int, *extra: str, timeout: float = 300) -> dict:
    r = subprocess.run([sys.executable, "-m", "swingloop.cli", *CAMPAIGN, "--runs", str(runs),
                        "--out", str(tmp), *extra], cwd=ROOT, capture_output=True, text=True,
                       timeout=timeout)
    assert r.returncode == 0, r.stdout + r.stderr
    return json.loads(r.stdout)


def _rows(tmp: Path) -> list[tuple]:
    with sqlite3.connect(tmp / "campaign.sqlite") as db:
        return list(db.execute("SELECT idx, params, results FROM runs ORDER BY idx"))


@pytest.mark.parametrize("k, n", [(0, 10), (5, 10), (10, 10), (81, 100), (3, 1000)])
def test_wilson_interval_is_the_score_test_inversion(k, n):
    """The interval is the set of p the score test does not reject: its ends solve
    |k/n - p| = z sqrt(p (1 - p) / n) (found here by root finding, not by the formula)."""
    from scipy.optimize import brentq
    from scipy.stats import norm

    z, ph = norm.ppf(0.975), k / n

    def g(p):
        return abs(ph - p) - z * (p * (1 - p) / n) ** 0.5

    lo = 0.0 if k == 0 else brentq(g, 1e-12, ph - 1e-12)
    hi = 1.0 if k == n else brentq(g, ph + 1e-12, 1 - 1e-12)
    a, b = wilson(k, n)
    assert a == pytest.approx(lo, abs=1e-9) and b == pytest.approx(hi, abs=1e-9)
    assert wilson(5, 10)[0] == pytest.approx(0.2366, abs=1e-4)  # the textbook example


def test_a_runs_draws_depend_on_its_index_only():
    v = [parse_vary("link.delay=0.01:0.05"), parse_vary("network.P0=0.5:0.6")]
    a = [draw(7, i, v) for i in range(20)]
    assert a[:5] == [draw(7, i, v) for i in range(5)]  # N does not matter
    assert len({x[0]["link.delay"] for x in a}) == 20 and all(0.01 <= x[0]["link.delay"] <= 0.05
                                                               for x in a)
    assert draw(8, 0, v) != a[0]
    with pytest.raises(ValueError, match="expected SECTION.KEY=LO:HI"):
        parse_vary("link.delay=0.01")


def test_split_does_not_change_results_and_a_killed_campaign_resumes(tmp_path):
    ref = _mc(tmp_path / "ref", 16, "--jobs", "1")
    assert ref["runs"] == 16 and ref["resumed_from_store"] == 0
    per = {p["t_cl"]: p for p in ref["by_clearing_time"]}
    assert per[0.35]["stable"] > per[0.373]["stable"] > 0  # a real probability, both ends
    # a longer campaign of the same draws on two processes, killed once some runs are
    # stored, then resumed (on the step engine: one task per run and clearing time, so the
    # store fills run by run; the engines agree bit for bit). Its first 16 runs are the
    # reference's: a run's draws and results depend on its index alone. 64 runs, so that
    # the kill lands mid-campaign even when a loaded machine polls late.
    out, n = tmp_path / "killed", 64
    p = subprocess.Popen([sys.executable, "-m", "swingloop.cli", *CAMPAIGN, "--runs", str(n),
                          "--out", str(out), "--jobs", "2"], cwd=ROOT,
                         stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL,
                         start_new_session=True, env={**os.environ, "SWINGLOOP_ENGINE": "step"})
    deadline = time.monotonic() + 240
    stored = 0
    while time.monotonic() < deadline and p.poll() is None:  # bounded poll of the store
        try:
            stored = len(_rows(out))
        except sqlite3.Error:
            stored = 0
        if stored >= 2:
            break
        time.sleep(0.2)
    os.killpg(p.pid, signal.SIGKILL)
    p.wait(timeout=30)
    kept = len(_rows(out))
    assert 2 <= kept < n, kept
    res = _mc(out, n)
    assert res["runs"] == n and res["resumed_from_store"] == kept  # stored: not recomputed
    assert _rows(out)[:16] == _rows(tmp_path / "ref")  # every run's draws and results, equal
    # another campaign in the same store is refused, naming it
    r = subprocess.run([sys.executable, "-m", "swingloop.cli", *CAMPAIGN, "--runs", "4",
                        "--out", str(out), "--root-seed", "1"], cwd=ROOT, capture_output=True,
                       text=True, timeout=120)
    assert r.returncode == 2 and "holds another campaign" in r.stderr


@pytest.fixture
def dask_cluster(tmp_path):
    pytest.importorskip("distributed")
    from bench.cluster import local_cluster

    with local_cluster(tmp_path) as address:
        yield address


def test_dask_cluster_gives_the_same_results(tmp_path, dask_cluster):
    local = _mc(tmp_path / "local", 8, "--jobs", "2")
    remote = _mc(tmp_path / "remote", 8, "--scheduler", dask_cluster)
    assert remote["by_clearing_time"] == local["by_clearing_time"]
    assert _rows(tmp_path / "remote") == _rows(tmp_path / "local")
    # the margin study too, through the environment variable
    env = {**os.environ, "DASK_SCHEDULER_ADDRESS": dask_cluster}
    args = [sys.executable, "-m", "swingloop.cli", "margin", "wams_smes", "--x",
            "link.delay=0.01:0.05:2", "--y", "uplink.drop=0,0.05", "--set", "study.window=1.0",
            "--no-progress"]
    a = subprocess.run([*args, "--out", str(tmp_path / "ma")], cwd=ROOT, env=env,
                       capture_output=True, text=True, timeout=300)
    b = subprocess.run([*args, "--out", str(tmp_path / "mb"), "--jobs", "1"], cwd=ROOT,
                       capture_output=True, text=True, timeout=300)
    assert a.returncode == 0 and b.returncode == 0, a.stderr + b.stderr
    assert (tmp_path / "ma" / "margin.json").read_bytes() == \
        (tmp_path / "mb" / "margin.json").read_bytes()
    # and a campaign on the batched engine: its passes travel to the workers whole
    runs = []
    for where, extra in (("bl", ["--jobs", "2"]), ("br", ["--scheduler", dask_cluster])):
        r = subprocess.run([sys.executable, "-m", "swingloop.cli", *BATCHED, "--runs", "16",
                            "--out", str(tmp_path / where), *extra], cwd=ROOT,
                           capture_output=True, text=True, timeout=600)
        assert r.returncode == 0, r.stdout + r.stderr
        runs.append(_rows(tmp_path / where))
    assert runs[0] == runs[1] and len(runs[0]) == 16



@pytest.mark.slow
def test_the_lanes_give_the_step_engines_campaign(tmp_path):
    """20 runs x 2 clearing times: 40 lanes of the trajectory engine, against 40 runs on the
    step engine (SWINGLOOP_ENGINE=step): the same stored draws and results, run by run."""
    out = {}
    for engine in ("auto", "step"):
        r = subprocess.run([sys.executable, "-m", "swingloop.cli", *BATCHED, "--runs", "20",
                            "--out", str(tmp_path / engine)], cwd=ROOT, capture_output=True,
                           text=True, timeout=600,
                           env={**os.environ, "SWINGLOOP_ENGINE": engine})
        assert r.returncode == 0, r.stdout + r.stderr
        out[engine] = json.loads(r.stdout)
    per = {p["t_cl"]: p for p in out["auto"]["by_clearing_time"]}
    assert per[0.36]["stable"] > per[0.376]["stable"]  # both outcomes occur
    assert out["auto"]["by_clearing_time"] == out["step"]["by_clearing_time"]
    assert _rows(tmp_path / "auto") == _rows(tmp_path / "step")
