"""Absolute-deadline pacing on the monotonic clock (realtime plant, replay)."""

from __future__ import annotations

import sys
import time


def sleep_until(deadline_ns: int) -> None:
    """Sleep most of the way to ``deadline_ns`` (time.monotonic_ns), spin the last 200 us."""
    while True:
        left = deadline_ns - time.monotonic_ns()
        if left <= 0:
            return
        if left > 300_000:
            time.sleep((left - 200_000) / 1e9)


def prompt_callbacks(interval_s: float = 1e-4) -> None:
    """Let Zenoh's callback threads take the GIL within ``interval_s`` of asking (Python's
    default switch interval is 5 ms): a realtime node's main loop spins the last 200 us of
    each step, and an answer arriving then would otherwise wait for the spin to end."""
    sys.setswitchinterval(interval_s)
