"""Scenario and parameter validation: every kind of bad input gets an error naming it."""

from __future__ import annotations

import math

import pytest

from swingloop.bus.errors import ParameterError, ScenarioError
from swingloop.bus.scenario import MachineParams, NetworkParams, Scenario, load_scenario
from swingloop.scenario import available, bundled_text, resolve


def write(tmp_path, text: str):
    p = tmp_path / "s.toml"
    p.write_text(text)
    return p


def test_defaults_are_physics_md():
    s = Scenario()
    assert (s.machine.x_d, s.machine.xd_prime, s.machine.H) == (1.5, 0.4, 6.204)
    assert (s.network.X_t, s.network.P0, s.smes.u_max, s.sssc.u_max) == (0.4, 0.58, 0.345, 0.22)
    assert math.isinf(s.governor.P_max)


def test_every_bundled_scenario_loads():
    names = available()
    assert "uncontrolled" in names
    for n in names:
        assert resolve(n).name == n


def test_unknown_key_is_named(tmp_path):
    with pytest.raises(ScenarioError, match=r"unknown key machine\.x_dd = 1\.2"):
        load_scenario(write(tmp_path, "[machine]\nx_dd = 1.2\n"))


def test_unknown_section_is_named(tmp_path):
    with pytest.raises(ScenarioError, match=r"unknown section or key 'machin'"):
        load_scenario(write(tmp_path, "[machin]\nx_d = 1.2\n"))


def test_wrong_type_is_named(tmp_path):
    with pytest.raises(ScenarioError, match=r"network\.P0 = 'high' has the wrong type"):
        load_scenario(write(tmp_path, '[network]\nP0 = "high"\n'))


def test_bool_is_not_a_number(tmp_path):
    with pytest.raises(ScenarioError, match=r"machine\.H = True has the wrong type"):
        load_scenario(write(tmp_path, "[machine]\nH = true\n"))


def test_out_of_range_is_named(tmp_path):
    with pytest.raises(ScenarioError, match=r"machine\.H = -1\.0 is out of range \(0, 1000\] s"):
        load_scenario(write(tmp_path, "[machine]\nH = -1.0\n"))


def test_non_finite_is_named(tmp_path):
    with pytest.raises(ScenarioError, match=r"avr\.K_e = nan is not finite"):
        load_scenario(write(tmp_path, "[avr]\nK_e = nan\n"))


def test_inconsistent_reactances(tmp_path):
    with pytest.raises(ScenarioError,
                       match=r"\[machine\] xd_prime = 1\.6 must be smaller than x_d = 1\.5"):
        load_scenario(write(tmp_path, "[machine]\nxd_prime = 1.6\n"))


def test_no_power_flow_solution():
    with pytest.raises(ParameterError, match=r"P0 = 1\.5 cannot be transferred"):
        NetworkParams(P0=1.5)


def test_control_period_must_be_multiple_of_step(tmp_path):
    with pytest.raises(ScenarioError, match=r"control_period = 0\.0015 must be a whole multiple"):
        load_scenario(write(tmp_path, "[sim]\nstep = 0.001\ncontrol_period = 0.0015\n"))


def test_bad_toml_and_missing_file(tmp_path):
    with pytest.raises(ScenarioError, match="not valid TOML"):
        load_scenario(write(tmp_path, "[machine\n"))
    with pytest.raises(ScenarioError, match="cannot read scenario"):
        load_scenario(tmp_path / "nope.toml")


def test_fault_bus_choice(tmp_path):
    with pytest.raises(ScenarioError, match=r"fault\.bus = 'M' is not one of S"):
        load_scenario(write(tmp_path, '[fault]\nbus = "M"\n'))


def test_replace_validates():
    s = Scenario().replace(network__P0=0.6)
    assert s.network.P0 == 0.6
    with pytest.raises(ParameterError, match=r"machine\.H = 0\.0 is out of range"):
        Scenario().replace(machine__H=0.0)


def test_int_accepted_for_float():
    assert MachineParams(H=6).H == 6.0 and isinstance(MachineParams(H=6).H, float)


def test_bundled_scenarios_are_package_data():
    assert {"uncontrolled", "paper_smes", "paper_sssc", "both"} <= set(available())
    assert "[control]" in bundled_text("paper_smes")
