"""Estimators of delta and omega against plant truth along fault trajectories."""

from __future__ import annotations

import math

import pytest

from measurement.reconstruct import TrackerConfig, seeded_tracker, track
from swingloop.bus.scenario import Scenario
from swingloop.studies import estimator_errors


@pytest.mark.parametrize("controller", ["none", "smes", "sssc"])
def test_phasor_is_exact_whatever_the_device(controller):
    e = estimator_errors(Scenario().replace(control__devices=controller), "phasor", clear=0.3)
    print(e)
    assert e.delta_max_deg < 1e-6
    assert e.omega_rms < 0.15 and e.omega_max < 0.3  # filter lag only (T_f = 5 ms)


def test_paper_exact_without_shunt_current():
    for c in ("none", "sssc"):
        e = estimator_errors(Scenario().replace(control__devices=c), "paper", clear=0.3)
        assert e.delta_max_deg < 1e-6


def test_paper_breaks_under_smes_current():
    """The known pitfall: the averaged q1/q2 ignores the SMES's own (large) current."""
    e = estimator_errors(Scenario().replace(control__devices="smes"), "paper", clear=0.3)
    print(e)
    assert 20.0 < e.delta_max_deg < 90.0


def test_blanking_predicts_through_fault_and_reanchors():
    cfg = TrackerConfig(T_f=0.005, v_fault=0.6, max_jump=0.3, M=0.04, P_m=0.58)
    s = seeded_tracker(0.55)
    for _ in range(100):  # 100 ms of fault: omega grows at P_m / M
        s = track(s, None, 0.001, cfg, p_e=0.0)
    assert s.predicting and s.valid and s.blanked == 100
    assert s.omega == pytest.approx(0.1 * 0.58 / 0.04, rel=1e-9)
    s = track(s, s.delta + 0.01, 0.001, cfg)
    assert not s.predicting and s.valid and s.omega == pytest.approx(1.45, rel=1e-9)


def test_blanking_without_predictor_reseeds():
    cfg = TrackerConfig(T_f=0.005, v_fault=0.6, max_jump=0.3)
    s = seeded_tracker(0.5)
    s = track(s, None, 0.001, cfg)
    assert not s.valid
    s = track(s, 0.9, 0.001, cfg)  # first good sample: anchor only
    assert not s.valid and s.delta == pytest.approx(0.9)
    s = track(s, 0.902, 0.001, cfg)  # second: rate re-seeded from the two samples
    assert s.valid and s.omega == pytest.approx(2.0)


def test_jump_reseeds_and_wraps():
    cfg = TrackerConfig()
    s = seeded_tracker(math.pi - 0.001)
    s = track(s, -math.pi + 0.001, 0.001, cfg)  # crossing +-pi is not a jump
    # unwrapped: 0.002 rad in 1 ms, through the T_f = 5 ms filter: omega = 2 * 1/6
    assert s.delta == pytest.approx(math.pi + 0.001) and s.omega == pytest.approx(2.0 / 6.0)
    s = track(s, 0.0, 0.001, cfg)  # a real jump re-seeds
    assert s.good == 1
