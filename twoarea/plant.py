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

from collections.abc import Sequence
from typing import Any, NamedTuple

import numpy as np

from bus.devices import STATUS_FIELDS, part
from bus.errors import ParameterError
from bus.scenario import Scenario
from measurement.local import FRAME_FIELDS, LocalFrame, frame_from_phasors
from plant_node.base import PlantBase
from plant_node.model import Description, plant_group
from twoarea.grid import AREA, N_BUS, branches, power_flow, tie_flow, ybus
from twoarea.machines import (
    ED,
    EFD,
    EQ,
    N_GEN,
    PR,
    PV,
    STATES,
    W0,
    Solution,
    constants,
    initial_state,
    rk4,
    solve,
)
from twoarea.network import SSSC_CIRCUIT, Config, configure, thevenin_8
from twoarea.params import SECTIONS

CSV_COLUMNS = ("t", *(f"{s}_{i}" for s in STATES for i in range(1, N_GEN + 1)), "delta_12",
               "omega_12", *FRAME_FIELDS, *STATUS_FIELDS)


class Output(NamedTuple):
    """The plant's outputs at one grid instant."""

    t: float
    x: list[float]  # flat state (twoarea.machines)
    sol: Solution
    frame: LocalFrame
    fault: bool
    delta_12: float  # inter-area angle between the inertia centres, rad
    omega_12: float  # its rate, rad/s


class TwoAreaPlant(PlantBase):
    """Kundur's two-area system with an SMES at bus 8 and an SSSC in circuit 7-8b."""

    name = "twoarea"
    SECTIONS = SECTIONS
    devices: tuple[str, ...] = ("smes", "sssc")
    csv_columns = CSV_COLUMNS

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
        v_t = self.pf.V[:N_GEN]
        init = initial_state(self.pf.S_gen, v_t, m, kk)
        h_of = np.array([m.H_1 if a == 1 else m.H_2 for a in AREA])
        self.H = h_of
        self._coi = tuple(float(v) for v in np.concatenate([h_of[:2] / h_of[:2].sum(),
                                                             h_of[2:] / h_of[2:].sum()]))
        self.c = constants(m, ex, gov, kk, g.f_nominal, h_of, init.efd0, init.V_t, init.P_m)
        self.x = init.x0
        y_load = self.pf.S_load.conj() / np.abs(self.pf.V) ** 2
        self.y_base = ybus(self.brs, g) + np.diag(y_load)
        y_gen = 1.0 / (kk * complex(m.R_a, m.xd_prime)) * np.ones(N_GEN)
        self.z_th8 = thevenin_8(self.y_base, y_gen)
        self.y_f = 1.0 / complex(ev.r_f, ev.x_f)
        self._known: tuple[Any, Solution] | None = None
        self._set_network()

    # -- configurations --------------------------------------------------------------

    def _set_network(self) -> None:
        """The commands changed: forget the configurations (each is rebuilt when needed:
        after the fault only one is, at every command change)."""
        self._known = None
        self._configs: dict[int, Config] = {}

    def _configure(self, phase: int) -> Config:
        u_p, u_q = part(self.u, "smes")
        (u_s,) = part(self.u, "sssc")
        trip = None if self.event.trip == "none" else self.event.trip
        if phase == 2 and trip is None:
            return self.config_phase(0)
        return configure(self.y_base, self.brs, tripped=trip if phase == 2 else None,
                         fault_bus=self.event.bus - 1 if phase == 1 else None, y_f=self.y_f,
                         y_s=complex(u_p, u_q) / self.z_th8, u_sssc=u_s, z_gen=self.c.z_gen)

    def config_phase(self, phase: int) -> Config:
        """The network before (0), during (1) and after (2) the fault, commands in force."""
        cfg = self._configs.get(phase)
        if cfg is None:
            cfg = self._configs[phase] = self._configure(phase)
        return cfg

    def config_at(self, t: float) -> Config:
        return self.config_phase(0 if t < self.t_on else 1 if t < self.t_off else 2)

    # -- the PlantModel protocol -------------------------------------------------------

    @property
    def angle(self) -> float:
        """The largest rotor-angle difference between two machines, rad."""
        d = self.x[:N_GEN]
        return max(d) - min(d)

    def step(self) -> None:
        t0, h = self.t, self.h
        t1 = t0 + h
        cuts = sorted(e for e in (self.t_on, self.t_off) if t0 < e < t1)
        x, lo = self.x, t0
        known = self._known
        for hi in (*cuts, t1):
            net = self.config_at(0.5 * (lo + hi)).net
            s = known[1] if known is not None and known[0] is net and lo == t0 else None
            x = rk4(x, net, self.c, hi - lo, s)
            lo = hi
        self._known = None
        self.x = x
        self.k += 1
        self.counters.steps += 1

    def output(self) -> Output:
        t = self.t
        cfg = self.config_at(t)
        sol = solve(self.x, cfg.net, self.c)
        self._known = (cfg.net, sol)  # k1 of the next step, if the network stays
        i0, i1, i2, i3 = sol.I
        v8, i_a, i_b = (r[0] * i0 + r[1] * i1 + r[2] * i2 + r[3] * i3 for r in cfg.rows)
        frame = LocalFrame(*frame_from_phasors(v8, i_a, i_b))
        d12, w12 = self.inter_area(self.x)
        return Output(t, self.x, sol, frame, self.fault_on(t), d12, w12)

    def inter_area(self, x: Sequence[float]) -> tuple[float, float]:
        """(angle between the areas' inertia centres rad, its rate rad/s)."""
        a = self._coi
        d = a[0] * x[0] + a[1] * x[1] - a[2] * x[2] - a[3] * x[3]
        w = a[0] * x[W0] + a[1] * x[W0 + 1] - a[2] * x[W0 + 2] - a[3] * x[W0 + 3]
        return d, w * self.c.omega_s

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

    def state(self, out: Output) -> dict[str, Any]:
        """The PlantState fields: delta and delta_line the inter-area angle, omega 1 + its
        rate in pu, eqp, edp, efd, pm those of G1, pe the tie flow into bus 8 (P_A)."""
        x = out.x
        return dict(delta=out.delta_12, omega=1.0 + out.omega_12 / self.c.omega_s,
                    eqp=x[EQ], edp=x[ED], efd=x[EFD],
                    pm=x[PR] + self.c.hp * (x[PV] - x[PR]), pe=out.frame.P_A,
                    delta_line=out.delta_12, fault=bool(out.fault))

    @staticmethod
    def csv_row(out: Output, u: Sequence[float]) -> tuple[float, ...]:
        return (out.t, *out.x, out.delta_12, out.omega_12, *out.frame, *u)


__all__ = ["CSV_COLUMNS", "N_BUS", "Output", "TwoAreaPlant"]
