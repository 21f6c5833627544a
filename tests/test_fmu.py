"""Controllers delivered as FMUs: a washout law built here in C as an FMI 2.0 and an FMI 3.0
co-simulation FMU runs in-process, in lockstep and in realtime, equals the same law written
in Python to the bit, is graded by check-controller, and fails by name."""

from __future__ import annotations

import json
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest

from controller_node.fmu import describe, pairs
from controller_node.law import LawError, make_law
from recordings.legacy import read as read_message
from recordings.mcapio import iter_records
from swingloop.api import simulate
from swingloop.bus.errors import ParameterError
from swingloop.bus.messages import COMMAND_TYPES, Measurement, frame_of
from swingloop.bus.scenario import apply_sets, load_scenario
from swingloop.launch import launch
from tests.fmus import WashoutLaw, build

ROOT = Path(__file__).resolve().parent.parent
MAPPING = """
[law.fmu]
inputs = "w_in = P_A"
outputs = "u_P = yP, u_Q = yQ"
parameters = "K = 2.0, T = 0.05"
"""


@pytest.fixture(scope="module")
def fmus(tmp_path_factory):
    tmp = tmp_path_factory.mktemp("fmus")
    return {v: build(tmp, v) for v in (2, 3)}


def _scenario(tmp: Path, law: str, extra: str = MAPPING, duration: float = 2.0) -> Path:
    p = tmp / "fmu.toml"
    p.write_text(f'name = "fmu"\n[fault]\nt_fault = 0.5\nclear = 0.3\n[sim]\nduration = '
                 f'{duration}\n[control]\ndevices = "smes"\nsmes = "{law}"\n{extra}')
    return p


@pytest.mark.parametrize("version", [2, 3])
def test_an_fmu_law_equals_its_python_twin_in_process(tmp_path, fmus, version):
    fmu = fmus[version]
    (tmp_path / fmu.name).write_bytes(fmu.read_bytes())
    scn = load_scenario(_scenario(tmp_path, f"fmu:{fmu.name}"))  # relative to the file
    assert scn.control.smes == f"fmu:{(tmp_path / fmu.name).resolve()}"
    twin = load_scenario(_scenario(tmp_path, "tests.fmus:WashoutLaw"))
    a, b = simulate(scn), simulate(twin)
    for r in (a, b):  # the step engine: neither has a compiled form
        assert r.result.why.endswith("has no compiled form"), r.result.why
    assert np.array_equal(a.data, b.data)  # to the bit
    u_q = a["u_Q"]
    assert np.count_nonzero(u_q) > 100 and a.stable  # it acted, and it held the swing
    # run twice with one law instance: initial_state() resets the FMU (the FMU refuses a
    # communication point that does not follow the previous one)
    _, law = make_law(scn, "smes")
    assert _outputs(law, [1e-3] * 5) == _outputs(law, [1e-3] * 5)
    # a missed frame: the step spans it, and the FMU's time stays continuous
    assert len(_outputs(law, [1e-3, 2e-3, 1e-3])) == 3
    law.close()


def _outputs(law, steps: list[float]) -> list[tuple[float, ...]]:
    s, out = law.initial_state(), []
    for f, dt in zip(_frames(len(steps)), steps, strict=True):
        s, y = law.step(s, f, dt)
        out.append(y)
    return out


def _frames(n: int) -> list:
    from swingloop.bus.messages import Frame

    return [Frame(k, k * 1e-3, 0.5 + 0.01 * k, -0.5, 0.1, -0.1, 1.0, 1.0, 1.0,
                  (0.0, 0.0, 0.0)) for k in range(n)]


@pytest.mark.slow
@pytest.mark.parametrize("version", [2, 3])
def test_an_fmu_law_runs_in_lockstep_and_realtime(tmp_path, fmus, version):
    scn = load_scenario(_scenario(tmp_path, f"fmu:{fmus[version]}", duration=1.0))
    csv = tmp_path / "lock.csv"
    res = launch(scn, clock="lockstep", runs_dir=tmp_path, run_id="lock", csv=str(csv),
                 record=False, log=lambda m: None)
    assert res.ok, res.codes
    lock = np.loadtxt(csv, delimiter=",", skiprows=1)
    inproc = simulate(scn).data
    assert np.array_equal(lock, inproc)  # lockstep equals in-process, to the bit
    res = launch(scn, clock="realtime", runs_dir=tmp_path, run_id="rt", log=lambda m: None)
    assert res.ok, res.codes
    s = res.summaries["smes"]
    assert s["law"].startswith("fmu:") and s["commands_sent"] >= 900
    assert s["rejected_total"] == 0
    # realtime: the commands it sent are its Python twin's on the frames it answered
    frames, commands = {}, []
    for r in iter_records(tmp_path / "rt" / "run.mcap"):
        if r.topic.endswith("plant/measurement"):
            m = read_message(Measurement, r.data)
            frames[m.seq] = frame_of(m)
        elif r.topic.endswith("smes/command"):
            commands.append(read_message(COMMAND_TYPES["smes"], r.data))
    twin = WashoutLaw(scn, "smes")
    state = twin.initial_state()
    assert [c.seq for c in commands] == list(range(len(commands)))  # in order, none lost
    # every command the plant took in was recorded; the controller's last answers may come
    # after the plant's end and the recorder's (seen once beside two busy loops: 1000 of
    # the 1001 sent recorded, so the equality this asserted before was too strong)
    taken = res.summaries["plant"]["commands_received"]["smes"]
    assert 900 <= taken <= len(commands) <= s["commands_sent"], (taken, s["commands_sent"])
    for c in commands:
        state, want = twin.step(state, frames[c.answers], scn.sim.control_period)
        assert (c.u_P, c.u_Q) == want, c


def test_check_controller_grades_an_fmu_law(tmp_path, fmus):
    scen = _scenario(tmp_path, f"fmu:{fmus[2]}", duration=1.0)
    out = tmp_path / "grade.json"
    r = subprocess.run([sys.executable, "-m", "swingloop", "check-controller", "smes",
                        str(scen), "--law", f"fmu:{fmus[2]}", "--json", str(out)],
                       cwd=ROOT, capture_output=True, text=True, timeout=900)
    assert r.returncode == 0, r.stdout + r.stderr
    report = json.loads(out.read_text())
    assert report["passed"], report


def test_a_failing_or_non_finite_fmu_is_named(tmp_path, fmus):
    for extra, what in (("fail_at = 0.2", "step at t = 0.2"),
                        ("nan_at = 0.2", "output yQ (u_Q) = nan")):
        scn = load_scenario(_scenario(tmp_path, f"fmu:{fmus[3]}",
                                      MAPPING.replace('T = 0.05"', f'T = 0.05, {extra}"')))
        with pytest.raises(LawError) as e:
            simulate(scn)
        assert fmus[3].name in str(e.value) and what in str(e.value), str(e.value)
        # as a controller node steps it: after a failure it is not stepped again until
        # the next run resets it
        _, law = make_law(scn, "smes")
        s = law.initial_state()
        frames = [f._replace(t=0.3) for f in _frames(3)]
        with pytest.raises(LawError, match=what.split(" ")[0]):
            for f in frames:
                s, _ = law.step(s, f, 0.15)
        with pytest.raises(LawError, match="not stepped again"):
            law.step(s, frames[0], 0.15)
        s = law.initial_state()
        assert law.step(s, frames[0], 1e-3)[0] == 1e-3  # reset: it runs again
        law.close()


def test_mapping_errors_name_the_key(tmp_path, fmus):
    cases = {
        'inputs = "nope = P_A"\noutputs = "u_P = yP, u_Q = yQ"': "law.fmu.inputs: washout2.fmu "
                                                                "has no variable 'nope'",
        'inputs = "w_in = P_X"\noutputs = "u_P = yP, u_Q = yQ"': "'P_X' is not a frame value",
        'inputs = "w_in = P_A"\noutputs = "u_P = yP"': "the smes needs u_Q",
        'inputs = "w_in = P_A"\noutputs = "u_P = w_in, u_Q = yQ"': "'w_in' is a input",
        'outputs = "u_P = yP, u_Q = yQ"\nparameters = "K = x"': "K = 'x' is not a number",
        'outputs = "u_P yP"': "is not NAME = VALUE",
    }
    for table, msg in cases.items():
        scn = load_scenario(_scenario(tmp_path, f"fmu:{fmus[2]}", "[law.fmu]\n" + table))
        with pytest.raises(ParameterError, match=msg.replace("(", r"\(")):
            make_law(scn, "smes")
    bad = tmp_path / "not.fmu"
    bad.write_bytes(b"not a zip")
    with pytest.raises(ParameterError, match="not.fmu: not a readable FMU"):
        make_law(load_scenario(_scenario(tmp_path, f"fmu:{bad}")), "smes")
    assert pairs("a=1, b = c", "x") == [("a", "1"), ("b", "c")]


def test_fmu_info_lists_the_variables_and_the_mapping(fmus):
    version, ident, variables = describe(str(fmus[3]))
    assert (version, ident) == ("3.0", "washout")
    assert {v.name: v.causality for v in variables}["w_in"] == "input"
    r = subprocess.run([sys.executable, "-m", "swingloop", "fmu-info", str(fmus[2])],
                       cwd=ROOT, capture_output=True, text=True, timeout=300)
    assert r.returncode == 0, r.stderr
    for text in ("FMI 2.0", "w_in", "input", "yQ", "output", "[law.fmu]",
                 'outputs = "u_P = yP, u_Q = yQ"'):
        assert text in r.stdout, (text, r.stdout)
    r = subprocess.run([sys.executable, "-m", "swingloop", "fmu-info", "/nonexistent.fmu"],
                       cwd=ROOT, capture_output=True, text=True, timeout=300)
    assert r.returncode == 2 and "nonexistent.fmu" in r.stderr


def test_set_overrides_reach_the_mapping(tmp_path, fmus):
    scn = load_scenario(_scenario(tmp_path, f"fmu:{fmus[2]}"))
    scn = apply_sets(scn, ['law.fmu.parameters="K = 0.0, T = 0.05"'])
    assert not np.any(simulate(scn)["u_Q"])  # K = 0: no action
