"""The uncontrolled results that must hold (issue 2, section 6)."""

from __future__ import annotations

import pytest

from plant_node.linear import electromechanical_mode
from swingloop.bus.scenario import Scenario
from swingloop.studies import find_cct, is_stable, max_p0_at


@pytest.fixture(scope="module")
def cct5():
    return find_cct(Scenario())


def test_uncontrolled_cct_matches_paper(cct5):
    print(f"uncontrolled CCT = {cct5.cct_s:.5f} s (paper 0.294 s)")
    assert abs(cct5.cct_s - 0.294) <= 0.002
    assert cct5.bounded and cct5.unstable_s - cct5.cct_s <= 1e-4


def test_cct_brackets_are_real(cct5):
    scn = Scenario()
    assert is_stable(scn, cct5.cct_s)
    assert not is_stable(scn, cct5.unstable_s)


@pytest.mark.parametrize("window", [10.0, 20.0])
def test_cct_independent_of_window(cct5, window):
    r = find_cct(Scenario(), window=window)
    print(f"window {window} s: CCT = {r.cct_s:.5f} s")
    assert abs(r.cct_s - cct5.cct_s) <= 1e-3


def test_cct_converged_in_step(cct5):
    r = find_cct(Scenario().replace(sim__step=0.0005, sim__control_period=0.0005))
    print(f"step 0.5 ms: CCT = {r.cct_s:.5f} s")
    assert abs(r.cct_s - cct5.cct_s) <= 1e-3


def test_electromechanical_mode():
    m = electromechanical_mode(Scenario())
    print(f"electromechanical mode: {m.freq_hz:.4f} Hz, damping ratio {m.damping_ratio:.4f}")
    assert 0.6 <= m.freq_hz <= 0.75
    assert 0.0 < m.damping_ratio < 0.05


def test_linearisation_predicts_small_swing_frequency():
    """Differential check: a tiny disturbance rings at the linearised frequency."""
    import numpy as np

    from plant_node.plant import Plant

    scn = Scenario().replace(fault__enabled=False)
    p = Plant(scn)
    p.x = (p.x[0] + 1e-4, *p.x[1:])
    d = []
    for _ in range(10000):
        p.step()
        d.append(p.x[0])
    d = np.array(d) - np.mean(d[-3000:])
    crossings = np.nonzero(np.diff(np.sign(d[2000:])) > 0)[0]
    f_sim = (len(crossings) - 1) / ((crossings[-1] - crossings[0]) * p.h)
    f_lin = electromechanical_mode(scn).freq_hz
    assert f_sim == pytest.approx(f_lin, rel=0.02)


def test_max_p0_interpolation():
    assert max_p0_at([0.5, 0.6, 0.7], [0.3, 0.25, 0.15], 0.2) == pytest.approx(0.65)
    assert max_p0_at([0.5, 0.6], [0.3, 0.25], 0.2) == 0.6
    assert str(max_p0_at([0.5, 0.6], [0.1, 0.05], 0.2)) == "nan"


@pytest.mark.parametrize("name", ["uncontrolled", "paper_smes"])
def test_the_cct_search_decides_alike_on_both_engines(name, monkeypatch):
    """The CCT search on the trajectory engine takes the step engine's decisions: the same
    CCT, exactly (SWINGLOOP_ENGINE=step forces the step engine)."""
    from swingloop.scenario import resolve

    scn = resolve(name)
    fast = find_cct(scn, tol=1e-3)
    monkeypatch.setenv("SWINGLOOP_ENGINE", "step")
    slow = find_cct(scn, tol=1e-3)
    assert (fast.cct_s, fast.evaluations) == (slow.cct_s, slow.evaluations)
    assert 0.05 < fast.cct_s < fast.unstable_s
