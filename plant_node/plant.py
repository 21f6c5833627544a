"""The plant: power-flow initialisation, fixed-step RK4 with exact fault switching, outputs.

Two ways to step, one implementation underneath (``machine.derivatives`` and
``network.thevenin`` take an ``ops`` namespace):

- :class:`Plant` steps one trajectory on Python floats (the loop engine: every mode);
- :func:`run_batch` steps many trajectories in one numpy pass (tests and benchmarks so far:
  the studies run the scalar loop engine, `plant_node.loop`).

Time is simulated time: step k covers ``[k h, (k + 1) h)``. A fault switching instant that
falls inside a step splits it into RK4 sub-steps, so clearing times need not lie on the
grid and the CCT resolution is not limited by h. Commands are held (zero-order hold) over
a step; the fault is on for ``t_fault <= t < t_fault + clear``.
"""

from __future__ import annotations

from collections.abc import Sequence
from typing import Any, NamedTuple

import numpy as np

from bus.devices import STATUS_FIELDS, disc, interval, part
from bus.scenario import Scenario
from measurement.local import LocalFrame
from plant_node.base import PlantBase
from plant_node.machine import (
    MachineConstants,
    State,
    derivatives,
    emf_angle,
    machine_constants,
    stator,
)
from plant_node.model import Description
from plant_node.network import (
    ArrayOps,
    NetworkConstants,
    ScalarOps,
    Thevenin,
    bus_m_frame,
    network_constants,
    thevenin,
)


class OperatingPoint(NamedTuple):
    """Pre-fault equilibrium (floats, or arrays for a batch of P0)."""

    x0: State
    efd0: Any
    p0: Any
    theta_t: Any  # terminal voltage angle, rad


def operating_point(scn: Scenario, p0: Any = None) -> OperatingPoint:
    """Power flow with |V_t| = V_t0, P = P0, V_inf at angle 0; every derivative is zero."""
    m, n = scn.machine, scn.network
    p0 = n.P0 if p0 is None else p0
    x_line = n.X_t + n.x_A + n.x_B
    s = np.asarray(p0, dtype=float) * x_line / (n.V_t0 * n.V_inf)
    if np.any(s >= 1.0):
        raise ValueError(f"P0 = {p0!r} has no power-flow solution (P0 X / (V_t0 V_inf) >= 1)")
    theta = np.arcsin(s)
    v_t = n.V_t0 * np.exp(1j * theta)
    i = (v_t - n.V_inf) / (1j * x_line)
    e_q = v_t + 1j * m.x_q * i
    delta = np.angle(e_q)
    rot = np.exp(-1j * (delta - np.pi / 2))
    i_dq, v_dq = i * rot, v_t * rot
    eqp = v_dq.imag + m.xd_prime * i_dq.real
    edp = v_dq.real - m.xq_prime * i_dq.imag
    efd0 = eqp + (m.x_d - m.xd_prime) * i_dq.real
    pe = (v_dq * i_dq.conjugate()).real
    conv = float if np.ndim(delta) == 0 else np.asarray
    x0 = tuple(conv(v) for v in (delta, np.ones_like(delta), eqp, edp, efd0, pe))
    return OperatingPoint(x0, conv(efd0), conv(pe), conv(theta))  # type: ignore[arg-type]


def rk4(x: State, th: Thevenin, mc: MachineConstants, h: Any, ops: Any) -> State:
    """One classical RK4 step of length h (a float, or an array of per-trajectory steps)."""
    k1 = derivatives(x, th, mc, ops)
    x2 = tuple(a + 0.5 * h * b for a, b in zip(x, k1, strict=True))
    k2 = derivatives(x2, th, mc, ops)  # type: ignore[arg-type]
    x3 = tuple(a + 0.5 * h * b for a, b in zip(x, k2, strict=True))
    k3 = derivatives(x3, th, mc, ops)  # type: ignore[arg-type]
    x4 = tuple(a + h * b for a, b in zip(x, k3, strict=True))
    k4 = derivatives(x4, th, mc, ops)  # type: ignore[arg-type]
    h6 = h / 6.0
    out = [a + h6 * (b + 2.0 * c + 2.0 * d + e)
           for a, b, c, d, e in zip(x, k1, k2, k3, k4, strict=True)]
    out[4] = ops.clip(out[4], mc.E_min, mc.E_max)
    out[5] = ops.clip(out[5], mc.P_min, mc.P_max)
    return tuple(out)  # type: ignore[return-value]


def _select(mask: Any, on: Thevenin, off: Thevenin, ops: Any) -> Thevenin:
    if ops is ScalarOps:
        return on if mask else off
    if mask.all():
        return on
    if not mask.any():
        return off
    return Thevenin(*(np.where(mask, a, b) for a, b in zip(on, off, strict=True)))


def advance(x: State, t0: float, h: float, t_on: Any, t_off: Any, th_on: Thevenin,
            th_off: Thevenin, mc: MachineConstants, ops: Any, split: bool | None = None) -> State:
    """Advance from grid time t0 by h, splitting the step at fault switching instants.

    ``split`` says whether a switching instant lies strictly inside the step (computed
    when None; the batch runner knows it in advance).
    """
    t1 = t0 + h
    if split is None:
        split = bool(np.any(((t_on > t0) & (t_on < t1)) | ((t_off > t0) & (t_off < t1))))
    if not split:
        mask = (t_on <= t0) & (t0 < t_off)
        return rk4(x, _select(mask, th_on, th_off, ops), mc, h, ops)
    b1 = ops.clip(t_on, t0, t1)
    b2 = ops.clip(t_off, t0, t1)
    for lo, hi in ((t0, b1), (b1, b2), (b2, t1)):
        seg = hi - lo
        if ops is ScalarOps and seg <= 0.0:
            continue
        mid = 0.5 * (lo + hi)
        mask = (t_on <= mid) & (mid < t_off)
        x = rk4(x, _select(mask, th_on, th_off, ops), mc, seg, ops)
    return x


CSV_COLUMNS = ("t", "delta", "omega", "eqp", "edp", "efd", "pm", "pe", "P_A", "P_B", "Q_A",
               "Q_B", "I_A", "I_B", "V_M", *STATUS_FIELDS)


class Output(NamedTuple):
    """Plant outputs at one grid instant (floats, or arrays over a batch)."""

    t: float
    x: State
    pe: Any
    frame: LocalFrame
    smes_s: Any  # SMES complex power absorbed (P + jQ), pu
    delta_line: Any  # angle of E' relative to the infinite bus (line power angle), rad
    fault: Any


class Plant(PlantBase):
    """The single-machine system on Python floats (the :class:`PlantModel` ``smib``):
    ``output()``, ``apply(u)``, ``step()``, repeat."""

    name = "smib"
    devices: tuple[str, ...] = ("smes", "sssc")  # at bus M; other table devices held at 0
    csv_columns = CSV_COLUMNS

    def __init__(self, scn: Scenario, *, clear: float | None = None) -> None:
        super().__init__(scn, clear)
        self.op = operating_point(scn)
        self.nc: NetworkConstants = network_constants(scn.network, scn.machine.xd_prime)
        self.mc = machine_constants(scn, self.op.efd0, self.op.p0)
        self.x: State = self.op.x0
        self._set_network()

    @property
    def angle(self) -> float:
        """The rotor angle the swing monitor watches (rad, relative to the infinite bus)."""
        return self.x[0]

    def _set_network(self) -> None:
        u_p, u_q = part(self.u, "smes")
        (u_s,) = part(self.u, "sssc")
        self._th_on = thevenin(self.nc, u_p, u_q, u_s, True, ScalarOps)
        self._th_off = thevenin(self.nc, u_p, u_q, u_s, False, ScalarOps)

    def step(self) -> None:
        self.x = advance(self.x, self.t, self.h, self.t_on, self.t_off, self._th_on,
                         self._th_off, self.mc, ScalarOps)
        self.k += 1
        self.counters.steps += 1

    def output(self) -> Output:
        fault = self.fault_on()
        th = self._th_on if fault else self._th_off
        return plant_output(self.t, self.x, th, self.mc, ScalarOps)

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

    def truth(self, out: Output) -> tuple[float, float]:
        """(line angle rad, speed deviation rad/s): what the ``ideal`` estimator reads."""
        return (out.delta_line, self.scn.machine.omega_s * (out.x[1] - 1.0))

    @staticmethod
    def state(out: Output) -> dict[str, Any]:
        """The PlantState fields (recording and viewing only)."""
        x = out.x
        return dict(delta=x[0], omega=x[1], eqp=x[2], edp=x[3], efd=x[4], pm=x[5], pe=out.pe,
                    delta_line=out.delta_line, fault=bool(out.fault))

    @staticmethod
    def csv_row(out: Output, u: Sequence[float]) -> tuple[float, ...]:
        """One CSV row: the instant's state and measurement, and the commands held next."""
        return (out.t, *out.x, out.pe, *out.frame, *u)


def plant_output(t: float, x: State, th: Thevenin, mc: MachineConstants, ops: Any) -> Output:
    """Electrical outputs and the bus-M frame for state x under network th."""
    i_d, i_q, _, _, _, p_e, sd, cd = stator(x, th, mc, ops)
    # (d + j q) exp(j (delta - pi/2)) = (d + j q)(sin d - j cos d)
    current = (i_d + 1j * i_q) * (sd - 1j * cd)
    frame, s_smes = bus_m_frame(th, current, ops)
    return Output(t, x, p_e, frame, s_smes, emf_angle(x, ops), th.fault)


class BatchResult(NamedTuple):
    """Outcome of :func:`run_batch` per trajectory (arrays of shape (n,))."""

    stable: np.ndarray  # delta stayed below delta_0 + pi over the whole window
    max_excursion: np.ndarray  # max over the window of delta - delta_0, rad
    t_unstable: np.ndarray  # first grid time delta - delta_0 exceeded pi (inf if never)
    steps: int
    non_finite: np.ndarray  # the state blew up (counted unstable, never stable)


def run_batch(scn: Scenario, *, clears: Any, p0: Any = None, window: float | None = None,
              policy: Any = None, observer: Any = None) -> BatchResult:
    """Run n trajectories (one per clearing time and/or P0) in one numpy pass.

    ``clears`` and ``p0`` broadcast to shape (n,). ``policy(out) -> (u_P, u_Q, u_s)`` is
    called every control period with the batch :class:`Output` and its commands are held
    (clamped to the ratings) from that step on; ``observer(out)`` sees every grid instant.
    The run stops early once every trajectory has lost synchronism.
    """
    clears = np.atleast_1d(np.asarray(clears, dtype=float))
    p0s = np.atleast_1d(np.asarray(scn.network.P0 if p0 is None else p0, dtype=float))
    clears, p0s = np.broadcast_arrays(clears, p0s)
    n = clears.shape[0]
    op = operating_point(scn, p0s.copy())
    nc = network_constants(scn.network, scn.machine.xd_prime)
    mc = machine_constants(scn, op.efd0, op.p0)
    f, h = scn.fault, scn.sim.step
    t_on = np.full(n, f.t_fault if f.enabled else np.inf)
    t_off = t_on + clears
    window = scn.study.window if window is None else window
    n_steps = int(round((f.t_fault + window) / h))
    spc = scn.sim.steps_per_control
    x = op.x0
    d0 = np.asarray(op.x0[0])
    zeros = np.zeros(n)
    u = (zeros, zeros, zeros)
    th_on = thevenin(nc, *u, True, ArrayOps)
    th_off = thevenin(nc, *u, False, ArrayOps)
    max_exc = np.zeros(n)
    t_uns = np.full(n, np.inf)
    blown = np.zeros(n, dtype=bool)
    events = np.concatenate([t_on, t_off])
    events = events[np.isfinite(events)]
    ev_k = np.floor(events / h).astype(np.int64)
    split_steps = {int(j) for j, e in zip(ev_k, events, strict=True) if e > j * h}
    k = 0
    for k in range(n_steps):
        t = k * h
        if policy is not None or observer is not None:
            mask = (t_on <= t) & (t < t_off)
            out = plant_output(t, x, _select(mask, th_on, th_off, ArrayOps), mc, ArrayOps)
            if observer is not None:
                observer(out)
            if policy is not None and k % spc == 0:
                u_p, u_q, u_s = policy(out)
                u_p, u_q = disc(u_p, u_q, scn.smes.u_max)
                u = (u_p, u_q, interval(u_s, scn.sssc.u_max))
                th_on = thevenin(nc, *u, True, ArrayOps)
                th_off = thevenin(nc, *u, False, ArrayOps)
        x = advance(x, t, h, t_on, t_off, th_on, th_off, mc, ArrayOps, k in split_steps)
        exc = x[0] - d0
        np.maximum(max_exc, exc, out=max_exc)
        bad = ~np.isfinite(exc)
        blown |= bad
        newly = ((exc > np.pi) | bad) & np.isinf(t_uns)
        if newly.any():
            t_uns[newly] = t + h
            if np.isfinite(t_uns).all():
                break
    return BatchResult(np.isinf(t_uns), max_exc, t_uns, k + 1, blown)
