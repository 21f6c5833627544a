"""A PSS/E case as the plant (``[plant] model = "psse"``): Kundur's system written as RAW/DYR
(swingloop/scenarios/cases), classical (``kundur_psse_smes``) and with its controls (the ``twoarea``
scenarios). The step engine and the trajectory engine equal each other bit for bit; a
scenario that places the devices where they cannot go is refused naming the key; the
two-area study reruns to its report. The hand-written two-area plant these files replaced
agreed with them before it was retired (docs/TWOAREA.md, "The hand-written plant"): the
figures it shared are pinned here."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest

from plant_node.model import csv_columns, make_model
from swingloop.bus.errors import ParameterError
from swingloop.engine.trajectory import run_lanes
from swingloop.scenario import resolve
from tests.test_engines import _check

ROOT = Path(__file__).resolve().parent.parent
PSSE = "kundur_psse_smes"
TWOAREA = ("twoarea", "twoarea_smes", "twoarea_sssc", "twoarea_both")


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
    within 5 % (measured 0.29 deg, 2.7 %), better than the two-area scenarios' fit
    (0.115, 0.11 pu: 2.5 deg, 10 % here; fitted over three faults on the detailed files); the
    tables put the laws' operating point at the frame's pre-fault point."""
    from swingloop.equivalent import error, fit, tables

    scn = resolve(PSSE)
    f = fit(scn)
    assert f.angle_rms_deg < 1.0 and f.rate_rms_share < 0.05, f
    hand = error(scn, 0.115, 0.11)
    assert f.angle_rms_deg < hand.angle_rms_deg and f.rate_rms_share < hand.rate_rms_share
    again = error(scn, f.X_A, f.X_B)
    assert again.angle_rms_deg == pytest.approx(f.angle_rms_deg, rel=1e-9)
    t = tables(scn, f.X_A, f.X_B)
    assert t["machine"]["xd_prime"] + t["network"]["x_A"] == pytest.approx(f.X_A)
    fr = make_model(scn.replace(fault__enabled=False)).output().frame
    assert t["network"]["P0"] == pytest.approx(fr.P_A, abs=1e-6)
    assert t["network"]["sssc"] == "parallel_A"  # the SSSC's line has a parallel


def test_the_cct_is_the_one_the_two_area_plant_gave():
    """The closed loop's critical clearing time on the classical case (fuzzy SMES law, on the
    0.1 ms grid): stable at 0.1706 s, lost at 0.1707 s. The hand-written plant at its
    classical level printed 0.1707 s from a bracketed bisection rounded to 0.1 ms, a stable
    time in [0.17065, 0.1707) s: the same boundary."""
    from swingloop.api import cct

    a = cct(resolve(PSSE))
    assert (a.cct_s, a.unstable_s) == (0.1706, 0.1707) and a.bounded, a


def test_the_studies_read_the_cases_columns():
    """The studies find the monitored angle and the commands among a case's own columns
    (they depend on its machines), as the fidelity comparison does."""
    from swingloop.studies import settling

    s = settling(resolve(PSSE).replace(control__devices="all"), 0.1, duration=2.5)
    assert s.stable and set(s.u_pp) == {"u_P", "u_Q", "u_sssc"}
    assert s.u_pp["u_sssc"] > 0.0 and s.delta_pp_deg > 0.0


def test_the_classical_modes_are_the_two_area_plants():
    """``swingloop modes`` on the classical case: the inter-area mode at 0.5315 Hz and the
    local ones at 1.1485 and 1.1818 Hz (the hand-written plant's classical level gave the
    same to 1e-6 Hz; the linearisation is checked against ANDES's in test_dynamic.py), the
    slowest tagged."""
    from plant_node.model import small_signal

    ours, tag, name = small_signal(resolve(PSSE))
    assert name == "slowest swing mode"
    assert [round(m.freq_hz, 4) for m in ours] == [0.5315, 1.1485, 1.1818]
    assert tag.freq_hz == ours[0].freq_hz


def test_the_controllers_tables_are_the_fitted_equivalents():
    """Every two-area scenario's [machine] and [network] tables are
    ``swingloop.equivalent.tables`` at the two-area fit's reactances (X_A = 0.115, X_B =
    0.11 pu; ``swingloop twoarea-results --fit``), so they follow the files."""
    from swingloop.equivalent import tables

    for name in TWOAREA:
        scn = resolve(name)
        t = tables(scn, 0.115, 0.11)
        for sec, kv in t.items():
            for k, v in kv.items():
                assert getattr(getattr(scn, sec), k) == v, (name, sec, k)


def test_the_detailed_files_have_the_two_area_plants_modes():
    """twoarea_smes (Kundur's detailed files: GENROU, SEXS, TGOV1) linearised: the
    inter-area mode at 0.6259 Hz and 0.70 %, as the hand-written plant's subtransient
    level gave (its every eigenvalue within 1e-5 1/s of these)."""
    from plant_node.model import small_signal

    ours, tag, _ = small_signal(resolve("twoarea_smes"))
    assert len(ours) >= 8
    assert round(tag.freq_hz, 4) == 0.6259 and round(100 * tag.damping_ratio, 2) == 0.70


def test_the_two_area_results_rerun_to_the_report():
    """docs/TWOAREA_RESULTS.md's study rerun (``swingloop twoarea-results``): the
    reconstruction table and the linearisation's inter-area mode print the same digits,
    every CCT the same to its last printed digit but one (1 ms: a bisection's end can land
    either side of a rounding boundary on another CPU). The damping figures are left out:
    the pencil's envelope fit of a switching law's response is the fragile figure."""
    from swingloop.twoarea_study import CASES, DELAYS, EVENTS, compute

    doc = (ROOT / "docs" / "TWOAREA_RESULTS.md").read_text()
    res = compute(jobs=1)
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
    assert moved <= 1


def _fit_scenario(tmp_path: Path) -> Path:
    """ieee39_smes written without its [machine] and [network] tables, asking for them to
    be fitted."""
    text = (ROOT / "swingloop" / "scenarios" / "ieee39_smes.toml").read_text()
    keep, skip = [], False
    for ln in text.splitlines():
        if ln.startswith("["):
            skip = ln in ("[machine]", "[network]")
        if not skip:
            keep.append(ln)
    body = "\n".join(keep).replace('raw = "cases/', f'raw = "{ROOT}/swingloop/scenarios/cases/')
    body = body.replace('dyr = "cases/', f'dyr = "{ROOT}/swingloop/scenarios/cases/')
    body = body.replace('side_a = "15-16:1,16-19:1,16-21:1,16-24:1"',
                        'side_a = "15-16:1,16-19:1,16-21:1,16-24:1"\nequivalent = "fit"')
    path = tmp_path / "mine.toml"
    path.write_text(body + "\n")
    return path


def test_a_scenario_can_ask_for_its_equivalent_to_be_fitted(tmp_path, capsys):
    """``[plant.facts] equivalent = "fit"``: loading the scenario fits the controllers'
    tables along its uncontrolled fault (what ``swingloop equivalent`` prints), says so,
    and marks them settled; a run of the unsettled scenario is refused naming the key."""
    from swingloop.api import scenario, simulate
    from swingloop.bus.scenario import load_scenario, to_toml
    from swingloop.cli import main
    from swingloop.equivalent import fit, tables

    path = _fit_scenario(tmp_path)
    raw = load_scenario(path)
    assert raw.machine.H != 139.6263  # the paper's tables until fitted
    with pytest.raises(ParameterError, match="plant.facts.equivalent = 'fit'"):
        make_model(raw)
    scn = scenario(str(path))
    f = fit(resolve("ieee39_smes"))
    for sec, kv in tables(resolve("ieee39_smes"), f.X_A, f.X_B).items():
        for k, v in kv.items():
            assert getattr(getattr(scn, sec), k) == v, (sec, k)
    assert scn.plant_table("facts")["equivalent"] == "tables"
    assert 'equivalent = "tables"' in to_toml(scn)  # what a launch writes for its nodes
    assert simulate(scn, duration=1.2).result.status == "stable"
    assert main(["simulate", str(path), "--duration", "1.2"]) == 0
    assert "equivalent at bus 16 fitted along the uncontrolled fault" in capsys.readouterr().err


@pytest.mark.slow
def test_the_equivalents_table_is_current():
    """docs/NETWORKS.md's table of the bundled cases' equivalents is what ``swingloop
    equivalent --bundled`` computes now, and covers every bundled case with a device bus."""
    from swingloop.docs import block
    from swingloop.equivalent import bundled, fits_table

    names = bundled()
    assert {"twoarea_smes", "ieee39_smes", "kundur_psse_smes"} <= set(names)
    assert block((ROOT / "docs" / "NETWORKS.md").read_text(), "equivalents") == fits_table(
        names)
