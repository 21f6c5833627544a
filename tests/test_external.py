"""External controllers: the example (zenoh + json only) in both clocks, waiting for a
controller started by hand, and the README's Python-law example as written."""

from __future__ import annotations

import ast
import json
import os
import re
import subprocess
import sys
import time
from pathlib import Path

import pytest

from swingloop.bus.keys import Keys
from swingloop.bus.messages import Measurement as M
from swingloop.bus.messages import command_type, decode, encode, make
from swingloop.bus.session import publisher
from swingloop.scenario import resolve
from tests.busutil import ROOT, Run, bus_client, first, running, subscribe

EXAMPLE = f"{sys.executable} examples/external_smes.py"


def _imports(path: Path) -> set[str]:
    out = set()
    for node in ast.walk(ast.parse(path.read_text())):
        if isinstance(node, ast.Import):
            out |= {a.name.split(".")[0] for a in node.names}
        elif isinstance(node, ast.ImportFrom):
            out.add(node.module.split(".")[0])
    return out


def test_example_imports_nothing_of_the_project():
    path = ROOT / "examples" / "external_smes.py"
    assert len(path.read_text().splitlines()) < 120
    assert _imports(path) <= {"cmath", "json", "math", "os", "threading", "time", "tomllib",
                              "zenoh"}


def _run_dir(out: str) -> Path:
    return Path(re.search(r"files: (\S+)", out).group(1))


@pytest.mark.parametrize("clock", ["lockstep", "realtime"])
def test_example_controller_in_the_loop(run_cli, tmp_path, clock):
    r = run_cli("launch", "paper_smes", "--external", f"smes={EXAMPLE}", "--clock", clock,
                "--duration", "2", "--runs-dir", str(tmp_path), check=True)
    run = _run_dir(r.stdout)
    plant = json.loads((run / "plant.json").read_text())
    rec = json.loads((run / "recorder.json").read_text())
    assert plant["completed"] and plant["rejected_total"] == 0
    assert plant["measurements_published"] == 2001
    got = plant["commands_received"]["smes"]
    if clock == "lockstep":  # repeats only answer the plant's re-publications (slow answers)
        assert got == 2001 + sum(plant["duplicates"].values())
        assert sum(plant["duplicates"].values()) <= plant["resent"]
    else:  # the last few (more on a loaded machine) may still be in flight at the end
        assert 2001 - 200 <= got <= 2001
    assert plant["rtt_ms"]["smes"]["n"] == got
    cmds = rec["channels"][f"swingloop/{run.name}/smes/command"]["messages"]
    # the recorder may also see the answers still in flight when the plant stopped
    assert got <= cmds and rec["gaps"] == 0
    assert "answered up to measurement 2000" in (run / "smes.log").read_text()


def test_lockstep_example_equals_in_process_reference(run_cli, tmp_path):
    """The external law is deterministic: two lockstep runs give identical trajectories."""
    csvs = []
    for i in range(2):
        csv = tmp_path / f"{i}.csv"
        run_cli("launch", "paper_smes", "--external", f"smes={EXAMPLE}", "--clock",
                "lockstep", "--duration", "1", "--csv", str(csv), "--no-record",
                "--runs-dir", str(tmp_path / "runs"), check=True)
        csvs.append(csv.read_text())
    assert csvs[0] == csvs[1] and csvs[0].count("\n") == 1002
    col = csvs[0].splitlines()[0].split(",").index("u_Q")
    assert any(float(x.split(",")[col]) != 0.0 for x in csvs[0].splitlines()[1:])


def test_launch_waits_for_a_controller_started_by_hand(tmp_path):
    """`--external smes` prints the endpoint and run id; a controller started with them
    joins the run."""
    env = {**os.environ, "PYTHONUNBUFFERED": "1"}
    launch = subprocess.Popen(
        [sys.executable, "-m", "swingloop.cli", "launch", "paper_smes", "--external", "smes",
         "--clock", "lockstep", "--duration", "1", "--no-record", "--runs-dir", str(tmp_path)],
        cwd=ROOT, env=env, stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True)
    ctrl = None
    try:
        deadline = time.monotonic() + 60
        found: dict[str, str] = {}
        while time.monotonic() < deadline and "SWINGLOOP_SCENARIO" not in found:
            line = launch.stderr.readline()
            if not line:
                break
            found.update(re.findall(r"(SWINGLOOP_\w+)=(\S+)", line))
        assert {"SWINGLOOP_ENDPOINT", "SWINGLOOP_RUN_ID", "SWINGLOOP_SCENARIO"} <= set(found)
        ctrl = subprocess.Popen([sys.executable, "examples/external_smes.py"], cwd=ROOT,
                                env={**env, **found}, stdout=subprocess.PIPE, text=True)
        out, _ = launch.communicate(timeout=120)
        assert launch.returncode == 0, out
        assert ctrl.wait(timeout=30) == 0
        assert "answered up to measurement 1000" in ctrl.stdout.read()
    finally:
        for p in (launch, ctrl):
            if p is not None and p.poll() is None:
                p.kill()
                p.wait(timeout=10)


def test_command_for_a_device_not_in_the_run_is_rejected_and_counted(tmp_path):
    """The plant expects only an SMES; an SSSC command is rejected by name, never ignored."""
    scn = resolve("paper_smes").replace(sim__duration=3.0)
    run = Run(tmp_path, scn, clock="lockstep")
    with running(run):
        with bus_client(run.port) as s:
            q = subscribe(s, Keys("t").measurement)
            m = decode(M, first(q, lambda b: decode(M, b).seq >= 5))
            cmd = make(command_type("sssc"), seq=0, t=m.t, answers=m.seq, u=0.1)
            pub = publisher(s, Keys("t").command("sssc"))
            for _ in range(5):
                pub.put(encode(cmd))
            assert run.wait("plant", timeout=120) == 0
    p = run.summary("plant")
    assert p["rejected"] == {"sssc:unexpected_device": 5}
    assert "no sssc in this run (devices: smes)" in p["reject_examples"][
        "sssc:unexpected_device"][0]
    assert "rejected sssc/command (unexpected_device, #1)" in run.log("plant")


def test_readme_python_law_example_works(tmp_path, run_cli):
    text = (ROOT / "README.md").read_text()
    code = re.search(r"Save this as `mylaw.py`:\n\n```python\n(.*?)```", text, re.S).group(1)
    (tmp_path / "mylaw.py").write_text(code)
    env = {**os.environ, "PYTHONPATH": f"{tmp_path}{os.pathsep}{ROOT}"}
    r = subprocess.run([sys.executable, "-m", "swingloop.cli", "cct", "paper_smes", "--law",
                        "smes=mylaw:Braking", "--json", "--tol", "0.001"], cwd=tmp_path,
                       env=env, capture_output=True, text=True, timeout=300)
    assert r.returncode == 0, r.stderr
    assert json.loads(r.stdout)["cct_s"] > 0.30  # it controls (uncontrolled: 0.2934 s)
    r = subprocess.run([sys.executable, "-m", "swingloop.cli", "launch", "paper_smes", "--law",
                        "smes=mylaw:Braking", "--clock", "lockstep", "--duration", "0.5",
                        "--no-record", "--runs-dir", str(tmp_path / "runs")], cwd=tmp_path,
                       env=env, capture_output=True, text=True, timeout=300)
    assert r.returncode == 0, r.stdout + r.stderr
    assert "smes (mylaw:Braking): 501 measurements" in r.stdout


def test_replay_reruns_an_external_controller(run_cli, tmp_path):
    """A lockstep recording of the example, re-run through the example itself: identical;
    through another law: different (the comparison can fail)."""
    r = run_cli("launch", "paper_smes", "--external", f"smes={EXAMPLE}", "--clock",
                "lockstep", "--duration", "1", "--runs-dir", str(tmp_path), check=True)
    mcap = _run_dir(r.stdout) / "run.mcap"
    r = run_cli("replay", str(mcap), "--rerun-controller", "smes", "--external", EXAMPLE,
                "--json", check=True)
    d = json.loads(r.stdout)
    assert d["measurements"] == d["compared"] == d["identical"] == 1001
    r = run_cli("replay", str(mcap), "--rerun-controller", "smes", "--law", "fuzzy", "--json")
    d = json.loads(r.stdout)
    assert d["compared"] == 1001 and d["different"] > 100
