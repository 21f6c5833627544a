"""The scenario: every parameter group of a run, and its TOML loading.

The declarations live here, in the shared contract, rather than in ``plant_node`` because
every process needs them: the plant (machine, network, fault), the controllers (device
ratings, the line model their estimators use), the recorder (metadata) and the launcher.
Keeping them in ``bus`` lets no node import another.

A scenario TOML file has optional top-level ``name`` and ``description`` and one table per
group below; every key is optional (defaults are the paper's values, see docs/MODEL.md) and
an unknown table or key is an error that names it.
"""

from __future__ import annotations

import dataclasses
import math
import tomllib
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

from swingloop.bus.channel import DIRECTIONS, JITTER_DISTS, LOSS_MODELS, parse_outages
from swingloop.bus.devices import NAMES as DEVICE_NAMES
from swingloop.bus.devices import parse_devices
from swingloop.bus.errors import ParameterError, ScenarioError
from swingloop.bus.params import Group, param
from swingloop.bus.rt import parse_cpus


@dataclass(frozen=True)
class MachineParams(Group):
    """Two-axis synchronous machine (per unit on the machine base, r_a = 0)."""

    SECTION = "machine"
    x_d: float = param(1.5, unit="pu", lo=0, lo_open=True, hi=5, status="inferred",
                       info="d-axis synchronous reactance")
    x_q: float = param(1.47, unit="pu", lo=0, lo_open=True, hi=5, status="legible",
                       info="q-axis synchronous reactance")
    xd_prime: float = param(0.4, unit="pu", lo=0, lo_open=True, hi=5, status="legible",
                            info="d-axis transient reactance x'd")
    xq_prime: float = param(0.4, unit="pu", lo=0, lo_open=True, hi=5, status="inferred",
                            info="q-axis transient reactance x'q")
    Td0_prime: float = param(5.5, unit="s", lo=0, lo_open=True, hi=100, status="inferred",
                             info="d-axis open-circuit transient time constant T'do")
    Tq0_prime: float = param(0.3, unit="s", lo=0, lo_open=True, hi=100, status="inferred",
                             info="q-axis open-circuit transient time constant T'qo")
    H: float = param(6.204, unit="s", lo=0, lo_open=True, hi=1000, status="legible",
                     info="inertia constant (an equivalent's on the system base may be "
                          "large: the IEEE 39 bus-16 one is 140 s)")
    D: float = param(0.015, unit="pu", lo=0, hi=100, status="inferred",
                     info="damping coefficient (pu torque per pu speed)")
    f_nominal: float = param(50.0, unit="Hz", lo=1, hi=1000, status="legible",
                             info="nominal frequency")

    def check(self) -> None:
        if self.xd_prime >= self.x_d:
            self.fail(f"xd_prime = {self.xd_prime!r} must be smaller than x_d = {self.x_d!r}")
        if self.xq_prime > self.x_q:
            self.fail(f"xq_prime = {self.xq_prime!r} must not exceed x_q = {self.x_q!r}")

    @property
    def omega_s(self) -> float:
        """Synchronous speed in rad/s."""
        return 2.0 * math.pi * self.f_nominal


@dataclass(frozen=True)
class AvrParams(Group):
    """First-order exciter/AVR with a ceiling."""

    SECTION = "avr"
    K_e: float = param(20.0, unit="pu/pu", lo=0, hi=1000, status="inferred", info="AVR gain")
    T_e: float = param(0.1, unit="s", lo=0, lo_open=True, hi=10, status="legible",
                       info="AVR time constant")
    E_min: float = param(-4.5, unit="pu", lo=-50, hi=50, status="assumed",
                         info="field voltage floor")
    E_max: float = param(4.5, unit="pu", lo=-50, hi=50, status="assumed",
                         info="field voltage ceiling (with 5.0 the CCT depends on the "
                              "window's length: docs/guide/limits.md)")

    def check(self) -> None:
        if self.E_min >= self.E_max:
            self.fail(f"E_min = {self.E_min!r} must be smaller than E_max = {self.E_max!r}")


@dataclass(frozen=True)
class GovernorParams(Group):
    """First-order governor/turbine with droop 1/K_g and output limits."""

    SECTION = "governor"
    K_g: float = param(20.0, unit="pu/pu", lo=0, hi=1000, status="inferred",
                       info="governor gain (5 % droop)")
    T_g: float = param(2.0, unit="s", lo=0, lo_open=True, hi=100, status="legible",
                       info="governor time constant")
    P_min: float = param(0.0, unit="pu", lo=-10, hi=10, status="assumed",
                         info="mechanical power floor")
    P_max: float = param(math.inf, unit="pu", lo=0, allow_inf=True, status="assumed",
                         info="mechanical power ceiling (inf: none)")

    def check(self) -> None:
        if self.P_min >= self.P_max:
            self.fail(f"P_min = {self.P_min!r} must be smaller than P_max = {self.P_max!r}")


@dataclass(frozen=True)
class NetworkParams(Group):
    """Machine terminal -> X_t -> bus S -> x_A -> bus M -> x_B -> infinite bus."""

    SECTION = "network"
    X_t: float = param(0.4, unit="pu", lo=0, hi=5, status="calibrated",
                       info="reactance terminal T to fault bus S (sets the uncontrolled CCT)")
    x_A: float = param(0.2, unit="pu", lo=0, lo_open=True, hi=5, status="inferred",
                       info="line section S-M")
    x_B: float = param(0.2, unit="pu", lo=0, lo_open=True, hi=5, status="inferred",
                       info="line section M-infinite bus")
    V_t0: float = param(1.03, unit="pu", lo=0.5, hi=1.5, status="legible",
                        info="pre-fault terminal voltage (AVR reference)")
    V_inf: float = param(1.0, unit="pu", lo=0.5, hi=1.5, status="legible",
                         info="infinite-bus voltage")
    P0: float = param(0.58, unit="pu", lo=0, lo_open=True, hi=50, status="legible",
                      info="pre-fault transfer (machine output; on a network's system base "
                           "it may be several pu: 5.5 into bus 16 of IEEE 39)")
    sssc: str = param("series", unit="-", status="setting", choices=("series", "parallel_A"),
                      info="where the SSSC sits, as the estimator models it: series (the "
                           "whole line x_A + x_B - u) or parallel_A (one of two equal "
                           "circuits making up x_A: the two-area tie 7-8)")
    z_th: float = param(0.0, unit="pu", lo=0, hi=10, status="derived",
                        info="the SMES's scale Z_th,M: the magnitude of the pre-fault "
                             "Thevenin impedance at the device bus without devices (the "
                             "SMES absorbs u_P V_M^2 / Z_th,M), as the plant computes it; "
                             "written into the scenario every node and external controller "
                             "reads; 0: not written; another value than the plant's is "
                             "refused")

    def check(self) -> None:
        x = self.X_t + self.x_A + self.x_B
        s = self.P0 * x / (self.V_t0 * self.V_inf)
        if s >= 1.0:
            self.fail(f"P0 = {self.P0!r} cannot be transferred: P0 (X_t + x_A + x_B) / "
                      f"(V_t0 V_inf) = {s:.3f} >= 1 (no power-flow solution)")


@dataclass(frozen=True)
class FaultParams(Group):
    """A bolted three-phase fault at bus S, self-clearing (the line is not tripped)."""

    SECTION = "fault"
    bus: str = param("S", unit="-", status="setting", choices=("S",),
                     info="faulted bus (only the sending bus S is modelled)")
    t_fault: float = param(0.0, unit="s", lo=0, hi=100, status="setting",
                           info="fault instant, simulated time")
    clear: float = param(0.25, unit="s", lo=0, hi=100, status="setting",
                         info="fault duration t_cl (cleared at t_fault + clear)")
    enabled: bool = param(True, unit="-", status="setting", info="apply the fault at all")


@dataclass(frozen=True)
class SimParams(Group):
    """Numerical settings of a trajectory."""

    SECTION = "sim"
    step: float = param(0.001, unit="s", lo=1e-5, hi=0.01, status="setting",
                        info="RK4 integration step h")
    control_period: float = param(0.001, unit="s", lo=1e-5, hi=1.0, status="setting",
                                  info="measurement/command period Ts (a multiple of h)")
    duration: float = param(5.0, unit="s", lo=0, lo_open=True, hi=3600, status="setting",
                            info="simulated time of `simulate` and of a bus run")

    def check(self) -> None:
        ratio = self.control_period / self.step
        if ratio < 1 - 1e-9 or abs(ratio - round(ratio)) > 1e-9:
            self.fail(f"control_period = {self.control_period!r} must be a whole multiple "
                      f"of step = {self.step!r}")

    @property
    def steps_per_control(self) -> int:
        return int(round(self.control_period / self.step))


@dataclass(frozen=True)
class StudyParams(Group):
    """CCT and loadability study settings (the CCT definition of docs/MODEL.md)."""

    SECTION = "study"
    window: float = param(5.0, unit="s", lo=0.5, hi=100, status="setting",
                          info="CCT window after the fault instant")
    tol: float = param(1e-4, unit="s", lo=1e-7, hi=0.01, status="setting",
                       info="CCT search resolution")
    t_max: float = param(1.0, unit="s", lo=0.01, hi=10, status="setting",
                         info="largest clearing time searched")
    p0_min: float = param(0.40, unit="pu", lo=0.01, hi=5, status="setting",
                          info="loadability sweep start")
    p0_max: float = param(0.80, unit="pu", lo=0.01, hi=5, status="setting",
                          info="loadability sweep end")
    p0_points: int = param(9, unit="-", lo=2, hi=200, status="setting",
                           info="loadability sweep points")
    cct_target: float = param(0.2, unit="s", lo=0.01, hi=5, status="setting",
                              info="CCT that defines the transfer capacity")

    def check(self) -> None:
        if self.p0_min >= self.p0_max:
            self.fail(f"p0_min = {self.p0_min!r} must be smaller than p0_max = {self.p0_max!r}")


@dataclass(frozen=True)
class SmesParams(Group):
    """SMES rating u_P^2 + u_Q^2 <= u_max^2 (docs/MODEL.md) and its fuzzy controller."""

    SECTION = "smes"
    u_max: float = param(0.345, unit="pu", lo=0, hi=2, status="inferred",
                         info="radius of the circular limit on (u_P, u_Q)")
    k_omega: float = param(1.0, unit="rad/s", lo=0, lo_open=True, hi=100, status="legible",
                           info="omega breakpoint k of the N/Z/P sets")
    gamma_deg: float = param(5.0, unit="deg", lo=0, lo_open=True, hi=30, status="assumed",
                             info="half-width of [gamma1, gamma2] around delta_s")
    resolution: int = param(301, unit="-", lo=21, hi=10001, status="setting",
                            info="grid points of the centroid")
    table: str = param("improved", unit="-", status="setting",
                       choices=("improved", "table1", "twoarea"),
                       info="rule table: the paper's Table I, it with the U/Z cell improved, "
                            "or that with u_P turned over for the two-area system's bus 8")
    delay_comp: str = param("off", unit="-", status="setting", choices=("off", "learned"),
                            info="learned: evaluate the law at delta + omega L, L the loop "
                                 "delay learned from the commands in force in each frame "
                                 "(controller_node/delaycomp.py); adds to control.lead")
    small_gain: float = param(1.0, unit="-", lo=0, hi=1, status="setting",
                              info="output scale at the operating point (1: the paper's "
                                   "law everywhere; see small_omega, small_delta_deg)")
    small_filter: float = param(0.0, unit="s", lo=0, hi=1, status="setting",
                                info="low-pass time constant of the output at the operating "
                                     "point (0: none), fading out towards a large swing")
    small_omega: float = param(2.0, unit="rad/s", lo=0, lo_open=True, hi=100,
                               status="setting",
                               info="|omega| from which the full gain is back")
    small_delta_deg: float = param(17.0, unit="deg", lo=0, lo_open=True, hi=180,
                                   status="setting",
                                   info="|delta - delta_s| from which the full gain is back")


@dataclass(frozen=True)
class SsscParams(Group):
    """SSSC rating 0 <= u <= u_max (line reactance x_A + x_B - u) and its fuzzy controller."""

    SECTION = "sssc"
    u_max: float = param(0.22, unit="pu", lo=0, hi=2, status="assumed",
                         info="largest series compensation: 0.22 = 0.55 (x_A + x_B), the middle "
                              "of the paper's 0.4-0.7 range (the appendix's 0.16 is reported too)")
    V_n: float = param(0.42, unit="pu", lo=0, lo_open=True, hi=100, status="assumed",
                       info="energy normalisation: i1 = (V / V_n)^(1/3)")
    resolution: int = param(301, unit="-", lo=21, hi=10001, status="setting",
                            info="grid points of the centroid")


@dataclass(frozen=True)
class PlantParams(Group):
    """Which power system the plant simulates (a registered plant model)."""

    SECTION = "plant"
    model: str = param("smib", unit="-", status="setting",
                       info="plant model: smib = one machine, a long line, the FACTS bus M; "
                            "psse = a PSS/E case, the FACTS devices at the bus it names "
                            "(its own tables: plant.case, plant.event, plant.facts)")


@dataclass(frozen=True)
class _ControlBase(Group):
    """Which devices close the loop, with which law, on which estimator."""

    SECTION = "control"
    devices: str = param("none", unit="-", status="setting",
                         info="devices in the loop: none, all (or both), or names joined by "
                              f"commas ({', '.join(DEVICE_NAMES)})")
    estimator: str = param("phasor", unit="-", status="setting",
                           choices=("ideal", "paper", "phasor"),
                           info="delta/omega reconstruction (ideal = plant truth, comparison only)")
    T_f: float = param(0.005, unit="s", lo=0, hi=1, status="assumed",
                       info="omega derivative filter time constant")
    v_fault: float = param(0.6, unit="pu", lo=0, hi=1.5, status="assumed",
                           info="|V_M| below this blanks the estimate (fault on)")
    max_jump: float = param(0.3, unit="rad", lo=0, lo_open=True, hi=10, status="assumed",
                            info="a larger one-sample change of delta re-seeds the filter")
    predictor: bool = param(True, unit="-", status="setting",
                            info="carry delta/omega through the fault with the swing equation")
    lead: float = param(0.0, unit="s", lo=0, hi=1, status="setting",
                        info="delay compensation: evaluate the law at delta + omega * lead")

    def check(self) -> None:
        parse_devices(self.devices)
        for d in DEVICE_NAMES:
            law = getattr(self, d)
            if not law.strip():
                self.fail(f"{d} = {law!r}: name a law (see `swingloop laws`)")

    @property
    def device_list(self) -> tuple[str, ...]:
        """The devices in the loop, in table order."""
        return parse_devices(self.devices)

    def law(self, device: str) -> str:
        """The law that drives ``device``: a registered name or "package.module:Class"."""
        return str(getattr(self, device))


# one law key per device of the table: [control] smes = "fuzzy", sssc = "fuzzy", ...
ControlParams: type[_ControlBase] = dataclasses.make_dataclass(
    "ControlParams",
    [(d, str, param("fuzzy", unit="-", status="setting",
                    info=f"law driving the {d} (a registered name, see `swingloop laws`, "
                         "package.module:Class, or fmu:PATH.fmu, PATH relative to the "
                         "scenario file)")) for d in DEVICE_NAMES],
    bases=(_ControlBase,), frozen=True, namespace={"__module__": __name__})


@dataclass(frozen=True)
class LinkParams(Group):
    """Controller-to-plant channel (the commands): delay, jitter, loss, trace, outages
    (seeded; each device draws from seed + its offset in the device table; per-device
    tables ``[link.DEVICE]`` override keys). The model and its closed forms:
    swingloop/bus/channel.py
    and docs/CHANNEL.md."""

    SECTION = "link"
    delay: float = param(0.0, unit="s", lo=0, hi=10, status="setting",
                         info="fixed one-way delay tau")
    jitter: float = param(0.0, unit="s", lo=0, hi=10, status="setting",
                          info="scale of the random part J (see jitter_dist)")
    jitter_dist: str = param("uniform", unit="-", status="setting", choices=JITTER_DISTS,
                             info="uniform: +jitter U(0,1); normal: +jitter N(0,1), total "
                                  "clipped at 0; exponential: +jitter Exp(1); gamma: +jitter "
                                  "Gamma(shape); pareto: +jitter Lomax(shape)")
    shape: float = param(2.0, unit="-", lo=0, lo_open=True, hi=1000, status="setting",
                         info="shape of the gamma (k) or pareto (alpha) jitter")
    slot: float = param(0.0, unit="s", lo=0, hi=10, status="setting",
                        info="pseudo-periodic part: a message waits for the next multiple of "
                             "slot (0: none)")
    loss: str = param("bernoulli", unit="-", status="setting", choices=LOSS_MODELS,
                      info="bernoulli (drop), burst (drop and mean burst length), "
                           "gilbert_elliott (ge_p, ge_r, ge_loss_good, ge_loss_bad)")
    drop: float = param(0.0, unit="-", lo=0, hi=1, hi_open=True, status="setting",
                        info="loss probability (bernoulli), or the loss rate (burst)")
    burst: float = param(1.0, unit="frames", lo=1, hi=1e6, status="setting",
                         info="mean number of consecutive losses (loss = burst)")
    ge_p: float = param(0.0, unit="-", lo=0, hi=1, status="setting",
                        info="Gilbert-Elliott: P(Good -> Bad) per message")
    ge_r: float = param(1.0, unit="-", lo=0, hi=1, status="setting",
                        info="Gilbert-Elliott: P(Bad -> Good) per message")
    ge_loss_good: float = param(0.0, unit="-", lo=0, hi=1, status="setting",
                                info="Gilbert-Elliott: loss probability in Good")
    ge_loss_bad: float = param(1.0, unit="-", lo=0, hi=1, status="setting",
                               info="Gilbert-Elliott: loss probability in Bad")
    trace: str = param("", unit="-", status="setting",
                       info="CSV of one-way delays (column delay in s; lost/empty = lost) "
                            "replayed by message; relative to the scenario file")
    trace_loop: bool = param(False, unit="-", status="setting",
                             info="replay the trace from its start when it runs out")
    reorder: bool = param(True, unit="-", status="setting",
                          info="a message may overtake an earlier one (the receiver drops the "
                               "older as stale); false: FIFO, held back instead")
    outages: str = param("", unit="-", status="setting",
                         info="windows START:END (simulated s, comma-separated) in which "
                              "every message is lost")
    seed: int = param(0, unit="-", lo=0, hi=2**63 - 1, status="setting",
                      info="random seed of jitter and loss")

    def check(self) -> None:
        parse_outages(self.outages, f"{self.SECTION}.outages")
        if self.loss == "burst" and self.drop > 0:
            p = self.drop / (self.burst * (1 - self.drop))
            if p > 1:
                self.fail(f"drop = {self.drop!r} with burst = {self.burst!r} needs "
                          f"P(Good -> Bad) = {p:.3g} > 1: lower drop or lengthen the burst")
        if self.loss == "gilbert_elliott" and self.ge_p + self.ge_r == 0:
            self.fail("ge_p = ge_r = 0: the chain never moves; set one of them")
        if self.trace and (self.jitter or self.drop or self.loss != "bernoulli"):
            self.fail(f"trace = {self.trace!r} gives the delays and losses itself: jitter, "
                      "drop and loss must stay at their defaults (delay adds to it)")
        if self.jitter_dist == "pareto" and self.jitter and self.shape <= 1:
            self.fail(f"shape = {self.shape!r}: a pareto jitter needs shape > 1 for a "
                      "finite mean delay")


@dataclass(frozen=True)
class UplinkParams(LinkParams):
    """Plant-to-controller channel (the measurement frames), the same keys as [link];
    default ideal. Per-device tables ``[uplink.DEVICE]`` override keys."""

    SECTION = "uplink"


def reporting_rates(f_nominal: float) -> tuple[int, ...]:
    """The reporting rates (frames/s) IEEE C37.118.1 lists for a system frequency (the
    divisors of it from 10 up, and twice it)."""
    f = int(round(f_nominal))
    return tuple(r for r in range(10, f + 1) if f % r == 0) + (2 * f,)


@dataclass(frozen=True)
class PmuParams(Group):
    """The measurement at bus M as a PMU gives it: noise on each phasor and a quantised
    timestamp (the reporting rate is ``sim.control_period``, see `--rate`)."""

    SECTION = "pmu"
    mag_noise: float = param(0.0, unit="-", lo=0, hi=0.5, status="setting",
                             info="relative magnitude error of each phasor (V_M, I_A, I_B), "
                                  "standard deviation")
    phase_noise: float = param(0.0, unit="rad", lo=0, hi=0.5, status="setting",
                               info="phase error of each phasor, standard deviation (rms "
                                    "TVE ~ sqrt(mag_noise^2 + phase_noise^2))")
    quantum: float = param(0.0, unit="s", lo=0, hi=1, status="setting",
                           info="timestamp resolution: the frame's t is rounded down to a "
                                "multiple (0: exact)")
    seed: int = param(0, unit="-", lo=0, hi=2**63 - 1, status="setting",
                      info="random seed of the measurement noise")

    @property
    def noisy(self) -> bool:
        return self.mag_noise > 0 or self.phase_noise > 0


@dataclass(frozen=True)
class BusParams(Group):
    """Bus runs (lockstep and realtime): clocks, watchdog, policies."""

    SECTION = "bus"
    watchdog: float = param(0.1, unit="s", lo=0.001, hi=60, status="setting",
                            info="realtime: a device whose controller is silent this long "
                                 "(simulated s) is set to zero and reported")
    answer_timeout: float = param(5.0, unit="s", lo=0.05, hi=600, status="setting",
                                  info="lockstep: wall time to wait for a controller's answer")
    resend_after: float = param(0.2, unit="s", lo=0.001, hi=60, status="setting",
                                info="lockstep: re-publish an unanswered measurement after this")
    silent: str = param("abort", unit="-", status="setting", choices=("abort", "zero"),
                        info="lockstep, silent controller: abort the run, or continue with "
                             "that device at zero")
    overrun_threshold: float = param(0.001, unit="s", lo=0, hi=10, status="setting",
                                     info="realtime: a step this late (wall) is an overrun")
    overrun_policy: str = param("continue", unit="-", status="setting",
                                choices=("continue", "abort"),
                                info="realtime: what to do past max_overruns")
    max_overruns: int = param(1000000, unit="-", lo=0, hi=10**9, status="setting",
                              info="realtime: overruns tolerated before overrun_policy applies")
    state_every: int = param(1, unit="steps", lo=1, hi=100000, status="setting",
                             info="publish the true state every N steps")
    startup_timeout: float = param(20.0, unit="s", lo=0.1, hi=600, status="setting",
                                   info="wall time to wait for the expected controllers")
    record_failure: str = param("stop", unit="-", status="setting", choices=("stop", "continue"),
                                info="launch, the recorder cannot write (a full disk): stop the "
                                     "run, or let it go on without a recording")
    max_command_rate: float = param(20000.0, unit="1/s", lo=1, hi=1e7, status="setting",
                                    info="commands per second the plant takes from one "
                                         "command key; beyond it payloads are dropped unread "
                                         "and counted (a flood)")
    max_command_burst: int = param(2000, unit="-", lo=1, hi=10**7, status="setting",
                                   info="commands one key may send at once above that rate "
                                        "(a controller catching up after a stall sends its "
                                        "backlog at once: 2 s of it at 1 kHz)")
    spin: float = param(0.0002, unit="s", lo=0, hi=0.01, status="setting",
                        info="realtime plant: the last part of each wait spent spinning "
                             "instead of sleeping (0: sleep all the way; --rt sets 0, a "
                             "spinning realtime thread uses up the kernel's realtime budget)")
    # realtime settings (swingloop/bus/rt.py); `launch --rt` sets sched = "fifo", mlock, gc =
    # "frozen",
    # spin = 0
    sched: str = param("other", unit="-", status="setting", choices=("other", "fifo", "rr"),
                       info="scheduling class of every node: other (time-sharing), fifo or rr "
                            "(realtime, needs CAP_SYS_NICE or RLIMIT_RTPRIO)")
    priority_plant: int = param(80, unit="-", lo=1, hi=99, status="setting",
                                info="realtime priority of the plant (sched fifo/rr)")
    priority_controller: int = param(70, unit="-", lo=1, hi=99, status="setting",
                                     info="realtime priority of our controllers")
    priority_pmu: int = param(60, unit="-", lo=0, hi=99, status="setting",
                              info="realtime priority of the C37.118 server (launch "
                                   "--c37118; 0: the normal class): below the controllers, "
                                   "whose deadlines come first, above the recorder, since a "
                                   "PDC waits for its frames")
    priority_recorder: int = param(0, unit="-", lo=0, hi=99, status="setting",
                                   info="realtime priority of the recorder and the viewer "
                                        "(0: they stay in the normal class and cannot take "
                                        "the loop's realtime budget)")
    cpus_plant: str = param("", unit="-", status="setting",
                            info="CPUs the plant may run on ('' any, '1', '0,1', '0-3')")
    cpus_controller: str = param("", unit="-", status="setting",
                                 info="CPUs our controllers may run on ('' any)")
    cpus_pmu: str = param("", unit="-", status="setting",
                          info="CPUs the C37.118 server may run on ('' any)")
    cpus_recorder: str = param("", unit="-", status="setting",
                               info="CPUs the recorder and the viewer may run on ('' any)")
    mlock: bool = param(False, unit="-", status="setting",
                        info="lock every node's memory (mlockall): no page faults mid-run")
    gc: str = param("auto", unit="-", status="setting", choices=("auto", "frozen"),
                    info="frozen: gc.freeze after set-up, young collections only at safe "
                         "points (slack before a deadline)")
    mmap_threshold: float = param(32.0, unit="kB", lo=0, hi=32768, status="calibrated",
                                  info="glibc mallopt(M_MMAP_THRESHOLD) in the controllers, the "
                                       "recorder and the C37.118 server: "
                                       "blocks this large get pages of their own, returned "
                                       "when freed (a node's burst of 48-64 kB buffers after a "
                                       "stall otherwise stays in its allocator's arena, 12 MB "
                                       "a 2 s stall; BENCHMARKS.md); 0 leaves glibc's own")
    trust_overrun_rate: float = param(0.005, unit="-", lo=0, hi=1, status="setting",
                                      info="realtime: above this overrun fraction the "
                                           "summary calls the run's timing untrustworthy")
    trust_max_late: float = param(0.01, unit="s", lo=0, hi=60, status="setting",
                                  info="realtime: a step later than this makes the run's "
                                       "timing untrustworthy")
    trust_window: float = param(10.0, unit="s", lo=0.001, hi=86400, status="setting",
                                info="realtime: the run is also judged window by window, "
                                     "this long each (simulated time), so the summary says "
                                     "which part of a long run held")

    def check(self) -> None:
        for tier in ("plant", "controller", "pmu", "recorder"):
            parse_cpus(getattr(self, f"cpus_{tier}"), f"bus.cpus_{tier}")


@dataclass(frozen=True)
class Scenario:
    """Everything a run needs; built by :func:`load_scenario` or with defaults."""

    name: str = "default"
    description: str = ""
    plant: PlantParams = field(default_factory=PlantParams)
    machine: MachineParams = field(default_factory=MachineParams)
    avr: AvrParams = field(default_factory=AvrParams)
    governor: GovernorParams = field(default_factory=GovernorParams)
    network: NetworkParams = field(default_factory=NetworkParams)
    fault: FaultParams = field(default_factory=FaultParams)
    sim: SimParams = field(default_factory=SimParams)
    study: StudyParams = field(default_factory=StudyParams)
    smes: SmesParams = field(default_factory=SmesParams)
    sssc: SsscParams = field(default_factory=SsscParams)
    control: _ControlBase = field(default_factory=ControlParams)
    link: LinkParams = field(default_factory=LinkParams)
    uplink: UplinkParams = field(default_factory=UplinkParams)
    pmu: PmuParams = field(default_factory=PmuParams)
    bus: BusParams = field(default_factory=BusParams)
    # [law.NAME] tables: each law's own parameters, validated by the law's group when the
    # law is built (bus only checks their shape): ((name, ((key, value), ...)), ...)
    law: tuple[tuple[str, tuple[tuple[str, Any], ...]], ...] = ()
    # [link.DEVICE] / [uplink.DEVICE] tables: keys overriding that direction's table for one
    # device: ((section, device, ((key, value), ...)), ...)
    channels: tuple[tuple[str, str, tuple[tuple[str, Any], ...]], ...] = ()
    # [plant.NAME] tables: the chosen plant model's own groups, validated by the model when
    # it is built (plant_node.model.plant_sections lists them): ((name, ((key, value), ...)),)
    plant_tables: tuple[tuple[str, tuple[tuple[str, Any], ...]], ...] = ()

    def __post_init__(self) -> None:
        n = self.network
        if self.sssc.u_max >= n.x_A + n.x_B:
            raise ParameterError(f"[sssc] u_max = {self.sssc.u_max!r} must be smaller than "
                                 f"x_A + x_B = {n.x_A + n.x_B!r}")
        for sec, dev, _ in self.channels:
            if dev not in DEVICE_NAMES:
                raise ParameterError(f"[{sec}.{dev}]: unknown device {dev!r} (devices: "
                                     f"{', '.join(DEVICE_NAMES)})")
            self.channel(dev, "up" if sec == "uplink" else "down")

    def channel(self, device: str, direction: str) -> LinkParams:
        """The channel table of ``device`` in ``direction`` (``up``: measurements to its
        controller, ``down``: its commands to the plant), per-device overrides applied."""
        sec = DIRECTIONS[direction]
        base = getattr(self, sec)
        for s, dev, items in self.channels:
            if s == sec and dev == device:
                try:
                    return type(base).from_mapping({**base.to_dict(), **dict(items)})
                except ParameterError as e:
                    raise ParameterError(f"[{sec}.{device}] {e}") from None
        return base

    def replace(self, **groups: Any) -> Scenario:
        """A copy with whole groups replaced, or single keys as ``section__key=value``
        (a law's key as ``law__NAME__key``)."""
        updates: dict[str, Any] = {}
        per_group: dict[str, dict[str, Any]] = {}
        laws = {n: dict(kv) for n, kv in self.law}
        tables = {n: dict(kv) for n, kv in self.plant_tables}
        for k, v in groups.items():
            if k.startswith("law__"):
                name, sep, key = k[5:].replace(".", "__", 1).partition("__")
                if not sep or not key:
                    raise ParameterError(f"law key {k!r}: expected law.NAME.KEY")
                laws.setdefault(name, {})[key] = v
            elif k.startswith("plant__") and ("." in k[7:] or "__" in k[7:]):
                name, _, key = k[7:].replace(".", "__", 1).partition("__")
                tables.setdefault(name, {})[key] = v
            elif "__" in k:
                sec, key = k.split("__", 1)
                per_group.setdefault(sec, {})[key] = v
            else:
                updates[k] = v
        chans = {(sec, dev): dict(kv) for sec, dev, kv in self.channels}
        for sec in DIRECTIONS.values():
            for key in list(per_group.get(sec, {})):
                dev, sep, name = key.replace(".", "__", 1).partition("__")
                if sep and dev in DEVICE_NAMES:
                    chans.setdefault((sec, dev), {})[name] = per_group[sec].pop(key)
            if not per_group.get(sec, True):
                del per_group[sec]
        if chans:
            updates["channels"] = _channel_tables(chans)
        for sec, kv in per_group.items():
            if sec not in group_types():
                raise ParameterError(f"unknown section {sec!r} in {sec}.{next(iter(kv))} "
                                     f"(known: {', '.join(group_types())}, law)")
            base = updates.get(sec, getattr(self, sec))
            updates[sec] = type(base).from_mapping({**base.to_dict(), **kv})
        if laws:
            updates["law"] = _law_tables(laws, "overrides")
        if tables != {n: dict(kv) for n, kv in self.plant_tables}:
            updates["plant_tables"] = _named_tables(tables)
        return dataclasses.replace(self, **updates)

    def plant_table(self, name: str) -> dict[str, Any]:
        """The ``[plant.NAME]`` table (empty when the scenario has none)."""
        return dict(dict(self.plant_tables).get(name, ()))

    def law_table(self, name: str) -> dict[str, Any]:
        """The ``[law.NAME]`` table (empty when the scenario has none)."""
        return dict(dict(self.law).get(name, ()))

    def to_dict(self) -> dict[str, Any]:
        out: dict[str, Any] = {"name": self.name, "description": self.description}
        for sec, _ in group_types().items():
            out[sec] = getattr(self, sec).to_dict()
        if self.law:
            out["law"] = {n: dict(kv) for n, kv in self.law}
        for sec, dev, kv in self.channels:
            out[sec][dev] = dict(kv)
        for name, kv in self.plant_tables:
            out["plant"][name] = dict(kv)
        return out


def _channel_tables(chans: dict[tuple[str, str], dict[str, Any]]
                    ) -> tuple[tuple[str, str, tuple[tuple[str, Any], ...]], ...]:
    return tuple((sec, dev, tuple(sorted(kv.items()))) for (sec, dev), kv in sorted(chans.items()))


def _split_channel_tables(sec: str, table: Any, source: str, base_dir: Path | None
                          ) -> tuple[dict[str, Any], dict[tuple[str, str], dict[str, Any]]]:
    """A [link]/[uplink] table -> (its own keys, {(sec, device): overrides}); relative
    trace paths resolved against the scenario file's directory."""
    if not isinstance(table, dict):
        return table, {}
    own, subs = {}, {}
    for k, v in table.items():
        if isinstance(v, dict):
            if k not in DEVICE_NAMES:
                raise ScenarioError(f"{source}: [{sec}.{k}]: unknown device {k!r} (devices: "
                                    f"{', '.join(DEVICE_NAMES)})")
            subs[(sec, k)] = dict(v)
        else:
            own[k] = v
    for kv in (own, *subs.values()):
        tr = kv.get("trace")
        if isinstance(tr, str) and tr and base_dir is not None and not Path(tr).is_absolute():
            kv["trace"] = str((base_dir / tr).resolve())
    return own, subs


def _named_tables(tables: dict[str, dict[str, Any]]
                  ) -> tuple[tuple[str, tuple[tuple[str, Any], ...]], ...]:
    return tuple((n, tuple(sorted(kv.items()))) for n, kv in sorted(tables.items()))


def _law_tables(data: Any, source: str) -> tuple[tuple[str, tuple[tuple[str, Any], ...]], ...]:
    """Validate the shape of ``[law.NAME]`` tables (the law's group checks the values)."""
    if not isinstance(data, dict):
        raise ScenarioError(f"{source}: law must be tables [law.NAME], got {data!r}")
    out = []
    for name, table in sorted(data.items()):
        if not isinstance(table, dict):
            raise ScenarioError(f"{source}: law.{name} must be a table, got {table!r}")
        for k, v in table.items():
            if not isinstance(v, (bool, int, float, str)):
                raise ScenarioError(f"{source}: law.{name}.{k} = {v!r} must be a number, "
                                    "a string or a boolean")
        out.append((name, tuple(sorted(table.items()))))
    return tuple(out)


def group_types() -> dict[str, type[Group]]:
    """Section name -> group class, in declaration order."""
    out = {}
    for f in dataclasses.fields(Scenario):
        if f.name in ("name", "description", "law", "channels", "plant_tables"):
            continue
        cls = f.default_factory  # type: ignore[misc]
        out[f.name] = cls
    return out


# the [plant.NAME] keys that name files (a plant read from case files), resolved against
# the scenario's folder when the scenario is loaded
CASE_FILE_KEYS = {"case": ("raw", "dyr")}


def _case_paths(name: str, table: dict[str, Any], base_dir: Path) -> dict[str, Any]:
    out = dict(table)
    for key in CASE_FILE_KEYS.get(name, ()):
        v = out.get(key)
        if isinstance(v, str) and v and not Path(v).is_absolute():
            out[key] = str((base_dir / v).resolve())
    return out


def fmu_path(value: Any, base_dir: Path) -> Any:
    """A ``control.DEVICE = "fmu:PATH"`` with PATH made absolute against ``base_dir`` (the
    scenario's folder; the working directory for --law and --set); other values as they
    are."""
    if isinstance(value, str) and value.startswith("fmu:") and not Path(value[4:]).is_absolute():
        return "fmu:" + str((base_dir / value[4:]).resolve())
    return value


def scenario_from_dict(data: dict[str, Any], *, source: str = "<dict>",
                       base_dir: Path | None = None) -> Scenario:
    """Validate a parsed TOML document into a Scenario (relative paths against
    ``base_dir``)."""
    groups = group_types()
    kwargs: dict[str, Any] = {}
    chans: dict[tuple[str, str], dict[str, Any]] = {}
    for key, value in data.items():
        if key in DIRECTIONS.values():
            value, subs = _split_channel_tables(key, value, source, base_dir)
            chans.update(subs)
        if key == "plant" and isinstance(value, dict):
            tables = {k: v for k, v in value.items() if isinstance(v, dict)}
            if base_dir is not None:
                tables = {k: _case_paths(k, v, base_dir) for k, v in tables.items()}
            value = {k: v for k, v in value.items() if k not in tables}
            kwargs["plant_tables"] = _named_tables(tables)
        if key in ("name", "description"):
            if not isinstance(value, str):
                raise ScenarioError(f"{source}: {key} = {value!r} must be a string")
            kwargs[key] = value
        elif key == "law":
            kwargs[key] = _law_tables(value, source)
        elif key in groups:
            if key == "control" and base_dir is not None and isinstance(value, dict):
                value = {k: fmu_path(v, base_dir) for k, v in value.items()}
            kwargs[key] = groups[key].from_mapping(value)
        else:
            raise ScenarioError(f"{source}: unknown section or key {key!r} (known: name, "
                                f"description, {', '.join(groups)}, law.NAME)")
    if chans:
        kwargs["channels"] = _channel_tables(chans)
    try:
        return Scenario(**kwargs)
    except ParameterError as e:
        raise ScenarioError(f"{source}: {e}") from None


def load_scenario(path: str | Path) -> Scenario:
    """Load and validate a scenario TOML file; errors name the file, key and value."""
    p = Path(path)
    try:
        text = p.read_text(encoding="utf-8")
    except OSError as e:
        raise ScenarioError(f"cannot read scenario {p}: {e.strerror}") from None
    try:
        data = tomllib.loads(text)
    except tomllib.TOMLDecodeError as e:
        raise ScenarioError(f"{p}: not valid TOML: {e}") from None
    data.setdefault("name", p.stem)
    try:
        return scenario_from_dict(data, source=str(p), base_dir=p.parent)
    except ScenarioError:
        raise
    except ParameterError as e:
        raise ScenarioError(f"{p}: {e}") from None


def parse_value(text: str) -> Any:
    """A --set value as TOML (numbers, true/false, "strings", inf); bare words as strings."""
    try:
        return tomllib.loads(f"v = {text}")["v"]
    except tomllib.TOMLDecodeError:
        return text


def apply_sets(scn: Scenario, items: list[str] | None) -> Scenario:
    """The scenario with ``--set SECTION.KEY=VALUE`` overrides (``law.NAME.KEY`` too);
    errors name the item."""
    overrides: dict[str, Any] = {}
    for item in items or []:
        key, sep, value = item.partition("=")
        sec, dot, name = key.strip().partition(".")
        if not sep or not dot or not name:
            raise ParameterError(f"--set {item!r}: expected SECTION.KEY=VALUE")
        if sec != "law" and sec not in group_types():
            raise ParameterError(f"--set {item!r}: unknown section {sec!r} (known: "
                                 f"{', '.join(group_types())}, law)")
        v = parse_value(value)
        overrides[f"{sec}__{name}"] = fmu_path(v, Path.cwd()) if sec == "control" else v
    return scn.replace(**overrides) if overrides else scn


def _toml_value(v: Any) -> str:
    if isinstance(v, bool):
        return "true" if v else "false"
    if isinstance(v, float):
        if math.isinf(v):
            return "inf" if v > 0 else "-inf"
        return repr(v)
    if isinstance(v, int):
        return str(v)
    return '"' + str(v).replace("\\", "\\\\").replace('"', '\\"') + '"'


def to_toml(scn: Scenario) -> str:
    """The complete scenario as TOML (every key written): what a bus run's nodes load."""
    d = scn.to_dict()
    lines = [f"name = {_toml_value(d.pop('name'))}",
             f"description = {_toml_value(d.pop('description'))}"]
    laws = d.pop("law", {})
    for sec, kv in d.items():
        lines.append(f"\n[{sec}]")
        lines += [f"{k} = {_toml_value(v)}" for k, v in kv.items() if not isinstance(v, dict)]
        for sub, skv in kv.items():
            if isinstance(skv, dict):
                lines.append(f"\n[{sec}.{sub}]")
                lines += [f"{k} = {_toml_value(v)}" for k, v in skv.items()]
    for name, kv in laws.items():
        lines.append(f"\n[law.{name}]")
        lines += [f"{k} = {_toml_value(v)}" for k, v in kv.items()]
    return "\n".join(lines) + "\n"
