"""Learning the loop delay from the bus, and a small-signal gain schedule.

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
"""

from __future__ import annotations

from typing import NamedTuple

WINDOW = 15  # samples of the round trip the median is taken over
HISTORY = 400  # commands remembered (400 ms at 1 kHz; longer round trips are not learned)


class DelayState(NamedTuple):
    sent: tuple[tuple[float, tuple[float, ...]], ...] = ()  # (t of the frame answered, values)
    seen: tuple[float, ...] | None = None  # the commands in force in the previous frame
    samples: tuple[float, ...] = ()
    delay: float = 0.0  # s, the learned round trip


def observe(st: DelayState, t: float, in_force: tuple[float, ...], period: float
            ) -> DelayState:
    """Learn from one frame (timestamp ``t``, its commands in force)."""
    if in_force == st.seen:
        return st
    samples = st.samples
    for t_j, values in reversed(st.sent):
        if values == in_force:
            samples = (*samples[-(WINDOW - 1):], t - t_j - 0.5 * period)
            break
    if samples is st.samples:
        return st._replace(seen=in_force)
    ordered = sorted(samples)
    return DelayState(st.sent, in_force, samples, max(0.0, ordered[len(ordered) // 2]))


def remember(st: DelayState, t: float, values: tuple[float, ...]) -> DelayState:
    """Note the command answering the frame at ``t`` (a repeat of the last one is not kept:
    it could not be told apart)."""
    if st.sent and st.sent[-1][1] == values:
        return st
    return st._replace(sent=(*st.sent[-(HISTORY - 1):], (t, values)))


def nearness(small_omega: float, small_delta: float, omega: float, delta_dev: float
             ) -> float:
    """s: 1 in a large swing, towards 0 at the operating point."""
    return min(1.0, max(abs(omega) / small_omega, abs(delta_dev) / small_delta))


def smooth(u: tuple[float, ...], held: tuple[float, ...], s: float, small_gain: float,
           small_filter: float, dt: float) -> tuple[float, ...]:
    """The scheduled output: scaled by max(small_gain, s), low-passed with
    small_filter (1 - s) from ``held`` (the previous output)."""
    a = max(small_gain, s)
    if a < 1.0:
        u = tuple(x * a for x in u)
    tau = small_filter * (1.0 - s)
    if tau <= 0.0 or len(held) != len(u):
        return u
    k = dt / (tau + dt)
    return tuple(h + (x - h) * k for x, h in zip(u, held, strict=True))
