"""The plant model (compiled pieces): equilibrium, the DOP853 oracle, measurements."""

from __future__ import annotations

import math

import numpy as np
import pytest
from scipy.integrate import solve_ivp

from plant_node.machine import derivatives, machine_constants, stator
from plant_node.network import N_TH, XA, XB, Z_THM, X, network_constants, thevenin
from plant_node.output import SwingMonitor
from plant_node.plant import Plant, operating_point
from swingloop.bus.scenario import Scenario


def _th(nc, fault: bool) -> np.ndarray:
    th = np.zeros(N_TH)
    thevenin(nc, 0.0, 0.0, 0.0, fault, th)
    return th


@pytest.mark.parametrize("p0", [0.3, 0.58, 0.8])
def test_equilibrium_derivatives_are_zero(p0):
    scn = Scenario().replace(network__P0=p0)
    p = Plant(scn)
    d = derivatives(p.x, p.th[0], p.mc)
    assert max(abs(v) for v in d) < 1e-9, d
    np.testing.assert_allclose(operating_point(scn).p0, p0, rtol=0, atol=1e-12)


def test_terminal_voltage_matches_set_point():
    p = Plant(Scenario().replace(fault__enabled=False))
    v_t = stator(p.x, p.th[0], p.mc)[4]
    assert v_t == pytest.approx(1.03, abs=1e-12)


def _ivp_reference(scn: Scenario, clear: float, t_eval: np.ndarray) -> np.ndarray:
    """delta(t_eval) from DOP853, integrating each network configuration separately."""
    op = operating_point(scn)
    nc = network_constants(scn.network, scn.machine.xd_prime)
    mc = machine_constants(scn, op.efd0, op.p0)
    th_f, th_n = _th(nc, True), _th(nc, False)
    t0, t_end = scn.fault.t_fault, float(t_eval[-1])
    pieces = [(0.0, t0, th_n), (t0, t0 + clear, th_f), (t0 + clear, t_end, th_n)]
    x = np.array(op.x0)
    out = np.full(t_eval.shape, np.nan)
    for a, b, th in pieces:
        if b <= a:
            continue
        sol = solve_ivp(lambda t, y, th=th: derivatives(tuple(y), th, mc), (a, b), x,
                        method="DOP853", rtol=1e-10, atol=1e-12, dense_output=True)
        assert sol.success
        sel = (t_eval >= a) & (t_eval <= b)
        out[sel] = sol.sol(t_eval[sel])[0]
        x = sol.y[:, -1]
    return out


@pytest.mark.parametrize("clear", [0.2, 0.2537])
def test_rk4_agrees_with_solve_ivp(clear):
    """Fixed-step RK4 at 1 ms vs DOP853 at rtol 1e-10 with the same switching instants."""
    scn = Scenario()
    t_end = 5.0
    p = Plant(scn, clear=clear)
    n = int(round(t_end / p.h))
    rk = [p.x[0]]
    for _ in range(n):
        p.step()
        rk.append(p.x[0])
    ref = _ivp_reference(scn, clear, np.arange(n + 1) * p.h)
    assert np.isfinite(ref).all()
    err = np.max(np.abs(np.array(rk) - ref))
    print(f"max |delta_RK4 - delta_ref| over 5 s, t_cl = {clear}: {err:.2e} rad")
    assert err < 1e-4
    assert np.ptp(ref) > 0.5  # a real swing, not a trivial trajectory


def test_efd_ceiling_is_hit_and_held():
    """The fault drives the AVR into its ceiling: the limiter matters for the CCT."""
    scn = Scenario()
    p = Plant(scn, clear=0.25)
    efd = []
    for _ in range(400):
        p.step()
        efd.append(p.x[4])
    assert max(efd) == scn.avr.E_max


def test_no_device_bus_m_frame_is_lossless():
    p = Plant(Scenario(), clear=0.2)
    for _ in range(250):
        p.step()
        f = p.output().frame
        assert f.P_A == pytest.approx(-f.P_B, abs=1e-12)
        assert f.Q_A == pytest.approx(-f.Q_B, abs=1e-12)
        assert f.I_A == pytest.approx(f.I_B, abs=1e-12)


@pytest.mark.parametrize("u", [(0.2, 0.0), (0.0, 0.3), (-0.15, 0.2), (0.3, -0.17)])
def test_smes_power_is_the_bus_m_difference(u):
    scn = Scenario().replace(fault__enabled=False)
    p = Plant(scn)
    p.apply((u[0], u[1], 0.0))
    for _ in range(50):
        p.step()
    out = p.output()
    f = out.frame
    z = p.nc[Z_THM]
    # SMES absorbs P = u_P V^2/|Z| and injects Q = u_Q V^2/|Z| (absorbs -Q)
    assert f.P_A + f.P_B == pytest.approx(u[0] * f.V_M**2 / z, abs=1e-12)
    assert f.Q_A + f.Q_B == pytest.approx(-u[1] * f.V_M**2 / z, abs=1e-12)
    assert out.smes_s.real == pytest.approx(f.P_A + f.P_B, abs=1e-12)


def test_sssc_changes_only_line_reactance():
    """An SSSC at u increases the steady transfer limit like a shorter line."""
    scn = Scenario().replace(fault__enabled=False)
    a, b = Plant(scn), Plant(scn)
    b.apply((0.0, 0.0, 0.16))
    th = b.th[0]
    assert th[X] == pytest.approx(0.4 + 0.4 - 0.16)
    assert th[XA] + th[XB] == pytest.approx(0.4 - 0.16)
    assert a.th[0][X] == pytest.approx(0.8)


def test_commands_are_clamped_and_counted():
    scn = Scenario()
    p = Plant(scn)
    assert p.apply((0.6, 0.8, 0.5)) == ("smes", "sssc")  # |u| = 1.0 > 0.345; 0.5 > 0.16
    assert math.hypot(p.u[0], p.u[1]) == pytest.approx(0.345)
    assert p.u[0] / p.u[1] == pytest.approx(0.75)
    assert p.u[2] == scn.sssc.u_max
    assert p.counters.clamped == {"smes": 1, "sssc": 1}
    assert p.apply((0.1, 0.1, 0.1)) == ()
    with pytest.raises(ValueError, match=r"command u_Q = nan is not finite"):
        p.apply((0.0, float("nan"), 0.0))


def test_an_angle_that_turns_back_only_after_slipping_has_no_first_swing_peak():
    """A run that goes on past the loss of synchronism (launch does) can see the angle turn
    back several poles later: that is no first swing. A swing that turns back in time is."""
    runaway = SwingMonitor(0.5, 0.0)
    for i, d in enumerate([0.5, 1.5, 3.0, 4.0, 8.0, 46.0, 45.0, 44.0]):
        runaway.update(0.01 * (i + 1), d)
    assert runaway.status == "lost_synchronism" and math.isnan(runaway.first_swing_peak)
    swing = SwingMonitor(0.5, 0.0)
    for i, d in enumerate([0.5, 1.5, 2.0, 1.8, 1.0]):
        swing.update(0.01 * (i + 1), d)
    assert swing.stable and swing.first_swing_peak == 2.0
