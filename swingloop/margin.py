"""The stability frontier over two impairment dimensions at one clearing time.

For a grid ``x_1 < ... < x_n`` (for example ``link.delay``) by ``y_1, ..., y_m`` (for
example ``uplink.burst`` or ``sim.control_period``) every cell runs the closed loop in
process for each seed (``link.seed``, ``uplink.seed`` and ``pmu.seed`` all set to it) with
the fault cleared at ``t_cl`` (through ``swingloop.verdicts``: cells that differ only in
channels and PMU share batched passes, the same verdicts as one by one); the cell's value
is the fraction of seeds that stay in synchronism over the study window. The frontier at
``y_j`` is the largest ``x_i`` such that every cell up to it is stable for every seed (None
when even ``x_1`` fails); a cell that is stable beyond a failing one is reported as
non-monotone.

The certificate is a JSON document that holds everything a rerun needs (the complete
scenario as TOML, the grid, the seeds, the clearing time) and the package versions, and is
written with sorted keys and no timings, so `swingloop margin --rerun CERT` recomputes it
and compares byte for byte.
"""

from __future__ import annotations

import hashlib
import json
import tomllib
from dataclasses import dataclass
from typing import Any

from swingloop.bus.errors import ParameterError
from swingloop.bus.scenario import Scenario, apply_sets, scenario_from_dict, to_toml
from swingloop.verdicts import stable_map

CERT_VERSION = 1
VERSION_PACKAGES = ("swingloop", "numpy", "scipy", "msgspec", "scikit-fuzzy")


@dataclass(frozen=True)
class Axis:
    key: str  # SECTION.KEY (a device's channel: link.smes.delay)
    values: tuple[float, ...]

    def set(self, v: float) -> str:
        return f"{self.key}={v!r}"


def parse_axis(text: str) -> Axis:
    """``KEY=LO:HI:N`` (N points, both ends included) or ``KEY=a,b,c``."""
    key, sep, spec = text.partition("=")
    key = key.strip()
    if not sep or "." not in key or not spec:
        raise ParameterError(f"axis {text!r}: expected SECTION.KEY=LO:HI:N or "
                             "SECTION.KEY=a,b,c")
    try:
        if ":" in spec:
            lo, hi, n = spec.split(":")
            k = int(n)
            if k < 2:
                raise ValueError
            a, b = float(lo), float(hi)
            vals = tuple(round(a + (b - a) * i / (k - 1), 12) for i in range(k))
        else:
            vals = tuple(float(x) for x in spec.split(","))
    except ValueError:
        raise ParameterError(f"axis {text!r}: expected LO:HI:N (N >= 2 points) or a,b,c "
                             "numbers") from None
    if list(vals) != sorted(set(vals)):
        raise ParameterError(f"axis {text!r}: values must increase")
    return Axis(key, vals)


def cell_scenario(scn: Scenario, x: Axis, xv: float, y: Axis, yv: float, seed: int
                  ) -> Scenario:
    sets = [x.set(xv), y.set(yv)]
    sets += [f"{s}.seed={seed}" for s in ("link", "uplink", "pmu")
             if f"{s}.seed" not in (x.key, y.key)]
    return apply_sets(scn, sets)


def frontier(stable: list[list[float]], x: Axis) -> tuple[list[float | None], list[int]]:
    """Per y row: the largest x with every cell up to it stable for every seed; and the
    rows with a stable cell beyond a failing one."""
    out, odd = [], []
    for j, row in enumerate(stable):
        first_bad = next((i for i, v in enumerate(row) if v < 1.0), None)
        out.append(x.values[-1] if first_bad is None else
                   (None if first_bad == 0 else x.values[first_bad - 1]))
        if first_bad is not None and any(v > 0 for v in row[first_bad + 1:]):
            odd.append(j)
    return out, odd


def versions() -> dict[str, str]:
    from importlib.metadata import PackageNotFoundError, version

    out = {}
    for pkg in VERSION_PACKAGES:
        try:
            out[pkg] = version(pkg)
        except PackageNotFoundError:
            out[pkg] = "not installed"
    return out


def margin(scn: Scenario, x: Axis, y: Axis, *, clear: float, seeds: int = 1,
           jobs: int | None = None, progress: Any = None, scheduler: str | None = None
           ) -> dict[str, Any]:
    """The certificate (a plain dict): grid, stable fractions, frontier, provenance."""
    for ax in (x, y):  # every value must make a valid scenario: fail before the runs
        for v in ax.values:
            cell_scenario(scn, x, v if ax is x else x.values[0], y,
                          v if ax is y else y.values[0], 0)
    items = [((i, j, s), cell_scenario(scn, x, xv, y, yv, s), clear)
             for j, yv in enumerate(y.values) for i, xv in enumerate(x.values)
             for s in range(seeds)]
    res = stable_map(items, jobs=jobs, progress=progress, scheduler=scheduler)
    stable = [[sum(res[(i, j, s)] for s in range(seeds)) / seeds
               for i in range(len(x.values))] for j in range(len(y.values))]
    front, odd = frontier(stable, x)
    text = to_toml(scn)
    return {
        "certificate": CERT_VERSION,
        "scenario": {"name": scn.name, "sha256": hashlib.sha256(text.encode()).hexdigest(),
                     "toml": text},
        "laws": {d: scn.control.law(d) for d in scn.control.device_list},
        "t_cl": clear, "seeds": list(range(seeds)),
        "x": {"key": x.key, "values": list(x.values)},
        "y": {"key": y.key, "values": list(y.values)},
        "stable_fraction": stable,
        "frontier": [{"y": yv, "x_max": f} for yv, f in zip(y.values, front, strict=True)],
        "non_monotone_rows": odd,
        "versions": versions(),
    }


def dumps(cert: dict[str, Any]) -> str:
    """The certificate's bytes: sorted keys, fixed layout, a final newline."""
    return json.dumps(cert, sort_keys=True, indent=1) + "\n"


def rerun_args(cert: dict[str, Any]) -> tuple[Scenario, Axis, Axis, float, int]:
    """What a certificate says to compute (its scenario checked against its hash)."""
    try:
        text = cert["scenario"]["toml"]
        if hashlib.sha256(text.encode()).hexdigest() != cert["scenario"]["sha256"]:
            raise ParameterError("certificate: the scenario does not match its sha256")
        scn = scenario_from_dict(tomllib.loads(text), source="certificate")
        x = Axis(cert["x"]["key"], tuple(cert["x"]["values"]))
        y = Axis(cert["y"]["key"], tuple(cert["y"]["values"]))
        return scn, x, y, float(cert["t_cl"]), len(cert["seeds"])
    except (KeyError, TypeError, tomllib.TOMLDecodeError) as e:
        raise ParameterError(f"certificate: missing or malformed field ({e})") from None
