"""Absolute-deadline pacing on the monotonic clock (realtime plant, replay)."""

from __future__ import annotations

import sys
import time

SPIN_NS = 200_000  # the default: spin the last 200 us (bus.spin)


def sleep_until(deadline_ns: int, spin_ns: int = SPIN_NS) -> None:
    """Sleep most of the way to ``deadline_ns`` (time.monotonic_ns), spin the last
    ``spin_ns`` (no sleep shorter than 100 us is tried: it would overshoot). ``spin_ns = 0``
    sleeps all the way: under SCHED_FIFO with 1 us timer slack the wake-up is 50 us late at
    the median here, 0.2 ms at p99, and no realtime CPU time is spent spinning."""
    margin = 100_000 if spin_ns else 0
    while True:
        left = deadline_ns - time.monotonic_ns()
        if left <= 0:
            return
        if left > spin_ns + margin:
            time.sleep((left - spin_ns) / 1e9)


def prompt_callbacks(interval_s: float = 1e-4) -> None:
    """Let Zenoh's callback threads take the GIL within ``interval_s`` of asking (Python's
    default switch interval is 5 ms): a realtime node's main loop spins the last 200 us of
    each step, and an answer arriving then would otherwise wait for the spin to end."""
    sys.setswitchinterval(interval_s)
