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

The gain schedule. With a delay, the estimator's fast response to the device's own command
(the local frame moves with u before the machine does) closes a loop through the derivative
filter that the paper's full gain sustains as a limit cycle (about 15 Hz, u_Q +-0.07 pu at
28 ms). Near the operating point the law's output is scaled by

    alpha = min(1, max(small_gain, |omega| / small_omega, |delta - delta_s| / small_delta))

so large swings see the paper's law unchanged and small ones a gain ``small_gain``.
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


def schedule(small_gain: float, small_omega: float, small_delta: float, omega: float,
             delta_dev: float) -> float:
    """The output scale alpha (1 away from the operating point)."""
    if small_gain >= 1.0:
        return 1.0
    return min(1.0, max(small_gain, abs(omega) / small_omega, abs(delta_dev) / small_delta))
