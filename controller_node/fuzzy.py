"""Mamdani fuzzy inference, vectorised over a batch.

Membership functions: triangle, trapezoid and the two shoulders. Inference: min for AND,
min (clipping) for implication, max aggregation, centroid defuzzification of the aggregate
sampled on a fixed grid of the output universe (the exact centroid of its piecewise-linear
interpolant, as scikit-fuzzy computes it). ``RuleBase.evaluate(x1, x2)`` takes arrays of
shape (n,) and returns (n,) outputs; ``evaluate_one`` is the scalar fast path of the node.

Rule bases are data (see ``controller_node/rules/*.toml``) and are validated when built:
a missing cell, an unknown label or a duplicate rule is an error that names it.
"""

from __future__ import annotations

import tomllib
from collections.abc import Mapping, Sequence
from dataclasses import dataclass
from importlib import resources
from typing import Any

import numpy as np

from bus.errors import ParameterError

MF_KINDS = {"triangle": 3, "trapezoid": 4, "left": 2, "right": 2}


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

    def scalar(self, x: float) -> float:
        """Membership of one float (the node path: no numpy call)."""
        p = self.points
        if self.kind == "triangle":
            return min(_ramp1(x, p[0], p[1]), 1.0 - _ramp1(x, p[1], p[2]))
        if self.kind == "trapezoid":
            return min(_ramp1(x, p[0], p[1]), 1.0 - _ramp1(x, p[2], p[3]))
        if self.kind == "left":
            return 1.0 - _ramp1(x, p[0], p[1])
        return _ramp1(x, p[0], p[1])

    def __call__(self, x: np.ndarray) -> np.ndarray:
        p = self.points
        if self.kind == "triangle":
            a, b, c = p
            return np.maximum(np.minimum(_ramp(x, a, b), 1.0 - _ramp(x, b, c)), 0.0)
        if self.kind == "trapezoid":
            a, b, c, d = p
            return np.maximum(np.minimum(_ramp(x, a, b), 1.0 - _ramp(x, c, d)), 0.0)
        if self.kind == "left":
            return 1.0 - _ramp(x, p[0], p[1])
        return _ramp(x, p[0], p[1])


def _ramp1(x: float, a: float, b: float) -> float:
    if b <= a:
        return 1.0 if x >= a else 0.0
    r = (x - a) / (b - a)
    return 0.0 if r <= 0.0 else 1.0 if r >= 1.0 else r


def _ramp(x: np.ndarray, a: float, b: float) -> np.ndarray:
    """0 below a, 1 above b, linear between (a step at a when a == b)."""
    if b <= a:
        return (x >= a).astype(float)
    r = (x - a) / (b - a)
    return np.minimum(np.maximum(r, 0.0), 1.0)


@dataclass(frozen=True)
class Variable:
    name: str
    sets: Mapping[str, MF]

    def memberships(self, x: np.ndarray) -> np.ndarray:
        """(n_sets, n) degrees of membership."""
        return np.stack([mf(x) for mf in self.sets.values()])


class RuleBase:
    """Two inputs, one output, a complete decision table."""

    def __init__(self, name: str, in1: Variable, in2: Variable, out: Variable,
                 universe: tuple[float, float], table: Mapping[str, Sequence[str]],
                 resolution: int = 301) -> None:
        self.name, self.in1, self.in2, self.out = name, in1, in2, out
        self.grid = np.linspace(universe[0], universe[1], resolution)
        self.mu_out = out.memberships(self.grid)  # (n_out_sets, n_grid)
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
        self.rules = np.array(rules, dtype=np.intp)  # (n_rules, 3)
        self._by_out = [self.rules[self.rules[:, 2] == s] for s in range(len(lo))]
        self._mf1 = [mf.scalar for mf in in1.sets.values()]
        self._mf2 = [mf.scalar for mf in in2.sets.values()]
        self._rules_py = [tuple(int(v) for v in r) for r in rules]
        self._n_out = len(lo)
        # the batched path: rules grouped by output set, and each set's support on the grid
        order = np.argsort(self.rules[:, 2], kind="stable")
        self._r1, self._r2 = self.rules[order, 0], self.rules[order, 1]
        outs = self.rules[order, 2]
        self._starts = np.flatnonzero(np.diff(outs, prepend=-1))
        self._sets = [(int(o), *self._support(int(o))) for o in outs[self._starts]]

    def _support(self, s: int) -> tuple[int, int]:
        nz = np.flatnonzero(self.mu_out[s] > 0)
        return (int(nz[0]), int(nz[-1]) + 1) if len(nz) else (0, 0)

    def strengths(self, x1: Any, x2: Any) -> np.ndarray:
        """(n_out_sets, n) firing strength of each output set (max over its rules)."""
        m1 = self.in1.memberships(np.atleast_1d(np.asarray(x1, dtype=float)))
        m2 = self.in2.memberships(np.atleast_1d(np.asarray(x2, dtype=float)))
        n = m1.shape[1]
        out = np.zeros((len(self._by_out), n))
        for s, r in enumerate(self._by_out):
            if len(r):
                out[s] = np.max(np.minimum(m1[r[:, 0]], m2[r[:, 1]]), axis=0)
        return out

    def memberships_one(self, x1: float, x2: float) -> tuple[list[float], list[float]]:
        """Input memberships of one sample (shareable between rule bases on the same inputs)."""
        return [f(x1) for f in self._mf1], [f(x2) for f in self._mf2]

    def evaluate_one(self, x1: float, x2: float) -> float:
        """Scalar fast path of :meth:`evaluate` (same arithmetic, floats until the centroid)."""
        return self.infer_one(*self.memberships_one(x1, x2))

    def infer_one(self, m1: list[float], m2: list[float]) -> float:
        """Inference and centroid from precomputed input memberships."""
        w = [0.0] * self._n_out
        for i, j, o in self._rules_py:
            v = m1[i] if m1[i] < m2[j] else m2[j]
            if v > w[o]:
                w[o] = v
        if not any(w):
            return 0.0
        agg = np.minimum(np.array(w)[:, None], self.mu_out).max(axis=0)
        area = agg @ self._w_area
        return float(agg @ self._w_moment / area) if area > 0 else 0.0

    def memberships(self, x1: Any, x2: Any) -> tuple[np.ndarray, np.ndarray]:
        """Input memberships over samples, (n_sets, n) each (shareable between rule bases
        on the same inputs, like :meth:`memberships_one`)."""
        return (self.in1.memberships(np.atleast_1d(np.asarray(x1, dtype=float))),
                self.in2.memberships(np.atleast_1d(np.asarray(x2, dtype=float))))

    def infer(self, m1: np.ndarray, m2: np.ndarray) -> np.ndarray:
        """:meth:`infer_one` over samples: each output set fires with the max over its
        rules of min(m1, m2); the aggregate (max of the clipped sets) is built on each
        set's support only, then its centroid."""
        fire = np.maximum.reduceat(np.minimum(m1[self._r1], m2[self._r2]), self._starts,
                                   axis=0)
        agg = np.zeros((m1.shape[1], len(self.grid)))
        for w, (s, lo, hi) in zip(fire, self._sets, strict=True):
            if hi > lo:
                part = agg[:, lo:hi]
                np.maximum(part, np.minimum(w[:, None], self.mu_out[s, lo:hi]), out=part)
        # row sums, not a BLAS product: a lane's value must not depend on the other rows
        area = (agg * self._w_area).sum(axis=1)
        num = (agg * self._w_moment).sum(axis=1)
        return np.where(area > 0, num / np.where(area > 0, area, 1.0), 0.0)

    def evaluate(self, x1: Any, x2: Any) -> np.ndarray:
        """Crisp outputs, shape (n,): centroid of the max-aggregated clipped output sets.

        Where no rule fires at all the output is 0 (no action).
        """
        return self.infer(*self.memberships(x1, x2))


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
