"""Kundur's two-area system as a plant model (``[plant] model = "twoarea"``).

The machines (``twoarea.machines``, equations there) on the network of ``twoarea.grid`` and
``twoarea.network``; fixed-step RK4 with the step split at the fault's switching instants,
as the single-machine plant. Three network configurations: before the fault, during it
(fault admittance at ``plant.event.bus``), after it (``plant.event.trip`` open); each is
built when first needed under the commands in force (a command change forgets them).

What the engine sees: the bus-8 frame (side A towards bus 7, side B towards bus 9; the
single-machine frame's fields); ``angle``, the swing monitor's: the largest rotor-angle
difference between two machines (loss of synchronism when it grows by more than pi);
``truth``: the inter-area angle between the areas' inertia-weighted centres and its rate.
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from typing import Any, NamedTuple

import numpy as np

from bus.devices import STATUS_FIELDS
from bus.errors import ParameterError
from bus.jit import njit
from bus.messages import truth_type
from bus.scenario import Scenario
from measurement.local import FRAME_FIELDS, LocalFrame, frame_from_phasors
from plant_node.base import PlantBase
from plant_node.model import (
    MACHINE_TRUTH,
    Description,
    PlantKernel,
    machine_truth,
    plant_group,
)
from plant_node.switching import piece_ends
from twoarea.grid import AREA, N_BUS, branches, power_flow, tie_flow, ybus
from twoarea.machines import (
    C_COI,
    C_EXC,
    C_GOV,
    C_INV2H,
    C_LEVEL,
    C_OMEGA_S,
    LEVELS,
    N_GEN,
    N_X,
    NET_ROWS,
    STATES,
    W0,
    WC_CUR,
    constants,
    initial_state,
    rk4_k,
    solve_k,
    workspaces,
)
from twoarea.network import (
    SSSC_CIRCUIT,
    branch_table,
    empty_nets,
    network_data,
    networks_k,
    thevenin_8,
)
from twoarea.params import SECTIONS

CSV_COLUMNS = ("t", *(f"{s}_{i}" for s in STATES for i in range(1, N_GEN + 1)), "delta_12",
               "omega_12", *FRAME_FIELDS, *STATUS_FIELDS)
# the outputs row: the state, the inter-area angle and its rate, the bus-8 frame
K_TRUTH, K_FRAME = N_X, N_X + 2
K_CSV = N_X + 2 + len(FRAME_FIELDS)  # the outputs row up to here is the CSV row's middle
K_TH = K_CSV  # then the angle of the bus-8 voltage in the network frame
N_OUT = K_TH + 1


@njit
def phase_at(t: float, t_on: float, t_off: float) -> int:
    """The network configuration at time t: 0 before the fault, 1 during, 2 after."""
    return 0 if t < t_on else 1 if t < t_off else 2


@njit
def kernel_angle(x: np.ndarray) -> float:
    """The swing monitor's angle: the largest rotor-angle difference between two machines."""
    return max(x[0], x[1], x[2], x[3]) - min(x[0], x[1], x[2], x[3])


@njit
def kernel_network(pd: Any, u: np.ndarray, nets: np.ndarray, t: float, t_on: float,
                   t_off: float) -> None:
    """The configurations under the command vector u from grid time t on."""
    networks_k(pd[1], pd[2], pd[3], u, t, t_on, t_off, nets)


@njit
def kernel_outputs(pd: Any, nets: np.ndarray, x: np.ndarray, t: float, t_on: float,
                   t_off: float, out: np.ndarray) -> None:
    """The outputs row at grid time t: x, (delta_12 rad, omega_12 rad/s), the bus-8 frame.
    ``delta_12`` is the angle between the areas' inertia centres."""
    tc, wc = pd[0], pd[5]
    net = nets[phase_at(t, t_on, t_off)]
    solve_k(x, net, tc, pd[4], wc)
    cur = wc[WC_CUR:WC_CUR + 4]
    for i in range(N_X):
        out[i] = x[i]
    a0, a1, a2, a3 = tc[C_COI], tc[C_COI + 1], tc[C_COI + 2], tc[C_COI + 3]
    out[K_TRUTH] = a0 * x[0] + a1 * x[1] - a2 * x[2] - a3 * x[3]
    w = a0 * x[W0] + a1 * x[W0 + 1] - a2 * x[W0 + 2] - a3 * x[W0 + 3]
    out[K_TRUTH + 1] = w * tc[C_OMEGA_S]
    r0, r1, r2 = net[NET_ROWS], net[NET_ROWS + 1], net[NET_ROWS + 2]
    i0, i1, i2, i3 = cur[0], cur[1], cur[2], cur[3]
    v8 = r0[0] * i0 + r0[1] * i1 + r0[2] * i2 + r0[3] * i3
    out[K_TH] = math.atan2(v8.imag, v8.real)
    frame = frame_from_phasors(v8,
                               r1[0] * i0 + r1[1] * i1 + r1[2] * i2 + r1[3] * i3,
                               r2[0] * i0 + r2[1] * i1 + r2[2] * i2 + r2[3] * i3)
    for i in range(7):
        out[K_FRAME + i] = frame[i]


@njit
def kernel_advance(pd: Any, nets: np.ndarray, x: np.ndarray, t0: float, h: float,
                   t_on: float, t_off: float) -> None:
    """Advance x from grid time t0 by h, the step split at a switching instant inside it
    (each piece on the configuration at its middle)."""
    tc, wr, wc = pd[0], pd[4], pd[5]
    n, e0, e1, e2 = piece_ends(t0, h, t_on, t_off)
    if n == 1:
        rk4_k(x, nets[phase_at(t0, t_on, t_off)], tc, h, wr, wc)
        return
    lo = t0
    for i in range(n):
        hi = e0 if i == 0 else e1 if i == 1 else e2
        rk4_k(x, nets[phase_at(0.5 * (lo + hi), t_on, t_off)], tc, hi - lo, wr, wc)
        lo = hi


class Output(NamedTuple):
    """The plant's outputs at one grid instant."""

    t: float
    x: list[float]  # flat state (twoarea.machines)
    frame: LocalFrame
    fault: bool
    delta_12: float  # inter-area angle between the inertia centres, rad
    omega_12: float  # its rate, rad/s
    theta_m: float  # angle of the bus-8 voltage in the network frame, rad


TRUTH = truth_type("twoarea", "TwoAreaState", (
    *MACHINE_TRUTH, ("p_tie", float, "pu", "the tie flow into bus 8 from side A (P_A)")),
    "Kundur's two-area system's truth (recording and viewing only): every machine's angle "
    "from the inertia centre; line_angle is the inter-area angle between the areas' "
    "inertia centres.")
MACHINES = ("G1", "G2", "G3", "G4")


class TwoAreaPlant(PlantBase):
    """Kundur's two-area system with an SMES at bus 8 and an SSSC in circuit 7-8b: each
    method one call of the compiled pieces above (``kernel()`` hands them to the
    trajectory engine)."""

    name = "twoarea"
    TRUTH = TRUTH
    SECTIONS = SECTIONS
    devices: tuple[str, ...] = ("smes", "sssc")
    csv_columns = CSV_COLUMNS
    angle_column = "delta_12"  # the inter-area angle, what the swing monitor watches
    SMALL_SIGNAL = "twoarea.linear:small_signal"

    def __init__(self, scn: Scenario, *, clear: float | None = None) -> None:
        super().__init__(scn, clear)
        self.grid = g = plant_group(scn, "grid")
        m = plant_group(scn, "machines")
        ex, gov, ev = (plant_group(scn, n) for n in ("exciter", "governor", "event"))
        self.event = ev
        self.brs = branches(g, m.S_n)
        x_sssc = next(b.x for b in self.brs if b.name == SSSC_CIRCUIT)
        if scn.sssc.u_max >= x_sssc:
            raise ParameterError(f"[sssc] u_max = {scn.sssc.u_max!r} must be smaller than the "
                                 f"reactance of circuit {SSSC_CIRCUIT}, {x_sssc:.4g} pu")
        self.pf = power_flow(g, self.brs)
        kk = g.S_base / m.S_n
        init = initial_state(self.pf.S_gen, self.pf.V[:N_GEN], m, kk)
        self.H = np.array([m.H_1 if a == 1 else m.H_2 for a in AREA])
        self.tc = constants(m, ex, gov, kk, g.f_nominal, self.H, init.efd0, init.V_t,
                            init.P_m)
        self.x0 = init.x0
        self.xa = init.x0.copy()
        y_load = self.pf.S_load.conj() / np.abs(self.pf.V) ** 2
        y_base = ybus(self.brs, g) + np.diag(y_load)
        y_gen = 1.0 / (kk * complex(m.R_a, m.xd_prime)) * np.ones(N_GEN)
        self.z_th8 = thevenin_8(y_base, y_gen)
        self.z_th = self.z_th8  # the PlantModel name
        x_s = {"subtransient": m.xd_pp, "classical": m.xd_prime}.get(m.level)
        nd = network_data(self.brs, tripped=None if ev.trip == "none" else ev.trip,
                          fault_bus=ev.bus - 1, z_th8=self.z_th8,
                          y_f=1.0 / complex(ev.r_f, ev.x_f),
                          z_gen=None if x_s is None else kk * complex(m.R_a, x_s))
        # the model's arrays: constants, network data, and the pieces' scratch arrays
        self.pd = (self.tc, y_base, branch_table(self.brs), nd, *workspaces())
        self.nets = empty_nets()
        self._out = np.zeros(N_OUT)
        self._set_network()

    @property
    def level(self) -> str:
        return LEVELS[int(self.tc[C_LEVEL])]

    @property
    def exciter(self) -> bool:
        return bool(self.tc[C_EXC])

    @property
    def governor(self) -> bool:
        return bool(self.tc[C_GOV])

    @property
    def x(self) -> list[float]:
        """The flat state (``twoarea.machines``) as floats."""
        return self.xa.tolist()

    @x.setter
    def x(self, value: Sequence[float]) -> None:
        self.xa[:] = value

    def _set_network(self) -> None:
        """The commands changed: the configurations still ahead, rebuilt."""
        kernel_network(self.pd, np.array(self.u), self.nets, self.t, self.t_on, self.t_off)

    def net_at(self, t: float) -> np.ndarray:
        """The configuration the machines see at time t (``twoarea.machines``' layout)."""
        return self.nets[phase_at(t, self.t_on, self.t_off)]

    # -- the PlantModel protocol -------------------------------------------------------

    @property
    def angle(self) -> float:
        """The largest rotor-angle difference between two machines, rad."""
        return float(kernel_angle(self.xa))

    def step(self) -> None:
        kernel_advance(self.pd, self.nets, self.xa, self.t, self.h, self.t_on, self.t_off)
        self.k += 1
        self.counters.steps += 1

    def output(self) -> Output:
        t = self.t
        kernel_outputs(self.pd, self.nets, self.xa, t, self.t_on, self.t_off, self._out)
        o = self._out.tolist()
        return Output(t, o[:N_X], LocalFrame(*o[K_FRAME:K_FRAME + 7]), self.fault_on(t),
                      o[K_TRUTH], o[K_TRUTH + 1], o[K_TH])

    @classmethod
    def kernel(cls, scn: Scenario, clear: float | None = None) -> PlantKernel:
        """The compiled pieces and their data, for the trajectory engine."""
        p = cls(scn, clear=clear)
        return PlantKernel(__name__, p.pd, p.nets.copy(), p.x0.copy(), p.t_on, p.t_off,
                           N_OUT, K_CSV, p.angle)

    @staticmethod
    def describe(scn: Scenario) -> Description:
        g, m, ev = (plant_group(scn, n) for n in ("grid", "machines", "event"))
        brs = branches(g, m.S_n)
        tie = tie_flow(g, brs, power_flow(g, brs).V)
        trip = "self-clearing" if ev.trip == "none" else f"cleared by opening {ev.trip}"
        return Description(
            tie, f"tie flow {tie * g.S_base:.1f} MW ({m.level} machines)",
            f"3-phase fault at bus {ev.bus} through {ev.r_f:g} + j{ev.x_f:g} pu, {trip}; "
            "spread = the largest rotor-angle difference between two machines", "spread")

    @staticmethod
    def numerics(scn: Scenario) -> list[str]:
        ex = plant_group(scn, "exciter")
        m = plant_group(scn, "machines")
        gov = plant_group(scn, "governor")
        h = scn.sim.step
        taus = {} if m.level == "classical" else {
            "plant.exciter.T_A": ex.T_A, "plant.machines.Tq0_prime": m.Tq0_prime,
            "plant.governor.T_1": gov.T_1}
        if m.level == "subtransient":
            taus |= {"plant.machines.Td0_pp": m.Td0_pp, "plant.machines.Tq0_pp": m.Tq0_pp}
        return [f"sim.step = {h:g} s is large against {k} = {tau:g} s (keep the step below "
                f"{tau / 2:g} s); a numerical blow-up is likely" for k, tau in taus.items()
                if h > 0.5 * tau]

    @staticmethod
    def frame(out: Output) -> tuple[float, ...]:
        return out.frame

    @staticmethod
    def truth(out: Output) -> tuple[float, float]:
        return (out.delta_12, out.omega_12)

    @staticmethod
    def nominal_hz(scn: Scenario) -> float:
        return plant_group(scn, "grid").f_nominal

    @staticmethod
    def angle_m(out: Output) -> float:
        """The angle of the bus-8 voltage in the network frame (machines' angles against
        a reference turning at the nominal frequency), rad."""
        return out.theta_m

    def state(self, out: Output) -> dict[str, Any]:
        """The truth message's own fields (:data:`TRUTH`)."""
        x, ng = out.x, N_GEN
        return dict(machine_truth(MACHINES, x[:ng], x[ng:2 * ng],
                                  [1.0 / self.tc[C_INV2H + i] for i in range(ng)]),
                    p_tie=out.frame.P_A, fault=bool(out.fault))

    @staticmethod
    def csv_row(out: Output, u: Sequence[float]) -> tuple[float, ...]:
        return (out.t, *out.x, out.delta_12, out.omega_12, *out.frame, *u)


__all__ = ["CSV_COLUMNS", "N_BUS", "Output", "TwoAreaPlant"]
