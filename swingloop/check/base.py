"""Shared pieces of the conformance kit: its settings, a graded check, the early stop."""

from __future__ import annotations

import math
from dataclasses import dataclass, field
from typing import Any

from swingloop.bus.errors import ParameterError

PASS, FAIL, SKIP = "pass", "fail", "skip"

DEFAULT_DURATION_S = 1.0  # simulated time of a graded run
ANSWER_TIMEOUT_S = 2.0  # wall time to wait for one answer
MAX_UNANSWERED_IN_A_ROW = 3  # then the run stops (a silent controller fails in ~3 timeouts)
LATENCY_P90_BOUND_S = 0.050  # "answers in time": p90 of the answer latency (wall)
EARLY_SAMPLES = 20  # answers after which a clearly slow run (median > 2 bound) is stopped
STARTUP_TIMEOUT_S = 15.0  # wall time for an external process to declare its token
DRAIN_S = 0.3  # after a run: wait this long for late or duplicate answers
ECHO_ROUND_TRIPS = 200
MIN_MEASUREMENTS = 50  # the probes below need this many
DEFAULT_CCT_TOL_S = 1e-3

REPEAT_AT = 10  # re-published (identically) once answered
GAP_AT = 20  # withheld: the controller sees 19 then 21
LATE_AFTER, LATE_OLD = 30, 25  # once 30 is answered, 25 is published again

CHECKS = ("starts", "answers-every-measurement", "wire-contract", "one-answer-each",
          "republish", "deterministic", "fault-frames", "sequence-gap", "late-republish",
          "answers-in-time", "within-rating", "exits", "cct")  # exits: processes only


@dataclass(frozen=True)
class Options:
    """How the kit runs and grades (seconds are simulated unless they say wall)."""

    duration: float = DEFAULT_DURATION_S
    timeout: float = ANSWER_TIMEOUT_S  # wall
    latency_bound: float = LATENCY_P90_BOUND_S  # wall
    startup_timeout: float = STARTUP_TIMEOUT_S  # wall
    strict_rating: bool = False
    cct: bool = False
    cct_tol: float = DEFAULT_CCT_TOL_S
    cct_window: float | None = None  # default: the scenario's study.window
    clock: str = "lockstep"  # realtime: also one realtime run, graded (swingloop.check.realtime)
    rt: bool = False  # that run with the realtime settings (bus.rt.RT_SETTINGS)

    def check(self) -> None:
        for name in ("duration", "timeout", "latency_bound", "startup_timeout", "cct_tol"):
            v = getattr(self, name)
            if not (math.isfinite(v) and v > 0):
                raise ParameterError(f"{name} = {v!r} must be a finite number > 0")
        if self.clock not in ("lockstep", "realtime"):
            raise ParameterError(f"clock = {self.clock!r}: lockstep or realtime")
        if self.rt and self.clock != "realtime":
            raise ParameterError("--rt sets up the realtime run: it needs --clock realtime")
        if self.cct_window is not None and not (math.isfinite(self.cct_window)
                                                and self.cct_window > 0):
            raise ParameterError(f"cct_window = {self.cct_window!r} must be a finite number "
                                 "> 0")


@dataclass
class Check:
    """One graded property."""

    name: str
    status: str  # pass, fail, skip
    detail: str
    data: dict[str, Any] = field(default_factory=dict)
    wall_s: float = 0.0

    @property
    def passed(self) -> bool:
        return self.status == PASS


def check(name: str, ok: bool, detail: str, **data: Any) -> Check:
    return Check(name, PASS if ok else FAIL, detail, data)


def skipped(name: str, why: str) -> Check:
    return Check(name, SKIP, f"not evaluated: {why}")


# -- the controller under test ----------------------------------------------------------------


class Stop(Exception):
    """Ends a graded run early: ``kind`` is unanswered, crash or slow."""

    def __init__(self, kind: str, detail: str, seq: int) -> None:
        super().__init__(detail)
        self.kind, self.detail, self.seq = kind, detail, seq
