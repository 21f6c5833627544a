"""Kundur's two-area plant (twoarea/) against ANDES's answers on the same data.

The reference numbers are committed (tests/data/twoarea_andes.json, written by
tests/oracle/andes_twoarea.py); the slow test at the end reruns ANDES on request
(SWINGLOOP_ORACLE_RERUN=1).
"""

from __future__ import annotations

import json
import math
import os
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest

from bus.errors import ParameterError
from bus.scenario import Scenario, apply_sets, load_scenario, scenario_from_dict, to_toml
from controller_node.estimation import estimator_setup
from engine.dispatch import ENGINE_ENV
from measurement.reconstruct import delta_phasor
from plant_node.model import make_model, plant_sections, small_signal
from swingloop.api import lanes
from swingloop.scenario import resolve
from swingloop.studies import is_stable, loadability
from twoarea.equivalent import bus8_equivalent
from twoarea.grid import branches, power_flow, tie_flow
from twoarea.linear import modes
from twoarea.machines import N_GEN, derivatives
from twoarea.params import GridParams, MachineParams
from twoarea.plant import TwoAreaPlant

ROOT = Path(__file__).resolve().parents[1]
REF = json.loads((ROOT / "tests" / "data" / "twoarea_andes.json").read_text())


def scenario(level: str = "subtransient", **kw: object) -> Scenario:
    return resolve("twoarea").replace(plant__machines__level=level, **kw)


def test_power_flow_matches_andes():
    g = GridParams()
    brs = branches(g, MachineParams().S_n)
    pf = power_flow(g, brs)
    ref = REF["power_flow"]
    np.testing.assert_allclose(np.abs(pf.V), ref["v"], atol=1e-5)  # ANDES stops at 1e-6
    np.testing.assert_allclose(np.angle(pf.V), ref["angle"], atol=1e-5)
    np.testing.assert_allclose(pf.S_gen.real * 100, ref["p_mw"], atol=1.0)
    np.testing.assert_allclose(pf.S_gen.imag * 100, ref["q_mvar"], atol=1.0)
    np.testing.assert_allclose(pf.S_gen.imag * 100, [185, 235, 176, 202], atol=1.0)
    tie = tie_flow(g, brs, pf.V) * 100
    assert abs(tie - 400.0) <= 2.0
    assert abs(tie - ref["tie_mw_from_7"]) < 0.01


@pytest.mark.parametrize("level", ["subtransient", "two_axis", "classical"])
def test_initial_state_is_an_equilibrium(level):
    p = TwoAreaPlant(scenario(level))
    dx = derivatives(p.x, p.net_at(0.0), p.tc)
    assert np.max(np.abs(dx)) < 1e-9
    # and the bus-8 frame with no device: what enters from side A leaves through side B
    f = p.frame(p.output())
    assert f.P_A == pytest.approx(-f.P_B, abs=1e-9)
    assert f.Q_A == pytest.approx(-f.Q_B, abs=1e-9)


def _oscillatory(lam: np.ndarray) -> np.ndarray:
    z = np.asarray(lam)
    z = z[(z.imag > 0.5) & (abs(z.real) < 5.0)]
    return z[np.argsort(z.imag)]


def test_classical_eigenvalues_match_andes_gencls():
    lam, mode = modes(TwoAreaPlant(scenario("classical")))
    ref = np.array([complex(a, b) for a, b in REF["eig_classical"]])
    mine, theirs = _oscillatory(lam), _oscillatory(ref)
    assert len(mine) == len(theirs) == 3  # one inter-area and two local modes
    np.testing.assert_allclose(mine.imag, theirs.imag, atol=1e-3)
    np.testing.assert_allclose(mine.real, theirs.real, atol=1e-3)
    assert mode.eigenvalue.imag == pytest.approx(theirs[0].imag, abs=1e-3)  # the slowest


def test_subtransient_modes_match_andes_genrou():
    """GENROU without saturation, SEXS and TGOV1 in ANDES; the same equations here."""
    lam, mode = modes(TwoAreaPlant(scenario("subtransient")))
    ref = np.array([complex(a, b) for a, b in REF["eig_genrou"]])
    near = ref[np.argmin(abs(ref - mode.eigenvalue))]
    assert mode.f_hz == pytest.approx(near.imag / (2 * math.pi), rel=0.01)
    assert abs(mode.zeta - (-near.real / abs(near))) < 0.005
    assert abs(mode.eigenvalue - near) < 1e-3  # in fact the same eigenvalue
    assert 0.0 < mode.zeta < 0.02  # weakly damped: "about 0" before any control
    mine, theirs = _oscillatory(lam), _oscillatory(ref)
    assert len(mine) == len(theirs)
    np.testing.assert_allclose(mine, theirs, atol=1e-3)


def test_two_axis_inter_area_mode_is_close_to_genrou():
    """The single-machine model's level: within 1.5 % in frequency of GENROU's mode."""
    _, mode = modes(TwoAreaPlant(scenario("two_axis")))
    _, ref = modes(TwoAreaPlant(scenario("subtransient")))
    assert mode.f_hz == pytest.approx(ref.f_hz, rel=0.015)
    assert abs(mode.zeta - ref.zeta) < 0.005


def test_classical_trajectory_matches_andes():
    """Rotor angles relative to the inertia centre within 0.05 deg over 5 s after a bus-7
    fault; the centre itself drifts apart by about 0.3 deg by then (a 3e-6 pu difference in
    the post-fault system frequency of an undamped system, docs/TWOAREA.md)."""
    tr = REF["trajectory"]
    scn = scenario("classical", fault__t_fault=REF["t_fault"], fault__clear=0.15,
                   plant__event__bus=7, plant__event__trip="7-8a")
    p = TwoAreaPlant(scn)
    w = p.H / p.H.sum()
    want = {round(t / p.h): np.asarray(d) for t, d in zip(tr["t"], tr["delta"], strict=True)}
    n = round((REF["t_fault"] + 5.0) / p.h)
    rel = absolute = 0.0
    for k in range(n + 1):
        if k in want:
            e = np.asarray(p.x[:N_GEN]) - want[k]
            absolute = max(absolute, float(np.max(np.abs(e))))
            rel = max(rel, float(np.max(np.abs(e - w @ e))))
        p.step()
    assert len(want) > 500
    assert math.degrees(rel) < 0.05, f"relative to the centre: {math.degrees(rel)} deg"
    assert math.degrees(absolute) < 0.5, f"absolute: {math.degrees(absolute)} deg"


@pytest.mark.parametrize("event,bus,trip", [("cct_bus7_trip", 7, "7-8a"),
                                            ("cct_bus8_self", 8, "none")])
def test_classical_cct_matches_andes_within_1ms(event, bus, trip):
    lo, hi = REF[event]
    scn = scenario("classical", fault__t_fault=REF["t_fault"], plant__event__bus=bus,
                   plant__event__trip=trip, study__window=REF["window"])
    assert is_stable(scn, lo - 1e-3)
    assert not is_stable(scn, hi + 1e-3)


def test_reference_ccts_are_near_the_quoted_ones():
    """The figures quoted when the work was filed, 0.160 s (bus 7, 7-8a opened) and 0.855 s
    (bus 8), are 2.5 and 1.7 ms from what ANDES gives on the same data at 0.1 ms resolution
    (docs/TWOAREA.md): the model is validated against the latter."""
    assert REF["cct_bus7_trip"][0] == pytest.approx(0.160, abs=3e-3)
    assert REF["cct_bus8_self"][0] == pytest.approx(0.855, abs=2e-3)
    assert REF["cct_bus7_trip"][1] - REF["cct_bus7_trip"][0] <= 1e-4


def test_smes_and_sssc_act_on_the_bus_8_frame():
    scn = scenario(fault__enabled=False)
    p = make_model(scn)
    base = p.frame(p.output())
    assert p.apply((0.05, 0.0, 0.0)) == ()  # SMES absorbs active power, within its rating
    f = p.frame(p.output())
    v8 = f.V_M
    # P_A + P_B is what the SMES absorbs: |V_8|^2 u_P / |Z_th,8|
    assert f.P_A + f.P_B == pytest.approx(v8 * v8 * 0.05 / p.z_th8, rel=1e-9)
    assert p.apply((0.2, 0.0, 0.0)) == ("smes",)  # beyond the circle: clamped, counted
    assert p.u[0] == pytest.approx(scn.smes.u_max)
    p.apply((0.0, 0.0, 0.04))  # SSSC compensates circuit 7-8b: more flows through bus 8
    g = p.frame(p.output())
    assert g.P_A == pytest.approx(-g.P_B, abs=1e-9)
    assert g.I_A != pytest.approx(base.I_A, rel=1e-6)


def test_sssc_rating_below_the_circuit_reactance():
    with pytest.raises(ParameterError, match=r"\[sssc\] u_max = 0.15 must be smaller than "
                                             r"the reactance of circuit 7-8b, 0.11 pu"):
        make_model(scenario(sssc__u_max=0.15))


def test_plant_tables_are_validated_and_round_trip():
    scn = load_scenario(ROOT / "scenarios" / "twoarea.toml")
    assert scn.plant_table("event") == {"bus": 7, "trip": "7-8a"}
    again = scenario_from_dict(__import__("tomllib").loads(to_toml(scn)))
    assert again.plant_tables == scn.plant_tables
    s2 = apply_sets(scn, ["plant.machines.level=classical", "plant.event.bus=8"])
    assert s2.plant_table("machines") == {"level": "classical"}
    assert s2.plant_table("event")["bus"] == 8
    with pytest.raises(ParameterError, match=r"unknown table \[plant.nope\]"):
        make_model(scn.replace(plant__nope__x=1))
    with pytest.raises(ParameterError, match=r"plant.event.bus = 12 is out of range"):
        make_model(scn.replace(plant__event__bus=12))
    with pytest.raises(ParameterError, match=r"unknown table \[plant.grid\] for plant.model = "
                                             r"'smib'"):
        make_model(Scenario().replace(plant__grid__P_2=600.0))
    assert {"plant.grid", "plant.machines", "plant.exciter", "plant.governor",
            "plant.event"} <= set(plant_sections())


@pytest.mark.parametrize("name", ["twoarea", "twoarea_smes", "twoarea_sssc", "twoarea_both"])
def test_scenarios_carry_the_current_bus_8_equivalent(name):
    """The controllers' [machine]/[network] tables are what twoarea.equivalent derives."""
    scn = resolve(name)
    eq = bus8_equivalent(scn)
    for sec, kv in eq.items():
        for key, value in kv.items():
            assert getattr(getattr(scn, sec), key) == pytest.approx(value, abs=2e-6), (sec, key)


def test_rebuilt_angle_sits_at_the_laws_operating_point():
    """Before the fault the phasor estimate equals the equivalent's delta_s exactly, so the
    constant offset to the true inter-area angle never reaches a law."""
    scn = resolve("twoarea_smes")
    es = estimator_setup(scn)
    p = make_model(scn)
    d, _ = delta_phasor(p.frame(p.output()), es.line)
    assert d == pytest.approx(es.steady.delta_s, abs=1e-5)
    assert abs(d - p.output().delta_12) > math.radians(1)  # the offset exists


@pytest.mark.slow
@pytest.mark.skipif(os.environ.get("SWINGLOOP_ORACLE_RERUN") != "1",
                    reason="reruns ANDES for 3-11 minutes: SWINGLOOP_ORACLE_RERUN=1 to run it")
def test_andes_reruns_to_the_committed_numbers(tmp_path):
    """Regenerate the reference with the installed ANDES and compare with the committed (on
    request: it bisects CCTs with ANDES, 662 s beside two CPU-bound processes)."""
    pytest.importorskip("andes")
    out = tmp_path / "ref.json"
    subprocess.run([sys.executable, str(ROOT / "tests" / "oracle" / "andes_twoarea.py"),
                    "--out", str(out)], check=True, timeout=1800)
    fresh = json.loads(out.read_text())
    np.testing.assert_allclose(fresh["power_flow"]["v"], REF["power_flow"]["v"], atol=1e-9)
    np.testing.assert_allclose(fresh["eig_classical"], REF["eig_classical"], atol=1e-6)
    np.testing.assert_allclose(fresh["eig_genrou"], REF["eig_genrou"], atol=1e-6)
    assert fresh["cct_bus7_trip"] == pytest.approx(REF["cct_bus7_trip"], abs=2e-4)
    assert fresh["cct_bus8_self"] == pytest.approx(REF["cct_bus8_self"], abs=2e-4)


def test_lockstep_equals_in_process_bit_for_bit(tmp_path, run_cli):
    """The seam held: both controllers over the bus on the two-area plant, the same CSV."""
    a, b = tmp_path / "inproc.csv", tmp_path / "lockstep.csv"
    args = ["twoarea_both", "--duration", "1.5"]
    run_cli("simulate", *args, "--csv", str(a), check=True)
    r = run_cli("launch", *args, "--clock", "lockstep", "--csv", str(b), "--runs-dir",
                str(tmp_path / "runs"), check=True, timeout=600)
    assert "the run completed" in r.stdout
    ta = a.read_text()
    assert ta.count("\n") == 1502
    assert ta == b.read_text()
    head = ta.splitlines()[0].split(",")
    rows = [line.split(",") for line in ta.splitlines()[1:]]
    for col in ("u_P", "u_Q", "u_sssc"):  # both devices acted after the fault
        assert any(float(r[head.index(col)]) != 0.0 for r in rows), col


@pytest.mark.parametrize(("level", "lo"), [("classical", 0.15), ("two_axis", 0.196)])
def test_the_lanes_agree_with_the_step_engine_at_the_boundary(level, lo, monkeypatch):
    """The compiled lanes over clearing times around the CCT: each lane's verdict is the
    step engine's, and the classical boundary is ANDES's."""
    scn = scenario(level)
    clears = np.linspace(lo, lo + 0.02, 9)
    sw = lanes([scn] * len(clears), clears=clears)
    assert sw.stable.any() and not sw.stable.all()
    monkeypatch.setenv(ENGINE_ENV, "step")
    for c, ok in zip(clears, sw.stable, strict=True):
        assert is_stable(scn, float(c)) == bool(ok), c
    if level == "classical":
        last = clears[sw.stable].max()
        assert abs(last - REF["cct_bus7_trip"][0]) <= clears[1] - clears[0]



def test_small_signal_through_the_seam_names_the_inter_area_mode():
    modes_, tagged, name = small_signal(resolve("twoarea"))
    assert name == "inter-area"
    assert tagged.freq_hz == pytest.approx(0.6259, abs=1e-3)
    assert tagged.damping_ratio == pytest.approx(0.0070, abs=5e-4)
    assert [m.freq_hz for m in modes_] == sorted(m.freq_hz for m in modes_)


def test_studies_that_only_mean_the_single_machine_system_refuse_it():
    with pytest.raises(ParameterError, match="loadability varies network.P0"):
        loadability(resolve("twoarea"), controllers=("none",), jobs=1)
