"""Mamdani fuzzy inference, compiled (numba).

Membership functions: triangle, trapezoid and the two shoulders. Inference: min for AND,
min (clipping) for implication, max aggregation, centroid defuzzification of the aggregate
sampled on a fixed grid of the output universe (the exact centroid of its piecewise-linear
interpolant, as scikit-fuzzy computes it).

Rule bases are data (see ``controller_node/rules/*.toml``) and are validated when built:
a missing cell, an unknown label or a duplicate rule is an error that names it. A built
:class:`RuleBase` carries its compiled form, ``rb.data`` (a tuple of arrays: the input sets,
the rules, the output sets on the grid and the centroid weights), which :func:`memberships_k`
and :func:`infer_k` evaluate; ``evaluate_one`` and ``evaluate`` call them from Python.
"""

from __future__ import annotations

import tomllib
from collections.abc import Mapping, Sequence
from dataclasses import dataclass
from importlib import resources
from typing import Any

import numpy as np

from swingloop.bus.errors import ParameterError
from swingloop.bus.jit import njit

MF_KINDS = {"triangle": 3, "trapezoid": 4, "left": 2, "right": 2}  # kind codes 0..3
TRIANGLE, TRAPEZOID, LEFT, RIGHT = range(4)


@njit
def _min(a: float, b: float) -> float:
    return b if b < a else a


@njit
def _ramp(x: float, a: float, b: float) -> float:
    """0 below a, 1 above b, linear between (a step at a when a == b)."""
    if b <= a:
        return 1.0 if x >= a else 0.0
    r = (x - a) / (b - a)
    return 0.0 if r <= 0.0 else 1.0 if r >= 1.0 else r


@njit
def membership_k(mf: np.ndarray, i: int, x: float) -> float:
    """Membership of x in set i of a variable (``mf`` rows: kind code, points)."""
    kind, a, b, c, d = mf[i, 0], mf[i, 1], mf[i, 2], mf[i, 3], mf[i, 4]
    if kind == TRIANGLE:
        return _min(_ramp(x, a, b), 1.0 - _ramp(x, b, c))
    if kind == TRAPEZOID:
        return _min(_ramp(x, a, b), 1.0 - _ramp(x, c, d))
    if kind == LEFT:
        return 1.0 - _ramp(x, a, b)
    return _ramp(x, a, b)


@njit
def memberships_k(mf: np.ndarray, x: float) -> np.ndarray:
    """Degrees of membership of x in each set of a variable."""
    out = np.empty(mf.shape[0])
    for i in range(mf.shape[0]):
        out[i] = membership_k(mf, i, x)
    return out


@njit
def infer_k(data: Any, m1: np.ndarray, m2: np.ndarray) -> float:
    """Inference and centroid from the input memberships (shareable between rule bases on
    the same inputs): each output set fires with the max over its rules of min(m1, m2);
    the aggregate is the max of the clipped sets; 0 when no rule fires."""
    rules, mu, w_area, w_moment, support = data[2], data[3], data[4], data[5], data[6]
    w, agg = data[7], data[8]  # the rule base's workspace (not re-entrant)
    n_out = mu.shape[0]
    w[:] = 0.0
    for r in range(rules.shape[0]):
        i, j, o = rules[r, 0], rules[r, 1], rules[r, 2]
        v = m1[i] if m1[i] < m2[j] else m2[j]
        if v > w[o]:
            w[o] = v
    # the aggregate on the fired sets' supports only (elsewhere it is 0 and adds nothing)
    lo, hi = mu.shape[1], 0
    for o in range(n_out):
        if w[o] != 0.0:
            lo, hi = min(lo, support[o, 0]), max(hi, support[o, 1])
    agg[lo:hi] = 0.0
    for o in range(n_out):
        wo = w[o]
        if wo != 0.0:
            a = support[o, 0]
            row, seg = mu[o, a:], agg[a:]  # from 0, branch-free: the compiler vectorises it
            for g in range(support[o, 1] - a):
                v = _min(wo, row[g])
                c = seg[g]
                seg[g] = v if v > c else c
    if hi <= lo:
        return 0.0
    # four interleaved partial sums (from lo, in steps of 4), added in order at the end:
    # a fixed order that does not wait on one addition at a time
    a0 = a1 = a2 = a3 = 0.0
    m0 = m1_ = m2_ = m3 = 0.0
    g = lo
    while g + 3 < hi:
        a0 += agg[g] * w_area[g]
        a1 += agg[g + 1] * w_area[g + 1]
        a2 += agg[g + 2] * w_area[g + 2]
        a3 += agg[g + 3] * w_area[g + 3]
        m0 += agg[g] * w_moment[g]
        m1_ += agg[g + 1] * w_moment[g + 1]
        m2_ += agg[g + 2] * w_moment[g + 2]
        m3 += agg[g + 3] * w_moment[g + 3]
        g += 4
    while g < hi:
        a0 += agg[g] * w_area[g]
        m0 += agg[g] * w_moment[g]
        g += 1
    area = (a0 + a1) + (a2 + a3)
    moment = (m0 + m1_) + (m2_ + m3)
    return moment / area if area > 0 else 0.0


@njit
def on_grid_k(mf: np.ndarray, grid: np.ndarray) -> np.ndarray:
    """(n_sets, len(grid)) degrees of membership of each grid point."""
    out = np.empty((mf.shape[0], grid.shape[0]))
    for i in range(mf.shape[0]):
        for g in range(grid.shape[0]):
            out[i, g] = membership_k(mf, i, grid[g])
    return out


@njit
def evaluate_k(data: Any, x1: float, x2: float) -> float:
    """The crisp output for inputs (x1, x2)."""
    return infer_k(data, memberships_k(data[0], x1), memberships_k(data[1], x2))


@dataclass(frozen=True)
class MF:
    """One membership function.

    ``triangle (a, b, c)``: 0 at a, 1 at b, 0 at c. ``trapezoid (a, b, c, d)``: rises a->b,
    1 on [b, c], falls c->d. ``left (a, b)``: 1 at or below a, falls to 0 at b.
    ``right (a, b)``: 0 at or below a, rises to 1 at b.
    """

    kind: str
    points: tuple[float, ...]

    def __post_init__(self) -> None:
        if self.kind not in MF_KINDS:
            raise ParameterError(f"unknown membership kind {self.kind!r} "
                                 f"(known: {', '.join(MF_KINDS)})")
        if len(self.points) != MF_KINDS[self.kind]:
            raise ParameterError(f"{self.kind} needs {MF_KINDS[self.kind]} points, got "
                                 f"{self.points!r}")
        if any(b < a for a, b in zip(self.points, self.points[1:], strict=False)):
            raise ParameterError(f"{self.kind} points {self.points!r} must be non-decreasing")

    def row(self) -> list[float]:
        """kind code, then the points (padded to four)."""
        pts = list(self.points) + [0.0] * (4 - len(self.points))
        return [float(list(MF_KINDS).index(self.kind)), *pts]


@dataclass(frozen=True)
class Variable:
    name: str
    sets: Mapping[str, MF]

    def table(self) -> np.ndarray:
        """(n_sets, 5): each set's kind code and points (the compiled form)."""
        return np.array([mf.row() for mf in self.sets.values()])

    def on(self, x: np.ndarray) -> np.ndarray:
        """(n_sets, len(x)) degrees of membership of the points x."""
        return on_grid_k(self.table(), np.asarray(x, dtype=float))


class RuleBase:
    """Two inputs, one output, a complete decision table."""

    def __init__(self, name: str, in1: Variable, in2: Variable, out: Variable,
                 universe: tuple[float, float], table: Mapping[str, Sequence[str]],
                 resolution: int = 301) -> None:
        self.name, self.in1, self.in2, self.out = name, in1, in2, out
        self.grid = np.linspace(universe[0], universe[1], resolution)
        self.mu_out = out.on(self.grid)  # (n_out_sets, n_grid)
        # Centroid of the piecewise-linear aggregate (exact between grid points, as
        # scikit-fuzzy computes it): area = agg @ w_area, moment = agg @ w_moment.
        x, h = self.grid, np.diff(self.grid)
        self._w_area = np.zeros_like(x)
        self._w_area[:-1] += h / 2
        self._w_area[1:] += h / 2
        self._w_moment = np.zeros_like(x)
        self._w_moment[:-1] += h / 6 * (2 * x[:-1] + x[1:])
        self._w_moment[1:] += h / 6 * (x[:-1] + 2 * x[1:])
        l1, l2, lo = list(in1.sets), list(in2.sets), list(out.sets)
        for row in table:
            if row not in in1.sets:
                raise ParameterError(f"{name}: unknown {in1.name} label {row!r} in the table "
                                     f"(known: {', '.join(l1)})")
        rules = []
        for i, a in enumerate(l1):
            if a not in table:
                raise ParameterError(f"{name}: the table has no row for {in1.name} = {a!r}")
            cells = list(table[a])
            if len(cells) != len(l2):
                raise ParameterError(f"{name}: row {a!r} has {len(cells)} cells, expected "
                                     f"{len(l2)} ({in2.name}: {', '.join(l2)})")
            for j, c in enumerate(cells):
                if c not in out.sets:
                    raise ParameterError(f"{name}: cell ({a}, {l2[j]}) = {c!r} is not an "
                                         f"{out.name} label (known: {', '.join(lo)})")
                rules.append((i, j, lo.index(c)))
        self.rules = np.array(rules, dtype=np.int64)  # (n_rules, 3)
        nz = [np.flatnonzero(m > 0) for m in self.mu_out]
        support = np.array([(z[0], z[-1] + 1) if len(z) else (0, 0) for z in nz],
                           dtype=np.int64).reshape(len(nz), 2)
        # the compiled form; its last two arrays are the inference's workspace
        self.data = (in1.table(), in2.table(), self.rules, np.ascontiguousarray(self.mu_out),
                     self._w_area, self._w_moment, support, np.zeros(len(lo)),
                     np.zeros(len(self.grid)))

    def memberships_one(self, x1: float, x2: float) -> tuple[np.ndarray, np.ndarray]:
        """Input memberships of one sample (shareable between rule bases on the same inputs)."""
        return memberships_k(self.data[0], x1), memberships_k(self.data[1], x2)

    def infer_one(self, m1: np.ndarray, m2: np.ndarray) -> float:
        """Inference and centroid from precomputed input memberships."""
        return float(infer_k(self.data, m1, m2))

    def evaluate_one(self, x1: float, x2: float) -> float:
        """The crisp output for one sample."""
        return float(evaluate_k(self.data, x1, x2))

    def evaluate(self, x1: Any, x2: Any) -> np.ndarray:
        """Crisp outputs over samples, shape (n,) (0 where no rule fires)."""
        a = np.atleast_1d(np.asarray(x1, dtype=float))
        b = np.atleast_1d(np.asarray(x2, dtype=float))
        return np.array([evaluate_k(self.data, float(p), float(q))
                         for p, q in zip(a, b, strict=True)])


def build_rule_base(name: str, spec: Mapping[str, Any], table: str,
                    scale: Mapping[str, float] | None = None, resolution: int = 301,
                    variant: str | None = None) -> RuleBase:
    """Build output ``table`` of a data spec (the TOML rule files).

    ``scale`` gives the values of named breakpoints used in the spec; ``variant`` names a
    ``[variants.NAME.TABLE]`` block whose rows replace the base table's.
    """
    scale = dict(scale or {})

    def point(v: Any) -> float:
        if isinstance(v, str):
            if v not in scale:
                raise ParameterError(f"{name}: unknown breakpoint name {v!r} "
                                     f"(known: {', '.join(sorted(scale))})")
            return float(scale[v])
        return float(v)

    def variable(key: str) -> Variable:
        try:
            vs = spec["variables"][key]
        except KeyError:
            raise ParameterError(f"{name}: missing variable {key!r}") from None
        sets = {}
        vname = vs.get("name", key)
        for label, mf in vs["sets"].items():
            try:
                sets[label] = MF(mf[0], tuple(point(v) for v in mf[1:]))
            except ParameterError as e:
                raise ParameterError(f"{name}: {vname} set {label}: {e}") from None
        return Variable(vname, sets)

    try:
        universe = tuple(float(v) for v in spec["universe"])
        cells = dict(spec["table"][table])
    except KeyError as e:
        raise ParameterError(f"{name}: missing {e.args[0]!r}") from None
    if variant is not None:
        variants = spec.get("variants", {})
        if variant not in variants:
            raise ParameterError(f"{name}: unknown table variant {variant!r} "
                                 f"(known: {', '.join(sorted(variants)) or 'none'})")
        for row, rcells in variants[variant].get(table, {}).items():
            if row not in cells:
                raise ParameterError(f"{name}: variant {variant!r} replaces unknown row {row!r}")
            cells[row] = rcells
    return RuleBase(f"{name}.{table}", variable("in1"), variable("in2"), variable("out"),
                    (universe[0], universe[1]), cells, resolution)


def load_spec(path: Any) -> dict[str, Any]:
    """Read a rule-base TOML file (a path, or a package resource from ``rules()``)."""
    try:
        return tomllib.loads(path.read_text(encoding="utf-8"))
    except (OSError, tomllib.TOMLDecodeError) as e:
        raise ParameterError(f"cannot load rule base {path}: {e}") from None


def rules(name: str) -> Any:
    """A bundled rule table (``controller_node/rules/<name>.toml``, package data)."""
    return resources.files("controller_node").joinpath("rules", f"{name}.toml")
