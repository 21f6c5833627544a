"""Learning the loop delay from the bus, and a small-signal gain schedule (compiled: the
fuzzy SMES law's ``delay_comp = "learned"`` and ``small_*`` options, ``smes_compensated``).

The loop delay. Every frame carries the commands in force when it was taken (its status
fields). A controller that remembers what it sent, and when (the timestamp of the frame each
command answered), sees its own command ``j`` appear in frame ``k``: the round trip then lies
in ``(t_k - t_j - Ts, t_k - t_j]`` (``Ts`` the reporting period: the plant applies a command
at a step boundary and the next frame shows it), so the learner takes

    L_k = t_k - t_j - Ts / 2

and keeps the median of the last ``WINDOW`` values (a lost or late command gives no sample
or a larger one; the median ignores a few). Matching is on exact values: a command that the
plant had to clamp, or that repeats the previous one, teaches nothing. Until the first
sample the learned delay is 0.

The small-signal schedule. With a delay, the estimator's fast response to the device's own
command (the local frame moves with u before the machine does) closes a loop through the
derivative filter that the paper's full gain sustains as a limit cycle (about 15 Hz, u_Q
+-0.07 pu at 28 ms). Near the operating point, with

    s = min(1, max(|omega| / small_omega, |delta - delta_s| / small_delta))

(1 in a large swing), the law's output is scaled by ``max(small_gain, s)`` and low-passed
with the time constant ``small_filter (1 - s)``: large swings see the paper's law unchanged,
small ones a lower gain and a filter that the 15 Hz loop cannot get through (at 30 ms it
passes a third of it) while the 1 Hz swing keeps most of its damping.

The state is one float64 array after the estimator's (index names ``D_*``): the last
commands in force seen, the window of round-trip samples (oldest first), the learned delay,
the output held from the previous frame, and a ring of the last ``HISTORY`` commands sent
with the time of the frame each answered.
"""

from __future__ import annotations

import numpy as np

from swingloop.bus.jit import njit

WINDOW = 15  # samples of the round trip the median is taken over
HISTORY = 400  # commands remembered (400 ms at 1 kHz; longer round trips are not learned)
# the delay state, after the estimator's N_TS entries of the law's state
D_SEEN, D_SEEN_V = 0, 1  # flag, then the two values
D_NS, D_SAMPLES = 3, 4  # count, then WINDOW samples, oldest first
D_DELAY = D_SAMPLES + WINDOW
D_HELD, D_HELD_V = D_DELAY + 1, D_DELAY + 2  # flag, then the two values
D_NSENT, D_HEAD, D_SENT = D_DELAY + 4, D_DELAY + 5, D_DELAY + 6  # count, oldest, ring
N_DELAY = D_SENT + 3 * HISTORY


@njit
def observe(d: np.ndarray, t: float, v0: float, v1: float, period: float) -> None:
    """Learn from one frame (timestamp ``t``, its commands in force (v0, v1)), in place."""
    if d[D_SEEN] != 0.0 and d[D_SEEN_V] == v0 and d[D_SEEN_V + 1] == v1:
        return
    d[D_SEEN], d[D_SEEN_V], d[D_SEEN_V + 1] = 1.0, v0, v1
    n = int(d[D_NSENT])
    head = int(d[D_HEAD])
    for i in range(n - 1, -1, -1):  # newest first
        j = D_SENT + 3 * ((head + i) % HISTORY)
        if d[j + 1] == v0 and d[j + 2] == v1:
            ns = int(d[D_NS])
            if ns == WINDOW:
                for m in range(WINDOW - 1):
                    d[D_SAMPLES + m] = d[D_SAMPLES + m + 1]
                ns -= 1
            d[D_SAMPLES + ns] = t - d[j] - 0.5 * period
            d[D_NS] = ns + 1
            ordered = np.sort(d[D_SAMPLES:D_SAMPLES + ns + 1])
            m = ordered[(ns + 1) // 2]
            d[D_DELAY] = m if m > 0.0 else 0.0
            return


@njit
def remember(d: np.ndarray, t: float, v0: float, v1: float) -> None:
    """Note the command answering the frame at ``t`` (a repeat of the last one is not
    kept: it could not be told apart)."""
    n, head = int(d[D_NSENT]), int(d[D_HEAD])
    if n > 0:
        j = D_SENT + 3 * ((head + n - 1) % HISTORY)
        if d[j + 1] == v0 and d[j + 2] == v1:
            return
    if n < HISTORY:
        j = D_SENT + 3 * ((head + n) % HISTORY)
        d[D_NSENT] = n + 1
    else:
        j = D_SENT + 3 * head
        d[D_HEAD] = (head + 1) % HISTORY
    d[j], d[j + 1], d[j + 2] = t, v0, v1


@njit
def nearness(small_omega: float, small_delta: float, omega: float, delta_dev: float
             ) -> float:
    """s: 1 in a large swing, towards 0 at the operating point."""
    a, b = abs(omega) / small_omega, abs(delta_dev) / small_delta
    m = b if b > a else a
    return m if m < 1.0 else 1.0


@njit
def smooth(u0: float, u1: float, d: np.ndarray, s: float, small_gain: float,
           small_filter: float, dt: float) -> tuple[float, float]:
    """The scheduled output: scaled by max(small_gain, s), low-passed with
    small_filter (1 - s) from the output held in ``d`` (none after an invalid frame)."""
    a = s if s > small_gain else small_gain
    if a < 1.0:
        u0, u1 = u0 * a, u1 * a
    tau = small_filter * (1.0 - s)
    if tau <= 0.0 or d[D_HELD] == 0.0:
        return u0, u1
    k = dt / (tau + dt)
    h0, h1 = d[D_HELD_V], d[D_HELD_V + 1]
    return h0 + (u0 - h0) * k, h1 + (u1 - h1) * k
