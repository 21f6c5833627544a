"""Small statistics helpers shared by the nodes' summaries."""

from __future__ import annotations

from collections.abc import Sequence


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
    :data:`EXAMPLES_PER_REASON` reasons of each kind in full (for the summary)."""
    kept = examples.setdefault(key, [])
    if len(kept) < EXAMPLES_PER_REASON:
        kept.append(detail)
    return count_and_should_report(counter, key)
