"""Monte Carlo campaigns: the probability of staying in synchronism over random seeds and
random parameters, with a Wilson 95 % interval, stored as the runs finish so that a killed
campaign resumes where it stopped.

Run ``i`` of a campaign with root seed ``S`` takes its own ``numpy.random.SeedSequence``:
the ``i``-th child of ``SeedSequence(S).spawn(N)`` (the child with ``spawn_key = (i,)``,
whatever N is), which gives

- the channel and PMU seeds (``link.seed``, ``uplink.seed``, ``pmu.seed``: three words of its
  state, 63 bits each), and
- each ``--vary KEY=LO:HI`` value, uniform in [LO, HI], drawn in the order given,

so a run's result depends on (scenario, vary, S, i) alone: not on N, the number of workers,
the order the runs finish in, or the machine they ran on. Each run simulates one trajectory
per clearing time ``t_cl`` (the study window) and records stable or not; the runs go through
``swingloop.verdicts``, which puts runs that differ only in channels and PMU (the seeds,
``--vary link.*``) on the batched engine, many to a pass, and any other on the scalar one.

For k stable runs out of n, the estimate is k / n and the Wilson score interval (z = 1.96)::

    centre = (k + z^2/2) / (n + z^2),  half = z sqrt(k (n - k) / n + z^2/4) / (n + z^2)

The store is one SQLite file: a ``meta`` row with the campaign's definition (a different
definition in the same file is refused) and one ``runs`` row per finished run (its varied
values, its seeds, its results), committed every ``COMMIT_EVERY`` rows or ``COMMIT_AFTER_S``
seconds and at the end or on interruption.
"""

from __future__ import annotations

import hashlib
import json
import math
import sqlite3
import time
from collections.abc import Sequence
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np

from plant_node.output import STABLE
from swingloop.bus.errors import ParameterError
from swingloop.bus.scenario import Scenario, apply_sets, to_toml
from swingloop.verdicts import verdicts

Z95 = 1.959963984540054
COMMIT_EVERY = 20  # rows, or
COMMIT_AFTER_S = 1.0  # seconds since the last commit, whichever comes first
SEED_KEYS = ("link.seed", "uplink.seed", "pmu.seed")


@dataclass(frozen=True)
class Vary:
    key: str  # SECTION.KEY
    lo: float
    hi: float


def parse_vary(text: str) -> Vary:
    """``SECTION.KEY=LO:HI``."""
    key, sep, spec = text.partition("=")
    lo, colon, hi = spec.partition(":")
    try:
        a, b = float(lo), float(hi)
    except ValueError:
        a = b = math.nan
    if not sep or "." not in key or not colon or not (math.isfinite(a) and math.isfinite(b)):
        raise ParameterError(f"--vary {text!r}: expected SECTION.KEY=LO:HI with numbers")
    if a > b:
        raise ParameterError(f"--vary {text!r}: LO must not exceed HI")
    return Vary(key.strip(), a, b)


def wilson(k: int, n: int, z: float = Z95) -> tuple[float, float]:
    """The Wilson score interval of a proportion k / n."""
    if n == 0:
        return 0.0, 1.0
    d = n + z * z
    centre = (k + z * z / 2) / d
    half = z * math.sqrt(k * (n - k) / n + z * z / 4) / d
    return max(0.0, centre - half), min(1.0, centre + half)


def draw(root: int, i: int, varies: Sequence[Vary]) -> tuple[dict[str, float], list[int]]:
    """Run i's varied values and seeds (from its SeedSequence child)."""
    child = np.random.SeedSequence(root, spawn_key=(i,))
    words = child.generate_state(len(SEED_KEYS), dtype=np.uint64)
    seeds = [int(w >> np.uint64(1)) for w in words]
    rng = np.random.default_rng(child)
    values = {v.key: float(v.lo + (v.hi - v.lo) * rng.random()) for v in varies}
    return values, seeds


def run_scenario(scn: Scenario, values: dict[str, float], seeds: list[int]) -> Scenario:
    sets = [f"{k}={v!r}" for k, v in values.items()]
    sets += [f"{k}={s}" for k, s in zip(SEED_KEYS, seeds, strict=True) if k not in values]
    return apply_sets(scn, sets)


def definition(scn: Scenario, varies: Sequence[Vary], clears: Sequence[float],
               root: int) -> dict[str, Any]:
    text = to_toml(scn)
    return {"scenario": scn.name, "scenario_sha256": hashlib.sha256(text.encode()).hexdigest(),
            "vary": [[v.key, v.lo, v.hi] for v in varies], "clears": list(clears),
            "seed": root, "laws": {d: scn.control.law(d) for d in scn.control.device_list}}


class Store:
    """The campaign's SQLite file (a context manager: commits and closes on exit)."""

    def __init__(self, path: Path, defn: dict[str, Any]) -> None:
        path.parent.mkdir(parents=True, exist_ok=True)
        self.db = sqlite3.connect(path)
        # the schema in one transaction: an interrupt leaves no store or a whole one
        self.db.executescript("BEGIN; CREATE TABLE IF NOT EXISTS meta (key TEXT PRIMARY KEY, "
                              "value TEXT); CREATE TABLE IF NOT EXISTS runs (idx INTEGER "
                              "PRIMARY KEY, params TEXT NOT NULL, results TEXT NOT NULL); "
                              "COMMIT;")
        want = json.dumps(defn, sort_keys=True)
        row = self.db.execute("SELECT value FROM meta WHERE key = 'campaign'").fetchone()
        if row is None:
            self.db.execute("INSERT INTO meta VALUES ('campaign', ?)", (want,))
            self.db.commit()
        elif row[0] != want:
            self.db.close()
            raise ParameterError(f"{path} holds another campaign ({row[0]}); give a new --out "
                                 "or delete it")
        self.pending = 0
        self.last_commit = time.monotonic()

    def done(self) -> set[int]:
        return {r[0] for r in self.db.execute("SELECT idx FROM runs")}

    def add(self, i: int, params: dict[str, Any], results: list[Any]) -> None:
        self.db.execute("INSERT OR REPLACE INTO runs VALUES (?, ?, ?)",
                        (i, json.dumps(params), json.dumps(results)))
        self.pending += 1
        now = time.monotonic()
        if self.pending >= COMMIT_EVERY or now - self.last_commit >= COMMIT_AFTER_S:
            self.db.commit()
            self.pending, self.last_commit = 0, now

    def rows(self, n: int) -> list[tuple[int, dict[str, Any], list[Any]]]:
        return [(i, json.loads(p), json.loads(r)) for i, p, r in self.db.execute(
            "SELECT idx, params, results FROM runs WHERE idx < ? ORDER BY idx", (n,))]

    def __enter__(self) -> Store:
        return self

    def __exit__(self, *exc: object) -> None:
        self.db.commit()
        self.db.close()


def campaign(scn: Scenario, *, runs: int, varies: Sequence[Vary], clears: Sequence[float],
             root: int, store_path: Path, jobs: int | None = None, progress: Any = None,
             scheduler: str | None = None) -> dict[str, Any]:
    """Run (or resume) a campaign of ``runs`` runs; returns the summary."""
    if runs < 1:
        raise ParameterError(f"--runs {runs}: need at least 1")
    for v in varies:  # a bad key or an out-of-range bound fails before any run
        for x in (v.lo, v.hi):
            apply_sets(scn, [f"{v.key}={x!r}"])
    clears = tuple(float(c) for c in clears)
    defn = definition(scn, varies, clears, root)
    with Store(store_path, defn) as store:
        done = store.done()
        todo = [i for i in range(runs) if i not in done]
        params = {i: draw(root, i, varies) for i in todo}
        scns = {i: run_scenario(scn, *params[i]) for i in todo}
        items = [((i, j), scns[i], c) for i in todo for j, c in enumerate(clears)]
        got: dict[int, dict[int, str]] = {}
        for batch in verdicts(items, jobs=jobs, progress=progress, scheduler=scheduler,
                              together=len(clears)):
            for (i, j), status in batch:
                got.setdefault(i, {})[j] = status
                if len(got[i]) == len(clears):
                    values, seeds = params[i]
                    res = [(c, got[i][k] == STABLE, got[i][k]) for k, c in enumerate(clears)]
                    store.add(int(i), {"values": values, "seeds": seeds}, res)
                    del got[i]
        rows = store.rows(runs)
    return summarize(defn, rows, resumed=len(done & set(range(runs))))


def summarize(defn: dict[str, Any], rows: list[tuple[int, dict[str, Any], list[Any]]],
              resumed: int = 0) -> dict[str, Any]:
    """Per clearing time: runs, stable, the estimate and its Wilson interval."""
    per = []
    for j, c in enumerate(defn["clears"]):
        n = len(rows)
        k = sum(1 for _, _, res in rows if res[j][1])
        lo, hi = wilson(k, n)
        bad = sum(1 for _, _, res in rows if res[j][2] == "non_finite")
        per.append({"t_cl": c, "runs": n, "stable": k, "p_stable": k / n if n else None,
                    "wilson95": [lo, hi], "non_finite": bad})
    return {"campaign": defn, "runs": len(rows), "resumed_from_store": resumed,
            "by_clearing_time": per}
