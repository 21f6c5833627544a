"""Small statistics helpers shared by the nodes' summaries.

Every statistic a node keeps over a run is bounded in memory whatever the run's length: a
:class:`Histogram` of fixed size per timed quantity, counters, and the first few examples
of each rejection. :func:`percentiles` is the exact version for a finished, bounded list
(a study's results, a test's samples).
"""

from __future__ import annotations

import bisect
from collections.abc import Iterable, Sequence


def percentiles(xs: Sequence[float], scale: float = 1.0) -> dict[str, float]:
    """n, mean, p50, p90, p99 and max of ``xs`` times ``scale`` (nearest-rank)."""
    if not xs:
        return {"n": 0}
    s = sorted(xs)

    def q(p: float) -> float:
        return s[min(len(s) - 1, int(p * (len(s) - 1) + 0.5))] * scale

    return {"n": len(s), "mean": sum(s) / len(s) * scale, "p50": q(0.5), "p90": q(0.9),
            "p99": q(0.99), "max": s[-1] * scale}


def count_and_should_report(counter: dict[str, int], key: str) -> int:
    """Count one rejected payload under ``key``; return its number if it should be reported
    on events (the first 100 of each kind, then every 1000th), else 0. The counters stay
    exact while the event stream stays small under a flood."""
    n = counter[key] = counter.get(key, 0) + 1
    return n if n <= 100 or n % 1000 == 0 else 0


EXAMPLES_PER_REASON = 3  # rejection reasons kept in full for a summary, per kind


def count_reject(counter: dict[str, int], examples: dict[str, list[str]], key: str,
                 detail: str) -> int:
    """:func:`count_and_should_report` for a rejection, also keeping the first
    :data:`EXAMPLES_PER_REASON` distinct reasons of each kind in full (for the summary; a
    measurement asked again and rejected again is one example)."""
    kept = examples.setdefault(key, [])
    if len(kept) < EXAMPLES_PER_REASON and detail not in kept:
        kept.append(detail)
    return count_and_should_report(counter, key)


SUB_BITS = 7  # Histogram: 2**SUB_BITS buckets per octave above 2**(SUB_BITS + 1) ns
TOP_NS = 1 << 40  # values at or above this (about 18 minutes) share the last bucket


class Histogram:
    """Streaming statistics of non-negative integers (nanoseconds), in fixed memory.

    Values below ``2**(SUB_BITS + 1)`` = 256 ns each have their own bucket (exact); above,
    every octave [2**b, 2**(b+1)) is cut into 128 equal buckets, so a bucket's width is at
    most 1/128 of its lower edge. A percentile is the midpoint of the bucket holding the
    nearest-rank sample, clamped to the exact minimum and maximum, so it is within
    **0.4 % (1/256) of the exact nearest-rank value, or 1 ns**, whichever is larger, for
    values below ``TOP_NS`` (2**40 ns, 18 minutes; above, the maximum is reported). Count,
    sum (hence the mean), minimum and maximum are exact. The bucket index is integer
    arithmetic (``bit_length`` and a shift):

        s = max(0, bitlen(v) - SUB_BITS - 1),   index = s * 2**SUB_BITS + (v >> s)

    ``edges_ns``: optional coarse bucket edges whose counts are kept exactly as well (for a
    display histogram that lines up between runs). About 4,400 counters: 35 kB, whatever
    the run's length.
    """

    RELATIVE = 1.0 / (1 << (SUB_BITS + 1))  # the stated resolution of a percentile

    __slots__ = ("counts", "n", "total", "lo", "hi", "edges_ns", "coarse")

    def __init__(self, edges_ns: Sequence[float] = ()) -> None:
        self.counts = [0] * (self.index(TOP_NS - 1) + 2)  # + one for TOP_NS and above
        self.n = self.total = 0
        self.lo = self.hi = 0
        self.edges_ns = tuple(edges_ns)
        self.coarse = [0] * (len(self.edges_ns) + 1)

    @staticmethod
    def index(v: int) -> int:
        s = v.bit_length() - SUB_BITS - 1
        return v if s <= 0 else (s << SUB_BITS) + (v >> s)

    @staticmethod
    def bucket(i: int) -> tuple[int, int]:
        """[low, high] (inclusive) of bucket ``i``."""
        if i < (2 << SUB_BITS):
            return i, i
        s, top = divmod(i, 1 << SUB_BITS)
        top += 1 << SUB_BITS
        s -= 1
        return top << s, ((top + 1) << s) - 1

    def add(self, v: int) -> None:
        # :meth:`index` written out (this runs several times a plant step)
        if v < 0:
            v = 0
        s = v.bit_length() - SUB_BITS - 1
        if s <= 0:
            self.counts[v] += 1
        else:
            self.counts[(s << SUB_BITS) + (v >> s) if v < TOP_NS else -1] += 1
        if self.n == 0:
            self.lo = self.hi = v
        elif v < self.lo:
            self.lo = v
        elif v > self.hi:
            self.hi = v
        self.n += 1
        self.total += v
        if self.edges_ns:
            self.coarse[bisect.bisect_left(self.edges_ns, v)] += 1

    def extend(self, values: Iterable[int]) -> Histogram:
        for v in values:
            self.add(v)
        return self

    def merge(self, other: Histogram) -> None:
        """Add ``other``'s samples (same coarse edges)."""
        if other.n == 0:
            return
        self.counts = [a + b for a, b in zip(self.counts, other.counts, strict=True)]
        self.coarse = [a + b for a, b in zip(self.coarse, other.coarse, strict=True)]
        self.lo = other.lo if self.n == 0 else min(self.lo, other.lo)
        self.hi = max(self.hi, other.hi)
        self.n += other.n
        self.total += other.total

    def quantile(self, p: float) -> float:
        """The nearest-rank ``p`` quantile (0..1), within :attr:`RELATIVE` (see above)."""
        if self.n == 0:
            return float("nan")
        rank = min(self.n - 1, int(p * (self.n - 1) + 0.5))
        seen, top = 0, len(self.counts) - 1
        for i, c in enumerate(self.counts):
            seen += c
            if seen > rank:
                if i == top:  # everything at or above TOP_NS: no resolution there
                    return float(self.hi)
                low, high = self.bucket(i)
                return min(max((low + high) / 2, self.lo), self.hi)
        return float(self.hi)

    def percentiles(self, scale: float = 1.0) -> dict[str, float]:
        """The same keys as :func:`percentiles`: n, mean, p50, p90, p99, max (times
        ``scale``)."""
        if self.n == 0:
            return {"n": 0}
        return {"n": self.n, "mean": self.total / self.n * scale,
                "p50": self.quantile(0.5) * scale, "p90": self.quantile(0.9) * scale,
                "p99": self.quantile(0.99) * scale, "max": self.hi * scale}
