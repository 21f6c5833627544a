"""The two-area system's parameters: the ``[plant.grid]``, ``[plant.machines]``,
``[plant.exciter]``, ``[plant.governor]`` and ``[plant.event]`` tables of a scenario with
``[plant] model = "twoarea"``.

Data of Kundur, *Power System Stability and Control* (1994), Example 12.6 (status
``legible``): 100 MVA and 230 kV base, 60 Hz; line data per km; step-up transformers and
generators on their 900 MVA rating. The exciter and the governor are this project's choices
(``assumed``): Example 12.6 gives a thyristor exciter of gain 200 and no governor.
"""

from __future__ import annotations

from dataclasses import dataclass

from bus.params import Group, param

_KUNDUR = "Kundur 1994, Example 12.6"


@dataclass(frozen=True)
class GridParams(Group):
    """Network, loads and dispatch (lines per km on 100 MVA / 230 kV; powers in MW, Mvar)."""

    SECTION = "plant.grid"
    S_base: float = param(100.0, unit="MVA", lo=1, hi=1e5, status="setting",
                          info="system power base of every per-unit quantity (frames too)")
    f_nominal: float = param(60.0, unit="Hz", lo=40, hi=70, status="legible",
                             info=f"nominal frequency ({_KUNDUR})")
    r_km: float = param(1e-4, unit="pu/km", lo=0, hi=0.1, status="legible",
                        info="line series resistance")
    x_km: float = param(1e-3, unit="pu/km", lo=0, lo_open=True, hi=0.1, status="legible",
                        info="line series reactance")
    b_km: float = param(1.75e-3, unit="pu/km", lo=0, hi=0.1, status="legible",
                        info="line shunt susceptance (total, half at each end)")
    len_56: float = param(25.0, unit="km", lo=0, lo_open=True, hi=2000, status="legible",
                          info="line 5-6 (area 1)")
    len_67: float = param(10.0, unit="km", lo=0, lo_open=True, hi=2000, status="legible",
                          info="line 6-7 (area 1)")
    len_78: float = param(110.0, unit="km", lo=0, lo_open=True, hi=2000, status="legible",
                          info="each of the two tie circuits 7-8")
    len_89: float = param(110.0, unit="km", lo=0, lo_open=True, hi=2000, status="legible",
                          info="each of the two tie circuits 8-9")
    len_910: float = param(10.0, unit="km", lo=0, lo_open=True, hi=2000, status="legible",
                           info="line 9-10 (area 2)")
    len_1011: float = param(25.0, unit="km", lo=0, lo_open=True, hi=2000, status="legible",
                            info="line 10-11 (area 2)")
    x_tr: float = param(0.15, unit="pu (900 MVA)", lo=0, lo_open=True, hi=1, status="legible",
                        info="step-up transformer reactance on the generator rating")
    P_L7: float = param(967.0, unit="MW", lo=0, hi=1e4, status="legible", info="load at bus 7")
    Q_L7: float = param(100.0, unit="Mvar", lo=-1e4, hi=1e4, status="legible",
                        info="load at bus 7")
    Q_C7: float = param(200.0, unit="Mvar", lo=0, hi=1e4, status="legible",
                        info="capacitors at bus 7 (at 1 pu voltage)")
    P_L9: float = param(1767.0, unit="MW", lo=0, hi=1e4, status="legible", info="load at bus 9")
    Q_L9: float = param(100.0, unit="Mvar", lo=-1e4, hi=1e4, status="legible",
                        info="load at bus 9")
    Q_C9: float = param(350.0, unit="Mvar", lo=0, hi=1e4, status="legible",
                        info="capacitors at bus 9 (at 1 pu voltage)")
    V_1: float = param(1.03, unit="pu", lo=0.8, hi=1.2, status="legible",
                       info="G1 terminal voltage (slack, angle 0)")
    P_2: float = param(700.0, unit="MW", lo=0, hi=900, status="legible", info="G2 output")
    V_2: float = param(1.01, unit="pu", lo=0.8, hi=1.2, status="legible", info="G2 voltage")
    P_3: float = param(719.0, unit="MW", lo=0, hi=900, status="legible", info="G3 output")
    V_3: float = param(1.03, unit="pu", lo=0.8, hi=1.2, status="legible", info="G3 voltage")
    P_4: float = param(700.0, unit="MW", lo=0, hi=900, status="legible", info="G4 output")
    V_4: float = param(1.01, unit="pu", lo=0.8, hi=1.2, status="legible", info="G4 voltage")


@dataclass(frozen=True)
class MachineParams(Group):
    """The four generators (the same data for each but the inertia; machine base)."""

    SECTION = "plant.machines"
    level: str = param("subtransient", unit="-", status="setting",
                       choices=("subtransient", "two_axis", "classical"),
                       info="subtransient: GENROU without saturation (e'q, e'd, psi1d, psi2q); "
                            "two_axis: e'q, e'd (the single-machine model's level); both with "
                            "exciter and governor. classical: constant EMF behind "
                            "R_a + j x'd, constant mechanical power (GENCLS)")
    S_n: float = param(900.0, unit="MVA", lo=1, hi=1e4, status="legible",
                       info="rating of each generator (base of the data below)")
    x_d: float = param(1.8, unit="pu", lo=0, lo_open=True, hi=5, status="legible",
                       info="d-axis synchronous reactance")
    x_q: float = param(1.7, unit="pu", lo=0, lo_open=True, hi=5, status="legible",
                       info="q-axis synchronous reactance")
    xd_prime: float = param(0.3, unit="pu", lo=0, lo_open=True, hi=2, status="legible",
                            info="d-axis transient reactance x'd")
    xq_prime: float = param(0.55, unit="pu", lo=0, lo_open=True, hi=2, status="legible",
                            info="q-axis transient reactance x'q")
    xd_pp: float = param(0.25, unit="pu", lo=0, lo_open=True, hi=2, status="legible",
                         info="subtransient reactance x''d = x''q (subtransient level)")
    x_l: float = param(0.2, unit="pu", lo=0, hi=2, status="legible",
                       info="leakage reactance (subtransient level)")
    R_a: float = param(0.0025, unit="pu", lo=0, hi=0.1, status="legible",
                       info="armature resistance")
    Td0_prime: float = param(8.0, unit="s", lo=0, lo_open=True, hi=20, status="legible",
                             info="d-axis open-circuit transient time constant")
    Tq0_prime: float = param(0.4, unit="s", lo=0, lo_open=True, hi=20, status="legible",
                             info="q-axis open-circuit transient time constant")
    Td0_pp: float = param(0.03, unit="s", lo=0, lo_open=True, hi=5, status="legible",
                          info="d-axis open-circuit subtransient time constant")
    Tq0_pp: float = param(0.05, unit="s", lo=0, lo_open=True, hi=5, status="legible",
                          info="q-axis open-circuit subtransient time constant")
    H_1: float = param(6.5, unit="s", lo=0, lo_open=True, hi=30, status="legible",
                       info="inertia constant of G1 and G2 (area 1)")
    H_2: float = param(6.175, unit="s", lo=0, lo_open=True, hi=30, status="legible",
                       info="inertia constant of G3 and G4 (area 2)")
    D: float = param(0.0, unit="pu", lo=0, hi=100, status="legible",
                     info="damping torque per unit speed deviation (Example 12.6: none)")

    def check(self) -> None:
        if self.xd_prime >= self.x_d or self.xq_prime >= self.x_q:
            self.fail(f"transient reactances must be below the synchronous ones (x'd = "
                      f"{self.xd_prime!r}, x_d = {self.x_d!r}, x'q = {self.xq_prime!r}, "
                      f"x_q = {self.x_q!r})")
        if not self.x_l < self.xd_pp < min(self.xd_prime, self.xq_prime):
            self.fail(f"need x_l < x''d < x'd, x'q (x_l = {self.x_l!r}, xd_pp = "
                      f"{self.xd_pp!r}, x'd = {self.xd_prime!r}, x'q = {self.xq_prime!r})")


@dataclass(frozen=True)
class ExciterParams(Group):
    """A static exciter on each generator: T_A de_fd/dt = -e_fd + e_fd0 + K_A (V_ref - V_t),
    e_fd held within [E_min, E_max] (two_axis only)."""

    SECTION = "plant.exciter"
    enabled: bool = param(True, unit="-", status="setting",
                          info="false: manual excitation (e_fd held at its initial value)")
    K_A: float = param(200.0, unit="pu/pu", lo=0, hi=1000, status="legible",
                       info=f"voltage regulator gain ({_KUNDUR}, thyristor exciter)")
    T_A: float = param(0.01, unit="s", lo=0, lo_open=True, hi=5, status="legible",
                       info="lag of the regulator (Example 12.6's transducer time constant)")
    E_min: float = param(-5.0, unit="pu", lo=-20, hi=0, status="assumed",
                         info="field voltage floor")
    E_max: float = param(5.0, unit="pu", lo=0, lo_open=True, hi=20, status="assumed",
                         info="field voltage ceiling")


@dataclass(frozen=True)
class GovernorParams(Group):
    """A steam-turbine governor on each generator (TGOV1's structure): valve
    ``T_1 dp_v/dt = -p_v + P_ref - (omega - 1) / R`` held within [P_min, P_max], reheater
    ``T_3 dp_r/dt = p_v - p_r``, mechanical power ``p_m = p_r + (T_2 / T_3)(p_v - p_r)``
    (machine base; subtransient and two_axis only)."""

    SECTION = "plant.governor"
    enabled: bool = param(True, unit="-", status="setting",
                          info="false: constant mechanical power")
    R: float = param(0.05, unit="pu", lo=0, lo_open=True, hi=1, status="assumed",
                     info="droop (5 %, the common setting)")
    T_1: float = param(0.5, unit="s", lo=0, lo_open=True, hi=20, status="assumed",
                       info="valve lag (TGOV1's typical data)")
    T_2: float = param(3.0, unit="s", lo=0, hi=50, status="assumed",
                       info="reheater lead: T_2 / T_3 is the high-pressure fraction "
                            "(TGOV1's typical data)")
    T_3: float = param(10.0, unit="s", lo=0, lo_open=True, hi=50, status="assumed",
                       info="reheater lag (TGOV1's typical data)")
    P_min: float = param(0.0, unit="pu", lo=0, hi=2, status="assumed",
                         info="valve floor (machine base)")
    P_max: float = param(1.0, unit="pu", lo=0, lo_open=True, hi=2, status="assumed",
                         info="valve ceiling (machine base)")

    def check(self) -> None:
        if self.T_2 > self.T_3:
            self.fail(f"T_2 = {self.T_2!r} must not exceed T_3 = {self.T_3!r}")


TRIPS = ("none", "7-8a", "8-9a", "5-6", "6-7", "9-10", "10-11")


@dataclass(frozen=True)
class EventParams(Group):
    """The disturbance: a three-phase fault at a bus through r_f + j x_f, from
    ``fault.t_fault`` for ``fault.clear`` seconds, and the circuit tripped when it clears."""

    SECTION = "plant.event"
    bus: int = param(7, unit="-", lo=1, hi=11, status="setting",
                     info="faulted bus (1-11, Kundur's numbering)")
    trip: str = param("7-8a", unit="-", status="setting", choices=TRIPS,
                      info="circuit opened at clearing (none: a self-clearing fault); the "
                           "SSSC sits in circuit 7-8b")
    r_f: float = param(0.0, unit="pu", lo=0, hi=10, status="setting",
                       info="fault resistance")
    x_f: float = param(1e-4, unit="pu", lo=0, lo_open=True, hi=10, status="setting",
                       info="fault reactance (ANDES's default for a bolted fault)")


SECTIONS: dict[str, type[Group]] = {g.SECTION.split(".", 1)[1]: g for g in (
    GridParams, MachineParams, ExciterParams, GovernorParams, EventParams)}
