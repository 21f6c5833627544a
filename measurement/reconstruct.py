"""Rebuilding the line power angle delta and its rate omega from the local frame at bus M.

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
"""

from __future__ import annotations

import cmath
import math
from typing import Any, NamedTuple

import numpy as np

from measurement.local import LocalFrame

ESTIMATORS = ("ideal", "paper", "phasor")


class LineModel(NamedTuple):
    """What a controller at M knows of the line (per unit reactances)."""

    X_A: float  # E' to bus M: x'd + X_t + x_A
    X_B: float  # bus M to the infinite bus: x_B
    x_A: float  # line section S-M (the part the SSSC compensates on side A)
    x_line: float  # x_A + x_B
    sssc: str = "series"  # where the SSSC sits: a key of SSSC_PLACEMENTS


def _series(line: LineModel, u: Any) -> tuple[Any, Any]:
    """The SSSC in series with the whole line: x_A + x_B - u, shared in proportion."""
    scale = 1.0 - u / line.x_line
    return line.X_A - line.x_A * (1.0 - scale), line.X_B * scale


def _parallel_a(line: LineModel, u: Any) -> tuple[Any, Any]:
    """The SSSC in one of two equal circuits that make up x_A (the two-area tie 7-8)."""
    x_c = 2.0 * line.x_A
    return line.X_A - line.x_A + x_c * (x_c - u) / (2.0 * x_c - u), line.X_B


# (X_A, X_B) the estimator uses under SSSC compensation u (floats or arrays alike)
SSSC_PLACEMENTS = {"series": _series, "parallel_A": _parallel_a}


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


def _reactances(line: LineModel, u_sssc: Any) -> tuple[Any, Any]:
    return SSSC_PLACEMENTS[line.sssc](line, u_sssc)  # type: ignore[no-any-return]


def delta_phasor(f: LocalFrame, line: LineModel, u_sssc: float = 0.0) -> tuple[float, float]:
    """Per-side phasor reconstruction: (delta in (-pi, pi] rad, |E_A| pu)."""
    v = f.V_M
    i_a = complex(f.P_A, -f.Q_A) / v
    i_b = -complex(f.P_B, -f.Q_B) / v
    xa, xb = _reactances(line, u_sssc)
    e_a = complex(v - xa * i_a.imag, xa * i_a.real)
    return cmath.phase(e_a / complex(v + xb * i_b.imag, -xb * i_b.real)), abs(e_a)


def delta_paper(f: LocalFrame, line: LineModel, u_sssc: float = 0.0) -> tuple[float, float]:
    """The paper's q1/q2 reconstruction: (delta rad, |E_A| pu)."""
    v = f.V_M
    q1 = (f.P_A - f.P_B) / (2.0 * v)
    q2 = 0.5 * (f.I_A * f.I_A + f.I_B * f.I_B)
    iq = math.sqrt(max(q2 - q1 * q1, 0.0))
    if f.Q_A - f.Q_B > 0.0:  # reactive power flowing into M from A: I lags V_M
        iq = -iq
    xa, xb = _reactances(line, u_sssc)
    i = complex(q1, iq)
    e_a = v + 1j * xa * i
    return cmath.phase(e_a / (v - 1j * xb * i)), abs(e_a)


class TrackerConfig(NamedTuple):
    T_f: float = 0.005  # derivative filter time constant, s
    v_fault: float = 0.6  # |V_M| below this: fault on, estimate blanked, pu
    max_jump: float = 0.3  # a larger change of delta in one sample re-seeds, rad
    M: float = 0.0  # inertia 2H/omega_s (pu s^2/rad); > 0 enables the fault-on predictor
    P_m: float = 0.0  # mechanical power the predictor assumes (the pre-fault P_A), pu
    E_s: float = 0.0  # pre-fault |E'|, pu; > 0 enables the plausibility check below
    e_ratio: float = 1.6  # |E_A| beyond e_ratio E_s cannot be the machine: fault on


class TrackerState(NamedTuple):
    delta: float  # last estimate (unwrapped), rad
    omega: float  # filtered d(delta)/dt, rad/s
    good: int  # consecutive good samples since the last (re)seed
    blanked: int  # samples blanked so far (counter)
    predicting: bool = False  # True while the fault-on predictor carries the estimate

    @property
    def valid(self) -> bool:
        return self.good >= 2 or self.predicting


INITIAL_TRACKER = TrackerState(math.nan, 0.0, 0, 0)


def seeded_tracker(delta_s: float) -> TrackerState:
    """A tracker that has been following the pre-fault steady state (delta_s, omega = 0)."""
    return TrackerState(delta_s, 0.0, 2, 0)


def _wrap(a: float) -> float:
    return (a + math.pi) % (2.0 * math.pi) - math.pi


def track(s: TrackerState, raw: float | None, dt: float, cfg: TrackerConfig,
          p_e: float = 0.0) -> TrackerState:
    """One sample of the blanked, re-seeded derivative filter. ``raw`` None means blanked.

    While blanked, and when ``cfg.M > 0`` and the tracker had a good estimate, the swing
    equation ``M d(omega)/dt = P_m - P_e`` (P_e the measured P_A) carries delta and omega
    through the fault; the first good sample afterwards re-anchors delta and keeps omega.
    """
    if raw is None:
        if cfg.M > 0.0 and (s.good >= 2 or s.predicting):
            omega = s.omega + dt * (cfg.P_m - p_e) / cfg.M
            return TrackerState(s.delta + dt * omega, omega, 0, s.blanked + 1, True)
        return TrackerState(s.delta, s.omega, 0, s.blanked + 1)
    if math.isnan(s.delta):
        return TrackerState(raw, s.omega, 1, s.blanked)
    d = s.delta + _wrap(raw - s.delta)
    if s.predicting:
        if abs(d - s.delta) > cfg.max_jump:
            return TrackerState(d, s.omega, 1, s.blanked)
        return TrackerState(d, s.omega, 2, s.blanked)
    if s.good == 0 or abs(d - s.delta) > cfg.max_jump:
        return TrackerState(d, s.omega, 1, s.blanked)
    rate = (d - s.delta) / dt
    if s.good == 1:  # re-seed the rate from the first two good samples
        return TrackerState(d, rate, 2, s.blanked)
    a = dt / (cfg.T_f + dt)
    return TrackerState(d, s.omega + a * (rate - s.omega), s.good + 1, s.blanked)


def estimate(kind: str, s: TrackerState, f: LocalFrame, dt: float, line: LineModel,
             cfg: TrackerConfig, u_sssc: float = 0.0) -> TrackerState:
    """Advance the estimator by one frame (``paper`` or ``phasor``)."""
    if not (f.V_M >= cfg.v_fault):  # also catches NaN
        return track(s, None, dt, cfg, f.P_A)
    fn = delta_phasor if kind == "phasor" else delta_paper
    delta, e_a = fn(f, line, u_sssc)
    if cfg.E_s > 0.0 and e_a > cfg.e_ratio * cfg.E_s:
        # A bolted fault at S makes M see -j x_A behind section A: the reconstructed E_A is
        # then about (1 - X_A/x_A) V_M, several times |E'|; the frame is not the machine's.
        return track(s, None, dt, cfg, f.P_A)
    return track(s, delta, dt, cfg, f.P_A)


# -- many lanes at once (the batched engine, ``swingloop.lanes``) ---------------------------
#
# The same arithmetic on numpy arrays, one element per lane; each branch of :func:`track`
# becomes a mask. Complex division is written out as CPython does it (Smith's method), so a
# lane follows the scalar estimator to the last bit wherever numpy's elementary functions
# are the C library's (tests/test_lanes.py compares them).


class Trackers(NamedTuple):
    """:class:`TrackerState` over lanes (arrays of shape (n,))."""

    delta: Any
    omega: Any
    good: Any  # int
    blanked: Any  # int
    predicting: Any  # bool

    @property
    def valid(self) -> Any:
        return (self.good >= 2) | self.predicting


def seeded_trackers(delta_s: float, n: int) -> Trackers:
    """:func:`seeded_tracker` for n lanes."""
    return Trackers(np.full(n, delta_s), np.zeros(n), np.full(n, 2, dtype=np.int64),
                    np.zeros(n, dtype=np.int64), np.zeros(n, dtype=bool))


def _quot(a_re: Any, a_im: Any, b_re: Any, b_im: Any) -> tuple[Any, Any]:
    """a / b for complex numbers given by parts, as CPython divides (Smith's method)."""
    real_big = np.abs(b_re) >= np.abs(b_im)
    with np.errstate(divide="ignore", invalid="ignore"):
        r1 = b_im / b_re
        d1 = b_re + b_im * r1
        r2 = b_re / b_im
        d2 = b_re * r2 + b_im
        re = np.where(real_big, (a_re + a_im * r1) / d1, (a_re * r2 + a_im) / d2)
        im = np.where(real_big, (a_im - a_re * r1) / d1, (a_im * r2 - a_re) / d2)
    return re, im


def delta_phasor_many(f: LocalFrame, line: LineModel, u_sssc: Any) -> tuple[Any, Any]:
    """:func:`delta_phasor` over lanes: (delta rad, |E_A| pu)."""
    v = f.V_M
    with np.errstate(divide="ignore", invalid="ignore"):
        ia_re, ia_im = f.P_A / v, -f.Q_A / v
        ib_re, ib_im = -f.P_B / v, f.Q_B / v
    xa, xb = _reactances(line, u_sssc)
    ea_re, ea_im = v - xa * ia_im, xa * ia_re
    q_re, q_im = _quot(ea_re, ea_im, v + xb * ib_im, -xb * ib_re)
    return np.arctan2(q_im, q_re), np.hypot(ea_re, ea_im)


def delta_paper_many(f: LocalFrame, line: LineModel, u_sssc: Any) -> tuple[Any, Any]:
    """:func:`delta_paper` over lanes: (delta rad, |E_A| pu)."""
    v = f.V_M
    with np.errstate(divide="ignore", invalid="ignore"):
        q1 = (f.P_A - f.P_B) / (2.0 * v)
    q2 = 0.5 * (f.I_A * f.I_A + f.I_B * f.I_B)
    iq = np.sqrt(np.maximum(q2 - q1 * q1, 0.0))
    iq = np.where(f.Q_A - f.Q_B > 0.0, -iq, iq)
    xa, xb = _reactances(line, u_sssc)
    ea_re, ea_im = v + (0.0 * q1 - xa * iq), 0.0 + xa * q1
    q_re, q_im = _quot(ea_re, ea_im, v - (0.0 * q1 - xb * iq), 0.0 - xb * q1)
    return np.arctan2(q_im, q_re), np.hypot(ea_re, ea_im)


def track_many(s: Trackers, raw: Any, blank: Any, dt: Any, cfg: TrackerConfig,
               p_e: Any) -> Trackers:
    """:func:`track` over lanes; ``blank`` marks the lanes whose sample is blanked."""
    with np.errstate(invalid="ignore", divide="ignore"):
        pred = blank & (cfg.M > 0.0) & ((s.good >= 2) | s.predicting)
        om_p = s.omega + dt * (cfg.P_m - p_e) / cfg.M if cfg.M > 0.0 else s.omega
        first = np.isnan(s.delta)
        d = s.delta + ((raw - s.delta + math.pi) % (2.0 * math.pi) - math.pi)
        jump = np.abs(d - s.delta) > cfg.max_jump
        rate = (d - s.delta) / dt
        a = dt / (cfg.T_f + dt)
        om_f = s.omega + a * (rate - s.omega)
    seed = ~first & ~s.predicting & ((s.good == 0) | jump)
    reseed = ~first & ~s.predicting & ~seed & (s.good == 1)
    follow = ~first & ~s.predicting & ~seed & ~reseed
    delta = np.where(first, raw, d)
    omega = np.where(reseed, rate, np.where(follow, om_f, s.omega))
    good = np.where(first | seed | (s.predicting & jump), 1,
                    np.where(follow, s.good + 1, 2))
    delta = np.where(blank, np.where(pred, s.delta + dt * om_p, s.delta), delta)
    omega = np.where(blank, np.where(pred, om_p, s.omega), omega)
    good = np.where(blank, 0, good)
    blanked = np.where(blank, s.blanked + 1, s.blanked)
    return Trackers(delta, omega, good, blanked, pred)


def estimate_many(kind: str, s: Trackers, f: LocalFrame, dt: Any, line: LineModel,
                  cfg: TrackerConfig, u_sssc: Any) -> Trackers:
    """:func:`estimate` over lanes (``paper`` or ``phasor``)."""
    fn = delta_phasor_many if kind == "phasor" else delta_paper_many
    with np.errstate(invalid="ignore", divide="ignore"):
        delta, e_a = fn(f, line, u_sssc)
        blank = ~(f.V_M >= cfg.v_fault)
        if cfg.E_s > 0.0:
            blank |= e_a > cfg.e_ratio * cfg.E_s
    return track_many(s, delta, blank, dt, cfg, f.P_A)
