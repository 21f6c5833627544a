"""What a node's memory did over a run, for its summary: the resident set and, when Python
traces its allocations (``PYTHONTRACEMALLOC=1`` or ``python -X tracemalloc``), the bytes
Python holds, at the start of the node's work, after its first :data:`EARLY` units of it
(steps, answers, messages) and at the end. A node whose memory is bounded shows the same
figure after the early mark and at the end whatever the run's length (``bench/soak.py``
samples the resident set from outside over hours; ``tests/test_memory.py`` compares traced
bytes across run lengths).
"""

from __future__ import annotations

import os
import resource
import tracemalloc
from typing import Any

EARLY = 2000  # units of work after which the early mark is taken
GROWTH_SITES = 5  # under tracing: the source lines whose allocations grew most, listed
_PAGE = os.sysconf("SC_PAGE_SIZE") if hasattr(os, "sysconf") else 4096


def sample() -> dict[str, float | None]:
    """Resident set (MB, from /proc/self/statm; None where there is none) and traced
    Python bytes (kB; None unless tracing)."""
    try:
        with open("/proc/self/statm", encoding="ascii") as f:
            rss: float | None = int(f.read().split()[1]) * _PAGE / 1e6
    except OSError:
        rss = None
    traced = tracemalloc.get_traced_memory()[0] / 1e3 if tracemalloc.is_tracing() else None
    return {"rss_mb": rss, "python_traced_kb": traced}


class MemoryProbe:
    """Marks: ``start`` (call :meth:`start`), ``early`` (the first :meth:`count` at or past
    ``early``: a node that holds a working buffer calls it where the buffer is empty), and
    the end (taken by :meth:`summary`)."""

    def __init__(self, early: int = EARLY) -> None:
        self.early = early
        self.marks: dict[str, dict[str, Any]] = {}
        self._snapshot: tracemalloc.Snapshot | None = None
        self._end: dict[str, Any] | None = None

    def start(self) -> None:
        self.marks["start"] = sample()

    def count(self, n: int) -> None:
        if n >= self.early and "early" not in self.marks:
            self.marks["early"] = {"at": n, **sample()}
            if tracemalloc.is_tracing():
                self._snapshot = tracemalloc.take_snapshot()

    def summary(self) -> dict[str, Any]:
        """The end mark; under tracing also the source lines whose held bytes grew most
        since the early mark (``growth_sites``: "file:line +kB (+blocks)"), to find a leak.
        Taken once: a later call returns the same figures (the comparison leaves objects
        that a node with its collector frozen never frees, about 250 kB, which a second
        mark would count as the node's own)."""
        if self._end is not None:
            return self._end
        peak = resource.getrusage(resource.RUSAGE_SELF).ru_maxrss / 1e3  # kB on Linux
        out = {**sample(), "peak_rss_mb": peak, **self.marks}
        if self._snapshot is not None:
            diff = tracemalloc.take_snapshot().compare_to(self._snapshot, "lineno")
            out["growth_sites"] = [
                f"{d.traceback[0].filename}:{d.traceback[0].lineno} {d.size_diff / 1e3:+.1f} "
                f"kB ({d.count_diff:+d} blocks)" for d in diff[:GROWTH_SITES]]
            self._snapshot = None
        self._end = out
        return out
