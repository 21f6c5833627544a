"""The single-machine plant: power-flow initialisation, fixed-step RK4 with exact fault
switching, outputs. The numerical pieces are compiled (numba) and shared by every engine:
the step engine's :class:`Plant` calls them once per step from Python, the trajectory
engine (``swingloop.engine.trajectory``) calls them inside its own compiled loop.

Time is simulated time: step k covers ``[k h, (k + 1) h)``. A fault switching instant that
falls inside a step splits it into RK4 sub-steps, so clearing times need not lie on the
grid and the CCT resolution is not limited by h. Commands are held (zero-order hold) over
a step; the fault is on for ``t_fault <= t < t_fault + clear``.

Outputs at a grid instant are one float64 row (index names ``O_*``): the state, P_e, the
bus-M frame (FRAME_FIELDS order), the SMES power, the line angle and the speed deviation
the ``ideal`` estimator reads.
"""

from __future__ import annotations

import cmath
import math
from collections.abc import Sequence
from typing import Any, NamedTuple

import numpy as np

from measurement.local import LocalFrame
from plant_node.base import PlantBase
from plant_node.machine import (
    E_MAX,
    E_MIN,
    OMEGA_S,
    P_MAX,
    P_MIN,
    clip,
    derivatives,
    emf_angle,
    machine_constants,
    stator,
)
from plant_node.model import Description, PlantKernel
from plant_node.network import N_TH, Z_THM, bus_m_frame, network_constants, networks
from swingloop.bus.devices import STATUS_FIELDS, part
from swingloop.bus.jit import njit
from swingloop.bus.messages import truth_type
from swingloop.bus.scenario import Scenario

State = tuple[float, float, float, float, float, float]
# the outputs row
O_X, O_PE, O_FRAME, O_S_RE, O_S_IM, O_DL, O_W, O_TH = 0, 6, 7, 14, 15, 16, 17, 18
N_OUT = 19


class OperatingPoint(NamedTuple):
    """Pre-fault equilibrium."""

    x0: State
    efd0: float
    p0: float
    theta_t: float  # terminal voltage angle, rad


def operating_point(scn: Scenario, p0: float | None = None) -> OperatingPoint:
    """Power flow with |V_t| = V_t0, P = P0, V_inf at angle 0; every derivative is zero."""
    m, n = scn.machine, scn.network
    p0 = n.P0 if p0 is None else p0
    x_line = n.X_t + n.x_A + n.x_B
    s = p0 * x_line / (n.V_t0 * n.V_inf)
    if s >= 1.0:
        raise ValueError(f"P0 = {p0!r} has no power-flow solution (P0 X / (V_t0 V_inf) >= 1)")
    theta = math.asin(s)
    v_t = n.V_t0 * cmath.exp(1j * theta)
    i = (v_t - n.V_inf) / (1j * x_line)
    e_q = v_t + 1j * m.x_q * i
    delta = cmath.phase(e_q)
    rot = cmath.exp(-1j * (delta - math.pi / 2))
    i_dq, v_dq = i * rot, v_t * rot
    eqp = v_dq.imag + m.xd_prime * i_dq.real
    edp = v_dq.real - m.xq_prime * i_dq.imag
    efd0 = eqp + (m.x_d - m.xd_prime) * i_dq.real
    pe = (v_dq * i_dq.conjugate()).real
    return OperatingPoint((delta, 1.0, eqp, edp, efd0, pe), efd0, pe, theta)


@njit
def rk4(x: Any, th: np.ndarray, mc: np.ndarray, h: float) -> State:
    """One classical RK4 step of length h; the AVR and governor states clipped to their
    limits afterwards."""
    k1 = derivatives(x, th, mc)
    x2 = (x[0] + 0.5 * h * k1[0], x[1] + 0.5 * h * k1[1], x[2] + 0.5 * h * k1[2],
          x[3] + 0.5 * h * k1[3], x[4] + 0.5 * h * k1[4], x[5] + 0.5 * h * k1[5])
    k2 = derivatives(x2, th, mc)
    x3 = (x[0] + 0.5 * h * k2[0], x[1] + 0.5 * h * k2[1], x[2] + 0.5 * h * k2[2],
          x[3] + 0.5 * h * k2[3], x[4] + 0.5 * h * k2[4], x[5] + 0.5 * h * k2[5])
    k3 = derivatives(x3, th, mc)
    x4 = (x[0] + h * k3[0], x[1] + h * k3[1], x[2] + h * k3[2], x[3] + h * k3[3],
          x[4] + h * k3[4], x[5] + h * k3[5])
    k4 = derivatives(x4, th, mc)
    h6 = h / 6.0
    return (x[0] + h6 * (k1[0] + 2.0 * k2[0] + 2.0 * k3[0] + k4[0]),
            x[1] + h6 * (k1[1] + 2.0 * k2[1] + 2.0 * k3[1] + k4[1]),
            x[2] + h6 * (k1[2] + 2.0 * k2[2] + 2.0 * k3[2] + k4[2]),
            x[3] + h6 * (k1[3] + 2.0 * k2[3] + 2.0 * k3[3] + k4[3]),
            clip(x[4] + h6 * (k1[4] + 2.0 * k2[4] + 2.0 * k3[4] + k4[4]), mc[E_MIN], mc[E_MAX]),
            clip(x[5] + h6 * (k1[5] + 2.0 * k2[5] + 2.0 * k3[5] + k4[5]), mc[P_MIN], mc[P_MAX]))


@njit
def fault_on(t: float, t_on: float, t_off: float) -> bool:
    return t_on <= t < t_off


@njit
def advance(x: Any, t0: float, h: float, t_on: float, t_off: float, th: np.ndarray,
            mc: np.ndarray) -> State:
    """Advance from grid time t0 by h (``th[0]`` fault off, ``th[1]`` on), splitting the
    step at a fault switching instant strictly inside it."""
    t1 = t0 + h
    if not ((t0 < t_on < t1) or (t0 < t_off < t1)):
        return rk4(x, th[1] if fault_on(t0, t_on, t_off) else th[0], mc, h)
    b1 = clip(t_on, t0, t1)
    b2 = clip(t_off, t0, t1)
    y = (x[0], x[1], x[2], x[3], x[4], x[5])
    for lo, hi in ((t0, b1), (b1, b2), (b2, t1)):
        if hi - lo <= 0.0:
            continue
        mid = 0.5 * (lo + hi)
        y = rk4(y, th[1] if fault_on(mid, t_on, t_off) else th[0], mc, hi - lo)
    return y


@njit
def outputs(x: Any, th: np.ndarray, mc: np.ndarray, out: np.ndarray) -> None:
    """The outputs row for state x under the network row th."""
    i_d, i_q, _, _, _, p_e, sd, cd = stator(x, th, mc)
    # (d + j q) exp(j (delta - pi/2)) = (d + j q)(sin d - j cos d)
    current = (i_d + 1j * i_q) * (sd - 1j * cd)
    frame, s_smes, v_m = bus_m_frame(th, current)
    for i in range(6):
        out[O_X + i] = x[i]
    out[O_PE] = p_e
    for i in range(7):
        out[O_FRAME + i] = frame[i]
    out[O_S_RE], out[O_S_IM] = s_smes.real, s_smes.imag
    out[O_DL] = emf_angle(x)
    out[O_W] = mc[OMEGA_S] * (x[1] - 1.0)
    out[O_TH] = math.atan2(v_m.imag, v_m.real)


# the trajectory engine's names (plant_node.model.PlantKernel): pd = (mc, nc), the network
# rows th, the outputs row's frame and truth, and how much of it the CSV row holds
K_FRAME, K_TRUTH, K_CSV = O_FRAME, O_DL, O_FRAME + 7


@njit
def kernel_angle(x: np.ndarray) -> float:
    """The swing monitor's angle: the rotor angle relative to the infinite bus."""
    return x[0]


@njit
def kernel_network(pd: Any, u: np.ndarray, th: np.ndarray, t: float, t_on: float,
                   t_off: float) -> None:
    """The network rows under the command vector u (both fault states, at any t)."""
    networks(pd[1], u, th)


@njit
def kernel_advance(pd: Any, th: np.ndarray, x: np.ndarray, t0: float, h: float, t_on: float,
                   t_off: float) -> bool:
    """:func:`advance` on the state array x (its network is linear: always solved)."""
    y = advance((x[0], x[1], x[2], x[3], x[4], x[5]), t0, h, t_on, t_off, th, pd[0])
    for i in range(6):
        x[i] = y[i]
    return True


@njit
def kernel_outputs(pd: Any, th: np.ndarray, x: np.ndarray, t: float, t_on: float,
                   t_off: float, out: np.ndarray) -> bool:
    """:func:`outputs` at grid time t (always solved)."""
    outputs((x[0], x[1], x[2], x[3], x[4], x[5]), th[1] if fault_on(t, t_on, t_off) else th[0],
            pd[0], out)
    return True


# The trajectory file's columns (`simulate --csv`, `launch --csv`) and their units: t s
# (simulated); delta rad (the rotor angle against the infinite bus); omega pu (the rotor
# speed, 1.0 = synchronous: not the speed deviation in rad/s of a law's ``est.omega``,
# which is omega_s (omega - 1)); eqp, edp, efd pu (e'_q, e'_d, the field voltage); pm, pe
# pu (mechanical, electrical power); P_A, P_B, Q_A, Q_B, I_A, I_B, V_M pu (the bus-M frame,
# swingloop/bus/frame.py); u_P, u_Q, u_sssc pu (the commands held over the next step,
# swingloop/bus/devices.py)
CSV_COLUMNS = ("t", "delta", "omega", "eqp", "edp", "efd", "pm", "pe", "P_A", "P_B", "Q_A",
               "Q_B", "I_A", "I_B", "V_M", *STATUS_FIELDS)


class Output(NamedTuple):
    """Plant outputs at one grid instant."""

    t: float
    x: State
    pe: float
    frame: LocalFrame
    smes_s: complex  # SMES complex power absorbed (P + jQ), pu
    delta_line: float  # angle of E' relative to the infinite bus (line power angle), rad
    fault: bool
    omega_dev: float  # omega_s (omega - 1), rad/s
    theta_m: float  # angle of V_M against the infinite bus, rad


TRUTH = truth_type("smib", "SmibState", (
    ("delta", float, "rad", "rotor angle against the infinite bus"),
    ("omega", float, "pu", "rotor speed"),
    ("eqp", float, "pu", "transient EMF e'_q"),
    ("edp", float, "pu", "transient EMF e'_d"),
    ("efd", float, "pu", "field voltage"),
    ("pm", float, "pu", "mechanical power"),
    ("pe", float, "pu", "electrical power out of the machine")),
    "The single machine's truth (recording and viewing only).")


class Plant(PlantBase):
    """The single-machine system (the :class:`PlantModel` ``smib``): ``output()``,
    ``apply(u)``, ``step()``, repeat; each a call of the compiled pieces."""

    name = "smib"
    TRUTH = TRUTH
    devices: tuple[str, ...] = ("smes", "sssc")  # at bus M; other table devices held at 0
    csv_columns = CSV_COLUMNS
    angle_column = "delta"  # the rotor angle against the infinite bus
    SMALL_SIGNAL = "plant_node.linear:small_signal"

    def __init__(self, scn: Scenario, *, clear: float | None = None) -> None:
        super().__init__(scn, clear)
        self.op = operating_point(scn)
        self.nc = network_constants(scn.network, scn.machine.xd_prime)
        self.z_th = float(self.nc[Z_THM])  # |Z_th,M|: the SMES scale
        self.mc = machine_constants(scn, self.op.efd0, self.op.p0)
        self.xa = np.array(self.op.x0)
        self.pd = (self.mc, self.nc)
        self.th = np.zeros((2, N_TH))
        self._out = np.zeros(N_OUT)
        self._set_network()

    @property
    def x(self) -> State:
        """The state (delta, omega, eqp, edp, efd, pm) as floats."""
        return tuple(self.xa.tolist())  # type: ignore[return-value]

    @x.setter
    def x(self, value: Sequence[float]) -> None:
        self.xa[:] = value

    @property
    def angle(self) -> float:
        """The rotor angle the swing monitor watches (rad, relative to the infinite bus)."""
        return float(self.xa[0])

    def _set_network(self) -> None:
        u_p, u_q = part(self.u, "smes")
        (u_s,) = part(self.u, "sssc")
        kernel_network(self.pd, np.array([u_p, u_q, u_s]), self.th, self.t, self.t_on,
                       self.t_off)

    def step(self) -> None:
        kernel_advance(self.pd, self.th, self.xa, self.t, self.h, self.t_on, self.t_off)
        self.k += 1
        self.counters.steps += 1

    def output(self) -> Output:
        t = self.t
        kernel_outputs(self.pd, self.th, self.xa, t, self.t_on, self.t_off, self._out)
        o = self._out.tolist()
        return Output(t, tuple(o[0:6]), o[O_PE], LocalFrame(*o[O_FRAME:O_FRAME + 7]),
                      complex(o[O_S_RE], o[O_S_IM]), o[O_DL], self.fault_on(t), o[O_W],
                      o[O_TH])

    @classmethod
    def kernel(cls, scn: Scenario, clear: float | None = None) -> PlantKernel:
        """The compiled pieces and their data, for the trajectory engine."""
        p = cls(scn, clear=clear)
        return PlantKernel(__name__, p.pd, p.th.copy(), p.xa.copy(), p.t_on, p.t_off, N_OUT,
                           K_CSV, p.angle)

    # -- what the loop engine and the nodes read (the PlantModel protocol) ---------------

    @staticmethod
    def describe(scn: Scenario) -> Description:
        return Description(scn.network.P0, f"P0 = {scn.network.P0} pu",
                           "bolted 3-phase fault at bus S, self-clearing", "delta")

    @staticmethod
    def numerics(scn: Scenario) -> list[str]:
        """Warnings when the RK4 step is large against a time constant of the model (more
        than half of it: accuracy goes first, then stability, near h = 2.8 tau)."""
        m, a, g, h = scn.machine, scn.avr, scn.governor, scn.sim.step
        taus = {"machine.Td0_prime": m.Td0_prime, "machine.Tq0_prime": m.Tq0_prime,
                "avr.T_e": a.T_e, "governor.T_g": g.T_g}
        return [f"sim.step = {h:g} s is large against {k} = {tau:g} s (keep the step below "
                f"{tau / 2:g} s); a numerical blow-up is likely" for k, tau in taus.items()
                if h > 0.5 * tau]

    @staticmethod
    def frame(out: Output) -> tuple[float, ...]:
        """The bus-M frame values (FRAME_FIELDS order)."""
        return out.frame

    @staticmethod
    def truth(out: Output) -> tuple[float, float]:
        """(line angle rad, speed deviation rad/s): what the ``ideal`` estimator reads."""
        return (out.delta_line, out.omega_dev)

    @staticmethod
    def nominal_hz(scn: Scenario) -> float:
        return scn.machine.f_nominal

    @staticmethod
    def angle_m(out: Output) -> float:
        """The angle of V_M in the network frame (the infinite bus at 0), rad."""
        return out.theta_m

    @staticmethod
    def state(out: Output) -> dict[str, Any]:
        """The truth message's own fields (:data:`TRUTH`)."""
        x = out.x
        return dict(delta=x[0], omega=x[1], eqp=x[2], edp=x[3], efd=x[4], pm=x[5], pe=out.pe,
                    fault=bool(out.fault))

    @staticmethod
    def csv_row(out: Output, u: Sequence[float]) -> tuple[float, ...]:
        """One CSV row: the instant's state and measurement, and the commands held next."""
        return (out.t, *out.x, out.pe, *out.frame, *u)
