"""Rebuilding the line power angle delta and its rate omega from the local frame at bus M
(compiled: numba; the Python functions at the end are thin wrappers for people and tests).

Estimators (docs/MODEL.md), all pure functions of the frame and a small state:

- ``phasor``: per-side phasors. With V_M as the real axis, each section's current follows
  from its P and Q (``I_A = (P_A - j Q_A)/|V_M|``); then ``E_A = V_M + j X_A I_A``,
  ``E_B = V_M - j X_B I_B`` and ``delta = angle(E_A) - angle(E_B)``. Exact for this network
  whatever the SMES does.
- ``paper``: the paper's averaged signals ``q1 = (P_A - P_B)/(2|V_M|)`` (active current) and
  ``q2 = (|I_A|^2 + |I_B|^2)/2`` (current magnitude squared); the reactive current's size is
  ``sqrt(q2 - q1^2)`` and its sign comes from Q. One average current for both sections: it
  ignores the SMES's own current, which is not small here.
- ``ideal``: the plant's truth (line angle of E', rotor speed); for comparison only.

omega is a filtered derivative of delta (first order, time constant ``T_f``), blanked while
the fault is on (``|V_M| < v_fault``, or a reconstructed |E_A| far above the machine's
|E'|: the frame then describes the fault, not the machine) or across an implausible jump,
and re-seeded from the first two good samples afterwards. Optionally (``M > 0``) a fault-on
predictor integrates the swing equation with the measured P_A while the measurement is
blanked, so the controller acts from the first sample after clearing.

Arrays: the estimator setup ``es`` (index names ``E_*``: kind, the line, the tracker's
settings, the lead and the pre-fault angle) and the tracker state ``ts`` (``T_*``: delta,
omega, good samples, blanked samples, predicting).
"""

from __future__ import annotations

import cmath
import math
from typing import Any, NamedTuple

import numpy as np

from swingloop.bus.jit import njit

ESTIMATORS = ("ideal", "paper", "phasor")  # kind codes 0, 1, 2
IDEAL, PAPER, PHASOR = 0, 1, 2
SSSC_PLACEMENTS = ("series", "parallel_A")  # codes 0, 1: where the SSSC sits (docstrings
# of series / parallel_a below)
(E_KIND, E_XA, E_XB, E_XSEC, E_XLINE, E_PLACE, E_TF, E_VFAULT, E_MAXJUMP, E_M, E_PM, E_ES,
 E_ERATIO, E_LEAD, E_DS) = range(15)
N_ES = 15
T_DELTA, T_OMEGA, T_GOOD, T_BLANKED, T_PRED = range(5)
N_TS = 5


class LineModel(NamedTuple):
    """What a controller at M knows of the line (per unit reactances)."""

    X_A: float  # E' to bus M: x'd + X_t + x_A
    X_B: float  # bus M to the infinite bus: x_B
    x_A: float  # line section S-M (the part the SSSC compensates on side A)
    x_line: float  # x_A + x_B
    sssc: str = "series"  # where the SSSC sits: one of SSSC_PLACEMENTS


class SteadyState(NamedTuple):
    delta_s: float  # pre-fault line angle angle(E') - angle(V_inf), rad
    E: float  # |E'|, pu


def line_model(*, xd_prime: float, X_t: float, x_A: float, x_B: float,
               sssc: str = "series") -> LineModel:
    return LineModel(xd_prime + X_t + x_A, x_B, x_A, x_A + x_B, sssc)


def steady_state(*, P0: float, V_t0: float, V_inf: float, xd_prime: float, X_t: float,
                 x_A: float, x_B: float) -> SteadyState:
    """Pre-fault line angle and |E'| from the power flow (E' = V_t + j x'd I)."""
    x = X_t + x_A + x_B
    theta = math.asin(P0 * x / (V_t0 * V_inf))
    v_t = V_t0 * cmath.exp(1j * theta)
    i = (v_t - V_inf) / (1j * x)
    e = v_t + 1j * xd_prime * i
    return SteadyState(cmath.phase(e), abs(e))


class TrackerConfig(NamedTuple):
    T_f: float = 0.005  # derivative filter time constant, s
    v_fault: float = 0.6  # |V_M| below this: fault on, estimate blanked, pu
    max_jump: float = 0.3  # a larger change of delta in one sample re-seeds, rad
    M: float = 0.0  # inertia 2H/omega_s (pu s^2/rad); > 0 enables the fault-on predictor
    P_m: float = 0.0  # mechanical power the predictor assumes (the pre-fault P_A), pu
    E_s: float = 0.0  # pre-fault |E'|, pu; > 0 enables the plausibility check below
    e_ratio: float = 1.6  # |E_A| beyond e_ratio E_s cannot be the machine: fault on


def setup_array(kind: str, line: LineModel, cfg: TrackerConfig, lead: float = 0.0,
                delta_s: float = 0.0) -> np.ndarray:
    """The ``es`` array of an estimator."""
    return np.array([ESTIMATORS.index(kind), line.X_A, line.X_B, line.x_A, line.x_line,
                     SSSC_PLACEMENTS.index(line.sssc), cfg.T_f, cfg.v_fault, cfg.max_jump,
                     cfg.M, cfg.P_m, cfg.E_s, cfg.e_ratio, lead, delta_s], dtype=float)


@njit
def reactances(es: np.ndarray, u: float) -> tuple[float, float]:
    """(X_A, X_B) the estimator uses under SSSC compensation u. ``series``: the SSSC in
    series with the whole line, x_A + x_B - u shared in proportion; ``parallel_A``: in one
    of two equal circuits that make up x_A (the two-area tie 7-8)."""
    if es[E_PLACE] == 0.0:
        scale = 1.0 - u / es[E_XLINE]
        return es[E_XA] - es[E_XSEC] * (1.0 - scale), es[E_XB] * scale
    x_c = 2.0 * es[E_XSEC]
    return es[E_XA] - es[E_XSEC] + x_c * (x_c - u) / (2.0 * x_c - u), es[E_XB]


@njit
def delta_phasor_k(P_A: float, P_B: float, Q_A: float, Q_B: float, V_M: float, xa: float,
                   xb: float) -> tuple[float, float]:
    """Per-side phasor reconstruction: (delta in (-pi, pi] rad, |E_A| pu)."""
    v = V_M
    i_a = complex(P_A, -Q_A) / v
    i_b = -complex(P_B, -Q_B) / v
    e_a = complex(v - xa * i_a.imag, xa * i_a.real)
    return cmath.phase(e_a / complex(v + xb * i_b.imag, -xb * i_b.real)), abs(e_a)


@njit
def delta_paper_k(P_A: float, P_B: float, Q_A: float, Q_B: float, I_A: float, I_B: float,
                  V_M: float, xa: float, xb: float) -> tuple[float, float]:
    """The paper's q1/q2 reconstruction: (delta rad, |E_A| pu)."""
    v = V_M
    q1 = (P_A - P_B) / (2.0 * v)
    q2 = 0.5 * (I_A * I_A + I_B * I_B)
    iq = math.sqrt(max(q2 - q1 * q1, 0.0))
    if Q_A - Q_B > 0.0:  # reactive power flowing into M from A: I lags V_M
        iq = -iq
    i = complex(q1, iq)
    e_a = v + 1j * xa * i
    return cmath.phase(e_a / (v - 1j * xb * i)), abs(e_a)


@njit
def _wrap(a: float) -> float:
    return (a + math.pi) % (2.0 * math.pi) - math.pi


@njit
def track_k(ts: np.ndarray, raw: float, blank: bool, dt: float, es: np.ndarray,
            p_e: float) -> None:
    """One sample of the blanked, re-seeded derivative filter, in place on ``ts``.

    While blanked, and when ``M > 0`` and the tracker had a good estimate, the swing
    equation ``M d(omega)/dt = P_m - P_e`` (P_e the measured P_A) carries delta and omega
    through the fault; the first good sample afterwards re-anchors delta and keeps omega.
    """
    delta, omega, good = ts[T_DELTA], ts[T_OMEGA], ts[T_GOOD]
    if blank:
        if es[E_M] > 0.0 and (good >= 2.0 or ts[T_PRED] != 0.0):
            omega = omega + dt * (es[E_PM] - p_e) / es[E_M]
            ts[T_DELTA], ts[T_OMEGA], ts[T_PRED] = delta + dt * omega, omega, 1.0
        else:
            ts[T_PRED] = 0.0
        ts[T_GOOD] = 0.0
        ts[T_BLANKED] += 1.0
        return
    predicting = ts[T_PRED] != 0.0
    ts[T_PRED] = 0.0
    if math.isnan(delta):
        ts[T_DELTA], ts[T_GOOD] = raw, 1.0
        return
    d = delta + _wrap(raw - delta)
    ts[T_DELTA] = d
    if predicting:
        ts[T_GOOD] = 1.0 if abs(d - delta) > es[E_MAXJUMP] else 2.0
        return
    if good == 0.0 or abs(d - delta) > es[E_MAXJUMP]:
        ts[T_GOOD] = 1.0
        return
    rate = (d - delta) / dt
    if good == 1.0:  # re-seed the rate from the first two good samples
        ts[T_OMEGA], ts[T_GOOD] = rate, 2.0
        return
    a = dt / (es[E_TF] + dt)
    ts[T_OMEGA], ts[T_GOOD] = omega + a * (rate - omega), good + 1.0


@njit
def valid_k(ts: np.ndarray) -> bool:
    return ts[T_GOOD] >= 2.0 or ts[T_PRED] != 0.0


@njit
def estimate_k(es: np.ndarray, ts: np.ndarray, P_A: float, P_B: float, Q_A: float,
               Q_B: float, I_A: float, I_B: float, V_M: float, u_sssc: float, dt: float
               ) -> None:
    """Advance a ``paper`` or ``phasor`` estimator by one frame, in place on ``ts``."""
    if not (V_M >= es[E_VFAULT]):  # also catches NaN
        track_k(ts, 0.0, True, dt, es, P_A)
        return
    xa, xb = reactances(es, u_sssc)
    if es[E_KIND] == PHASOR:
        delta, e_a = delta_phasor_k(P_A, P_B, Q_A, Q_B, V_M, xa, xb)
    else:
        delta, e_a = delta_paper_k(P_A, P_B, Q_A, Q_B, I_A, I_B, V_M, xa, xb)
    # A bolted fault at S makes M see -j x_A behind section A: the reconstructed E_A is
    # then about (1 - X_A/x_A) V_M, several times |E'|; the frame is not the machine's.
    track_k(ts, delta, es[E_ES] > 0.0 and e_a > es[E_ERATIO] * es[E_ES], dt, es, P_A)


# -- thin wrappers on Python values (tests, notebooks, the estimator library) -------------


class TrackerState(NamedTuple):
    delta: float  # last estimate (unwrapped), rad
    omega: float  # filtered d(delta)/dt, rad/s
    good: int  # consecutive good samples since the last (re)seed
    blanked: int  # samples blanked so far (counter)
    predicting: bool = False  # True while the fault-on predictor carries the estimate

    @property
    def valid(self) -> bool:
        return self.good >= 2 or self.predicting

    def array(self) -> np.ndarray:
        return np.array([self.delta, self.omega, self.good, self.blanked,
                         1.0 if self.predicting else 0.0])

    @staticmethod
    def of(ts: np.ndarray) -> TrackerState:
        d, w, g, b, p = ts.tolist()
        return TrackerState(d, w, int(g), int(b), p != 0.0)


INITIAL_TRACKER = TrackerState(math.nan, 0.0, 0, 0)


def seeded_tracker(delta_s: float) -> TrackerState:
    """A tracker that has been following the pre-fault steady state (delta_s, omega = 0)."""
    return TrackerState(delta_s, 0.0, 2, 0)


def track(s: TrackerState, raw: float | None, dt: float, cfg: TrackerConfig,
          p_e: float = 0.0) -> TrackerState:
    """:func:`track_k` on a TrackerState (``raw`` None: blanked)."""
    ts = s.array()
    line = LineModel(1.0, 1.0, 0.5, 1.0)
    track_k(ts, 0.0 if raw is None else raw, raw is None, dt,
            setup_array("phasor", line, cfg), p_e)
    return TrackerState.of(ts)


def delta_phasor(f: Any, line: LineModel, u_sssc: float = 0.0) -> tuple[float, float]:
    """:func:`delta_phasor_k` on a frame (anything with P_A ... V_M): (delta rad, |E_A|)."""
    xa, xb = reactances(setup_array("phasor", line, TrackerConfig()), u_sssc)
    return delta_phasor_k(f.P_A, f.P_B, f.Q_A, f.Q_B, f.V_M, xa, xb)


def delta_paper(f: Any, line: LineModel, u_sssc: float = 0.0) -> tuple[float, float]:
    """:func:`delta_paper_k` on a frame: (delta rad, |E_A|)."""
    xa, xb = reactances(setup_array("paper", line, TrackerConfig()), u_sssc)
    return delta_paper_k(f.P_A, f.P_B, f.Q_A, f.Q_B, f.I_A, f.I_B, f.V_M, xa, xb)
