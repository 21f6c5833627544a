"""The fuzzy engine against scikit-fuzzy (the oracle), and rule-base validation."""

from __future__ import annotations

import copy

import numpy as np
import pytest
import skfuzzy as fuzz

from controller_node.fuzzy import MF, RuleBase, build_rule_base, load_spec, rules
from controller_node.laws.fuzzy_smes import SmesController, smes_setup
from controller_node.laws.fuzzy_sssc import SsscController, sssc_setup
from swingloop.bus.errors import ParameterError
from swingloop.bus.scenario import Scenario

BIG = 1e6


def sk_membership(mf: MF, x: np.ndarray) -> np.ndarray:
    p = mf.points
    if mf.kind == "triangle":
        return fuzz.trimf(x, list(p))
    if mf.kind == "trapezoid":
        return fuzz.trapmf(x, list(p))
    if mf.kind == "left":
        return fuzz.trapmf(x, [-BIG, -BIG, p[0], p[1]])
    return fuzz.trapmf(x, [p[0], p[1], BIG, BIG])


def sk_infer(rb: RuleBase, x1: float, x2: float) -> float:
    """Mamdani by scikit-fuzzy's primitives: fmin AND/implication, fmax aggregation."""
    m1 = [sk_membership(mf, np.array([x1]))[0] for mf in rb.in1.sets.values()]
    m2 = [sk_membership(mf, np.array([x2]))[0] for mf in rb.in2.sets.values()]
    out_mfs = [sk_membership(mf, rb.grid) for mf in rb.out.sets.values()]
    agg = np.zeros_like(rb.grid)
    for i, j, o in rb.rules:
        agg = np.fmax(agg, np.fmin(np.fmin(m1[i], m2[j]), out_mfs[o]))
    return float(fuzz.defuzz(rb.grid, agg, "centroid"))


def rule_bases():
    scn = Scenario()
    sm, ss = smes_setup(scn), sssc_setup(scn)
    return {"smes.u_P": (sm.rb_p, (-0.6, 3.5), (-3.0, 3.0)),
            "smes.u_Q": (sm.rb_q, (-0.6, 3.5), (-3.0, 3.0)),
            "sssc.u": (ss.rb, (0.0, 1.5), (-2.0, 2.0))}


@pytest.mark.parametrize("name", ["smes.u_P", "smes.u_Q", "sssc.u"])
def test_engine_matches_scikit_fuzzy(name):
    rb, r1, r2 = rule_bases()[name]
    rng = np.random.default_rng(42)
    n = 1000
    x1 = rng.uniform(*r1, n)
    x2 = rng.uniform(*r2, n)
    # include the breakpoints themselves, where off-by-one errors live
    pts1 = np.array(sorted({p for mf in rb.in1.sets.values() for p in mf.points}))
    pts2 = np.array(sorted({p for mf in rb.in2.sets.values() for p in mf.points}))
    x1 = np.concatenate([x1, np.repeat(pts1, len(pts2))])
    x2 = np.concatenate([x2, np.tile(pts2, len(pts1))])
    ref = np.array([sk_infer(rb, a, b) for a, b in zip(x1, x2, strict=True)])
    batch = rb.evaluate(x1, x2)
    one = np.array([rb.evaluate_one(a, b) for a, b in zip(x1, x2, strict=True)])
    span = rb.grid[-1] - rb.grid[0]
    assert np.max(np.abs(batch - ref)) <= 1e-6 * span
    assert np.max(np.abs(one - ref)) <= 1e-6 * span
    assert np.ptp(ref) > 0.5  # the inputs exercised the table, not one corner


def test_smes_quiet_at_equilibrium_and_inside_circle():
    scn = Scenario()
    c = SmesController(smes_setup(scn))
    u_p, u_q = c.command(c.setup.delta_s, 0.0)
    assert abs(u_p[0]) < 1e-12 and abs(u_q[0]) < 1e-12
    rng = np.random.default_rng(0)
    u_p, u_q = c.command(rng.uniform(-1, 4, 5000), rng.uniform(-5, 5, 5000))
    assert np.all(np.hypot(u_p, u_q) <= scn.smes.u_max * (1 + 1e-12))
    assert np.hypot(u_p, u_q).max() > 0.99 * scn.smes.u_max  # the limit is reached


def test_sssc_range_and_quiet_at_equilibrium():
    scn = Scenario()
    c = SsscController(sssc_setup(scn))
    assert abs(c.command(c.setup.delta_s, 0.0, scn.network.P0)[0]) < 1e-12
    rng = np.random.default_rng(1)
    u = c.command(rng.uniform(-1, 4, 5000), rng.uniform(-5, 5, 5000), rng.uniform(-1, 2, 5000))
    assert u.min() == 0.0 and u.max() == pytest.approx(scn.sssc.u_max)


@pytest.fixture
def spec():
    return copy.deepcopy(load_spec(rules("smes")))


BP = dict(delta_s=0.55, half_ds=0.275, gamma1=0.46, gamma2=0.64, d80=1.396, d115=2.007,
          d150=2.618, k=1.0, neg_k=-1.0)


def test_missing_cell_is_named(spec):
    spec["table"]["u_P"]["M"] = ["NS", "ZE"]
    with pytest.raises(ParameterError, match=r"smes\.u_P: row 'M' has 2 cells, expected 3"):
        build_rule_base("smes", spec, "u_P", BP)


def test_missing_row_is_named(spec):
    del spec["table"]["u_Q"]["EQ"]
    with pytest.raises(ParameterError, match=r"smes\.u_Q: the table has no row for delta = 'EQ'"):
        build_rule_base("smes", spec, "u_Q", BP)


def test_unknown_output_label_is_named(spec):
    spec["table"]["u_P"]["L"] = ["ZE", "XX", "ZE"]
    with pytest.raises(ParameterError, match=r"cell \(L, Z\) = 'XX' is not an u label"):
        build_rule_base("smes", spec, "u_P", BP)


def test_unknown_row_label_is_named(spec):
    spec["table"]["u_P"]["Q"] = ["ZE", "ZE", "ZE"]
    with pytest.raises(ParameterError, match=r"unknown delta label 'Q' in the table"):
        build_rule_base("smes", spec, "u_P", BP)


def test_unknown_breakpoint_and_variant(spec):
    with pytest.raises(ParameterError, match=r"unknown breakpoint name 'half_ds'"):
        build_rule_base("smes", spec, "u_P", {})
    with pytest.raises(ParameterError, match=r"unknown table variant 'best'"):
        build_rule_base("smes", spec, "u_P", BP, variant="best")


def test_bad_membership_function():
    with pytest.raises(ParameterError, match=r"triangle needs 3 points, got \(0\.0, 1\.0\)"):
        MF("triangle", (0.0, 1.0))
    with pytest.raises(ParameterError, match=r"must be non-decreasing"):
        MF("triangle", (0.0, 2.0, 1.0))
    with pytest.raises(ParameterError, match=r"unknown membership kind 'gauss'"):
        MF("gauss", (0.0, 1.0))


def test_improved_variant_differs_only_in_row_u():
    scn = Scenario()
    a = smes_setup(scn)
    b = smes_setup(scn.replace(smes__table="table1"))
    diff = {(int(r[0]), int(r[1])) for r, s in zip(a.rb_q.rules, b.rb_q.rules, strict=True)
            if r[2] != s[2]}
    diff |= {(int(r[0]), int(r[1])) for r, s in zip(a.rb_p.rules, b.rb_p.rules, strict=True)
             if r[2] != s[2]}
    assert diff == {(5, 1)}  # row U, column Z
