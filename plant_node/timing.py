"""Per-step wall timing of a bus run, each overrun's cause, and whether the timing held.

For step k the clock notes four instants on the monotonic clock: its deadline D_k
(realtime: t0 + k h / speed), when it woke (W_k), and when its bus exchange began and ended
(X0_k, X1_k: publishing the measurement, taking in commands; in lockstep, waiting for every
answer). The step ends when the clock is entered for step k + 1 (E_k). Then, per step:

    late_k = W_k - D_k                         (0 in lockstep)
    bus_k  = X1_k - X0_k
    work_k = (X0_k - W_k) + (E_k - X1_k)       (outputs, commands applied, CSV, RK4 step)

An overrun is a step with late_k > ``bus.overrun_threshold``. Its cause:

- ``long_step``: step k - 1 ended after D_k (E_{k-1} > D_k) and mostly computing;
- ``bus``: step k - 1 ended after D_k and mostly in its bus exchange;
- ``late_wakeup``: step k - 1 ended in time, the operating system woke us late.

A run's timing is *trustworthy* when overruns are at most ``bus.trust_overrun_rate`` of the
steps and no step was later than ``bus.trust_max_late``; the summary says which failed.
"""

from __future__ import annotations

import bisect
from collections import Counter
from typing import Any

from bus.stats import percentiles

# histogram bucket upper edges, ms (the last bucket is everything above the last edge)
EDGES_MS = (0.05, 0.1, 0.2, 0.5, 1.0, 2.0, 5.0, 10.0, 20.0, 50.0)
CAUSES = ("late_wakeup", "long_step", "bus")
BATCH = 20  # steps per Timing message (50 messages/s at 1 kHz)


def histogram(values_ns: list[int] | list[float], edges_ms: tuple[float, ...] = EDGES_MS
              ) -> dict[str, int]:
    """Counts per bucket, labelled by upper edge ('<=0.5 ms', ..., '>50 ms'); every bucket
    is present so histograms of two runs line up."""
    counts = [0] * (len(edges_ms) + 1)
    edges_ns = [e * 1e6 for e in edges_ms]
    for v in values_ns:
        counts[bisect.bisect_left(edges_ns, v)] += 1
    labels = [f"<={e:g} ms" for e in edges_ms] + [f">{edges_ms[-1]:g} ms"]
    return dict(zip(labels, counts, strict=True))


class StepTiming:
    """The timing record of one run (both clocks feed it)."""

    def __init__(self, threshold_ns: float) -> None:
        self.threshold_ns = threshold_ns
        self.late_ns: list[int] = []
        self.work_ns: list[int] = []
        self.bus_ns: list[int] = []
        self.causes: Counter[str] = Counter()
        self.overruns = 0
        self._woke = self._x0 = self._x1 = 0
        self._prev_end = 0  # E_{k-1}
        self._prev_work = self._prev_bus = 0
        self._batch_start = 0  # index of the first step not yet published

    def woke(self, deadline_ns: int, now_ns: int, entered_ns: int) -> int:
        """Step k woke at ``now_ns`` for ``deadline_ns``; ``entered_ns``: when the clock was
        entered for it (E_{k-1}). Closes step k - 1; returns the lateness (ns)."""
        if self.late_ns:  # close the previous step
            work = (self._x0 - self._woke) + (entered_ns - self._x1)
            self.work_ns.append(work)
            self._prev_work, self._prev_bus = work, self._x1 - self._x0
        late = max(0, now_ns - deadline_ns)
        self.late_ns.append(late)
        if late > self.threshold_ns:
            self.overruns += 1
            if len(self.late_ns) > 1 and entered_ns > deadline_ns:
                self.causes["long_step" if self._prev_work >= self._prev_bus else "bus"] += 1
            else:
                self.causes["late_wakeup"] += 1
        self._woke = self._x0 = self._x1 = now_ns
        return late

    def exchanged(self, start_ns: int, end_ns: int) -> None:
        self._x0, self._x1 = start_ns, end_ns
        self.bus_ns.append(end_ns - start_ns)

    def finish(self, end_ns: int) -> None:
        """The run ended after the last step's exchange and ``after``."""
        if len(self.work_ns) < len(self.late_ns):
            self.work_ns.append((self._x0 - self._woke) + (end_ns - self._x1))

    def batch(self) -> tuple[int, list[float], list[float], list[float]] | None:
        """The next :data:`BATCH` closed steps (k0, late, work, bus in us), or None."""
        k0 = self._batch_start
        if len(self.work_ns) - k0 < BATCH:
            return None
        return self._take(k0, k0 + BATCH)

    def rest(self) -> tuple[int, list[float], list[float], list[float]] | None:
        """Whatever closed steps were not yet batched (at the end of the run)."""
        k0, k1 = self._batch_start, min(len(self.work_ns), len(self.bus_ns))
        return self._take(k0, k1) if k1 > k0 else None

    def _take(self, k0: int, k1: int) -> tuple[int, list[float], list[float], list[float]]:
        self._batch_start = k1
        us = 1e-3
        return (k0, [x * us for x in self.late_ns[k0:k1]],
                [x * us for x in self.work_ns[k0:k1]], [x * us for x in self.bus_ns[k0:k1]])

    def trust(self, bus: Any, clock: str) -> tuple[bool, str]:
        """(trustworthy, why): the overrun rate and the worst lateness against ``bus``'s
        trust thresholds. Lockstep timing never decides a result: always trustworthy."""
        if clock == "lockstep":
            return True, "lockstep: the trajectory does not depend on wall timing"
        n = max(len(self.late_ns), 1)
        rate, worst = self.overruns / n, max(self.late_ns, default=0) / 1e9
        why = []
        if rate > bus.trust_overrun_rate:
            why.append(f"{100 * rate:.2f} % of steps overran (trust_overrun_rate "
                       f"{100 * bus.trust_overrun_rate:g} %)")
        if worst > bus.trust_max_late:
            why.append(f"a step woke {worst * 1e3:.1f} ms late (trust_max_late "
                       f"{bus.trust_max_late * 1e3:g} ms)")
        if why:
            return False, "; ".join(why)
        return True, (f"{100 * rate:.2f} % overruns, worst {worst * 1e3:.2f} ms late: within "
                      "the trust thresholds")

    def summary(self, bus: Any, clock: str) -> dict[str, Any]:
        ok, why = self.trust(bus, clock)
        return {"trustworthy": ok, "why": why,
                "overruns_by_cause": {c: self.causes.get(c, 0) for c in CAUSES},
                "late_ms": {**percentiles(self.late_ns, 1e-6),
                            "histogram": histogram(self.late_ns)},
                "work_ms": percentiles(self.work_ns, 1e-6),
                "bus_ms": percentiles(self.bus_ns, 1e-6)}
