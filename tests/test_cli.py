"""The real `swingloop` CLI run as processes."""

from __future__ import annotations

import csv
import json
import tomllib

EXPECTED_COLUMNS = ["t", "delta", "omega", "eqp", "edp", "efd", "pm", "pe", "P_A", "P_B",
                    "Q_A", "Q_B", "I_A", "I_B", "V_M", "u_P", "u_Q", "u_sssc"]


def test_help_explains(run_cli):
    r = run_cli("--help", check=True)
    for word in ("simulate", "cct", "loadability", "demo", "Exit codes"):
        assert word in r.stdout
    r = run_cli("simulate", "--help", check=True)
    assert "--clear" in r.stdout and "fault duration" in r.stdout


def test_simulate_csv_columns(run_cli, tmp_path):
    out = tmp_path / "run.csv"
    r = run_cli("simulate", "uncontrolled", "--clear", "0.2", "--duration", "1.0",
                "--csv", str(out), check=True)
    assert "STABLE" in r.stdout
    with out.open() as f:
        rows = list(csv.reader(f))
    assert rows[0] == EXPECTED_COLUMNS
    assert len(rows) == 1 + 1001
    assert float(rows[1][0]) == 0.0 and float(rows[-1][0]) == 1.0
    assert all(float(v) == 0.0 for row in rows[1:] for v in row[15:])


def test_cct_json(run_cli):
    r = run_cli("cct", "--json", check=True)
    d = json.loads(r.stdout)
    assert {"cct_s", "window_s", "step_s", "p0"} <= d.keys()
    assert abs(d["cct_s"] - 0.294) <= 0.002 and d["window_s"] == 5.0 and d["p0"] == 0.58


def test_loadability_json_uncontrolled(run_cli, tmp_path):
    r = run_cli("loadability", "--json", "--no-progress", "--controllers", "none",
                "--set", "study.p0_points=5", "--plot", str(tmp_path / "l.png"), check=True)
    d = json.loads(r.stdout)
    assert d["controllers"] == ["none"]
    assert 0.60 < d["max_p0"]["none"] < 0.72
    # the exact (bisection) and the interpolated answers agree on a 0.1 pu grid
    assert abs(d["max_p0"]["none"] - d["max_p0_interp"]["none"]) < 0.02
    ccts = d["cct_s"]["none"]
    assert ccts == sorted(ccts, reverse=True) and len(ccts) == 5
    assert (tmp_path / "l.png").stat().st_size > 10_000


def test_bad_scenario_exit_2(run_cli, tmp_path):
    bad = tmp_path / "bad.toml"
    bad.write_text("[network]\nP0 = 0.58\nX_tt = 0.3\n")
    r = run_cli("cct", str(bad))
    assert r.returncode == 2
    assert "unknown key network.X_tt = 0.3" in r.stderr


def test_bad_override_exit_2(run_cli):
    r = run_cli("cct", "--set", "machine.H=-3")
    assert r.returncode == 2
    assert "machine.H = -3.0 is out of range" in r.stderr
    r = run_cli("simulate", "--clear", "nan")
    assert r.returncode == 2 and "--clear = nan" in r.stderr


def test_launch_clear_is_simulate_clear(run_cli, tmp_path):
    """`launch --clear S` clears the fault S after it starts, as `simulate --clear S` does
    (lockstep: the same trajectory bit for bit) and as `--set fault.clear=S`, which it
    overrides; the run folder's scenario says so."""
    r = run_cli("launch", "--help", check=True)
    assert "--clear S" in r.stdout and "fault.clear" in r.stdout
    a, b = tmp_path / "inproc.csv", tmp_path / "lockstep.csv"
    run_cli("simulate", "paper_smes", "--clear", "0.2", "--duration", "1.5", "--csv", str(a),
            check=True)
    run_cli("launch", "paper_smes", "--set", "fault.clear=0.4", "--clear", "0.2",
            "--duration", "1.5", "--clock", "lockstep", "--no-record", "--csv", str(b),
            "--runs-dir", str(tmp_path / "runs"), "--run-id", "clear", check=True)
    assert a.read_text() == b.read_text()
    scn = tomllib.loads((tmp_path / "runs" / "clear" / "scenario.toml").read_text())
    assert scn["fault"]["clear"] == 0.2
    r = run_cli("launch", "paper_smes", "--clear", "-1")
    assert r.returncode == 2 and "--clear = -1.0" in r.stderr


def test_params_shows_a_scenarios_values_beside_the_defaults(run_cli):
    """`params` says whose values it shows: the demo's scenario unless one is named (with
    --set applied), in a column beside the declared default, bold where they differ."""
    r = run_cli("params", "--help", check=True)
    assert "paper_smes" in r.stdout and "declared default" in r.stdout
    r = run_cli("params", check=True)
    assert "value in scenario paper_smes" in r.stdout
    assert "| key | default | in paper_smes | unit | range | status | meaning |" in r.stdout
    assert "| `fault.t_fault` | 0.0 | **0.5** | s |" in r.stdout
    assert "| `fault.enabled` | True | True | - |" in r.stdout
    assert "| `plant.event.bus` | 0 | - | - |" in r.stdout  # the psse model's table
    r = run_cli("params", "uncontrolled", "--set", "fault.t_fault=1.0", check=True)
    assert "| `fault.t_fault` | 0.0 | **1.0** | s |" in r.stdout
    r = run_cli("params", "uncontrolled", "--set", "fault.t_fault=-1")
    assert r.returncode == 2 and "fault.t_fault = -1.0 is out of range" in r.stderr


def test_demo_runs_flat_and_says_how_to_read_its_verdicts(tmp_path, monkeypatch, capsys):
    """The demo's run folder is OUT/<run id> (beside its CSV and figure), and its summary
    ends saying what STABLE, 'the run completed' and the timing verdict each mean, with the
    scenario's trust thresholds (the bus run and the CCT search stubbed out)."""
    import swingloop.launch
    import swingloop.runs
    from swingloop.launch import LaunchResult

    seen = {}

    def fake_launch(scn, **kw):
        seen.update(kw)
        return LaunchResult("rid", kw["runs_dir"] / "rid", "realtime", {"plant": 1},
                            {"plant": None}, died=["plant"])

    monkeypatch.setattr(swingloop.launch, "launch", fake_launch)
    monkeypatch.setattr(swingloop.runs, "margin_line", lambda scn: "  margin: stubbed")
    assert swingloop.runs.demo(tmp_path / "demo", rt=False) == 1
    assert seen["runs_dir"] == tmp_path / "demo"
    out = capsys.readouterr().out
    assert f"files: {tmp_path / 'demo' / 'rid'}" in out
    legend = out[out.index("how to read it"):]
    assert "STABLE (or UNSTABLE) is the physics" in legend and "synchronism" in legend
    assert "'the run completed'" in legend and "exited cleanly" in legend
    assert "NOT TRUSTWORTHY" in legend and "at most 0.5 % of its steps" in legend
    assert "none by more than 10 ms" in legend


def test_unknown_scenario_name(run_cli):
    r = run_cli("cct", "no_such_case")
    assert r.returncode == 2 and "no scenario file 'no_such_case'" in r.stderr


def test_ctrl_c_stops_a_study_and_its_workers(tmp_path):
    """SIGINT during a long study (the process pool busy): exit 130, no worker left behind."""
    import os
    import signal
    import subprocess
    import sys
    import time
    from pathlib import Path

    from tests.busutil import ROOT

    p = subprocess.Popen([sys.executable, "-m", "swingloop.cli", "delay-sweep", "paper_smes",
                          "--no-progress"], cwd=ROOT, stdout=subprocess.PIPE,
                         stderr=subprocess.PIPE, text=True, start_new_session=True)
    children = Path(f"/proc/{p.pid}/task/{p.pid}/children")
    deadline = time.monotonic() + 120
    while time.monotonic() < deadline and p.poll() is None:  # bounded: until the pool is up
        if children.exists() and children.read_text().split():
            break
        time.sleep(0.1)
    os.kill(p.pid, signal.SIGINT)  # the handler is in place before the pool starts
    _, err = p.communicate(timeout=120)
    assert p.returncode == 130 and "interrupted" in err, err
    try:  # the pool was terminated and joined before the CLI exited: nothing is left
        os.killpg(p.pid, 0)
        left = True
    except ProcessLookupError:
        left = False
    assert not left, "a worker of the study outlived it"
