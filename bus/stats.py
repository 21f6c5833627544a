"""Small statistics helpers shared by the nodes' summaries."""

from __future__ import annotations

from collections.abc import Sequence


def percentiles(xs: Sequence[float], scale: float = 1.0) -> dict[str, float]:
    """n, p50, p90, p99 and max of ``xs`` times ``scale`` (nearest-rank)."""
    if not xs:
        return {"n": 0}
    s = sorted(xs)

    def q(p: float) -> float:
        return s[min(len(s) - 1, int(p * (len(s) - 1) + 0.5))] * scale

    return {"n": len(s), "p50": q(0.5), "p90": q(0.9), "p99": q(0.99), "max": s[-1] * scale}
