"""Per-step wall timing of a bus run, each overrun's cause, and whether the timing held, for
the whole run and for each window of it.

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

A stretch of steps is *trustworthy* when overruns are at most ``bus.trust_overrun_rate`` of
its steps and none was later than ``bus.trust_max_late``. The whole run is judged so, and so
is every window of ``bus.trust_window`` seconds (the last one may be shorter): a stall in
one part of an hour's run leaves the rest of it usable, and the summary says which part.
A run of n steps has n + 1 instants (0 .. n, each timed); window w spans the simulated
times (w W, (w + 1) W] of its W steps (the first also holds instant 0), so n = 3 W makes
exactly three windows.

Memory is fixed whatever the run's length: lateness, work and bus time go into
:class:`swingloop.bus.stats.Histogram` (percentiles within 0.4 %), the steps not yet published wait
in
one batch of at most :data:`BATCH`, and untrustworthy windows are kept (at most
:data:`MAX_BAD_WINDOWS`; a good window is only counted).
"""

from __future__ import annotations

import bisect
from collections import Counter, deque
from dataclasses import dataclass
from typing import Any

from swingloop.bus.stats import Histogram

# histogram bucket upper edges, ms (the last bucket is everything above the last edge)
EDGES_MS = (0.05, 0.1, 0.2, 0.5, 1.0, 2.0, 5.0, 10.0, 20.0, 50.0)
EDGES_NS = tuple(e * 1e6 for e in EDGES_MS)
CAUSES = ("late_wakeup", "long_step", "bus")
BATCH = 20  # steps per Timing message (50 messages/s at 1 kHz)
MAX_BAD_WINDOWS = 1000  # untrustworthy windows kept for the summary (the rest are counted)


def histogram(values_ns: Any, edges_ms: tuple[float, ...] = EDGES_MS) -> dict[str, int]:
    """Counts per bucket, labelled by upper edge ('<=0.5 ms', ..., '>50 ms'); every bucket
    is present so histograms of two runs line up. ``values_ns``: a list of values, or a
    :class:`Histogram` built with :data:`EDGES_NS` (its exact coarse counts)."""
    labels = [f"<={e:g} ms" for e in edges_ms] + [f">{edges_ms[-1]:g} ms"]
    if isinstance(values_ns, Histogram):
        return dict(zip(labels, values_ns.coarse, strict=True))
    counts = [0] * (len(edges_ms) + 1)
    edges_ns = [e * 1e6 for e in edges_ms]
    for v in values_ns:
        counts[bisect.bisect_left(edges_ns, v)] += 1
    return dict(zip(labels, counts, strict=True))


def timing_histogram() -> Histogram:
    """A histogram of ns with the display buckets :data:`EDGES_MS` kept exactly too."""
    return Histogram(EDGES_NS)


@dataclass(frozen=True)
class Window:
    """One closed window of the run: ``steps`` instants, the last one ``k_end``; it spans
    the instants ``k_start .. k_end`` (simulated ``k_start h .. k_end h``)."""

    index: int
    k_start: int
    k_end: int
    steps: int
    overruns: int
    worst_ns: int
    trustworthy: bool


class StepTiming:
    """The timing record of one run (both clocks feed it).

    ``window_steps``: steps per trust window (0: the run is one window). The thresholds
    judge the run and each window (:meth:`for_run` takes them from ``bus``).
    """

    def __init__(self, threshold_ns: float, *, window_steps: int = 0,
                 trust_overrun_rate: float = 0.005, trust_max_late_ns: float = 10e6) -> None:
        self.threshold_ns = threshold_ns
        self.window_steps = window_steps
        self.trust_rate, self.trust_late_ns = trust_overrun_rate, trust_max_late_ns
        self.late, self.work, self.bus = (timing_histogram(), timing_histogram(),
                                          timing_histogram())
        self.steps = 0  # steps woken so far
        self.causes: Counter[str] = Counter()
        self.overruns = 0
        self._woke = self._x0 = self._x1 = 0
        self._prev_work = self._prev_bus = 0
        self._k0 = 0  # the first step not yet published
        self._late: list[int] = []  # steps _k0.. (work: the closed ones)
        self._work: list[int] = []
        self._bus: list[int] = []
        # the open window, the closed bad ones, the good ones' count, the not yet published
        self._w_steps = self._w_over = self._w_worst = 0
        self.windows = 0
        self.good_windows = 0
        self.bad: list[Window] = []
        self.bad_not_kept = 0
        self.closed: deque[Window] = deque(maxlen=64)

    @classmethod
    def for_run(cls, bus: Any, step: float) -> StepTiming:
        return cls(bus.overrun_threshold * 1e9,
                   window_steps=max(1, round(bus.trust_window / step)),
                   trust_overrun_rate=bus.trust_overrun_rate,
                   trust_max_late_ns=bus.trust_max_late * 1e9)

    def woke(self, deadline_ns: int, now_ns: int, entered_ns: int) -> int:
        """Step k woke at ``now_ns`` for ``deadline_ns``; ``entered_ns``: when the clock was
        entered for it (E_{k-1}). Closes step k - 1; returns the lateness (ns)."""
        if self.steps:  # close the previous step
            work = (self._x0 - self._woke) + (entered_ns - self._x1)
            self._close_step(work)
            self._prev_work, self._prev_bus = work, self._x1 - self._x0
            if self.window_steps and self.steps > 1 and (
                    self.steps - 1) % self.window_steps == 0:
                self._close_window()  # the instants (w W, (w + 1) W] are window w's
        late = max(0, now_ns - deadline_ns)
        self.late.add(late)
        self._late.append(late)
        over = late > self.threshold_ns
        if over:
            self.overruns += 1
            if self.steps and entered_ns > deadline_ns:
                self.causes["long_step" if self._prev_work >= self._prev_bus else "bus"] += 1
            else:
                self.causes["late_wakeup"] += 1
        self._w_steps += 1
        self._w_over += over
        self._w_worst = max(self._w_worst, late)
        self.steps += 1
        self._woke = self._x0 = self._x1 = now_ns
        return late

    def _close_step(self, work: int) -> None:
        self.work.add(work)
        self._work.append(work)

    def _close_window(self) -> None:
        if not self._w_steps:
            return
        ok = self._judge(self._w_steps, self._w_over, self._w_worst)
        k_end = self.steps - 1  # the last instant woken
        span = min(self._w_steps, self.window_steps) if self.window_steps else self._w_steps
        w = Window(self.windows, max(0, k_end - span), k_end, self._w_steps, self._w_over,
                   self._w_worst, ok)
        self.windows += 1
        if ok:
            self.good_windows += 1
        elif len(self.bad) < MAX_BAD_WINDOWS:
            self.bad.append(w)
        else:
            self.bad_not_kept += 1
        self.closed.append(w)
        self._w_steps = self._w_over = self._w_worst = 0

    def _judge(self, steps: int, overruns: int, worst_ns: int) -> bool:
        return overruns <= self.trust_rate * steps and worst_ns <= self.trust_late_ns

    def exchanged(self, start_ns: int, end_ns: int) -> None:
        self._x0, self._x1 = start_ns, end_ns
        self.bus.add(end_ns - start_ns)
        self._bus.append(end_ns - start_ns)

    def finish(self, end_ns: int) -> None:
        """The run ended after the last step's exchange and ``after``: closes the last step
        and the last (perhaps shorter) window."""
        if len(self._work) < len(self._late):
            self._close_step((self._x0 - self._woke) + (end_ns - self._x1))
        self._close_window()

    def batch(self) -> tuple[int, list[float], list[float], list[float]] | None:
        """The next :data:`BATCH` closed steps (k0, late, work, bus in us), or None. The
        node takes one after every step, so at most a batch waits."""
        if len(self._work) < BATCH:
            return None
        return self._take(BATCH)

    def rest(self) -> tuple[int, list[float], list[float], list[float]] | None:
        """Whatever closed steps were not yet batched (at the end of the run)."""
        n = min(len(self._work), len(self._bus))
        return self._take(n) if n else None

    def _take(self, n: int) -> tuple[int, list[float], list[float], list[float]]:
        us = 1e-3
        k0 = self._k0
        out = (k0, [x * us for x in self._late[:n]], [x * us for x in self._work[:n]],
               [x * us for x in self._bus[:n]])
        del self._late[:n], self._work[:n], self._bus[:n]
        self._k0 += n
        return out

    def new_windows(self) -> list[Window]:
        """Windows closed since the last call (for the Timing messages)."""
        out = list(self.closed)
        self.closed.clear()
        return out

    def trust(self, bus: Any, clock: str) -> tuple[bool, str]:
        """(trustworthy, why): the overrun rate and the worst lateness against ``bus``'s
        trust thresholds. Lockstep timing never decides a result: always trustworthy."""
        if clock == "lockstep":
            return True, "lockstep: the trajectory does not depend on wall timing"
        n = max(self.steps, 1)
        rate, worst = self.overruns / n, self.late.hi / 1e9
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

    def window_summary(self, step: float) -> dict[str, Any]:
        """Which windows held: counts, the untrustworthy ones merged into stretches (from,
        to in simulated s, the worst step of each) and one sentence saying so."""
        stretches: list[dict[str, Any]] = []
        for w in self.bad:
            t0, t1 = w.k_start * step, w.k_end * step
            last = stretches[-1] if stretches else None
            if last is not None and abs(last["to_s"] - t0) < step / 2:
                last.update(to_s=t1, windows=last["windows"] + 1,
                            steps=last["steps"] + w.steps,
                            overruns=last["overruns"] + w.overruns,
                            worst_late_ms=max(last["worst_late_ms"], w.worst_ns / 1e6))
            else:
                stretches.append({"from_s": t0, "to_s": t1, "windows": 1, "steps": w.steps,
                                  "overruns": w.overruns, "worst_late_ms": w.worst_ns / 1e6})
        n_bad = len(self.bad) + self.bad_not_kept
        return {"length_s": self.window_steps * step, "count": self.windows,
                "trustworthy": self.good_windows, "untrustworthy": n_bad,
                "stretches": stretches, "not_listed": self.bad_not_kept,
                "text": windows_text(stretches, self.windows, n_bad, self.bad_not_kept)}

    def summary(self, bus: Any, clock: str, step: float = 1.0) -> dict[str, Any]:
        ok, why = self.trust(bus, clock)
        return {"trustworthy": ok, "why": why,
                "windows": self.window_summary(step),
                "overruns_by_cause": {c: self.causes.get(c, 0) for c in CAUSES},
                "late_ms": {**self.late.percentiles(1e-6), "histogram": histogram(self.late)},
                "work_ms": self.work.percentiles(1e-6),
                "bus_ms": self.bus.percentiles(1e-6),
                "resolution": f"percentiles within {100 * Histogram.RELATIVE:.2g} % "
                              "(fixed-size histograms); n, mean and max exact"}


def windows_text(stretches: list[dict[str, Any]], count: int, n_bad: int,
                 not_listed: int = 0) -> str:
    """'untrustworthy: 120-210 s, worst step 243 ms late; the rest within thresholds'."""
    if not count:
        return "no window closed"
    if not n_bad:
        return f"every window within the thresholds ({count})"
    parts = [f"{s['from_s']:g}-{s['to_s']:g} s, worst step {s['worst_late_ms']:.3g} ms late"
             for s in stretches]
    more = f" and {not_listed} more windows" if not_listed else ""
    good = count - n_bad
    rest = (f"the other {good} window{'s' if good > 1 else ''} within thresholds" if good
            else "no window within thresholds")
    return f"untrustworthy: {'; '.join(parts)}{more}; {rest}"
