"""Detailed machine dynamics of PSS/E cases (pssenet.dynamic): GENROU machines with EXDC2
and IEEEX1 exciters and TGOV1 governors, checked against ANDES's trajectories of its own
bundled cases (tests/data/dynamic_andes.json, written by tests/oracle/andes_dynamic.py;
ANDES's files read from the installed package, never copied), against the classical
trajectory where every machine is GENCLS, and block by block."""

from __future__ import annotations

import importlib.util
import json
import re
import tempfile
from pathlib import Path

import numpy as np
import pytest
from scipy.optimize import linear_sum_assignment

from swingloop.api import simulate
from swingloop.bus.errors import CaseError
from swingloop.docs import block
from swingloop.pssenet import controls as ct
from swingloop.pssenet import dynamic as dy
from swingloop.pssenet.blocks import quad_sat, sat
from swingloop.pssenet.declared import CONS, markdown
from swingloop.pssenet.dyr import LAYOUTS, read_dyr
from swingloop.pssenet.loads import N_L
from swingloop.pssenet.network import build
from swingloop.pssenet.powerflow import solve
from swingloop.pssenet.raw import read_raw
from swingloop.pssenet.reduction import Event, oscillatory, relative_to_coi
from swingloop.scenario import resolve
from tests.oracle.networks_table import EIG_CASES
from tests.oracle.variants import case_file

ROOT = Path(__file__).resolve().parent.parent
REF = json.loads((ROOT / "tests" / "data" / "dynamic_andes.json").read_text())
# the CCT searched on ANDES's trajectories (tests/oracle/andes_cct.py --detailed)
CCT = json.loads((ROOT / "tests" / "data" / "cct_detailed_andes.json").read_text())
# ANDES on ieee39_full near its CCT, restarted at the clearing (tests/oracle/andes_restart.py)
RESTART = json.loads((ROOT / "tests" / "data" / "restart_andes.json").read_text())
_SPEC = importlib.util.find_spec("andes")
CASES = (Path(_SPEC.submodule_search_locations[0]) / "cases") if _SPEC else None
needs_andes = pytest.mark.skipif(CASES is None, reason="ANDES's bundled cases are read from "
                                 "the installed package: pip install 'swingloop[oracle]'")
# ANDES's eigenvalues at the power flow (tests/oracle/andes_eig.py): its EIG routine's and
# the same reduction on Jacobians differentiated from its own residuals
EIG = json.loads((ROOT / "tests" / "data" / "eig_andes.json").read_text())
# ANDES reads four models otherwise than PSS/E (pssenet.dynamic.CONVENTIONS): compared
# with its reading, asked for by name
AS_ANDES = "andes"
NO_LOADS = np.zeros((0, N_L), complex)  # the load table of constant-admittance loads


_VARIANTS = tempfile.TemporaryDirectory(prefix="swingloop-variants-")


def _file(name: str) -> Path:
    return case_file(name, CASES, Path(_VARIANTS.name))


def _case(raw: str, dyr: str, **kw):
    net = build(read_raw(_file(raw)))
    pf = solve(net)
    return net, pf, dy.dynamics(net, pf, read_dyr(_file(dyr)), dyr, **kw)


def _event(ref: dict) -> Event:
    f, t, c = ref["event"]["trip"]
    return Event(bus=ref["event"]["bus"], t_fault=ref["event"]["t_fault"],
                 t_clear=ref["event"]["t_clear"], trip=(f"line {f}-{t}:{c}",))


@needs_andes
@pytest.mark.parametrize("name", sorted(REF))
def test_detailed_trajectory_matches_andes(name):
    """Every machine's angle against the inertia centre within 0.1 deg of ANDES's over 5 s
    after a bus fault cleared by opening a branch (measured: 0.03 deg on Kundur's four
    GENROU/EXDC2/TGOV1 units, 0.005 deg on NPCC's 48 machines, a dozen of whose IEEEX1
    regulators sit at a limit for up to 0.4 s, 0.006 deg on IEEE 14's five with both
    stabilisers, 0.03 deg on WECC's 29 swinging 87 deg apart, 0.002 deg on Kundur's with
    SEXS exciters, 0.009 deg on ANDES's spreadsheet IEEE 39, ten GENROU/IEEEX1/TGOV1/IEEEST
    units swinging 89 deg, read from its RAW/DYR conversion)."""
    ref = REF[name]
    net, pf, dyn = _case(ref["raw"], ref["dyr"], convention=AS_ANDES)
    t, delta = dy.trajectory(net, pf, dyn, _event(ref), duration=ref["t"][-1])
    every = round((ref["t"][1] - ref["t"][0]) / (t[1] - t[0]))
    rel = relative_to_coi(delta, dyn.M)[::every]
    assert rel.shape[0] == len(ref["t"])
    assert sorted(dyn.name) == sorted(ref["delta_coi"])
    swing = max(np.ptp(v) for v in ref["delta_coi"].values())
    assert np.degrees(swing) > 5  # the event moves the machines: the check is not idle
    for j, n in enumerate(dyn.name):
        gap = np.degrees(np.max(np.abs(rel[:, j] - np.array(ref["delta_coi"][n]))))
        assert gap < 0.1, (n, gap)


def _cct(name: str):
    ref = CCT[name]
    e = ref["event"]
    net, pf, dyn = _case(ref["raw"], ref["dyr"], convention=AS_ANDES)
    f, t, c = e["trip"]
    ev = Event(bus=e["bus"], t_fault=e["t_fault"], t_clear=e["t_fault"],
               trip=(f"line {f}-{t}:{c}",))
    return ref, net, pf, dyn, ev, dy.cct(net, pf, dyn, ev, duration=e["duration"],
                                         h=e["h"], longest=e["longest"])


@needs_andes
def test_detailed_cct_matches_andes():
    """The critical clearing time of the detailed models (1 ms grid from 0 to 1 s, the same
    definition on both tools' trajectories) within 1 ms of ANDES's, where ANDES finished
    every run of its search (measured: 0.602 s against 0.603 s on Kundur's full case)."""
    ref, *_, res = _cct("kundur_full")
    assert ref["unfinished"] == {} and not ref["lost_at_once"]
    assert not res.lost_at_once and res.cct is not None and ref["cct"] is not None
    assert abs(res.cct - ref["cct"]) <= ref["event"]["h"] + 1e-9, (res.cct, ref["cct"])


@needs_andes
@pytest.mark.parametrize("name", ["ieee14", "ieee39_full"])
def test_where_andes_cannot_finish_the_cct_is_bounded_by_its_last_finished_run(name):
    """IEEE 14: ANDES's Newton iteration fails at the clearing instant of every fault from
    235 ms on (its search records them as unfinished), so its 0.234 s is where it stops,
    not a CCT; the spreadsheet IEEE 39 likewise from 195 ms (0.194 s; why, and ANDES's CCT
    restarted: the next test). Ours must hold
    where ANDES's last finished run held, and carry the faults ANDES cannot to the end
    (measured: CCT 0.347 s, 0.211 s)."""
    ref, net, pf, dyn, ev, res = _cct(name)
    assert ref["unfinished"]
    assert min(int(k) for k in ref["unfinished"]) == round(ref["cct"] * 1e3) + 1
    assert res.cct is not None and res.cct >= ref["cct"]
    for ms in sorted(int(k) for k in ref["unfinished"]):
        _, delta = dy.trajectory(net, pf, dyn, Event(ev.bus, ev.t_fault, ev.t_fault + ms / 1e3,
                                                     ev.trip), duration=5.0)
        assert np.all(np.isfinite(delta))


@needs_andes
@pytest.mark.parametrize("name", ["ieee39_full", "ieee14"])
def test_restarted_at_the_clearing_andes_gives_our_cct(name):
    """Where ANDES's search stops (above) it is no CCT: its Newton iteration at the
    clearing, started from the pre-fault voltages, lands on ieee39_full on a network with a
    load bus at |V| = 0 (a fault that never clears, after which the machines part), and on
    IEEE 14 does not converge. Started from the post-clearing network's voltages instead
    (tests/oracle/andes_restart.py), ANDES's own equations hold at the fault our CCT holds
    and lose at the next step of the grid, with the first swing ours has: the CCT within
    1 ms (measured: equal, 0.211 s and 0.347 s)."""
    ref, net, pf, dyn, ev, res = _cct(name)
    runs = {(r["ms"], r["restart"]): r for r in RESTART["cases"][name]["runs"]}
    own = [r for (_, restarted), r in runs.items() if not restarted]
    assert own and all(r["dead_bus"] or r["lost"] is None for r in own), own
    ms = round(res.cct * 1e3)
    held, lost = runs[(ms, True)], runs[(ms + 1, True)]
    assert held["finished"] and not held["lost"] and not held["dead_bus"], held
    assert lost["lost"] and not lost["dead_bus"], lost
    for r in (*own, held):  # ours holds every one, the last with the first swing ANDES has
        _, delta = dy.trajectory(net, pf, dyn, Event(ev.bus, ev.t_fault,
                                                     ev.t_fault + r["ms"] / 1e3, ev.trip),
                                 duration=5.0)
        peak = np.degrees(np.max(np.abs(relative_to_coi(delta, dyn.M))))
        assert peak < 180.0, (r["ms"], peak)
    assert abs(peak - held["peak_deg"]) < 0.1, (peak, held["peak_deg"])


def _matched(ours: np.ndarray, theirs: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """(|ours - nearest of theirs| one to one, the eigenvalues of theirs left over)."""
    gap = np.abs(ours[:, None] - theirs[None, :])
    rows, cols = linear_sum_assignment(gap)
    assert len(rows) == len(ours)
    return gap[rows, cols], np.delete(theirs, cols)


def _eig(ref: dict) -> np.ndarray:
    return np.array(ref["re"]) + 1j * np.array(ref["im"])


# the cases whose every model ANDES linearises as it simulates: IEEE 14's, WECC's and the
# spreadsheet IEEE 39's bundled IEEEST filters are pass-throughs, which ANDES's
# linearisation freezes (variants.py), so those three are compared with their filters live
# (EIG_CASES, tests/oracle/networks_table.py)


@needs_andes
@pytest.mark.parametrize("name", EIG_CASES)
def test_detailed_modes_match_andes(name):
    """Every eigenvalue of the linearisation at the power flow against ANDES's (its own
    residuals differentiated, reduced as its EIG does), one to one. ANDES carries states
    swingloop has not (a BusFreq, two states, at every stabiliser's bus, read by no model
    here unless a stabiliser's input is the bus frequency, whose transducer is that
    BusFreq; ESDC2A's transducer lag, which its time domain skips): those must be all that
    is left over, each a real eigenvalue of its own block. Measured: 3e-6 1/s on Kundur,
    8e-6 on NPCC's 334, 9e-5 on WECC's 499, 9.8e-5 on the spreadsheet IEEE 39's 180 (its
    fastest pair, -152.5 +- 9.8j, 6e-7 of its size); asserted 1e-4 (the goal is 1e-3)."""
    ref = EIG[name]
    net, pf, dyn = _case(ref["raw"], ref["dyr"], convention=AS_ANDES)
    ours = dy.modes(net, pf, dyn)
    gap, left = _matched(ours, _eig(ref["numeric"]))
    assert np.max(gap) < 1e-4, np.max(gap)
    ours_freq = int(np.count_nonzero(dyn.S[:, ct.S_FREQ]))  # our transducers: theirs too
    extra = (2 * (ref["extra"].get("BusFreq", 0) - ours_freq)
             + sum(m[1] == "ESDC2A" for m in dyn.models))
    assert len(left) == extra and np.all(np.abs(left.imag) < 1e-9), left
    assert len(oscillatory(ours)) >= len(dyn.name) - 1  # each machine swings


def test_the_spreadsheet_case_converted_is_andes_own_case():
    """ANDES's run of the RAW/DYR files convert.py writes from ieee39_full.xlsx against its
    run of the spreadsheet (andes_eig.py): the same power flow and the same eigenvalues of
    its EIG, one to one, with TGOV1 read where the spreadsheet has TGOV1N (the two are one
    model with paux = 0 and pref constant) and no ACEc or Toggle (measured: 7e-16 pu, 5e-13
    1/s; a field mapped wrong or a base missed moves both by far more)."""
    conv = EIG["ieee39_full"]["conversion"]
    assert conv["v_gap"] < 1e-9 and conv["eig_gap"] < 1e-9, conv
    assert conv["n"][0] == conv["n"][1] == len(EIG["ieee39_full"]["symbolic"]["re"])
    assert {"GENROU", "IEEEX1", "IEEEST", "TGOV1"} <= set(conv["models"])
    assert not {"TGOV1N", "ACEc", "Toggle"} & set(conv["models"])


@needs_andes
def test_where_andes_eig_is_not_its_own_linearisation():
    """Why the numeric reading is the oracle: ANDES's EIG holds ESST3A's source voltage V_E
    constant (a VarService in its Jacobian), so on IEEE 14 its eigenvalues differ from the
    derivative of its own equations by 0.04 1/s; ours agree with the latter; where no
    ESST3A is (Kundur, NPCC) the two readings of ANDES agree."""
    ref = EIG["ieee14_ieeest"]
    sym, num = _eig(ref["symbolic"]), _eig(ref["numeric"])
    assert 0.01 < np.max(_matched(num, sym)[0]) < 0.1
    for name in ("kundur_full", "npcc_full"):
        assert np.max(_matched(_eig(EIG[name]["numeric"]),
                               _eig(EIG[name]["symbolic"]))[0]) < 1e-5


@needs_andes
def test_a_limit_at_rest_is_linearised_as_free():
    """IEEE 14's machine at bus 6 rests with its TGOV1 valve on V_MIN: the linearisation
    takes the free side (the valve's own rate -1/T_1 and its droop -1/(R T_1) on the
    speed), not the average of the free and the held side a central difference gives."""
    net, pf, dyn = _case("ieee14/ieee14.raw", "ieee14/ieee14.dyr", convention=AS_ANDES)
    i = dyn.name.index("6:1")
    T = dyn.T[i]
    assert dyn.models[i][2] == "TGOV1" and abs(dyn.x0[i, ct.X_PV] - T[ct.T_VMIN]) < 1e-9
    A, keep = dy.state_matrix(net, pf, dyn)
    pv, w = keep.index((i, ct.X_PV)), keep.index((i, dy.X_OMEGA))
    assert A[pv, pv] == pytest.approx(-1 / T[ct.T_T1], rel=1e-6)
    assert A[pv, w] == pytest.approx(-1 / (T[ct.T_R] * T[ct.T_T1]), rel=1e-6)


@needs_andes
@pytest.mark.parametrize("raw,dyr", [("kundur/kundur.raw", "kundur/kundur_full.dyr"),
                                     ("npcc/npcc.raw", "npcc/npcc_full.dyr")])
def test_every_state_rests_at_the_power_flow(raw, dyr):
    """At the initial state every rate is zero: the machines' fluxes, the exciters' and the
    governors' states (Newton on each machine's own equations, then the controls back from
    the field voltage and torque it needs), to the power flow's own 1e-8 pu mismatch."""
    net, pf, dyn = _case(raw, dyr)
    assert {m[0] for m in dyn.models} >= {"GENROU"}
    n = len(dyn.bus)
    dx = np.zeros_like(dyn.x0)
    dy.deriv(dyn.x0.copy(), dy.reduced(net, pf, dyn), dyn.G, dyn.Ex, dyn.T, dyn.S,
             1 / dyn.y_source, dyn.omega_b, dx, np.empty(n, complex), np.empty(n, complex),
             NO_LOADS)
    assert np.max(np.abs(dx)) < 1e-7


def test_exdc2_limits_scale_with_the_terminal_voltage():
    """EXDC2's regulator output is held within V_RMIN V_T, V_RMAX V_T (IEEE type DC2);
    IEEEX1's, and EXDC2's as ANDES has it, within V_RMIN, V_RMAX."""
    Ex = np.zeros((3, ct.NE))
    Ex[:, ct.E_CODE] = [1, 2, 1]
    Ex[:, ct.E_VRMAX], Ex[:, ct.E_VRMIN], Ex[:, ct.E_TA] = 2.0, -2.0, 0.05
    for i, model in enumerate(("EXDC2", "IEEEX1")):
        for col, v in ct.DC_EXCITERS[model].items():
            Ex[i, col] = v
    Ex[2, ct.E_VTLIM] = 0.0  # convention = "andes"
    x = np.zeros((3, ct.NX))
    x[:, ct.X_VR] = [5.0, 5.0, -5.0]
    T = np.zeros((3, ct.NT))
    for i in range(3):
        ct.clamp(x, Ex, T, i, 0.5)
    assert list(x[:, ct.X_VR]) == [1.0, 2.0, -2.0]


@needs_andes
@pytest.mark.parametrize("name", ["kundur_full", "wecc_full"])
def test_the_convention_is_asked_for_and_matters(name):
    """On Kundur's event EXDC2's regulators reach their limits, on WECC's IEEEG1's valves
    their rate limits: the two readings differ by more than the 0.1-degree agreement, so
    the choice is a stated one."""
    ref = REF[name]
    runs = []
    for convention in dy.CONVENTIONS:
        net, pf, dyn = _case(ref["raw"], ref["dyr"], convention=convention)
        _, delta = dy.trajectory(net, pf, dyn, _event(ref), duration=3.0)
        runs.append(relative_to_coi(delta, dyn.M))
    assert np.degrees(np.max(np.abs(runs[0] - runs[1]))) > 0.1
    with pytest.raises(CaseError, match="convention = 'both' is not one of psse, andes"):
        _case(ref["raw"], ref["dyr"], convention="both")


def _edited(tmp_path: Path, src: str, line_re: str, old: str, new: str) -> Path:
    """A copy of an ANDES DYR file with one value of the record matching line_re changed."""
    text = (CASES / src).read_text(encoding="latin-1").splitlines()
    k = next(i for i, s in enumerate(text) if re.search(line_re, s))
    recs = "\n".join(text[k:])
    end = recs.index("/")
    body = re.sub(rf"(?<![\w.]){re.escape(old)}(?![\w.])", new, recs[:end], count=1)
    out = tmp_path / Path(src).name
    out.write_text("\n".join(text[:k]) + "\n" + body + recs[end:] + "\n", encoding="latin-1")
    return out


def _ieeest(tmp_path: Path, t5: float, t6: float) -> Path:
    """ANDES's IEEE 14 with machine 3's IEEEST (its electrical power input, non-zero at
    rest) given washout constants T5, T6."""
    recs = (CASES / "ieee14/ieee14.dyr").read_text(encoding="latin-1").split("/")
    k = next(i for i, r in enumerate(recs) if re.match(r"\s*3 'IEEEST'", r))
    recs[k] = (f"\n      3 'IEEEST' 1  3 0  0 0 0 0 0 0  0 0 0 0.75 {t5:g} {t6:g}  -2.0 0.1 "
               "-0.1 0 0 ")
    out = tmp_path / f"ieee14_t5_{t5:g}_t6_{t6:g}.dyr"
    out.write_text("/".join(recs), encoding="latin-1")
    return out


@needs_andes
def test_a_stabiliser_whose_output_is_not_zero_at_rest_still_starts_at_rest(tmp_path):
    """IEEEST with T5 = 0 reads its washout as a lag (PSS/E): its output at rest is KS times
    the electrical power, clipped, which the exciter's V_ref offsets, so every rate is
    zero; T6 = 0 with T5 > 0 (a pure derivative) is refused naming both."""
    net = build(read_raw(CASES / "ieee14/ieee14.raw"))
    pf = solve(net)
    dyn = dy.dynamics(net, pf, read_dyr(_ieeest(tmp_path, 0.0, 4.2)))
    n = len(dyn.bus)
    i = dyn.name.index("3:1")
    E = np.array([dy._emf(dyn.x0, dyn.G, j) for j in range(n)])
    cur = dy.reduced(net, pf, dyn) @ E
    te = (E[i] * np.conj(cur[i])).real
    vph = E[i] - cur[i] / dyn.y_source[i]
    assert abs(ct.stabiliser(dyn.x0, dyn.S, i, te, te, abs(vph), np.angle(vph),
                             np.zeros_like(dyn.x0))) == pytest.approx(0.1)  # at LSMAX
    dx = np.zeros_like(dyn.x0)
    dy.deriv(dyn.x0.copy(), dy.reduced(net, pf, dyn), dyn.G, dyn.Ex, dyn.T, dyn.S,
             1 / dyn.y_source, dyn.omega_b, dx, np.empty(n, complex), np.empty(n, complex),
             NO_LOADS)
    assert np.max(np.abs(dx)) < 1e-7
    with pytest.raises(CaseError, match=r"IEEEST of machine 3:1: T5 = 1 with T6 = 0 makes "
                                        r"its washout a pure derivative"):
        dy.dynamics(net, pf, read_dyr(_ieeest(tmp_path, 1.0, 0.0)))


@needs_andes
def test_a_constant_out_of_range_names_the_file_line_and_constant(tmp_path):
    dyr = _edited(tmp_path, "kundur/kundur_full.dyr", r"^\s*1 'EXDC2\s*'", "0.20000E-01",
                  "-0.20000E-01")
    net = build(read_raw(CASES / "kundur/kundur.raw"))
    pf = solve(net)
    recs = read_dyr(dyr)
    line = next(r.line for r in recs if r.model == "EXDC2" and r.bus == 1)
    with pytest.raises(CaseError, match=rf"kundur_full.dyr:{line}: EXDC2 of machine 1:1: "
                                        r"TR = -0.02 is out of range \[0, 10\] s"):
        dy.dynamics(net, pf, recs, str(dyr))


IEEE39_FULL = ("convert:raw:ieee39/ieee39_full.xlsx", "convert:dyr:ieee39/ieee39_full.xlsx")


@needs_andes
def test_genrou_subtransient_below_leakage_is_read_only_as_andes_reads_it():
    """ANDES's ieee39_full gives nine GENROU machines of ten X''_d below X_l (machine 30:
    0.00792 against 0.125), which PSS/E's model refuses: the PSS/E reading names the
    relation, file and line; ANDES's waives that relation alone and reads the case."""
    net = build(read_raw(_file(IEEE39_FULL[0])))
    pf = solve(net)
    recs = read_dyr(_file(IEEE39_FULL[1]))
    with pytest.raises(CaseError, match=r"ieee39_full.dyr:1: GENROU of machine 30:1: "
                                        r"Xl < Xd_pp does not hold \(.*Xd_pp = 0.00792, "
                                        r"Xl = 0.125\)"):
        dy.dynamics(net, pf, recs, str(_file(IEEE39_FULL[1])))
    dyn = dy.dynamics(net, pf, recs, IEEE39_FULL[1], convention=AS_ANDES)
    assert sum(m[0] == "GENROU" for m in dyn.models) == 10
    bad = next(r for r in recs if r.model == "GENROU" and r.bus == 30)
    bad.params = {**bad.params, "Xl": bad.params["Xd_p"]}  # X'_d = X_l: still refused
    with pytest.raises(CaseError, match=r"Xl < Xd_p and Xl < Xq_p does not hold"):
        dy.dynamics(net, pf, recs, "x.dyr", convention=AS_ANDES)


@needs_andes
def test_a_model_not_simulated_is_named_never_replaced(tmp_path):
    """Kundur's full case with machine 1 a GENTPJ1 (a model swingloop does not know): an
    error naming the generator, the model and its line, not a run without it."""
    recs = (CASES / "kundur/kundur_full.dyr").read_text(encoding="latin-1").split("/")
    k = next(i for i, r in enumerate(recs) if re.match(r"\s*1 'GENROU", r))
    recs[k] = ("\n      1 'GENTPJ1' 1  8.0 0.03 0.4 0.05 6.5 0.0 1.8 1.7 0.3 0.55 0.25 "
               "0.2 0.0 0.0 0.0 ")
    dyr = tmp_path / "kundur_gentpj1.dyr"
    dyr.write_text("/".join(recs), encoding="latin-1")
    net = build(read_raw(CASES / "kundur/kundur.raw"))
    pf = solve(net)
    recs = read_dyr(dyr)
    line = next(r.line for r in recs if r.model == "GENTPJ1")
    with pytest.raises(CaseError, match=rf"generator 1:1 has no machine model in the DYR "
                                        rf"file swingloop knows \(its GENTPJ1, line {line}, "
                                        r"is none of GENCLS, GENROU, GENSAL\)"):
        dy.dynamics(net, pf, recs)


def test_declared_constants_are_the_readers_layouts():
    """Every simulated model's constants are declared, in the DYR file's order, and the
    docs' table lists each of them."""
    assert set(dy.SIMULATED) == set(CONS)
    table = markdown()
    for model, cons in CONS.items():
        assert list(cons) == [*LAYOUTS[model][1], *LAYOUTS[model][2]]
        for name in cons:
            assert f"| {model} | `{name}` |" in table


def test_the_docs_table_is_the_declarations():
    text = (ROOT / "docs" / "MODEL.md").read_text(encoding="utf-8")
    assert block(text, "dyr-params") == markdown()


def test_quadratic_saturation_passes_through_its_two_points():
    A, B = quad_sat(1.0, 0.05, 1.2, 0.3)
    for e, s in ((1.0, 0.05), (1.2, 0.3)):
        assert abs(sat(e, A, B) - s) < 1e-12
    assert quad_sat(1.0, 0.0, 1.2, 0.3) == (0.0, 0.0)


def _kundur_full_plant(**kw):
    return resolve("kundur_psse_smes").replace(
        plant__case__raw=str(CASES / "kundur/kundur.raw"),
        plant__case__dyr=str(CASES / "kundur/kundur_full.dyr"), **kw)


@needs_andes
def test_the_plant_runs_the_detailed_models_as_the_trajectory_does():
    """Kundur's full case (GENROU, EXDC2, TGOV1, ANDES's files) as the plant, devices off:
    the plant's steps give the trajectory's angles (one RK4 step of one kernel); with the
    SMES's damping law in the loop at bus 8 the device acts and the angles move."""
    tr = simulate(_kundur_full_plant(control__devices="none"), duration=3.0)
    net, pf, dyn = _case("kundur/kundur.raw", "kundur/kundur_full.dyr")
    _, delta = dy.trajectory(net, pf, dyn, Event(bus=7, t_fault=1.0, t_clear=1.1,
                                                 trip=("line 7-8:1",)), duration=3.0)
    cols = [tr.columns.index(f"delta_{n.replace(':', '_')}") for n in dyn.name]
    assert tr.data.shape[0] == delta.shape[0] == 3001
    assert np.ptp(delta) > 0.1
    np.testing.assert_allclose(tr.data[:, cols], delta, atol=1e-9)
    on = simulate(_kundur_full_plant(control__devices="smes", control__smes="damping"),
                  duration=3.0)
    u = on.data[:, on.columns.index("u_Q")]
    assert np.ptp(u) > 1e-3  # the SMES acted
    assert np.max(np.abs(on.data[:, cols] - delta)) > 1e-3
    assert np.all(np.isfinite(on.data[:, cols]))


@needs_andes
def test_the_networks_validation_tables_are_current():
    """docs/NETWORKS.md's tables are what tests/oracle/networks_table.py computes now."""
    from tests.oracle.networks_table import tables

    assert block((ROOT / "docs" / "NETWORKS.md").read_text(), "validation") == tables()


def _kundur_as(tmp_path: Path, model: str, saturated: bool = False) -> Path:
    """Kundur's full case with every GENROU record rewritten: as GENSAL, or as GENROU with
    x'_q = x_q (its q axis then GENSAL's); unsaturated, or with IEEE 14's saturation."""
    text = (CASES / "kundur" / "kundur_full.dyr").read_text()
    out = []
    for rec in text.split("/"):
        m = re.match(r"(\s*\d+\s+)'GENROU'(\s+\S+)(.*)", rec, re.S)
        if m is None:
            out.append(rec)
            continue
        v = m.group(3).split()  # Tdo' Tdo'' Tqo' Tqo'' H D Xd Xq Xd' Xq' Xd'' Xl S10 S12
        v[12:14] = ["0.09", "0.38"] if saturated else ["0", "0"]  # IEEE 14's, or none
        if model == "GENSAL":
            v = [v[0], v[1], v[3], v[4], v[5], v[6], v[7], v[8], v[10], v[11], v[12], v[13]]
        else:
            v[9] = v[7]
        out.append(f"{m.group(1)}'{model}'{m.group(2)} {' '.join(v)} ")
    path = tmp_path / f"kundur_{model.lower()}{'_sat' if saturated else ''}.dyr"
    path.write_text("/".join(out))
    return path


@needs_andes
def test_gensal_is_genrou_with_no_q_axis_transient_circuit(tmp_path):
    """PSS/E's GENSAL has no q-axis transient circuit and saturates on e'_q alone: without
    saturation it is GENROU with x'_q = x_q. Kundur's full case (exciters, governors) both
    ways, the bus-8 fault: the same angles to 1e-9 rad over 5 s, and the same modes."""
    raw = CASES / "kundur" / "kundur.raw"
    net = build(read_raw(raw))
    pf = solve(net)
    runs = {}
    for model in ("GENSAL", "GENROU"):
        dyn = dy.dynamics(net, pf, read_dyr(_kundur_as(tmp_path, model)))
        assert {m[0] for m in dyn.models} == {model}
        ev = Event(bus=8, t_fault=1.0, t_clear=1.1, trip=("line 8-9:1",))
        _, delta = dy.trajectory(net, pf, dyn, ev, duration=5.0)
        runs[model] = (delta, dy.modes(net, pf, dyn))
    assert np.max(np.abs(runs["GENSAL"][0] - runs["GENROU"][0])) < 1e-9
    assert np.max(np.abs(runs["GENSAL"][0] - runs["GENSAL"][0][0])) > 0.1  # it swung
    sal, rou = runs["GENSAL"][1], runs["GENROU"][1]
    # GENROU keeps e'_d, a decoupled state decaying at -1/T'_q0: all else the same
    gap, left = _matched(sal, rou)
    assert np.max(gap) < 1e-6 and len(left) == 4 and np.all(np.abs(left.imag) < 1e-9)


@needs_andes
def test_a_saturated_gensal_rests_at_the_power_flow(tmp_path):
    raw = CASES / "kundur" / "kundur.raw"
    net = build(read_raw(raw))
    pf = solve(net)
    dyn = dy.dynamics(net, pf, read_dyr(_kundur_as(tmp_path, "GENSAL", saturated=True)))
    n = len(dyn.name)
    dx = np.zeros_like(dyn.x0)
    dy.deriv(dyn.x0, dy.reduced(net, pf, dyn), dyn.G, dyn.Ex, dyn.T, dyn.S,
             1 / dyn.y_source, dyn.omega_b, dx, np.empty(n, complex), np.empty(n, complex),
             NO_LOADS)
    assert np.max(np.abs(dx)) < 1e-7
    assert all(sat(dyn.x0[i, dy.X_E1Q], dyn.G[i, dy.G_SA], dyn.G[i, dy.G_SB]) > 1e-3
               for i in range(n))  # saturated indeed, on e'_q


@needs_andes
def test_swing_modes_are_told_apart_by_their_rotor_share():
    """Kundur's full case: its three swing modes (ANDES's 0.647, 1.108 and 1.141 Hz) are
    the ones whose participation lies in the rotor angles and speeds; the exciters' and
    governors' oscillatory modes lie elsewhere."""
    net, pf, dyn = _case("kundur/kundur.raw", "kundur/kundur_full.dyr")
    mu, share, top = dy.rotor_shares(net, pf, dyn)
    np.testing.assert_allclose(np.sort(mu), np.sort(dy.modes(net, pf, dyn)), atol=1e-9)
    osc = mu.imag > 1e-3
    swing = np.sort(mu[osc & (share > 0.8)].imag / (2 * np.pi))
    np.testing.assert_allclose(swing, [0.6469, 1.1078, 1.1414], atol=1e-3)
    assert np.all(share[osc & ~(share > 0.8)] < 0.5) and np.all((0 <= share) & (share <= 1))
    assert {dyn.name[t] for t in top[osc & (share > 0.8)]} <= set(dyn.name)
