"""`swingloop check-controller`: its arguments and its run (the help text is HELP).

``swingloop check-controller DEVICE [SCENARIO] --law NAME`` grades a Python law;
``swingloop check-controller DEVICE [SCENARIO] [options] -- CMD ...`` grades an external
process (everything after ``--`` is its command: several words are quoted for the shell,
a single word is taken as a shell command line as written). The checks are those of
:mod:`swingloop.check`; exit 0 when every check passes, 1 when one fails, 2 for bad usage.
"""

from __future__ import annotations

import argparse
import shlex
import sys
from collections.abc import Sequence
from pathlib import Path
from typing import Any

from swingloop.bus.cli import EXIT_FAIL, EXIT_OK
from swingloop.bus.devices import NAMES as DEVICE_NAMES
from swingloop.bus.errors import ParameterError
from swingloop.bus.scenario import apply_sets, fmu_path
from swingloop.check import Controller, Options, run_kit, write_json, write_junit
from swingloop.check import base as kit
from swingloop.commands.common import settled
from swingloop.scenario import available, resolve

NAME = "check-controller"
HELP = ("run a controller (a Python law, or an external process after --) against the plant "
        "in lockstep (and with --clock realtime in real time) and grade it: answers, wire "
        "contract, repeats, determinism, robustness, latency, rating, optionally the CCT")

EPILOG_EXTRA = """\
Examples:
  swingloop check-controller smes --law fuzzy
  swingloop check-controller smes paper_smes --junit report.xml -- python examples/external_smes.py

  swingloop check-controller smes --clock realtime --rt -- python examples/external_smes.py

A graded run is lockstep, 1 s of simulated time by default (--duration). When the scenario's
fault does not fit in it with a 10 % margin at the end, the graded fault is moved to 0.1 of
the run and the report's header says so, with both instants (--cct always uses the
scenario's own fault). A check with nothing to judge (no valid answer, a run that stopped)
is SKIP with the reason, never PASS. The default scenario is paper_<DEVICE> when bundled.

--cct passes when the CCT with the controller is at least the uncontrolled CCT minus the
resolution (--tol): the controller must not make the system less stable. Both CCTs are
found with the same window (--window) and resolution: the last stable clearing time on the
grid of --tol (default 1 ms, since an external controller's CCT is a lockstep run per
bisection step), the grid `swingloop cct` uses too, so `swingloop cct --tol 0.001` with the
same law prints the same number (its default, 0.1 ms, a finer one).

--clock realtime adds one realtime run of the same scenario, graded from the plant's own
clock: rt-timing (the plant's timing was trustworthy; otherwise the next three are SKIP),
rt-answers-in-period (every frame answered, round trip p99 within one control period),
rt-jitter (round trip p99 - p50 within half a period), rt-applied-as-held (every answer
taken in was applied, superseded, overtaken in the channel or lost by it, as the zero-order
hold says; none forged, stale or ignored; no watchdog trip). --rt runs it with the realtime
settings (see `swingloop doctor`).
"""


def add_arguments(sp: argparse.ArgumentParser) -> None:
    sp.epilog = EPILOG_EXTRA + "\n" + (sp.epilog or "")
    sp.usage = ("%(prog)s DEVICE [SCENARIO] [options] --law NAME\n"
                "       %(prog)s DEVICE [SCENARIO] [options] -- CMD ...")
    sp.add_argument("device", choices=DEVICE_NAMES, help="the device the controller drives")
    sp.add_argument("scenario", nargs="?", default=None,
                    help="scenario TOML path or bundled name (default: paper_DEVICE if "
                         "bundled, else uncontrolled)")
    sp.add_argument("--set", action="append", metavar="SECTION.KEY=VALUE",
                    help="override one parameter (repeatable)")
    sp.add_argument("--law", metavar="NAME",
                    help="grade a Python law: a registered name or package.module:Class")
    sp.add_argument("--duration", type=float, default=kit.DEFAULT_DURATION_S, metavar="S",
                    help=f"simulated time of a graded run (default {kit.DEFAULT_DURATION_S:g})")
    sp.add_argument("--timeout", type=float, default=kit.ANSWER_TIMEOUT_S, metavar="S",
                    help="wall time to wait for one answer (default "
                         f"{kit.ANSWER_TIMEOUT_S:g}); the run stops after "
                         f"{kit.MAX_UNANSWERED_IN_A_ROW} unanswered in a row")
    sp.add_argument("--latency-bound", type=float, default=kit.LATENCY_P90_BOUND_S,
                    metavar="S", help="answers in time: p90 of the answer latency at most "
                                      f"this (default {kit.LATENCY_P90_BOUND_S:g} s)")
    sp.add_argument("--startup-timeout", type=float, default=kit.STARTUP_TIMEOUT_S,
                    metavar="S", help="wall time for an external process to declare its "
                                      f"liveliness token (default {kit.STARTUP_TIMEOUT_S:g})")
    sp.add_argument("--strict-rating", action="store_true",
                    help="fail within-rating when any command is beyond the device rating "
                         "(default: count them, the plant clamps)")
    r = sp.add_argument_group("real time")
    r.add_argument("--clock", choices=("lockstep", "realtime"), default="lockstep",
                   help="realtime: also grade one realtime run (see below)")
    r.add_argument("--rt", action="store_true",
                   help="run the realtime run with the realtime settings (SCHED_FIFO, "
                        "mlock, frozen gc; needs --clock realtime)")
    g = sp.add_argument_group("critical clearing time")
    g.add_argument("--cct", action="store_true",
                   help="also find the CCT with the controller and without any")
    g.add_argument("--tol", type=float, default=kit.DEFAULT_CCT_TOL_S, metavar="S",
                   help=f"CCT resolution (default {kit.DEFAULT_CCT_TOL_S:g} s)")
    g.add_argument("--window", type=float, metavar="S",
                   help="seconds simulated after the fault (default: study.window)")
    o = sp.add_argument_group("reports")
    o.add_argument("--json", metavar="FILE", help="write the report as JSON")
    o.add_argument("--junit", metavar="FILE", help="write JUnit XML (one testcase per check)")
    sp.set_defaults(external_command=[])
    _take_command_after_dashes(sp)


def _take_command_after_dashes(sp: argparse.ArgumentParser) -> None:
    """Everything after the first ``--`` is the external command (argparse would give its
    first word to the optional SCENARIO positional); before it, positionals and options may
    be intermixed (``smes --law fuzzy paper_smes``)."""
    inner = sp.parse_known_args
    busy = False

    def parse_known_args(args: Sequence[str] | None = None, namespace: Any = None
                         ) -> tuple[argparse.Namespace, list[str]]:
        nonlocal busy
        if busy:  # parse_known_intermixed_args calls back in: plain parsing
            return inner(args, namespace)
        words = list(sys.argv[1:] if args is None else args)
        command: list[str] = []
        if "--" in words:
            i = words.index("--")
            words, command = words[:i], words[i + 1:]
        busy = True
        try:
            ns, rest = sp.parse_known_intermixed_args(words, namespace)
        finally:
            busy = False
        ns.external_command = command
        return ns, rest

    sp.parse_known_args = parse_known_args  # type: ignore[method-assign]


def shell_command(words: Sequence[str]) -> str | None:
    """The shell command line of the words after ``--`` (None when there are none)."""
    if not words:
        return None
    return words[0] if len(words) == 1 else shlex.join(words)


def default_scenario(device: str) -> str:
    name = f"paper_{device}"
    return name if name in available() else "uncontrolled"


def run(args: argparse.Namespace) -> int:
    command = shell_command(args.external_command)
    if args.law is not None and command is not None:
        raise ParameterError("--law and a command after --: grade one controller at a time")
    law = None if args.law is None else fmu_path(args.law, Path.cwd())  # fmu:PATH from here
    ctl = Controller(args.device, law=law, command=command)
    scn = settled(apply_sets(resolve(args.scenario or default_scenario(args.device)), args.set))
    opts = Options(duration=args.duration, timeout=args.timeout,
                   latency_bound=args.latency_bound, startup_timeout=args.startup_timeout,
                   strict_rating=args.strict_rating, cct=args.cct, cct_tol=args.tol,
                   cct_window=args.window, clock=args.clock, rt=args.rt)
    report = run_kit(ctl, scn, opts,
                     log=lambda m: print(f"check-controller: {m}", file=sys.stderr, flush=True))
    print(report.table(), flush=True)
    for path, write in ((args.json, write_json), (args.junit, write_junit)):
        if path:
            try:
                write(report, path)
            except OSError as e:
                raise ParameterError(f"cannot write {path}: {e.strerror}") from None
    return EXIT_OK if report.passed else EXIT_FAIL
