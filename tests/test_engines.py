"""The engines agree bit for bit: the trajectory engine (one compiled call per trajectory)
equals the step engine (Python orchestration of the same compiled pieces) row by row in
the CSV, for every built-in law, the three estimators and every channel case of
tests/test_lanes.py; a lane alone equals the same lane among others; a user law with a
compiled form runs in the lanes and equals its own Python step."""

from __future__ import annotations

import numpy as np
import pytest

from controller_node.law import LawError
from plant_node.model import csv_columns
from swingloop.engine.dispatch import simulate
from swingloop.engine.inprocess import run
from swingloop.engine.trajectory import run_lanes
from swingloop.scenario import resolve
from tests.test_lanes import CHANNELS, _lanes

LAWS = {"fuzzy-smes": ("smes", {}), "fuzzy-sssc": ("sssc", {}),
        "damping": ("smes", dict(control__smes="damping")),
        "bangbang": ("sssc", dict(control__sssc="bangbang")),
        "modulation": ("sssc", dict(control__sssc="modulation")),
        "both": ("smes,sssc", {}),
        "paper-estimator": ("smes,sssc", dict(control__estimator="paper")),
        "ideal-estimator": ("smes", dict(control__estimator="ideal")),
        "predictor-lead": ("smes,sssc", dict(control__predictor=True, control__lead=0.01)),
        # the learned delay and the small-signal schedule (wams_smes's settings)
        "learned-delay": ("smes", dict(smes__delay_comp="learned", smes__small_gain=0.8,
                                       smes__small_filter=0.03, control__lead=0.0))}
CLEARS = [0.25, 0.33, 0.36]


def _step_rows(scn, clear, duration):
    rows: list = []
    res = run(scn, clear=clear, duration=duration, stop_unstable=True, on_row=rows.append)
    return res, np.array(rows)


def _check(scns, duration, clears=CLEARS):
    r = run_lanes(scns, clears=clears, duration=duration, rows=True)
    for i, (scn, c) in enumerate(zip(scns, clears, strict=True)):
        s, rows = _step_rows(scn, c, duration)
        assert r.status[i] == s.status
        assert r.steps[i] == s.steps and r.t_unstable[i] == s.t_unstable
        assert r.max_excursion[i] == s.max_excursion
        assert r.rows[i].shape == rows.shape and np.array_equal(r.rows[i], rows)
        for d in scn.control.device_list:
            assert r.counters[d]["applied"][i] == s.counters["applied"][d]
            assert r.counters[d]["stale"][i] == s.counters["stale"][d]
    return r


@pytest.mark.parametrize("law", list(LAWS))
def test_every_law_equals_the_step_engine_bit_for_bit(law):
    devices, kw = LAWS[law]
    scns = _lanes("ideal", devices, **kw)
    r = _check(scns, scns[0].fault.t_fault + 1.2)
    assert len(r.rows[0]) > 1000  # compared whole trajectories, not one row


@pytest.mark.slow
@pytest.mark.parametrize("case", [c for c in CHANNELS if c != "ideal"])
@pytest.mark.parametrize("law", ["both", "damping", "bangbang", "learned-delay"])
def test_every_channel_case_equals_the_step_engine_bit_for_bit(case, law):
    devices, kw = LAWS[law]
    scns = _lanes(case, devices, **kw)
    _check(scns, scns[0].fault.t_fault + 1.2)


# Kundur's two-area system from its files (the detailed and the classical case), each
# device, a channel case (clearing times that straddle each case's CCT: a stable, an
# unstable and a boundary lane)
TWOAREA = {"uncontrolled": ("twoarea", {}),
           "smes": ("twoarea_smes", {}),
           "sssc": ("twoarea_sssc", {}),
           "both-reorder": ("twoarea_both", CHANNELS["reorder"]),
           "both-pmu": ("twoarea_both", CHANNELS["pmu"]),
           "classical": ("kundur_psse_smes", {}),
           "ideal-estimator": ("twoarea_smes", dict(control__estimator="ideal"))}
TWOAREA_CLEARS = [0.1, 0.2, 0.45]


@pytest.mark.parametrize("case", list(TWOAREA))
def test_the_two_area_plant_equals_the_step_engine_bit_for_bit(case):
    name, kw = TWOAREA[case]
    base = resolve(name).replace(**kw)
    scns = [base.replace(link__seed=10 + i, uplink__seed=20 + i, pmu__seed=30 + i)
            for i in range(3)]
    r = _check(scns, base.fault.t_fault + 1.5, TWOAREA_CLEARS)
    columns = csv_columns(base)
    assert len(r.rows[0]) > 1000 and r.rows[0].shape[1] == len(columns)
    assert r.status[0] == "stable" and r.status[2] == "lost_synchronism"  # the monitor, too
    one = run_lanes(scns[1:2], clears=TWOAREA_CLEARS[1:2], duration=base.fault.t_fault + 1.5,
                    rows=True)  # the model's scratch arrays carry nothing from lane to lane
    assert np.array_equal(one.rows[0], r.rows[1])


def test_the_cases_span_stable_and_unstable_runs():
    """The clearing times straddle the CCT for the SSSC law (a comparison of only stable
    runs would not check the monitor)."""
    scns = _lanes("ideal", "sssc")
    r = run_lanes(scns, clears=CLEARS, duration=scns[0].fault.t_fault + 1.2)
    assert list(r.status) == ["stable", "stable", "lost_synchronism"]


def test_a_lane_does_not_depend_on_the_others():
    """The same lane alone and among others: the same bits (so a campaign's results do not
    depend on how its runs are split into tasks)."""
    scns = _lanes("reorder", "smes,sssc", n=5)
    duration = scns[0].fault.t_fault + 0.8
    many = run_lanes(scns, clears=[0.2, 0.3, 0.33, 0.36, 0.4], duration=duration, rows=True)
    one = run_lanes(scns[2:3], clears=[0.33], duration=duration, rows=True)
    assert np.array_equal(many.rows[2], one.rows[0]) and many.status[2] == one.status[0]


def test_the_dispatch_says_which_engine_ran_and_why():
    fast = simulate(resolve("paper_smes"), duration=1.0)
    assert fast.engine == "trajectory" and "compiled" in fast.why
    assert simulate(resolve("wams_smes"), duration=1.0).engine == "trajectory"
    slow = simulate(resolve("paper_smes").replace(control__smes="tests.laws:ProportionalSmes"),
                    duration=1.0)  # a law in plain Python
    assert slow.engine == "step" and "no compiled form" in slow.why
    other = simulate(resolve("twoarea_both"), duration=0.2)
    assert other.engine == "trajectory"
    slow = simulate(resolve("twoarea_smes").replace(control__smes="tests.laws:ProportionalSmes"),
                    duration=0.2)
    assert slow.engine == "step" and "no compiled form" in slow.why


def test_a_users_compiled_law_runs_in_the_lanes_and_equals_its_python_step():
    scns = _lanes("fixed", "smes", control__smes="tests.laws:CompiledProportionalSmes")
    r = _check(scns, scns[0].fault.t_fault + 1.2)
    assert r.counters["smes"]["applied"][0] > 1000
    # and its Python step is a pure function of its state: the same call twice, the same
    from controller_node.law import make_law
    from swingloop.bus.messages import Frame

    _, law = make_law(scns[0], "smes")
    s0 = law.initial_state()
    f = Frame(0, 0.0, 0.5, -0.5, 0.1, -0.1, 0.6, 0.6, 1.0, (0.0, 0.0, 0.0))
    assert law.step(s0, f, 0.001)[1] == law.step(s0, f, 0.001)[1]


def test_a_law_returning_nan_is_named_by_the_trajectory_engine():
    scn = resolve("paper_smes").replace(control__smes="tests.laws:CompiledNanSmes")
    with pytest.raises(LawError, match=r"law 'tests.laws:CompiledNanSmes' driving smes: "
                                       r"u_P = nan is not finite on measurement 101 "):
        run_lanes([scn], clears=[0.2], duration=1.0)
    with pytest.raises(LawError, match=r"u_P = nan is not finite on measurement 101 "):
        run(scn, clear=0.2, duration=1.0)
