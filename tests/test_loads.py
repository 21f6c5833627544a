"""Loads in the time domain (pssenet.loads): ``loads = "zip"`` against the constant-admittance
default, the load characteristics at a solved network, the conversion below
``load_v_min``, a network solution that cannot converge, and ANDES's trajectories with its
loads at constant power (tests/data/zip_andes.json, written by tests/oracle/andes_zip.py;
ANDES's files read from the installed package, never copied)."""

from __future__ import annotations

import importlib.util
import json
import re
import tempfile
from pathlib import Path

import numpy as np
import pytest

from plant_node.model import make_model, plant_group
from swingloop.api import simulate
from swingloop.bus.errors import CaseError, ParameterError
from swingloop.cli import main as cli_main
from swingloop.engine.inprocess import run
from swingloop.engine.trajectory import run_lanes
from swingloop.pssenet import dynamic as dy
from swingloop.pssenet import loads as lm
from swingloop.pssenet.dyr import read_dyr
from swingloop.pssenet.network import build
from swingloop.pssenet.params import CaseParams
from swingloop.pssenet.powerflow import solve
from swingloop.pssenet.raw import read_raw
from swingloop.pssenet.reduction import Event, admittance, reduced, relative_to_coi
from swingloop.scenario import resolve
from tests.oracle.variants import materialise
from tests.test_engines import _check

ROOT = Path(__file__).resolve().parent.parent
CASES_DIR = ROOT / "swingloop" / "scenarios" / "cases"
KUNDUR = CASES_DIR / "kundur.raw"  # loads at buses 7 and 9, PL and QL
KUNDUR_DYR = CASES_DIR / "kundur.dyr"  # GENCLS
REF = json.loads((ROOT / "tests" / "data" / "zip_andes.json").read_text())
_SPEC = importlib.util.find_spec("andes")
CASES = (Path(_SPEC.submodule_search_locations[0]) / "cases") if _SPEC else None
needs_andes = pytest.mark.skipif(CASES is None, reason="ANDES's bundled cases are read from "
                                 "the installed package: pip install 'swingloop[oracle]'")
EVENT = Event(bus=8, t_fault=1.0, t_clear=1.1, trip=("line 8-9:1",))
_VARIANTS = tempfile.TemporaryDirectory(prefix="swingloop-variants-")


def _file(name: str) -> Path:
    """ANDES's bundled DIR/FILE, or a variant of one (tests/oracle/variants.py)."""
    if name.startswith("variant:"):
        return materialise(name, CASES, Path(_VARIANTS.name))
    return CASES / name


def _case(raw: Path, dyr: Path = KUNDUR_DYR, **kw):
    net = build(read_raw(raw))
    pf = solve(net, tol=1e-10)
    return net, pf, dy.dynamics(net, pf, read_dyr(dyr), str(dyr), **kw)


def _kundur_loads_as(tmp_path: Path, part: str) -> Path:
    """Swingloop's Kundur RAW file with every load's PL and QL moved to its constant-current
    (``"i"``: IP, IQ) or constant-admittance (``"y"``: YP, -YQ) part, at 1 pu."""
    out = []
    for line in KUNDUR.read_text().splitlines():
        m = re.match(r"(\s*[79], '1', 1, \d, 1), ([\d.]+), ([\d.]+), 0.0, 0.0, 0.0, 0.0,(.*)",
                     line)
        if m is None:
            out.append(line)
            continue
        p, q = float(m.group(2)), float(m.group(3))
        parts = f"0.0, 0.0, {p}, {q}, 0.0, 0.0" if part == "i" else \
            f"0.0, 0.0, 0.0, 0.0, {p}, {-q}"
        out.append(f"{m.group(1)}, {parts},{m.group(4)}")
    path = tmp_path / f"kundur_{part}.raw"
    path.write_text("\n".join(out) + "\n")
    assert path.read_text() != KUNDUR.read_text()
    return path


def test_zip_with_admittance_parts_only_is_the_constant_admittance_model(tmp_path):
    """Loads whose RAW parts are all admittances keep no bus (``zip`` is then ``z``, step
    for step); the same case with the parts as constant power moves the angles."""
    net, pf, dyn = _case(_kundur_loads_as(tmp_path, "y"))
    loads = lm.load_model(net, pf, "zip", CaseParams.load_v_min)
    assert len(loads.bus) == 0
    _, dz = dy.trajectory(net, pf, dyn, EVENT, duration=2.0)
    _, dzip = dy.trajectory(net, pf, dyn, EVENT, duration=2.0, loads=loads)
    assert np.array_equal(dz, dzip)
    net, pf, dyn = _case(KUNDUR)
    loads = lm.load_model(net, pf, "zip", CaseParams.load_v_min)
    assert [net.numbers[k] for k in loads.bus] == [7, 9]
    _, dz = dy.trajectory(net, pf, dyn, EVENT, duration=2.0)
    _, dp = dy.trajectory(net, pf, dyn, EVENT, duration=2.0, loads=loads)
    assert np.max(np.abs(dp - dz)) > np.radians(1)


def test_zip_rests_at_the_power_flow_and_linearises():
    """At the power flow the load buses' injections are zero: the rates are z mode's and the
    equilibrium holds; the state matrix differences the same kernel, and constant-power
    loads move the inter-area mode."""
    net, pf, dyn = _case(KUNDUR)
    loads = lm.load_model(net, pf, "zip", CaseParams.load_v_min)
    n = len(dyn.bus)
    rates = []
    for ld, yr in ((np.zeros((0, lm.N_L), complex), reduced(net, pf, dyn)),
                   (loads.fresh(), reduced(net, pf, dyn, loads=loads))):
        dx = np.zeros_like(dyn.x0)
        assert dy.deriv(dyn.x0.copy(), yr, dyn.G, dyn.Ex, dyn.T, dyn.S, 1 / dyn.y_source,
                        dyn.omega_b, dx, np.empty(n, complex), np.empty(n, complex), ld)
        rates.append(dx)
    np.testing.assert_allclose(rates[1], rates[0], atol=1e-9)
    assert np.max(np.abs(rates[0])) < 1e-7
    mu_z = dy.modes(net, pf, dyn)
    mu_p = dy.modes(net, pf, dyn, loads=loads)
    assert len(mu_z) == len(mu_p)
    slow = [np.min(np.abs(m[m.imag > 1e-3])) for m in (mu_z, mu_p)]
    assert abs(slow[0] - slow[1]) > 1e-3, slow


def _solved(net, pf, dyn, loads, scale: float):
    """The load table solved for the machines' EMFs at rest times ``scale``, and the bus
    voltages of the whole network with those injections."""
    n = len(dyn.bus)
    yn = reduced(net, pf, dyn, loads=loads)
    e = np.array([dy._emf(dyn.x0, dyn.G, i) for i in range(n)]) * scale
    ld = loads.fresh()
    assert lm.solve_voltages(yn, e, ld)
    inj = np.array([lm._injection(ld, k, ld[k, lm.L_V])[0] for k in range(len(loads.bus))])
    rhs = np.zeros(net.n, complex)
    np.add.at(rhs, dyn.bus, dyn.y_source * e)
    rhs[loads.bus] += inj
    v = np.linalg.solve(admittance(net, pf, dyn), rhs)  # the unreduced network
    np.testing.assert_allclose(v[loads.bus], ld[:, lm.L_V], atol=1e-10)
    drawn = ld[:, lm.L_Y0] * v[loads.bus] - inj  # what the load takes from its bus
    return v[loads.bus], v[loads.bus] * np.conj(drawn)


def test_a_constant_power_load_holds_its_power_at_a_perturbed_voltage():
    """EMFs 3 % up: the load buses' voltages move by several percent, solved on the
    whole network; constant-power loads draw their PL + jQL, constant-current ones
    (IP + jIQ) their current times |V|."""
    net, pf, dyn = _case(KUNDUR)
    loads = lm.load_model(net, pf, "zip", CaseParams.load_v_min)
    v, s = _solved(net, pf, dyn, loads, 1.03)
    assert np.all(np.abs(np.abs(v) - np.abs(pf.V[loads.bus])) > 0.03)
    assert np.all(np.abs(v) > CaseParams.load_v_min)
    np.testing.assert_allclose(s, net.load_p[loads.bus], rtol=1e-9)


def test_a_constant_current_load_draws_its_current(tmp_path):
    net, pf, dyn = _case(_kundur_loads_as(tmp_path, "i"))
    loads = lm.load_model(net, pf, "zip", CaseParams.load_v_min)
    v, s = _solved(net, pf, dyn, loads, 1.03)
    assert np.all(np.abs(np.abs(v) - np.abs(pf.V[loads.bus])) > 0.02)
    np.testing.assert_allclose(s, net.load_i[loads.bus] * np.abs(v), rtol=1e-9)


def test_below_load_v_min_a_load_is_an_admittance():
    """load_v_min above the perturbed voltages: the loads are the admittances they are at
    it, S = S_P |V|^2 / v_min^2 (v_min the bus's power-flow voltage where that is lower)."""
    net, pf, dyn = _case(KUNDUR)
    loads = lm.load_model(net, pf, "zip", 1.0)
    vt = np.minimum(1.0, np.abs(pf.V[loads.bus]))
    for scale in (0.9, 0.7):
        v, s = _solved(net, pf, dyn, loads, scale)
        assert np.all(np.abs(v) < vt - 0.03)
        np.testing.assert_allclose(s, net.load_p[loads.bus] * np.abs(v) ** 2 / vt ** 2,
                                   rtol=1e-9)


def test_a_network_solution_that_does_not_converge_names_the_case():
    """A bolted fault at a constant-power load with no conversion (load_v_min = 0): the
    load's current would have to grow without bound; the run stops with the case named."""
    net, pf, dyn = _case(KUNDUR)
    loads = lm.load_model(net, pf, "zip", 0.0)
    ev = Event(bus=9, t_fault=1.0, t_clear=1.1, trip=("line 8-9:1",))
    with pytest.raises(CaseError, match=r"kundur\.raw: loads = 'zip': the network solution "
                                        r"did not converge at t = 1\.0000 s .* at bus 9\)"):
        dy.trajectory(net, pf, dyn, ev, duration=2.0, loads=loads)
    # the default conversion carries the same fault through
    _, delta = dy.trajectory(net, pf, dyn, ev, duration=2.0,
                             loads=lm.load_model(net, pf, "zip", CaseParams.load_v_min))
    assert np.all(np.isfinite(delta))


def test_the_load_options_are_declared_and_checked():
    with pytest.raises(ParameterError, match=r"plant.case.loads = 'zi' is not one of z, zip"):
        CaseParams(loads="zi")
    with pytest.raises(ParameterError, match=r"plant.case.load_v_min = 1.5 is out of range"):
        CaseParams(load_v_min=1.5)
    net, pf, _ = _case(KUNDUR)
    with pytest.raises(ParameterError, match=r"plant.case.loads = 'p' is not one of z, zip"):
        lm.load_model(net, pf, "p", CaseParams.load_v_min)
    with pytest.raises(ParameterError, match=r"plant.case.loads = 'y' is not one of z, zip"):
        make_model(resolve("kundur_psse_smes").replace(plant__case__loads="y"))


def _plant_against_trajectory(name: str, duration: float):
    """The scenario's plant with ZIP loads and the devices off, and the case's own
    trajectory of the same event (the model checked against ANDES above)."""
    scn = resolve(name).replace(plant__case__loads="zip", control__devices="none")
    tr = simulate(scn, duration=duration)
    plant = make_model(scn)
    case, ev = plant.case, plant_group(scn, "event")
    trip = tuple(b.name for b in plant.lay.trip)
    event = Event(bus=ev.bus, t_fault=scn.fault.t_fault,
                  t_clear=scn.fault.t_fault + scn.fault.clear, trip=trip,
                  z_fault=complex(ev.r_f, ev.x_f))
    _, delta = dy.trajectory(case.net, case.pf, case.mach, event, duration=duration,
                             loads=plant.loads)
    cols = [tr.columns.index(f"delta_{n.replace(':', '_')}") for n in case.mach.name]
    return scn, plant, tr.data[:, cols], delta


@pytest.mark.parametrize(("name", "kept"), [("twoarea", []), ("ieee39", None)])
def test_the_plant_runs_zip_loads_as_the_trajectory_does(name, kept):
    """Devices off, the plant's angles are the case's own ZIP trajectory (one kernel): on
    Kundur's files, whose two load buses are among the buses kept for the frame at bus 8,
    and on IEEE 39, whose load buses are mostly elsewhere; every row until synchronism is
    lost (constant-power loads lose it where admittances hold). At the power flow the
    frame is the constant-admittance plant's."""
    scn, plant, got, want = _plant_against_trajectory(name, 3.0)
    extra = [b for b in plant.loads.bus if b not in plant.lay.kept]
    assert len(plant.loads.bus) >= 2
    assert (extra == []) if kept == [] else len(extra) >= 10
    assert 1000 < len(got) <= len(want)
    np.testing.assert_allclose(got, want[:len(got)], atol=1e-9)
    assert np.ptp(got) > 1.0
    z = make_model(scn.replace(plant__case__loads="z"))
    np.testing.assert_allclose(plant.output().frame, z.output().frame, rtol=0, atol=1e-12)
    zt = simulate(scn.replace(plant__case__loads="z"), duration=3.0)
    cols = [zt.columns.index(f"delta_{n.replace(':', '_')}") for n in plant.case.mach.name]
    assert np.max(np.abs(zt.data[:len(got), cols] - got)) > np.radians(5)


def test_zip_loads_in_the_closed_loop_equal_the_step_engine_bit_for_bit():
    """Both devices at bus 8 of Kundur's files with ZIP loads, over a lossy link: the lanes
    and the step engine agree bit for bit (each run solves from its own last voltages)."""
    base = resolve("twoarea_both").replace(plant__case__loads="zip")
    scns = [base.replace(link__seed=10 + i) for i in range(2)]
    r = _check(scns, 2.0, [0.1, 0.05])
    assert len(r.rows[0]) == 2001
    one = run_lanes(scns[1:], clears=[0.05], duration=2.0, rows=True)
    assert np.array_equal(one.rows[0], r.rows[1])


def test_a_plant_whose_network_does_not_solve_stops_naming_the_bus_and_time():
    """A bolted fault at load bus 7 with no conversion (load_v_min = 0): both engines stop
    at the fault's first step with the case, time and bus named (and the lane)."""
    bad = resolve("twoarea_both").replace(plant__case__loads="zip", plant__case__load_v_min=0.0)
    says = (r"kundur\.raw: loads = 'zip': the network solution did not converge at "
            r"t = 1\.0000 s .* at bus 7\)")
    with pytest.raises(CaseError, match=says + r".*\(lane 0\)$"):
        run_lanes([bad, bad], clears=[0.1, 0.05], duration=1.5)
    with pytest.raises(CaseError, match=says):
        run(bad, duration=1.5)


def test_the_case_command_takes_the_load_model(capsys):
    args = ["case", str(KUNDUR), str(KUNDUR_DYR), "--fault", "8", "--trip", "8-9:1",
            "--duration", "2", "--json"]
    assert cli_main([*args, "--loads", "zip"]) == 0
    out = json.loads(capsys.readouterr().out)
    assert out["loads"] == "zip" and out["load_v_min"] == CaseParams.load_v_min
    assert cli_main([*args, "--loads", "zip", "--load-v-min", "2"]) == 2
    assert "plant.case.load_v_min = 2.0 is out of range" in capsys.readouterr().err


@needs_andes
@pytest.mark.parametrize("name", sorted(REF))
def test_constant_power_trajectory_matches_andes(name):
    """Every machine's angle from the inertia centre within 0.1 deg of ANDES's over 5 s,
    ANDES's loads at constant power in the time domain (its PQ p2p = q2q = 1), or split
    0.4/0.3/0.3 into constant power, current and impedance (the zip variant of the RAW
    file, and ANDES's PQ split alike), ours ``loads = "zip"`` with no conversion (ANDES 2.0
    converts in the power flow only); the constant-admittance model is far from it (the
    check is not idle). Measured: 0.0022 deg at constant power, 0.0019 deg split."""
    ref = REF[name]
    net, pf, dyn = _case(_file(ref["raw"]), _file(ref["dyr"]), convention="andes")
    e = ref["event"]
    f, t, c = e["trip"]
    ev = Event(bus=e["bus"], t_fault=e["t_fault"], t_clear=e["t_clear"],
               trip=(f"line {f}-{t}:{c}",), z_fault=complex(0.0, e["x_f"]))
    every = round((ref["t"][1] - ref["t"][0]) / 1e-3)
    gaps = {}
    for model in ("zip", "z"):
        loads = lm.load_model(net, pf, model, 0.0)
        _, delta = dy.trajectory(net, pf, dyn, ev, duration=ref["t"][-1], loads=loads)
        rel = relative_to_coi(delta, dyn.M)[::every]
        assert rel.shape[0] == len(ref["t"])
        gaps[model] = max(np.degrees(np.max(np.abs(rel[:, j] - ref["delta_coi"][n])))
                          for j, n in enumerate(dyn.name))
    assert gaps["zip"] < 0.1, gaps
    assert gaps["z"] > 10 * gaps["zip"], gaps
