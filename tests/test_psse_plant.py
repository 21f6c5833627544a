"""A PSS/E case as the plant (``[plant] model = "psse"``), checked against the hand-written
two-area plant: Kundur's system written as RAW/DYR (scenarios/cases) with classical machines
is the twoarea plant at ``level = "classical"``, so the two must give the same trajectory,
frame and truth open loop and with both devices in the loop, in the step engine and the
trajectory engine (which equal each other bit for bit). And a scenario that places the
devices where they cannot go is refused naming the key."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest

from bus.errors import ParameterError
from engine.trajectory import run_lanes
from plant_node.model import csv_columns, make_model
from swingloop.api import simulate
from swingloop.scenario import resolve
from tests.test_engines import _check

ROOT = Path(__file__).resolve().parent.parent
PSSE = "kundur_psse_smes"
# the psse CSV's columns and the twoarea CSV's columns that hold the same quantity
SAME = {"delta_AB": "delta_12", "omega_AB": "omega_12", "P_A": "P_A", "P_B": "P_B",
        "Q_A": "Q_A", "Q_B": "Q_B", "I_A": "I_A", "I_B": "I_B", "V_M": "V_M",
        "u_P": "u_P", "u_Q": "u_Q", "u_sssc": "u_sssc"}


def _twoarea(**kw):
    return resolve("twoarea_smes").replace(plant__machines__level="classical", **kw)


def test_open_loop_equals_the_two_area_plant():
    a = make_model(resolve(PSSE).replace(control__devices="none"))
    b = make_model(_twoarea(control__devices="none"))
    assert a.z_th == pytest.approx(b.z_th, rel=1e-12)
    worst = 0.0
    for _ in range(2500):  # through the fault (1.0-1.1 s) and the trip, to 2.5 s
        oa, ob = a.output(), b.output()
        worst = max(worst, abs(oa.delta_ab - ob.delta_12), abs(oa.omega_ab - ob.omega_12),
                    float(np.max(np.abs(np.subtract(oa.frame, ob.frame)))))
        a.step()
        b.step()
    assert worst < 1e-9, worst  # measured 4e-12
    assert a.angle == pytest.approx(b.angle, abs=1e-10)


def test_both_devices_in_the_loop_equal_the_two_area_plant():
    kw = dict(control__devices="all")
    ta = simulate(resolve(PSSE).replace(**kw), duration=3.0)
    tb = simulate(_twoarea(**kw), duration=3.0)
    assert ta.data.shape[0] == tb.data.shape[0] == 3001
    for ca, cb in SAME.items():
        xa = ta.data[:, ta.columns.index(ca)]
        xb = tb.data[:, tb.columns.index(cb)]
        assert np.max(np.abs(xa - xb)) < 1e-7, (ca, np.max(np.abs(xa - xb)))
    u = ta.data[:, ta.columns.index("u_sssc")]
    assert np.ptp(u) > 0.01  # the SSSC did act (the comparison is not of zeros)


def test_the_psse_plant_equals_the_step_engine_bit_for_bit():
    base = resolve(PSSE).replace(control__devices="all")
    scns = [base.replace(link__seed=10 + i) for i in range(2)]
    r = _check(scns, 2.5, [0.1, 0.2])
    assert r.rows[0].shape[1] == len(csv_columns(base))
    one = run_lanes(scns[1:], clears=[0.2], duration=2.5, rows=True)
    assert np.array_equal(one.rows[0], r.rows[1])


def test_a_branch_is_found_by_either_end_first():
    a = make_model(resolve(PSSE).replace(plant__event__trip="8-7:1", plant__facts__sssc="8-7:2"))
    b = make_model(resolve(PSSE))
    assert a.lay.trip == b.lay.trip and a.lay.sssc == b.lay.sssc


def test_the_columns_name_each_machine():
    cols = csv_columns(resolve(PSSE))
    assert cols[:11] == ("t", "delta_AB", "omega_AB", "P_A", "P_B", "Q_A", "Q_B", "I_A",
                         "I_B", "V_M", "theta_M")
    assert [c for c in cols if c.startswith("delta_") and c != "delta_AB"] == [
        "delta_1_1", "delta_2_1", "delta_3_1", "delta_4_1"]


@pytest.mark.parametrize(("sets", "says"), [
    (dict(plant__facts__bus=99), "plant.facts.bus = 99"),
    (dict(plant__facts__sssc="5-6:1"), "one end at bus M"),
    (dict(plant__facts__sssc="7-8:3"), "plant.facts.sssc = '7-8:3'"),
    (dict(plant__facts__sssc="none", plant__facts__side_a=""), "plant.facts.side_a"),
    (dict(plant__facts__side_a="7-8:1,7-8:2,8-9:1,8-9:2"), "side B would be empty"),
    (dict(plant__event__trip="7-8:2"), "opens the SSSC's branch"),
    (dict(plant__event__trip="7-9:1"), "plant.event.trip = '7-9:1'"),
    (dict(plant__event__trip="6-9:1"), "(near: 5-6:1, 6-7:1, 8-9:1"),
    (dict(plant__event__bus=0), "plant.event.bus = 0"),
    (dict(plant__case__raw="nowhere.raw"), "plant.case: 'nowhere.raw' is not a file"),
    (dict(sssc__u_max=0.2, control__devices="all"), "[sssc] u_max = 0.2"),
])
def test_a_misplaced_device_or_event_is_refused_naming_the_key(sets, says):
    with pytest.raises(ParameterError) as e:
        make_model(resolve(PSSE).replace(**sets))
    assert says in str(e.value)


def test_the_fitted_equivalent_rebuilds_the_angle_and_beats_the_hand_fit():
    """``swingloop equivalent``: on the scenario's own uncontrolled fault the fitted
    reactances rebuild the angle between the inertia centres within 1 deg RMS and its rate
    within 5 % (measured 0.29 deg, 2.7 %), better than the two-area plant's hand fit
    (0.115, 0.11 pu: 2.5 deg, 10 % here; it was fitted on the subtransient model); the
    tables put the laws' operating point at the frame's pre-fault point."""
    from swingloop.equivalent import error, fit, tables

    scn = resolve(PSSE)
    f = fit(scn)
    assert f.angle_rms_deg < 1.0 and f.rate_rms_share < 0.05, f
    hand = error(scn, 0.115, 0.11)
    assert f.angle_rms_deg < hand.angle_rms_deg and f.rate_rms_share < hand.rate_rms_share
    again = error(scn, f.X_A, f.X_B)
    assert again.angle_rms_deg == pytest.approx(f.angle_rms_deg, rel=1e-9)
    t = tables(scn, f)
    assert t["machine"]["xd_prime"] + t["network"]["x_A"] == pytest.approx(f.X_A)
    fr = make_model(scn.replace(fault__enabled=False)).output().frame
    assert t["network"]["P0"] == pytest.approx(fr.P_A, abs=1e-6)
    assert t["network"]["sssc"] == "parallel_A"  # the SSSC's line has a parallel


def test_the_cct_equals_the_two_area_plants():
    """The closed loop's critical clearing time (fuzzy SMES law, bisection to 0.1 ms) is the
    same on the case read from files and on the hand-written plant (both 0.1707 s)."""
    from swingloop.api import cct

    a = cct(resolve(PSSE))
    b = cct(_twoarea())
    assert a.cct_s == b.cct_s and 0.1 < a.cct_s < 0.3 and a.bounded, (a.cct_s, b.cct_s)


def test_the_studies_read_the_cases_columns():
    """The studies find the monitored angle and the commands among a case's own columns
    (they depend on its machines), as the fidelity comparison does."""
    from swingloop.studies import settling

    s = settling(resolve(PSSE).replace(control__devices="all"), 0.1, duration=2.5)
    assert s.stable and set(s.u_pp) == {"u_P", "u_Q", "u_sssc"}
    assert s.u_pp["u_sssc"] > 0.0 and s.delta_pp_deg > 0.0


def test_the_modes_equal_the_two_area_plants():
    """``swingloop modes`` on the case read from files: the classical machines' modes (the
    linearisation checked against ANDES's EIG in test_psse.py) are the two-area plant's at
    its classical level (0.53 Hz inter-area, 1.15 and 1.18 Hz local), the slowest tagged."""
    from plant_node.model import small_signal

    ours, tag, name = small_signal(resolve(PSSE))
    theirs, inter, _ = small_signal(_twoarea())
    assert len(ours) == len(theirs) == 3 and name == "slowest swing mode"
    for a, b in zip(ours, theirs, strict=True):
        assert a.freq_hz == pytest.approx(b.freq_hz, abs=1e-6)
    assert tag.freq_hz == pytest.approx(inter.freq_hz, abs=1e-6)


def _detailed(tmp_path, drop: tuple[str, ...] = ()):
    """kundur_psse_smes on scenarios/cases/kundur_full.dyr (GENROU, SEXS, TGOV1), the
    models in ``drop`` left out."""
    src = (ROOT / "scenarios" / "cases" / "kundur_full.dyr").read_text().splitlines()
    path = tmp_path / "kundur.dyr"
    path.write_text("\n".join(ln for ln in src if not any(f"'{m}'" in ln for m in drop)))
    return resolve(PSSE).replace(control__devices="none", plant__case__dyr=str(path))


def _gap(a, b, seconds: float) -> float:
    worst = 0.0
    for _ in range(round(seconds / a.h)):
        oa, ob = a.output(), b.output()
        worst = max(worst, abs(oa.delta_ab - ob.delta_12), abs(oa.omega_ab - ob.omega_12))
        a.step()
        b.step()
    return worst


def test_the_detailed_files_are_the_two_area_plants_machines(tmp_path):
    """Kundur's example written with its machines, exciters and governors
    (scenarios/cases/kundur_full.dyr) on the general model against the hand-written
    two-area plant at its subtransient level, the bus-7 fault, open loop: the machines and
    governors are the same (measured 5e-13 rad); with the exciters, whose fields reach
    their +-5 pu limits during the fault, the two differ only by how a step's stages meet
    the limit, a gap that shrinks with the step (measured 3.0e-4, 4.0e-5 and 1.3e-5 rad
    at 1, 0.5 and 0.25 ms over 3 s)."""
    two = resolve("twoarea_smes").replace(control__devices="none")
    a = make_model(_detailed(tmp_path, drop=("SEXS",)))
    b = make_model(two.replace(plant__exciter__enabled=False))
    assert _gap(a, b, 3.0) < 1e-9
    gaps = []
    for h in (1e-3, 2.5e-4):
        a = make_model(_detailed(tmp_path, drop=("TGOV1",)).replace(sim__step=h))
        b = make_model(two.replace(plant__governor__enabled=False, sim__step=h))
        gaps.append(_gap(a, b, 3.0))
    assert gaps[0] < 1e-3 and gaps[1] < gaps[0] / 5, gaps


def test_the_detailed_files_have_the_two_area_plants_modes():
    """kundur_psse_full_smes (the general model on Kundur's detailed files) linearised: the
    two-area plant's subtransient modes, docs/TWOAREA_RESULTS.md's inter-area 0.6259 Hz at
    0.70 % among them, every one within 1e-5 1/s."""
    from plant_node.model import small_signal

    ours, tag, _ = small_signal(resolve("kundur_psse_full_smes"))
    theirs, inter, _ = small_signal(resolve("twoarea_smes"))
    assert len(ours) == len(theirs) >= 8
    for a, b in zip(ours, theirs, strict=True):
        assert abs(a.eigenvalue - b.eigenvalue) < 1e-5, (a, b)
    assert tag.eigenvalue == pytest.approx(inter.eigenvalue, abs=1e-5)
    assert round(tag.freq_hz, 4) == 0.6259 and round(100 * tag.damping_ratio, 2) == 0.70


def test_the_two_area_results_rerun_on_the_detailed_files():
    """docs/TWOAREA_RESULTS.md's study rerun on Kundur's RAW/DYR files on the general model
    (``swingloop twoarea-results --system psse``): the reconstruction table and the
    linearisation's inter-area mode print the same digits, every CCT within 1 ms (measured:
    one row of eight and two delay rows of four move by 1 ms). The switching laws' damping
    figures are left out: the pencil's envelope fit of a switching response moves far more
    than the response (the SMES fuzzy law's 18.5 % reads 24.5 % while the two plants'
    ringdowns stay within 3.2e-3 rad)."""
    from swingloop.twoarea_study import CASES, DELAYS, EVENTS, compute

    doc = (ROOT / "docs" / "TWOAREA_RESULTS.md").read_text()
    res = compute(system="psse", jobs=1)
    t = res.tasks
    for label, _ in EVENTS:
        r = t[("rec", label)][0]
        row = (f"| {r.event} | {r.offset_deg:.2f} | {r.angle_rms_deg:.2f} | "
               f"{r.swing_deg:.1f} | {r.speed_rms:.1%} | {r.valid:.0%} |")
        assert row in doc, row
    assert f"f = {res.eig['f_hz']:.4f} Hz, zeta = {res.eig['zeta']:.2%}" in doc
    rows = {ln.split(" | ")[0].lstrip("| "): ln.split(" | ") for ln in doc.splitlines()
            if ln.startswith("| ")}

    def within_1ms(ours: float, printed: str) -> bool:  # as the report prints it
        return abs(float(f"{ours:.3f}") - float(printed)) <= 1e-3 + 1e-9

    moved = 0
    for label, _, _ in CASES:
        assert within_1ms(t[("cct", label)], rows[label][1]), label
        moved += f"{t[('cct', label)]:.3f}" != rows[label][1]
    for d in DELAYS:
        row = rows[f"{d * 1e3:g}"]
        assert within_1ms(t[("cct_delay", "smes", d)], row[1]), d
        assert within_1ms(t[("cct_delay", "sssc", d)], row[3]), d
    assert moved <= 2  # the comparison is of equal figures, mostly
