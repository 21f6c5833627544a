"""Running the kit: two graded runs, every check, the optional CCT."""

from __future__ import annotations

import time
from collections.abc import Callable

from controller_node.law import LawError, make_law
from swingloop.bus.scenario import Scenario
from swingloop.bus.stats import Histogram
from swingloop.check.base import CHECKS, Check, Options, Stop, check, skipped
from swingloop.check.endpoints import Controller
from swingloop.check.grades import (
    grade_answers,
    grade_cct,
    grade_contract,
    grade_deterministic,
    grade_exit,
    grade_fault,
    grade_gap,
    grade_late,
    grade_once,
    grade_rating,
    grade_republish,
    grade_time,
    latency_split,
)
from swingloop.check.realtime import realtime_checks
from swingloop.check.records import Run, RunRecord, fault_note, graded_run, kit_scenario
from swingloop.check.report import Report
from swingloop.external import ExternalError


def validate(ctl: Controller, scn: Scenario) -> None:
    """Bad usage before any run: a law that cannot be loaded is a ParameterError."""
    if ctl.law is not None:
        make_law(scn, ctl.device, ctl.law)


def run_kit(ctl: Controller, scn: Scenario, opts: Options | None = None,
            log: Callable[[str], None] | None = None) -> Report:
    """Grade ``ctl`` on ``scn`` (the scenario is adapted by :func:`kit_scenario`)."""
    opts = opts or Options()
    opts.check()
    say = log or (lambda m: None)
    t0 = time.perf_counter()
    kscn = kit_scenario(scn, ctl, opts.duration)
    f = kscn.fault
    report = Report(ctl.device, ctl.label, ctl.kind, scn.name, opts.duration, 0,
                    (f.t_fault, f.t_fault + f.clear), [], fault_note=fault_note(scn, kscn))
    try:
        validate(ctl, kscn)  # an unknown law is bad usage: ParameterError, before any run
        say(f"run 1: {ctl.label} on {scn.name}")
        first = graded_run(ctl, kscn, opts, transport=True)
    except (ExternalError, LawError) as e:
        report.checks = [check("starts", False, str(e))] + [
            skipped(n, "the controller did not start") for n in CHECKS[1:]
            if (n != "cct" or opts.cct) and (n != "exits" or ctl.command is not None)]
        report.wall_s = time.perf_counter() - t0
        return report
    second = None
    if first.record.stop is None:
        say("run 2: the same with a fresh controller")
        try:
            second = graded_run(ctl, kscn, opts, transport=False)
        except (ExternalError, LawError) as e:
            second = Run(RunRecord(ctl.device, stop=Stop("crash", str(e), 0)), None, None,
                         None, None, 0.0)
    rec = first.record
    report.withheld = int(rec.withheld is not None)
    report.measurements = len(rec.meas) - report.withheld
    report.checks = grade_all(ctl, kscn, first, second, opts)
    if opts.clock == "realtime":
        say("realtime run" + (" with the realtime settings (--rt)" if opts.rt else ""))
        report.clock = "lockstep and realtime" + (" (--rt)" if opts.rt else "")
        rscn = kit_scenario(scn, ctl, opts.duration, keep_uplink=True)
        report.checks += realtime_checks(ctl, rscn, opts)
    if opts.cct:  # on the scenario as given: its fault instant, not the graded run's
        say("cct: bisection on the clearing time")
        t1 = time.perf_counter()
        c = grade_cct(ctl, scn, opts)
        c.wall_s = time.perf_counter() - t1
        report.checks.append(c)
    report.wall_s = time.perf_counter() - t0
    return report


def grade_all(ctl: Controller, scn: Scenario, first: Run, second: Run | None,
              opts: Options) -> list[Check]:
    """Every check but the CCT, from the two runs."""
    rec, rec2 = first.record, (second.record if second else None)
    started = ("the law built" if ctl.law is not None else
               "the process started and declared its liveliness token")
    lat = rec.latencies() + (rec2.latencies() if rec2 else [])
    compute = None
    if first.compute_ns is not None:
        compute = Histogram()
        for run in (first, second):
            if run is not None and run.compute_ns is not None:
                compute.merge(run.compute_ns)
    cpu = None
    if first.cpu_ns is not None and first.record.replies:
        cpu = first.cpu_ns / len(first.record.replies)
    split = latency_split(lat, compute, first.transport_ns, cpu)
    probe = first.clock.fault_probe if first.clock else None
    graders: list[tuple[Callable[[], Check], float]] = [  # (grader, wall of a run it needed)
        (lambda: check("starts", True, started), 0.0),
        (lambda: grade_answers(rec), first.wall_s),  # the first run is this check's
        (lambda: grade_contract(rec), 0.0), (lambda: grade_once(rec), 0.0),
        (lambda: grade_republish(rec, probe), 0.0),
        (lambda: grade_deterministic(rec, rec2), second.wall_s if second else 0.0),
        (lambda: grade_fault(rec), 0.0), (lambda: grade_gap(rec), 0.0),
        (lambda: grade_late(rec), 0.0),
        (lambda: grade_time(rec, split, opts.latency_bound), 0.0),
        (lambda: grade_rating(rec, scn, opts.strict_rating), 0.0)]
    if ctl.command is not None:  # a process: it must also end when the run does
        stop = f"the run stopped at measurement {rec.stop.seq}" if rec.stop else ""
        graders.append((lambda: grade_exit(first.exit, stop), 0.0))
    checks = []
    for grade, run_wall in graders:
        t = time.perf_counter()
        c = grade()
        c.wall_s = run_wall + time.perf_counter() - t  # JUnit: each testcase its own time
        checks.append(c)
    return checks
