"""The controller-to-plant link model, and the plant's queue of commands in flight.

Pure and seeded: the same object runs in simulated time (in-process and lockstep, which
therefore agree bit for bit) and in wall time (realtime, on top of the real transport).

Every ``transit()`` draws exactly two numbers from the generator (loss, then jitter), whatever
the outcome, so changing the loss probability never shifts the jitter sequence.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field
from typing import Any

import numpy as np

JITTER_DISTS = ("uniform", "normal", "exponential")
APPLY_TOLERANCE = 1e-9  # s: a command due within this of a step boundary is applied there


@dataclass
class LinkModel:
    """Delay ``delay`` + jitter of scale ``jitter`` from ``dist``, loss probability ``drop``."""

    delay: float = 0.0
    jitter: float = 0.0
    dist: str = "uniform"
    drop: float = 0.0
    seed: int = 0
    sent: int = 0
    dropped: int = 0
    _rng: Any = field(default=None, repr=False)

    def __post_init__(self) -> None:
        for name in ("delay", "jitter"):
            v = getattr(self, name)
            if not (math.isfinite(v) and v >= 0):
                raise ValueError(f"link {name} = {v!r} must be a finite number >= 0 (s)")
        if not (0.0 <= self.drop < 1.0):
            raise ValueError(f"link drop = {self.drop!r} must be in [0, 1)")
        if self.dist not in JITTER_DISTS:
            raise ValueError(f"link jitter distribution {self.dist!r} is not one of "
                             f"{', '.join(JITTER_DISTS)}")
        self._rng = np.random.default_rng(self.seed)

    @classmethod
    def from_params(cls, p: Any, seed_offset: int = 0) -> LinkModel:
        return cls(p.delay, p.jitter, p.jitter_dist, p.drop, p.seed + seed_offset)

    def transit(self) -> float | None:
        """Transit time of the next message in s, or None when it is lost."""
        u_loss = float(self._rng.random())
        if self.dist == "uniform":
            extra = self.jitter * float(self._rng.random())
        elif self.dist == "normal":
            extra = self.jitter * float(self._rng.standard_normal())
        else:
            extra = self.jitter * float(self._rng.standard_exponential())
        self.sent += 1
        if u_loss < self.drop:
            self.dropped += 1
            return None
        return max(0.0, self.delay + extra)


@dataclass
class CommandQueue:
    """Commands in flight towards one device; the plant applies them with zero-order hold.

    A command is applied from the first step boundary at or after its arrival time. When
    several are due, the one answering the newest measurement wins; a command older than
    the one already applied is stale and discarded (counted).
    """

    pending: list[tuple[float, int, Any]] = field(default_factory=list)
    last_seq: int = -1
    applied: int = 0
    stale: int = 0
    superseded: int = 0

    def push(self, t_apply: float, seq: int, payload: Any) -> None:
        self.pending.append((t_apply, seq, payload))

    def pop_due(self, t: float) -> Any | None:
        """The command to apply at grid time t, or None to keep holding the last one."""
        if not self.pending:
            return None
        if len(self.pending) == 1:  # the common case, the same rule without the lists
            t_apply, seq, payload = self.pending[0]
            if t_apply > t + APPLY_TOLERANCE:
                return None
            self.pending = []
            if seq <= self.last_seq:
                self.stale += 1
                return None
            self.last_seq = seq
            self.applied += 1
            return payload
        due = [c for c in self.pending if c[0] <= t + APPLY_TOLERANCE]
        if not due:
            return None
        self.pending = [c for c in self.pending if c[0] > t + APPLY_TOLERANCE]
        best = max(due, key=lambda c: c[1])
        fresh = [c for c in due if c[1] > self.last_seq]
        self.stale += len(due) - len(fresh)
        if best[1] <= self.last_seq:
            return None
        self.superseded += len(fresh) - 1
        self.last_seq = best[1]
        self.applied += 1
        return best[2]
