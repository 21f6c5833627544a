"""PSS/E cases: the RAW and DYR readers, the per-unit network and the power flow.

The oracle is ANDES's power flow on ANDES's own bundled case files, read from the installed
package (never copied here); its answers are committed in tests/data/psse_andes.json
(written by tests/oracle/andes_psse.py) and the slow test reruns ANDES to check them.
"""

from __future__ import annotations

import importlib.util
import json
import os
import subprocess
import sys
import tempfile
from pathlib import Path

import numpy as np
import pytest
from scipy.optimize import linear_sum_assignment

from swingloop.bus.errors import CaseError, ParameterError
from swingloop.pssenet.dynamic import cct, dynamics, modes, trajectory
from swingloop.pssenet.dyr import LAYOUTS, census, read_dyr
from swingloop.pssenet.network import build
from swingloop.pssenet.powerflow import solve
from swingloop.pssenet.raw import read_raw, tokens
from swingloop.pssenet.reduction import Event, oscillatory, relative_to_coi
from swingloop.pssenet.summary import inspect, render
from tests.oracle.variants import case_file

ROOT = Path(__file__).resolve().parent.parent
REF = json.loads((ROOT / "tests" / "data" / "psse_andes.json").read_text())
CLASSICAL = json.loads((ROOT / "tests" / "data" / "classical_andes.json").read_text())
CCT = json.loads((ROOT / "tests" / "data" / "cct_andes.json").read_text())
_SPEC = importlib.util.find_spec("andes")
CASES = (Path(_SPEC.submodule_search_locations[0]) / "cases") if _SPEC else None
needs_andes = pytest.mark.skipif(CASES is None, reason="ANDES's bundled cases are read from "
                                 "the installed package: pip install 'swingloop[oracle]'")

# the worst gap to ANDES, MW or Mvar, per case. WECC's is 0.036 MW: its lines 68-71 have
# X = 3e-4 pu (3,954 pu of flow per rad), where 1e-7 rad of angle is 0.04 MW, and ANDES's own
# line equation at its reported voltages is off the branch's physics by the same amount
POWER_TOL = {"wecc/wecc.raw": 0.05}
# wscc9_3wxfr is a degenerate test case (bus voltages of 0.0-0.4 pu at its solution; ANDES
# and this solver stop at different collapsed points): read and solved, not compared
COMPARED = [c for c in REF if c != "wscc9/wscc9_3wxfr.raw"]


_CONVERTED = tempfile.TemporaryDirectory(prefix="swingloop-convert-")


def _raw(name: str) -> Path:
    """ANDES's bundled RAW file, or ``convert:raw:DIR/FILE``: the RAW file tests/oracle/
    convert.py writes from ANDES's spreadsheet case FILE."""
    return case_file(name, CASES, Path(_CONVERTED.name))


def _solved(name: str):
    net = build(read_raw(_raw(name)))
    return net, solve(net)


@needs_andes
@pytest.mark.parametrize("name", COMPARED)
def test_power_flow_matches_andes(name):
    ref = REF[name]
    net, pf = _solved(name)
    assert pf.mismatch < 1e-8
    buses = [int(b) for b in ref["v"]]
    assert sorted(buses) == sorted(int(b) for b in net.numbers)  # no bus lost or added
    k = [net.index(b) for b in buses]
    np.testing.assert_allclose(np.abs(pf.V[k]), [ref["v"][str(b)] for b in buses], atol=5e-6)
    np.testing.assert_allclose(np.angle(pf.V[k]), [ref["a"][str(b)] for b in buses],
                               atol=2e-5)
    tol = POWER_TOL.get(name, 0.01)
    mine = {f"{b}:{i}": (p, q) for b, i, p, q in pf.gen_pq()}
    assert sorted(mine) == sorted(ref["gens"])
    for key, (p, q) in ref["gens"].items():
        assert abs(mine[key][0] - p) < tol, key
        assert abs(mine[key][1] - q) < tol, key


@needs_andes
def test_the_degenerate_three_winding_case_is_read_and_solved():
    net, pf = _solved("wscc9/wscc9_3wxfr.raw")
    assert sum(1 for br in net.branches if br.name.startswith("xfmr 4-5-6")) == 3
    assert net.n == 10 and net.names[-1] == "star 4-5-6"
    assert pf.mismatch < 1e-8


def _write(tmp_path: Path, name: str, text: str) -> Path:
    p = tmp_path / name
    p.write_text(text)
    return p


TWO_BUS = """0, 100.0, 33, 0, 1, 60.0 / a two-bus case
TITLE ONE
TITLE TWO
1,'SWING', 230.0, 3, 1, 1, 1, 1.02, 0.0
2,'LOAD', 230.0, 1, 1, 1, 1, 1.0, 0.0
0 / END OF BUS DATA
2,'1', 1, 1, 1, 80.0, 30.0, 0.0, 0.0, 0.0, 0.0, 1, 1, 0
0 / END OF LOAD DATA
0 / END OF FIXED SHUNT DATA
1,'1', 80.0, 0.0, 999.0, -999.0, 1.02, 0, 100.0, 0.0, 0.3, 0.0, 0.0, 1.0, 1, 100.0, 200, 0
0 / END OF GENERATOR DATA
{branch}
0 / END OF BRANCH DATA
{xfmr}0 / END OF TRANSFORMER DATA
0 / AREA
0 / TWO-TERMINAL DC
{vsc}0 / VSC DC
Q
"""
LINE = "1, 2,'1', 0.01, 0.1, 0.02, 0, 0, 0, 0, 0, 0, 0, 1, 1, 0.0, 1, 1.0"


def test_a_two_bus_case_solves_to_the_closed_form(tmp_path):
    raw = _write(tmp_path, "two.raw", TWO_BUS.format(branch=LINE, xfmr="", vsc=""))
    net = build(read_raw(raw))
    pf = solve(net)
    # closed form: the receiving end's S from the sending end's voltage and the pi line
    y, b = 1 / complex(0.01, 0.1), 0.02
    v1 = 1.02
    v2 = pf.V[1]
    s2 = v2 * np.conj((v2 - v1) * y + 0.5j * b * v2)
    assert abs(-s2 - complex(0.8, 0.3)) < 1e-7  # the solver stops at 1e-8 pu
    assert pf.iterations <= 5


def test_a_two_winding_transformer_with_both_ratios(tmp_path):
    xf = ("1, 2, 0,'1', 1, 1, 1, 0.0, 0.0, 2,'T1', 1, 1, 1.0\n"
          "0.0, 0.08, 100.0\n1.05, 0.0, 5.0, 0, 0, 0, 0, 0, 1.1, 0.9, 1.1, 0.9, 33, 0, 0, 0\n"
          "0.98, 0.0\n")
    raw = _write(tmp_path, "xf.raw", TWO_BUS.format(branch="", xfmr=xf, vsc=""))
    net = build(read_raw(raw))
    pf = solve(net)
    ti, tj, y = 1.05 * np.exp(1j * np.radians(5.0)), 0.98, 1 / 0.08j
    v1, v2 = pf.V
    i2 = y / tj**2 * v2 - y / (ti * tj) * v1  # the winding-2 current, both ratios
    assert abs(-(v2 * np.conj(i2)) - complex(0.8, 0.3)) < 1e-7


def test_a_three_winding_transformer_is_its_star_equivalent(tmp_path):
    """The same case written with a three-winding transformer (ratios and a phase shift on
    every winding, a load on the third) and with its windings as two-winding transformers
    to an explicit star bus solves the same; STAT = 3 (winding 3 out) leaves the third bus
    without its path, and the island is named."""
    windings = ((1.02, 0.0), (0.98, 3.0), (1.01, -2.0))
    z12, z23, z31 = 0.1, 0.25, 0.3
    zw = ((z12 + z31 - z23) / 2, (z12 + z23 - z31) / 2, (z23 + z31 - z12) / 2)
    buses = "3,'C', 230.0, 1, 1, 1, 1, 1.0, 0.0\n"
    load3 = "3,'1', 1, 1, 1, 20.0, 5.0, 0.0, 0.0, 0.0, 0.0, 1, 1, 0\n0 / END OF LOAD DATA"

    def case(xfmr: str, extra_bus: str = "", stat: int = 1) -> str:
        return (TWO_BUS.replace("0 / END OF BUS DATA", buses + extra_bus + "0 / END OF BUS DATA")
                .replace("0 / END OF LOAD DATA", load3)
                .format(branch="", vsc="", xfmr=xfmr.replace("STAT", str(stat))))

    three = case("1, 2, 3,'1', 1, 1, 1, 0.0, 0.0, 2,'T3', STAT, 1, 1.0\n"
                 f"0.0, {z12}, 100, 0.0, {z23}, 100, 0.0, {z31}, 100, 1.0, 0.0\n"
                 + "".join(f"{a}, 0.0, {ang}\n" for a, ang in windings))
    star = case("".join(f"{bus}, 9, 0,'1', 1, 1, 1, 0.0, 0.0, 2,'W', 1, 1, 1.0\n"
                        f"0.0, {x}, 100\n{a}, 0.0, {ang}\n1.0, 0.0\n"
                        for bus, x, (a, ang) in zip((1, 2, 3), zw, windings, strict=True)),
                extra_bus="9,'S', 230.0, 1, 1, 1, 1, 1.0, 0.0\n")
    pf3 = solve(build(read_raw(_write(tmp_path, "three.raw", three))))
    pfs = solve(build(read_raw(_write(tmp_path, "star.raw", star))))
    assert min(zw) > 0.01  # no winding is a tie
    np.testing.assert_allclose(pf3.V, pfs.V, atol=1e-10)
    with pytest.raises(CaseError, match=r"1 bus\(es\) not connected to the swing bus 1: 3"):
        build(read_raw(_write(tmp_path, "stat3.raw", case(
            "1, 2, 3,'1', 1, 1, 1, 0.0, 0.0, 2,'T3', STAT, 1, 1.0\n"
            f"0.0, {z12}, 100, 0.0, {z23}, 100, 0.0, {z31}, 100, 1.0, 0.0\n"
            + "".join(f"{a}, 0.0, {ang}\n" for a, ang in windings), stat=3))))


@pytest.mark.parametrize(("codes", "z", "w1", "w2"), [
    ("2, 1, 1", "0.0, 0.08, 100.0", "241.5, 0.0, 5.0", "225.4, 0.0"),  # CW 2: kV
    ("3, 1, 1", "0.0, 0.08, 100.0", "1.05, 230.0, 5.0", "0.98, 230.0"),  # CW 3: pu of NOMV
    ("1, 2, 1", "0.0, 0.16, 200.0", "1.05, 0.0, 5.0", "0.98, 0.0"),  # CZ 2: on SBASE1-2
    ("1, 3, 1", "0.0, 0.16, 200.0", "1.05, 0.0, 5.0", "0.98, 0.0"),  # CZ 3: 0 W and |Z|
])
def test_transformer_codes_give_the_same_branch(tmp_path, codes, z, w1, w2):
    """The same transformer in each CW and CZ code solves like its CW = CZ = 1 form."""
    def xf(c: str, zz: str, a: str, b: str) -> str:
        return (f"1, 2, 0,'1', {c}, 0.0, 0.0, 2,'T1', 1, 1, 1.0\n{zz}\n"
                f"{a}, 0, 0, 0, 0, 0, 1.1, 0.9, 1.1, 0.9, 33, 0, 0, 0\n{b}\n")
    ref = TWO_BUS.format(branch="", vsc="", xfmr=xf("1, 1, 1", "0.0, 0.08, 100.0",
                                                   "1.05, 0.0, 5.0", "0.98, 0.0"))
    other = TWO_BUS.format(branch="", vsc="", xfmr=xf(codes, z, w1, w2))
    a = solve(build(read_raw(_write(tmp_path, "ref.raw", ref))))
    b = solve(build(read_raw(_write(tmp_path, "other.raw", other))))
    np.testing.assert_allclose(a.V, b.V, atol=1e-12)


# a revision-34 file laid out as PSS/E 34.0 writes one: "@!" header lines naming each
# block's fields, system-wide data, a branch NAME and 12 ratings, a switching-device block
# and the substation block; generators without NREG, switched shunts as in revision 33
V34 = (ROOT / "tests" / "data" / "psse_v34.raw").read_text()  # written by hand
V33_SAME = """0, 100.0, 33, 0, 1, 50.0 / the same case in revision 33


1,'', 0.0, 3, 1, 1, 1, 1.0, 0.0
2,'', 0.0, 1, 1, 1, 1, 1.0, 0.0
0 / END OF BUS DATA
2,'1', 1, 1, 1, 100.0, 50.0, 0, 0, 0, 0, 1, 1, 0
0 / END OF LOAD DATA
0 / END OF FIXED SHUNT DATA
1,'1', 0, 0, 9999, -9999, 1.0, 0, 100.0, 0, 1.0, 0, 0, 1.0, 1, 100.0, 9999, -9999, 1, 1.0
0 / END OF GENERATOR DATA
1, 2,'1', 0.0, 0.1, 0.0, 0, 0, 0, 0, 0, 0, 0, 1, 1, 0.0, 1, 1.0
0 / END OF BRANCH DATA
0 / END OF TRANSFORMER DATA
0 / AREA
0 / TWO-TERMINAL DC
0 / VSC DC
0 / IMPEDANCE CORRECTION
0 / MULTI-TERMINAL DC
0 / MULTI-SECTION LINE
0 / ZONE
0 / INTER-AREA TRANSFER
0 / OWNER
0 / FACTS
2, 1, 0, 1, 1.02, 0.95, 0, 100.0, '', 30.0, 4, 25.0
0 / END OF SWITCHED SHUNT DATA
Q
"""


def test_revision_34_reads_as_pssE_writes_it(tmp_path):
    """Header lines skipped and the fields found by name; the same network as revision 33;
    a later release's generator record with NREG after IREG read through its header."""
    a = solve(build(read_raw(_write(tmp_path, "a.raw", V33_SAME))))
    b_case = read_raw(_write(tmp_path, "b.raw", V34))
    assert b_case.skipped == {"system-wide": 2} and len(b_case.switched_shunts) == 1
    b = solve(build(b_case))
    np.testing.assert_allclose(a.V, b.V, atol=1e-12)
    assert abs(b.s_shunt[1].imag * 100 + 30.0 * abs(b.V[1]) ** 2) < 1e-9  # BINIT, not B1
    nreg = (V34.replace("VS,    IREG,     MBASE", "VS,    IREG, NREG,    MBASE")
            .replace("1.00000,     0,   100.000,", "1.00000,     0,   0,   100.000,"))
    c = solve(build(read_raw(_write(tmp_path, "c.raw", nreg))))
    np.testing.assert_allclose(a.V, c.V, atol=1e-12)
    assert read_raw(_write(tmp_path, "c.raw", nreg)).generators[0]["MBASE"] == 100.0


@pytest.mark.parametrize(("edit", "match"), [
    (("1,'SWING', 230.0, 3", "1,'SWING', 230.0, x"), r"bad\.raw:4: field IDE = 'x' is not"),
    (("0.01, 0.1, 0.02", "0.01, , 0.02"), r"bad\.raw:12: field X is missing"),
    (("0 / VSC DC", "'DC1', 1, 2\n0 / VSC DC"), r"bad\.raw:17: vsc dc data are not modelled"),
    (("33, 0, 1, 60.0", "31, 0, 1, 60.0"), r"field REV = 31: RAW revision 31 is not read"),
    (("2,'1', 1, 1, 1, 80.0", "7,'1', 1, 1, 1, 80.0"), r"bad\.raw:7: field I = 7 is not a bus"),
    (("1,'SWING', 230.0, 3", "1,'SWING', 230.0, 1"), r"no swing bus"),
])
def test_errors_name_the_file_line_and_field(tmp_path, edit, match):
    text = TWO_BUS.format(branch=LINE, xfmr="", vsc="").replace(*edit)
    with pytest.raises(CaseError, match=match):
        solve(build(read_raw(_write(tmp_path, "bad.raw", text))))


def test_a_bus_apart_from_the_swing_bus_is_named(tmp_path):
    text = TWO_BUS.format(branch="", xfmr="", vsc="")
    with pytest.raises(CaseError, match=r"1 bus\(es\) not connected to the swing bus 1: 2"):
        build(read_raw(_write(tmp_path, "apart.raw", text)))


def test_tokens_follow_the_raw_format():
    assert tokens("1,'BUS 1 / A', 230.0,,3 / comment") == ["1", "BUS 1 / A", "230.0", None,
                                                          "3"]
    assert tokens(" 1  2   'X'  4.5") == ["1", "2", "X", "4.5"]
    assert tokens("1 , 2 ,") == ["1", "2", None]


DYR = """ 1 'GENCLS' 1  6.5 0.0 /
 1 'SEXS' 1  0.1 10.0 100.0 0.05 -5.0
     5.0 /  2 'GENCLS' 1 3.0 0.0 /
 1 'HYGOV' 1 0.05 0.2 /
 2 'USRMDL' 1 'MYGEN' 1 2 0.5 /
"""


def test_dyr_records_named_counted_and_unknown_ones_listed(tmp_path):
    recs = read_dyr(_write(tmp_path, "a.dyr", DYR))
    assert [(r.bus, r.model, r.line) for r in recs] == [(1, "GENCLS", 1), (1, "SEXS", 2),
                                                        (2, "GENCLS", 3), (1, "HYGOV", 4),
                                                        (2, "USRMDL", 5)]
    assert recs[1].params == {"TA_TB": 0.1, "TB": 10.0, "K": 100.0, "TE": 0.05,
                              "EMIN": -5.0, "EMAX": 5.0}
    assert recs[3].params is None and recs[3].raw == ("0.05", "0.2")
    assert recs[4].raw == ("MYGEN", "1", "2", "0.5")  # strings kept, not refused
    assert census(recs) == [("GENCLS", "machine", 2), ("SEXS", "exciter", 1),
                            ("HYGOV", "unknown", 1), ("USRMDL", "unknown", 1)]


def test_a_dyr_record_of_the_wrong_length_names_the_model(tmp_path):
    with pytest.raises(CaseError, match=r"b\.dyr:2: GENROU at bus 3 machine '1' has 3 values; "
                                        r"GENROU has 14 \(Tdo_p"):
        read_dyr(_write(tmp_path, "b.dyr", " 1 'GENCLS' 1 6.5 0 /\n 3 'GENROU' 1 1 2 3 /\n"))
    with pytest.raises(CaseError, match=r"c\.dyr:1: the record is not ended by '/'"):
        read_dyr(_write(tmp_path, "c.dyr", " 1 'GENCLS' 1 6.5 0\n"))


@needs_andes
@pytest.mark.parametrize(("dyr", "known"), [
    ("ieee14/ieee14.dyr", 18), ("kundur/kundur_full.dyr", 12), ("npcc/npcc_full.dyr", 101),
    ("wecc/wecc_full.dyr", 116)])
def test_andes_dyr_files_read_with_every_record_accounted(dyr, known):
    recs = read_dyr(CASES / dyr)
    text = (CASES / dyr).read_text()
    assert len(recs) == text.count("/")  # every '/'-ended record, none dropped
    assert sum(1 for r in recs if r.model in LAYOUTS) == known


@needs_andes
def test_case_report_says_what_it_read_and_solved():
    r = inspect(CASES / "ieee14" / "ieee14.raw", CASES / "ieee14" / "ieee14.dyr")
    assert r["counts"]["buses"] == 14 and r["counts"]["generators in service"] == 5
    assert r["powerflow"]["mismatch_mva"] < 1e-6
    models = {m["model"]: m for m in r["dynamics"]["models"]}
    assert models["GENROU"]["count"] == 5 and models["TOGGLE"]["kind"] == "unknown"
    text = render(r)
    assert "converged in" in text and "TOGGLE" in text and "--fault" in text
    assert {m["status"] for k, m in models.items() if k != "TOGGLE"} == {"simulated"}


@needs_andes
def test_the_case_command_exits_2_naming_the_line(tmp_path):
    bad = _write(tmp_path, "bad.raw", TWO_BUS.replace("80.0, 30.0", "80.0, 3x").format(
        branch=LINE, xfmr="", vsc=""))
    p = subprocess.run([sys.executable, "-m", "swingloop", "case", str(bad)],
                       capture_output=True, text=True, timeout=120)
    assert p.returncode == 2 and "bad.raw:7: field QL = '3x' is not a number" in p.stderr
    p = subprocess.run([sys.executable, "-m", "swingloop", "case", "--json",
                        str(CASES / "kundur" / "kundur.raw")],
                       capture_output=True, text=True, timeout=120)
    assert p.returncode == 0, p.stderr
    assert json.loads(p.stdout)["counts"]["generators in service"] == 4


def _rerun_oracle(script: str, tmp_path: Path) -> dict:
    """The oracle script's answers, regenerated with the installed ANDES."""
    out = tmp_path / "fresh.json"
    subprocess.run([sys.executable, str(ROOT / "tests" / "oracle" / script),
                    "--out", str(out)], check=True, timeout=900)
    return json.loads(out.read_text())


@pytest.mark.slow
@needs_andes
def test_andes_reruns_to_the_committed_numbers(tmp_path):
    fresh = _rerun_oracle("andes_psse.py", tmp_path)
    for name in COMPARED:
        for b, v in REF[name]["v"].items():
            assert abs(fresh[name]["v"][b] - v) < 1e-9, (name, b)


def _file(name: str) -> Path:
    return case_file(name, CASES, Path(_CONVERTED.name))


def _classical(ref: dict):
    net = build(read_raw(_file(ref["raw"])))
    pf = solve(net)
    mach = dynamics(net, pf, read_dyr(_file(ref["dyr"])))
    f, t, c = ref["event"]["trip"]
    ev = Event(bus=ref["event"]["bus"], t_fault=ref["event"]["t_fault"],
               t_clear=ref["event"]["t_clear"], trip=(f"line {f}-{t}:{c}",))
    return net, pf, mach, ev


@needs_andes
@pytest.mark.parametrize("name", sorted(CLASSICAL))
def test_classical_trajectory_matches_andes(name):
    """GENCLS machines, constant-impedance loads, a bus fault cleared by opening a branch:
    the angles against the inertia centre within 0.1 deg of ANDES's over 5 s (measured:
    0.0016 deg on Kundur, 0.0056 deg on WECC swinging to 189 degrees apart and back, 0.014
    deg on WECC losing synchronism)."""
    ref = CLASSICAL[name]
    net, pf, mach, ev = _classical(ref)
    t, delta = trajectory(net, pf, mach, ev, duration=ref["t"][-1])
    every = round((ref["t"][1] - ref["t"][0]) / (t[1] - t[0]))
    rel = relative_to_coi(delta, mach.M)[::every]
    assert rel.shape[0] == len(ref["t"])
    assert sorted(mach.name) == sorted(ref["delta_coi"])
    for j, n in enumerate(mach.name):
        gap = np.degrees(np.max(np.abs(rel[:, j] - np.array(ref["delta_coi"][n]))))
        assert gap < 0.1, (n, gap)


@needs_andes
@pytest.mark.parametrize("name", ["kundur", "wecc", "ieee39_swingloop"])
def test_classical_modes_match_andes(name):
    """The eigenvalues of the pre-fault linearisation against ANDES's EIG, matched one to
    one (measured: 1.1e-6 rad/s on Kundur, 1.0e-5 on WECC; asserted 1e-4, ten times under
    the 1e-3 goal)."""
    ref = CLASSICAL[name]
    net, pf, _, _ = _classical(ref)
    mach = dynamics(net, pf, read_dyr(_file(ref["dyr"])))
    ours = modes(net, pf, mach)
    theirs = np.array(ref["modes"]["re"]) + 1j * np.array(ref["modes"]["im"])
    assert len(ours) == len(theirs) == 2 * len(mach.name)
    gap = np.abs(ours[:, None] - theirs[None, :])
    rows, cols = linear_sum_assignment(gap)
    assert np.max(gap[rows, cols]) < 1e-4, np.max(gap[rows, cols])
    assert len(oscillatory(theirs)) == len(oscillatory(ours)) >= len(mach.name) - 2


@needs_andes
@pytest.mark.parametrize("name", sorted(CCT))
def test_classical_cct_matches_andes(name):
    """The critical clearing time (1 ms grid, 0-1 s, the same definition on both tools'
    trajectories) equal to ANDES's (the goal is 1 ms; both land on the same grid step), and
    an event whose branch opening alone loses synchronism 'lost at once' in both."""
    ref = CCT[name]
    net, pf, mach, ev = _classical(CLASSICAL[name])
    e = ref["event"]
    res = cct(net, pf, mach, ev, duration=e["duration"], h=e["h"], longest=e["longest"])
    assert res.lost_at_once == ref["lost_at_once"]
    if ref["lost_at_once"]:
        assert res.cct is None and res.runs == 1
        return
    assert res.cct is not None and ref["cct"] is not None
    assert res.cct == pytest.approx(ref["cct"], abs=1e-9), (res.cct, ref["cct"])
    assert res.runs == ref["runs"]


@needs_andes
def test_classical_cct_past_the_longest_fault_and_its_bounds():
    """Synchronism that holds at the longest fault tried gives no CCT (two runs); a longest
    fault that ends past the duration, or is shorter than a step, is an error naming it."""
    net, pf, mach, ev = _classical(CLASSICAL["kundur"])  # its CCT is 0.826 s
    res = cct(net, pf, mach, ev, duration=2.0, longest=0.05)
    assert (res.cct, res.lost_at_once, res.runs) == (None, False, 2)
    for longest in (1.5, 1e-4, float("nan")):
        with pytest.raises(ParameterError, match="longest = "):
            cct(net, pf, mach, ev, duration=2.0, longest=longest)


@needs_andes
def test_classical_machines_rest_at_the_power_flow():
    """Before the fault every machine stays where the power flow put it (Pm = Pe, omega 1)."""
    ref = CLASSICAL["wecc"]
    net, pf, mach, ev = _classical(ref)
    ev.t_fault = ev.t_clear = 1.0
    ev.trip = ()
    _, delta = trajectory(net, pf, mach, ev, duration=1.0)
    assert np.max(np.abs(delta - delta[0])) < 1e-9


@needs_andes
def test_classical_errors_name_the_branch():
    net, pf = _solved("kundur/kundur.raw")
    mach = dynamics(net, pf, read_dyr(CASES / "kundur" / "kundur_gencls.dyr"))
    with pytest.raises(CaseError, match=r"no branch 'line 8-9:7' in service"):
        trajectory(net, pf, mach, Event(bus=8, t_fault=1.0, t_clear=1.1,
                                        trip=("line 8-9:7",)), duration=2.0)


@pytest.mark.slow
@needs_andes
def test_andes_classical_reruns_to_the_committed_numbers(tmp_path):
    fresh = _rerun_oracle("andes_classical.py", tmp_path)
    for name, ref in CLASSICAL.items():
        for n, series in ref["delta_coi"].items():
            assert np.max(np.abs(np.array(fresh[name]["delta_coi"][n]) - series)) < 1e-7
        for part in ("re", "im"):
            assert np.max(np.abs(np.array(fresh[name]["modes"][part])
                                 - ref["modes"][part])) < 1e-7


@pytest.mark.slow
@needs_andes
@pytest.mark.skipif(os.environ.get("SWINGLOOP_ORACLE_RERUN") != "1",
                    reason="the CCT search reruns ANDES 25 times (half an hour here): "
                           "SWINGLOOP_ORACLE_RERUN=1")
def test_andes_cct_reruns_to_the_committed_numbers(tmp_path):
    fresh = _rerun_oracle("andes_cct.py", tmp_path)
    assert {k: (v["cct"], v["lost_at_once"]) for k, v in fresh.items()} == \
        {k: (v["cct"], v["lost_at_once"]) for k, v in CCT.items()}


@needs_andes
def test_the_case_command_runs_the_classical_trajectory(tmp_path):
    k = CASES / "kundur"
    p = subprocess.run([sys.executable, "-m", "swingloop", "case", str(k / "kundur.raw"),
                        str(k / "kundur_gencls.dyr"), "--fault", "8", "--trip", "9-8:1",
                        "--json", "--plot", str(tmp_path / "k.png")],
                       capture_output=True, text=True, timeout=300)
    assert p.returncode == 0, p.stderr
    out = json.loads(p.stdout)
    assert out["synchronism"] == "kept" and out["trip"] == ["line 8-9:1"]
    assert 5 < out["largest_angle_from_coi_deg"] < 180
    assert (tmp_path / "k.png").stat().st_size > 10_000
    p = subprocess.run([sys.executable, "-m", "swingloop", "case", str(k / "kundur.raw"),
                        str(k / "kundur_gencls.dyr"), "--fault", "8", "--clear", "0.8",
                        "--trip", "7-8:1"], capture_output=True, text=True, timeout=300)
    assert p.returncode == 1 and "synchronism LOST" in p.stdout  # a 0.8 s fault: lost
    p = subprocess.run([sys.executable, "-m", "swingloop", "case", str(k / "kundur.raw"),
                        "--trip", "8-9:1"], capture_output=True, text=True, timeout=300)
    assert p.returncode == 2 and "give --fault BUS" in p.stderr
    p = subprocess.run([sys.executable, "-m", "swingloop", "case", str(k / "kundur.raw"),
                        str(k / "kundur_gencls.dyr"), "--fault", "8", "--trip", "8-9:1",
                        "--cct", "--json"], capture_output=True, text=True, timeout=300)
    assert p.returncode == 0, p.stderr
    assert json.loads(p.stdout)["cct"] == pytest.approx(CCT["kundur"]["cct"], abs=1e-9)
    p = subprocess.run([sys.executable, "-m", "swingloop", "case", str(k / "kundur.raw"),
                        str(k / "kundur_gencls.dyr"), "--modes"],
                       capture_output=True, text=True, timeout=300)
    assert p.returncode == 0, p.stderr
    assert "3 oscillatory modes" in p.stdout and "0.4618" in p.stdout  # the inter-area mode


@needs_andes
def test_the_case_command_runs_the_detailed_models():
    """GENROU machines with their exciters and governors: the same command, the models
    named in the summary, the convention a flag."""
    k = CASES / "kundur"
    runs = {}
    for limits in ("psse", "andes"):
        p = subprocess.run([sys.executable, "-m", "swingloop", "case", str(k / "kundur.raw"),
                            str(k / "kundur_full.dyr"), "--fault", "8", "--trip", "8-9:1",
                            "--duration", "3", "--convention", limits, "--json"],
                           capture_output=True, text=True, timeout=300)
        assert p.returncode == 0, p.stderr
        runs[limits] = json.loads(p.stdout)
    assert runs["psse"]["models"] == "4 machines (GENROU 4; EXDC2 4; TGOV1 4)"
    assert runs["psse"]["synchronism"] == "kept"
    assert runs["psse"]["largest_angle_from_coi_deg"] != \
        runs["andes"]["largest_angle_from_coi_deg"]
    p = subprocess.run([sys.executable, "-m", "swingloop", "case",
                        str(CASES / "kundur" / "kundur.raw"),
                        str(CASES / "kundur" / "kundur_full.dyr"), "--modes"],
                       capture_output=True, text=True, timeout=300)
    assert p.returncode == 0, p.stderr  # ANDES's inter-area mode: -0.1395 +4.0646j, 0.6469 Hz
    assert "52 eigenvalues" in p.stdout and "0.6469" in p.stdout
    assert "+4.06458j" in p.stdout and "small-signal stable" in p.stdout


@needs_andes
def test_the_case_command_says_cct_in_words_and_refuses_flags_that_do_not_go_together():
    k, w = CASES / "kundur", CASES / "wecc"

    def case(*argv):
        return subprocess.run([sys.executable, "-m", "swingloop", "case", *map(str, argv)],
                              capture_output=True, text=True, timeout=300)

    p = case(w / "wecc.raw", w / "wecc_gencls.dyr", "--fault", "30", "--trip", "30-79:1",
             "--cct")
    assert p.returncode == 1 and "LOST even with the fault cleared at once" in p.stdout
    p = case(k / "kundur.raw", k / "kundur_gencls.dyr", "--fault", "8", "--trip", "8-9:1",
             "--cct", "--longest", "0.05", "--duration", "2")
    assert p.returncode == 0 and "CCT > 0.05 s" in p.stdout, p.stdout + p.stderr
    raw, dyr = k / "kundur.raw", k / "kundur_gencls.dyr"
    for argv, says in [((raw, dyr, "--fault", "8", "--cct", "--plot", "x.png"), "not with"),
                       ((raw, dyr, "--fault", "8", "--cct", "--clear", "0.2"), "not with"),
                       ((raw, dyr, "--modes", "--fault", "8"), "takes no event"),
                       ((raw, "--modes"), "need the DYR file"),
                       ((raw, dyr, "--fault", "8", "--longest", "0.5"), "belongs to --cct"),
                       ((raw, dyr, "--fault", "8", "--cct", "--longest", "4.5"),
                        "ends past --duration"),
                       ((raw, dyr, "--fault", "8", "--cct", "--longest", "nan"),
                        "--longest = nan")]:
        p = case(*argv)
        assert p.returncode == 2 and says in p.stderr, (argv, p.stderr)
