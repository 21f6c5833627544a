"""Laws as plug-ins: the registry, a user's law in every mode, failing laws named."""

from __future__ import annotations

import json

import numpy as np
import pytest

from controller_node.law import LawError, check_scenario, load, make_law, registered
from controller_node.runner import Answerer, Runner
from swingloop.bus.devices import DEVICES
from swingloop.bus.errors import ParameterError
from swingloop.bus.messages import (
    FRAME_FIELDS,
    STATUS_FIELDS,
    Frame,
    Measurement,
    command_type,
    command_values,
    decode,
    encode,
    make,
)
from swingloop.bus.scenario import Scenario
from swingloop.engine.inprocess import make_runners, run
from swingloop.scenario import resolve
from tests.busutil import Run, running

USER_LAW = "tests.laws:ProportionalSmes"


def test_builtin_laws_are_registered():
    assert {"fuzzy", "damping", "bangbang"} <= set(registered())
    assert load("damping").DEVICES == ("smes",)


def test_unknown_law_says_what_is_known():
    scn = Scenario().replace(control__devices="smes", control__smes="fuzy")
    with pytest.raises(ParameterError, match=r"control.smes = 'fuzy' is not a registered law "
                                             r"\(did you mean 'fuzzy'\?"):
        make_law(scn, "smes")


def test_law_for_the_wrong_device_is_refused():
    scn = Scenario().replace(control__devices="sssc", control__sssc="damping")
    with pytest.raises(ParameterError, match=r"control.sssc = 'damping': this law drives smes"):
        check_scenario(scn)


def test_module_class_that_does_not_exist():
    scn = Scenario().replace(control__devices="smes", control__smes="tests.laws:Nope")
    with pytest.raises(ParameterError, match=r"control.smes = 'tests.laws:Nope': cannot load") as e:
        make_law(scn, "smes")
    assert "PYTHONPATH" not in str(e.value)  # the module was found: its class was not
    missing = scn.replace(control__smes="nowhere_mylaw:Braking")
    with pytest.raises(ParameterError, match=r"No module named 'nowhere_mylaw'\); a module of "
                                             r"your own .* PYTHONPATH=\."):
        make_law(missing, "smes")


def test_law_parameters_are_validated_and_named():
    scn = Scenario().replace(control__devices="smes", control__smes="damping",
                             law__damping__K_Q=1000.0)
    with pytest.raises(ParameterError, match=r"law.damping.K_Q = 1000.0 is out of range"):
        check_scenario(scn)
    scn = Scenario().replace(control__devices="smes", law__damping__gain=1.0)
    with pytest.raises(ParameterError, match=r"unknown key law.damping.gain"):
        check_scenario(scn)
    scn = Scenario().replace(law__nosuch__x=1.0)
    with pytest.raises(ParameterError, match=r"unknown table \[law.nosuch\]"):
        check_scenario(scn)


def test_law_tables_round_trip_through_toml(tmp_path):
    from swingloop.bus.scenario import load_scenario, to_toml

    scn = Scenario().replace(control__devices="smes", control__smes="damping",
                             law__damping__K_Q=0.5)
    p = tmp_path / "s.toml"
    p.write_text(to_toml(scn))
    back = load_scenario(p)
    assert back.law_table("damping") == {"K_Q": 0.5}
    assert back.replace(name=scn.name) == scn


def test_params_and_laws_commands_list_the_law_groups(run_cli):
    r = run_cli("params", check=True)
    assert "`law.damping.K_Q`" in r.stdout and "`law.bangbang.band`" in r.stdout
    r = run_cli("laws", check=True)
    assert "damping" in r.stdout and "drives smes" in r.stdout


def test_baselines_beat_no_control():
    from swingloop.studies import find_cct

    none = find_cct(Scenario(), tol=1e-3).cct_s
    damp = find_cct(Scenario().replace(control__devices="smes", control__smes="damping"),
                    tol=1e-3).cct_s
    bang = find_cct(Scenario().replace(control__devices="sssc", control__sssc="bangbang"),
                    tol=1e-3).cct_s
    print(f"CCT none {none:.4f}, damping {damp:.4f}, bang-bang {bang:.4f}")
    assert damp > none + 0.05 and bang > none + 0.02


def _user_scenario():
    return resolve("paper_smes").replace(control__smes=USER_LAW, sim__duration=1.0)


@pytest.mark.parametrize("scenario,law,column", [
    ("paper_smes", f"smes={USER_LAW}", "u_Q"),  # a user's law, by module:Class
    ("paper_smes", "smes=damping", "u_Q"),  # the built-in baselines (fuzzy: test_bus.py)
    ("paper_sssc", "sssc=bangbang", "u_sssc"),
], ids=["user-law", "damping", "bangbang"])
def test_law_in_process_and_lockstep_bit_identical(tmp_path, run_cli, scenario, law, column):
    a, b = tmp_path / "inproc.csv", tmp_path / "lockstep.csv"
    args = [scenario, "--law", law, "--duration", "1"]
    run_cli("simulate", *args, "--csv", str(a), check=True)
    r = run_cli("launch", *args, "--clock", "lockstep", "--csv", str(b), "--runs-dir",
                str(tmp_path / "runs"), "--no-record", check=True)
    dev, name = law.split("=")
    assert f"{dev} ({name})" in r.stdout
    ta = a.read_text()
    assert ta.count("\n") == 1002
    assert ta == b.read_text()
    # it really acted: the device's column is not zero everywhere
    col = ta.splitlines()[0].split(",").index(column)
    assert any(float(line.split(",")[col]) != 0.0 for line in ta.splitlines()[1:])


def test_user_law_runs_in_realtime(tmp_path):
    run = Run(tmp_path, _user_scenario(), clock="realtime")
    with running(run):
        assert run.wait("plant", timeout=120) == 0
        assert run.wait("smes", timeout=30) == 0
    p, c = run.summary("plant"), run.summary("smes")
    assert p["completed"] and c["law"] == USER_LAW
    assert c["measurements_received"] == p["measurements_published"] == 1001
    assert c["rejected_total"] == 0


@pytest.mark.parametrize("law,match", [
    ("tests.laws:Raises", r"law 'tests.laws:Raises' driving smes: step raised "
                          r"ZeroDivisionError: this law divides by zero after the fault"),
    ("tests.laws:ReturnsNan", r"law 'tests.laws:ReturnsNan' driving smes: u_P = nan is not "
                              r"finite"),
])
def test_failing_law_in_process_is_named(law, match):
    scn = resolve("paper_smes").replace(control__smes=law)
    with pytest.raises(LawError, match=match):
        run(scn, duration=1.0)


def test_failing_law_in_process_cli_exit_code(run_cli):
    r = run_cli("simulate", "paper_smes", "--law", "smes=tests.laws:Raises", "--duration", "1")
    assert r.returncode == 1 and "law 'tests.laws:Raises' driving smes" in r.stderr


def test_failing_law_on_the_bus_is_named_and_the_plant_survives(tmp_path):
    """Lockstep: the plant names the silent controller and ends cleanly (exit 1, summary
    written); the controller names the law in its rejections. Realtime: the watchdog holds
    the device at zero and the run completes."""
    scn = resolve("paper_smes").replace(control__smes="tests.laws:Raises", sim__duration=1.0,
                                        bus__answer_timeout=0.5)
    run = Run(tmp_path, scn, clock="lockstep")
    with running(run):
        assert run.wait("plant", timeout=120) == 1
        run.wait("smes", timeout=30)
    p, c = run.summary("plant"), run.summary("smes")
    assert "the smes controller did not answer measurement" in p["error"]
    assert p["silent"] == ["smes"]
    ex = c["reject_examples"]["measurement:law_error"]
    assert "law 'tests.laws:Raises' driving smes: step raised ZeroDivisionError" in ex[0]
    assert len(ex) == len(set(ex))  # the measurement asked again: one example, counted again

    rt = tmp_path / "rt"
    rt.mkdir()
    run = Run(rt, scn.replace(control__smes="tests.laws:ReturnsNan"), clock="realtime")
    with running(run):
        assert run.wait("plant", timeout=120) == 0
        assert run.wait("smes", timeout=30) == 0
    p, c = run.summary("plant"), run.summary("smes")
    assert p["completed"] and p["watchdog"].get("smes", 0) >= 1  # held at zero, not crashed
    assert c["rejected"]["measurement:law_error"] == 1001 - 101  # t > 0.1 s: 900 frames
    assert "u_P = nan is not finite" in c["reject_examples"]["measurement:law_error"][0]
    assert json.dumps(p)  # the summary is complete JSON


@pytest.mark.parametrize("device,law", [("smes", "fuzzy"), ("smes", "damping"),
                                        ("sssc", "fuzzy"), ("sssc", "bangbang")])
def test_law_invariants_on_the_node_path(device, law):
    """Through the controller node's own answer path (Answerer.handle on payloads): quiet
    at the pre-fault equilibrium, finite and within the rating on every frame of a fault
    trajectory and on random frames."""
    scn = resolve("both").replace(control__devices=device, **{f"control__{device}": law},
                                  link__delay=0.0)
    frames = []

    class Tap:
        device = "tap"

        def answer(self, frame):
            frames.append(frame)

    run(scn, clear=0.3, duration=2.0, runners=[*make_runners(scn), Tap()])
    rng = np.random.default_rng(7)
    for i in range(500):  # random but decodable frames (positive magnitudes)
        vals = dict(zip(FRAME_FIELDS, map(float, rng.uniform(-2, 2, 7)), strict=True))
        vals.update(I_A=abs(vals["I_A"]), I_B=abs(vals["I_B"]), V_M=float(rng.uniform(0.05, 1.5)))
        frames.append(Frame(0, 2.0 + i * 1e-3, *vals.values(), (0.0,) * len(STATUS_FIELDS)))
    ans = Answerer(Runner(scn, device), clock="lockstep")
    row, u_max = DEVICES[device], DEVICES[device].u_max(scn)
    first = None
    for seq, f in enumerate(frames):
        m = make(Measurement, seq=seq, t=f.t, **dict(zip(FRAME_FIELDS, f[2:9], strict=True)),
                 **dict(zip(STATUS_FIELDS, f.u, strict=True)))
        out = ans.handle(encode(m))
        if out is None:  # a frame the law cannot use is rejected and counted
            continue
        values = command_values(device, decode(command_type(device), out))
        first = values if first is None else first
        assert all(np.isfinite(values))
        assert not row.clamp(values, u_max)[1], (seq, values)
    assert max(map(abs, first)) < 1e-9  # quiet at the pre-fault equilibrium
    assert ans.stats.received + sum(ans.stats.rejected.values()) == len(frames)


def test_a_law_module_that_does_not_import_is_named_with_its_file_and_line(tmp_path,
                                                                           monkeypatch):
    """A module of one's own with a syntax error, or one that raises as it is imported, is
    a parameter error (exit 2) naming the key, the file and the line, not a traceback."""
    (tmp_path / "broken_law.py").write_text("class Braking:\n    def step(self\n",
                                            encoding="utf-8")
    (tmp_path / "raising_law.py").write_text("import math\nK = math.sqrt(-1)\n",
                                             encoding="utf-8")
    monkeypatch.syspath_prepend(str(tmp_path))
    scn = Scenario().replace(control__devices="smes", control__smes="broken_law:Braking")
    with pytest.raises(ParameterError, match=r"control.smes = 'broken_law:Braking': cannot "
                                             r"load it: .* in .*broken_law.py, line 2"):
        make_law(scn, "smes")
    with pytest.raises(ParameterError, match=r"importing it raised ValueError: math domain "
                                             r"error \(.*raising_law.py, line 2\)"):
        make_law(scn.replace(control__smes="raising_law:Braking"), "smes")
