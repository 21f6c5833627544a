"""Numerical failures are named: a non-finite state is never 'stable' nor 'lost synchronism'."""

from __future__ import annotations

import json

from plant_node.model import numerics_warnings
from swingloop.bus.scenario import Scenario
from swingloop.engine.inprocess import run
from swingloop.engine.trajectory import run_lanes
from swingloop.studies import is_stable

BLOWUP = ["--set", "sim.step=0.01", "--set", "sim.control_period=0.01", "--set",
          "machine.Tq0_prime=0.001"]


def _blowup() -> Scenario:
    return Scenario().replace(sim__step=0.01, sim__control_period=0.01,
                              machine__Tq0_prime=0.001)


def test_simulate_names_the_blow_up(run_cli):
    r = run_cli("simulate", *BLOWUP, "--clear", "0.1")
    assert r.returncode == 1
    assert "FAILED (non-finite state at t = " in r.stdout
    assert "UNSTABLE" not in r.stdout and "STABLE" not in r.stdout.replace("UNSTABLE", "")
    assert "warning: sim.step = 0.01 s is large against machine.Tq0_prime" in r.stderr


def test_in_process_status_and_studies_count_it_unstable():
    res = run(_blowup(), clear=0.1, duration=2.0)
    assert res.status == "non_finite" and not res.stable
    assert res.steps < 200  # the run ended at the blow-up, not at 2 s
    assert not is_stable(_blowup(), 0.1)
    assert numerics_warnings(_blowup()) and not numerics_warnings(Scenario())


def test_the_trajectory_engine_names_it_too():
    s = _blowup()
    r = run_lanes([s, s], clears=[0.05, 0.1], duration=2.0, stop_unstable=False)
    assert list(r.status) == ["non_finite", "non_finite"]
    assert (r.steps < 200).all() and not r.stable.any()
    one = run(s, clear=0.1, duration=2.0)
    assert r.steps[1] == one.steps and r.monitor(1).t_non_finite == one_t(s, 0.1)
    # a lane that turns NaN without passing pi first is caught too (it is not 'stable')
    q = _blowup().replace(fault__enabled=False, machine__Tq0_prime=0.0004)
    assert list(run_lanes([q], clears=[0.0], duration=1.0).status) != ["stable"]


def one_t(s: Scenario, clear: float) -> float:
    """The step engine's instant of the numerical failure."""
    from swingloop.engine.inprocess import InProcessClock, PlantLoop, drive

    loop = PlantLoop(s, clear=clear, devices=(), outputs=False)
    drive(loop, 2000, InProcessClock(loop, [], None, False))
    return loop.mon.t_non_finite


def test_plant_node_ends_a_blow_up_as_failed(run_cli, tmp_path):
    r = run_cli("launch", "uncontrolled", *BLOWUP, "--clock", "lockstep", "--duration", "2",
                "--no-record", "--runs-dir", str(tmp_path))
    assert r.returncode == 1
    plant = json.loads(next(tmp_path.glob("*/plant.json")).read_text())
    assert plant["status"] == "non_finite" and not plant["stable"]
    assert "non-finite" in plant["error"]
    assert "non-finite" in r.stdout


def test_a_short_run_is_only_stable_so_far(run_cli):
    r = run_cli("simulate", "paper_smes", "--duration", "1", check=True)
    assert r.stdout.startswith("STABLE so far (the run ended 0.500 s after the fault instant")
    r = run_cli("simulate", "paper_smes", "--duration", "0.01", check=True)
    assert r.stdout.startswith("STABLE so far (the run ended before the fault at t = 0.5 s)")
    r = run_cli("simulate", "paper_smes", check=True)  # 5.5 s: the whole window
    assert r.stdout.startswith("STABLE: ")
