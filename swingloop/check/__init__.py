"""The conformance kit: run one controller against the plant in lockstep and grade it.

A controller is either a Python law (a registered name or ``module:Class``, answered through
the controller node's own :class:`~controller_node.runner.Answerer`) or an external process
(started by :class:`~swingloop.external.ExternalController` on a private loopback router).
The kit plays the lockstep plant: it drives :class:`~plant_node.loop.PlantLoop` through a
clock of its own that publishes each measurement, waits (bounded) for the answer, and hands
valid answers to the loop, which draws their downlink as the plant does. A short run
(default 1 s of simulated time) with a fault in it is graded by these checks, each with a
name, a status and a detail line. A check with nothing to judge is SKIP with the reason,
never PASS:

- ``starts``: the law builds, or the process starts and declares its liveliness token;
- ``answers-every-measurement``: every published measurement gets a *valid* answer within
  ``timeout`` (the run stops after :data:`MAX_UNANSWERED_IN_A_ROW` unanswered in a row);
- ``wire-contract``: every command payload decodes strictly (schema version 2, non-finite
  values, missing or unknown fields, types) and answers the measurement that was asked,
  with its ``t``;
- ``one-answer-each``: no measurement is answered more often than it was published;
- ``republish``: a measurement published again (identical bytes, as a lockstep plant does
  after ``bus.resend_after``), once before and once during the fault, gets the same reply;
- ``deterministic``: a second run, with a fresh controller, gives identical commands;
- ``fault-frames``: every fault-on measurement is answered, with finite values;
- ``sequence-gap``: after measurement 19, measurement 20 is withheld: 21 is answered;
- ``late-republish``: measurement 25 is re-published after 30: nothing crashes and 31 is
  answered (the robustness checks judge "answered" and "finite"; every other defect of a
  payload is the wire contract's, and a reply invalid for such a reason leaves them
  nothing to judge: SKIP);
- ``answers-in-time``: answer latency p90 within ``latency_bound`` (default
  :data:`LATENCY_P90_BOUND_S`, generous: a lockstep answer normally takes well under a
  millisecond), beside its parts, each measured on its own (Python laws: the law's step
  per answer, no transport; external processes: an echo round trip over the same router,
  and the process's on-CPU time per answer). A run whose median latency over any
  :data:`EARLY_SAMPLES` consecutive answers exceeds twice the bound is stopped early;
- ``within-rating``: the commands beyond the device rating are counted (the plant clamps
  them; a failure only with ``strict_rating``);
- ``cct`` (optional): the critical clearing time achieved against the uncontrolled one,
  on the scenario as given (a law: in-process :func:`~swingloop.studies.find_cct`; a
  process: bisection on lockstep runs through this harness, a fresh process each); it
  passes when it is at least the uncontrolled CCT minus the resolution;
- with ``clock = "realtime"``: the checks of :mod:`swingloop.check.realtime`.

Payloads are told apart by the ``answers`` they claim, so a wrong ``answers`` is reported
as such rather than as a silence.

Every wait is bounded; nothing here parses command lines (see
``swingloop.commands.check_controller``).
"""

from __future__ import annotations

from swingloop.check.base import CHECKS, FAIL, PASS, SKIP, Check, Options
from swingloop.check.endpoints import Controller
from swingloop.check.grades import bisect_cct
from swingloop.check.kit import run_kit
from swingloop.check.report import Report, write_json, write_junit

__all__ = ["CHECKS", "FAIL", "PASS", "SKIP", "Check", "Controller", "Options", "Report",
           "bisect_cct", "run_kit", "write_json", "write_junit"]
