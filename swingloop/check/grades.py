"""The checks: each turns a run's record into a named pass or fail with a detail line."""

from __future__ import annotations

import math
from collections.abc import Callable
from typing import Any

from plant_node.loop import PlantLoop, drive
from swingloop.bus.devices import device as device_row
from swingloop.bus.scenario import Scenario
from swingloop.bus.stats import Histogram, percentiles
from swingloop.check.base import (
    GAP_AT,
    LATE_AFTER,
    MAX_UNANSWERED_IN_A_ROW,
    Check,
    Options,
    Stop,
    check,
    skipped,
)
from swingloop.check.endpoints import Controller
from swingloop.check.records import CheckClock, RunRecord
from swingloop.external import ExternalError
from swingloop.launch import END_EXIT_S
from swingloop.studies import find_cct, grid_bisect, on_grid

# -- grading -------------------------------------------------------------------------------------


def _stopped(rec: RunRecord) -> str:
    return f"the run stopped at measurement {rec.stop.seq}" if rec.stop else ""


def grade_answers(rec: RunRecord) -> Check:
    """Every published measurement gets a *valid* answer: one the plant would apply (an
    invalid one it rejects, and a lockstep plant then waits until it gives up)."""
    asked = sorted(rec.meas.keys() - {rec.withheld})
    answered = [s for s in asked if s in rec.replies]
    valid = [s for s in answered if rec.replies[s].valid]
    invalid = len(answered) - len(valid)
    n, a, v = len(asked), len(answered), len(valid)
    data = {"published": n, "answered": a, "valid": v, "invalid": invalid,
            "unanswered": [s for s, _ in rec.unanswered], "late": len(rec.late)}
    head = f"{v} of {n} published measurements answered validly"
    if invalid:
        head += f" ({invalid} more answered invalidly: see wire-contract)"
    if rec.stop is not None and rec.stop.kind == "unanswered":
        return check("answers-every-measurement", False, f"{head}; first unanswered: "
                     f"{rec.unanswered[0][1]}; the run stopped after "
                     f"{MAX_UNANSWERED_IN_A_ROW} unanswered in a row (at measurement "
                     f"{rec.stop.seq})", **data)
    if rec.stop is not None and rec.stop.kind == "crash":
        return check("answers-every-measurement", False, f"{head}; {rec.stop.detail}", **data)
    if rec.unanswered:
        late = f"; {len(rec.late)} answer(s) arrived late" if rec.late else ""
        return check("answers-every-measurement", False, f"{head}; first unanswered: "
                     f"{rec.unanswered[0][1]}{late}", **data)
    if not n:
        return skipped("answers-every-measurement", "no measurement was published")
    stop = f" ({_stopped(rec)})" if rec.stop else ""
    return check("answers-every-measurement", v == n, head + stop, **data)


def grade_contract(rec: RunRecord) -> Check:
    total = sum(rec.violation_count.values())
    data = {"payloads": rec.payloads, "violations": dict(rec.violation_count),
            "examples": rec.violations}
    late = f" ({len(rec.late)} of them after their measurement's timeout)" if rec.late else ""
    if not rec.payloads:
        return skipped("wire-contract", _stopped(rec) or "no command payload arrived")
    if not total:
        return check("wire-contract", True, f"all {rec.payloads} command payloads{late} "
                     "decode strictly (v2) and answer the measurement asked, with its t",
                     **data)
    parts = [f"{r} x{c} (first: {rec.violations[r][0]})"
             for r, c in rec.violation_count.most_common()]
    return check("wire-contract", False, f"{total} violation(s) in {rec.payloads} payloads: "
                 + "; ".join(parts), **data)


def grade_once(rec: RunRecord) -> Check:
    data = {"answered_more_than_published": len(rec.doubles),
            "extra_answers": sum(rec.doubles.values()),
            "republished": sum(c - 1 for c in rec.published.values() if c > 1)}
    if rec.doubles:
        s = min(rec.doubles)
        return check("one-answer-each", False, f"{len(rec.doubles)} measurement(s) answered "
                     f"more often than published ({data['extra_answers']} extra answers); "
                     f"first: measurement {s} answered {rec.received[s]} times, published "
                     f"{rec.published[s]} time(s)", **data)
    return check("one-answer-each", True, "no measurement answered more often than it was "
                 f"published ({data['republished']} re-publishes)", **data)


def grade_republish(rec: RunRecord, fault_probe: int | None) -> Check:
    probes = rec.repeat_probes
    data = {"probes": [s for s, _ in probes], "fault_probe": fault_probe}
    if not probes:
        return skipped("republish", _stopped(rec) or "no measurement with a valid answer "
                       "was there to re-publish (see wire-contract)")
    bad = [e for _, e in probes if e]
    if bad:
        return check("republish", False, f"{len(bad)} of {len(probes)} re-published "
                     f"measurement(s) not answered with the same reply: {bad[0]}", **data)
    seqs = ", ".join(f"{s}{' (fault on)' if s == fault_probe else ''}" for s, _ in probes)
    missing = "" if fault_probe is not None else (
        f"; the fault-on probe was not reached ({_stopped(rec) or 'no fault frames'})")
    return check("republish", True, f"measurement(s) {seqs} published again: the same "
                 f"reply, byte for byte{missing}", **data)


def grade_deterministic(a: RunRecord, b: RunRecord | None) -> Check:
    if b is None:
        return skipped("deterministic", f"the first run did not complete ({_stopped(a)})")
    if b.stop is not None:
        return check("deterministic", False, f"the second run stopped early: {b.stop.detail}")
    ca, cb = a.replied(), b.replied()
    if not a.valid_replied():
        return skipped("deterministic", "no valid answer in the first run to compare (see "
                       "wire-contract)")
    for s in sorted(ca.keys() | cb.keys()):
        x, y = ca.get(s), cb.get(s)
        if x != y:
            def say(k: tuple[str, ...] | None) -> str:
                return "nothing" if k is None else ", ".join(k)

            return check("deterministic", False, f"measurement {s}: run 1 answered "
                         f"{say(x)}; run 2 {say(y)}", first_difference=s, compared=len(ca))
    return check("deterministic", True, f"two runs with a fresh controller: {len(ca)} "
                 "identical answers (answers, t, values)", compared=len(ca))


def _judged(a: Any) -> str:
    """How a robustness check sees one reply: ``ok`` (valid), ``bad`` (none, or a
    non-finite value: the robustness defect itself) or ``other`` (invalid for another
    reason, the wire contract's to judge: nothing valid here to judge)."""
    if a is None or not a.finite:
        return "bad"
    return "ok" if a.valid else "other"


def grade_fault(rec: RunRecord) -> Check:
    seqs = [s for s, m in sorted(rec.meas.items()) if m.fault and s != rec.withheld]
    if not seqs:
        return skipped("fault-frames", _stopped(rec) or "no fault-on measurement")
    how = {s: _judged(rec.replies.get(s)) for s in seqs}
    if all(h == "other" for h in how.values()):
        return skipped("fault-frames", f"none of the {len(seqs)} fault-on answers is valid "
                       "(see wire-contract): nothing valid to judge")
    bad = [s for s in seqs if how[s] == "bad"]
    data = {"fault_on": len(seqs), "bad": len(bad)}
    if bad:
        s = bad[0]
        why = ("not answered" if s not in rec.replies else
               "answered with a non-finite value (see wire-contract)")
        return check("fault-frames", False, f"{len(bad)} of {len(seqs)} fault-on measurements "
                     f"without a finite answer; first: measurement {s} "
                     f"(t = {rec.meas[s].t:.3f} s) {why}", **data)
    stop = f" ({_stopped(rec)})" if rec.stop else ""
    other = sum(h == "other" for h in how.values())
    note = f" ({other} answered invalidly: see wire-contract)" if other else ""
    return check("fault-frames", True, f"all {len(seqs)} fault-on measurements answered, with "
                 f"finite values{note}{stop}", **data)


def grade_gap(rec: RunRecord) -> Check:
    nxt = GAP_AT + 1
    if rec.withheld is None or nxt not in rec.meas:
        return skipped("sequence-gap", _stopped(rec) or "no gap was made")
    a = rec.replies.get(nxt)
    j = _judged(a)
    if j == "other":
        return skipped("sequence-gap", f"the answer to measurement {nxt} after the gap is "
                       "invalid (see wire-contract): nothing valid to judge")
    how = "answered" if j == "ok" else ("not answered" if a is None else "answered with NaN")
    return check("sequence-gap", j == "ok", f"measurement {nxt} after {GAP_AT - 1} "
                 f"({GAP_AT} withheld) {how}")


def grade_late(rec: RunRecord) -> Check:
    nxt = LATE_AFTER + 1
    if rec.late_probe is None:
        return skipped("late-republish", _stopped(rec) or "no late re-publish was made")
    old = rec.late_probe
    if rec.stop is not None and rec.stop.kind == "crash" and rec.stop.seq <= nxt + 1:
        return check("late-republish", False, f"measurement {old} re-published after "
                     f"{LATE_AFTER}: {rec.stop.detail}")
    a = rec.replies.get(nxt)
    j = _judged(a)
    if j == "other":
        return skipped("late-republish", f"the answer to measurement {nxt} is invalid (see "
                       "wire-contract): nothing valid to judge")
    again = len(rec.repeats.get(old, [])) - rec.late_before  # after the probe only
    ok = j == "ok" and not again  # the rule: a stale measurement is ignored, not answered
    note = (f"; it answered the old measurement again ({again}x): a measurement older than "
            "the last one answered is stale, to be ignored" if again else
            "; the old measurement was ignored")
    how = "answered" if ok else ("not answered" if a is None else "answered with NaN")
    return check("late-republish", ok, f"measurement {old} re-published after {LATE_AFTER}: "
                 f"no crash, measurement {nxt} {how}{note}", answered_old=again)


def grade_exit(run_exit: tuple[int | None, float] | None, stopped: str) -> Check:
    """The process exits with code 0 once the plant's end event says the run is over."""
    if stopped:
        return skipped("exits", stopped)
    assert run_exit is not None
    code, waited = run_exit
    if code is None:
        return check("exits", False, f"still running {END_EXIT_S:g} s after the end event "
                     "(it was stopped): exit once the plant's end event says the run is "
                     "over (docs/WIRE.md, 'End of run')")
    return check("exits", code == 0, f"exited with code {code} {waited:.2f} s after the end "
                 "event" + ("" if code == 0 else " (0 expected)"), code=code, wall_s=waited)


def latency_split(lat: list[int], compute: Histogram | None, transport: list[int] | None,
                  cpu_per_answer_ns: float | None = None) -> dict[str, Any]:
    """The answer latency (ms, measured at the kit: publication to receipt) beside what was
    measured of its parts, each from its own source (nothing derived by subtraction): a
    Python law's compute per answer (the law's step inside the answer path; no transport:
    it runs in the kit's process); an external process's transport (an echo round trip
    over the same router) and its compute as the on-CPU time of its processes during the
    run per answer (a mean: the kernel's per-thread run time, its bus threads included)."""
    out: dict[str, Any] = {"latency_ms": percentiles(lat, 1e-6)}
    if compute is not None:
        out["compute_ms"] = compute.percentiles(1e-6)
        out["compute_source"] = "the law's step, timed inside the answer path, per answer"
        out["transport_ms"] = None
        out["transport_source"] = "none: the law runs in the kit's own process"
        return out
    if transport:
        out["transport_ms"] = percentiles(transport, 1e-6)
        out["transport_source"] = (f"echo round trip over the same router "
                                   f"({len(transport)} samples)")
    if cpu_per_answer_ns is not None:
        out["compute_ms"] = {"mean": cpu_per_answer_ns * 1e-6}
        out["compute_source"] = ("on-CPU time of the controller's processes during the run "
                                 "(/proc schedstat) per answer, its bus threads included")
    return out


def grade_time(rec: RunRecord, split: dict[str, Any], bound: float) -> Check:
    lat = split["latency_ms"]
    if rec.stop is not None and rec.stop.kind == "slow":
        return check("answers-in-time", False, rec.stop.detail, **split)
    if not lat.get("n"):
        return skipped("answers-in-time", _stopped(rec) or "no answer")
    p90 = lat["p90"]

    def ms(d: dict[str, float] | None) -> str:
        if d and "p90" in d:
            return f"p50 {d['p50']:.3f} / p90 {d['p90']:.3f} ms"
        if d and "mean" in d:
            return f"mean {d['mean']:.3f} ms of CPU"
        return "not measured"

    transport = ("none (in-process)" if split.get("transport_source", "").startswith("none")
                 else ms(split.get("transport_ms")))
    text = (f"latency {ms(lat)} (compute {ms(split.get('compute_ms'))}, transport "
            f"{transport}) over {lat['n']} answers; bound p90 <= {bound * 1e3:g} ms")
    return check("answers-in-time", p90 <= bound * 1e3, text, **split)


def grade_rating(rec: RunRecord, scn: Scenario, strict: bool) -> Check:
    row = device_row(rec.device)
    u_max = row.u_max(scn)
    cmds = rec.commands()
    beyond = sum(1 for v in cmds.values() if row.clamp(v, u_max)[1])
    data = {"commands": len(cmds), "beyond_rating": beyond, "u_max": u_max}
    if not cmds:
        return skipped("within-rating", "no valid answer to judge (see "
                       "answers-every-measurement and wire-contract)")
    if not beyond:
        return check("within-rating", True, f"all {len(cmds)} commands within the rating "
                     f"({row.rating_text}, u_max = {u_max:g})", **data)
    return check("within-rating", not strict, f"{beyond} of {len(cmds)} commands beyond the "
                 f"rating ({row.rating_text}, u_max = {u_max:g}): the plant clamped them"
                 + (" (strict: a failure)" if strict else ""), **data)


# -- the CCT ---------------------------------------------------------------------------------------


def bisect_cct(stable: Callable[[float], bool], t_max: float, tol: float,
               guess: float | None = None) -> tuple[float, bool, int]:
    """(largest stable clearing time, bounded, evaluations): the last stable time on the grid
    k * tol up to t_max (a zero-length fault is taken as stable), ``guess`` tried first, as
    ``swingloop cct`` finds it (:func:`swingloop.studies.grid_bisect`), so the two agree to
    the coarser of their resolutions."""
    n_max = int(math.floor(t_max / tol + 1e-9))
    g = None if guess is None else min(max(int(round(guess / tol)), 0), n_max)
    lo, _, evals = grid_bisect(lambda k: stable(on_grid(k, tol)), n_max, guess=g,
                               step=n_max)
    return on_grid(lo, tol), lo < n_max, evals


def lockstep_stable(ctl: Controller, scn: Scenario, clear: float, window: float,
                    opts: Options) -> bool:
    """One trajectory through the harness with a fresh controller (no probes); a
    controller that stops answering or crashes raises Stop."""
    rec = RunRecord(ctl.device)
    with ctl.open(scn, opts.startup_timeout) as ep:
        loop = PlantLoop(scn, clear=clear, devices=(ctl.device,))
        clock = CheckClock(ep, scn, ctl.device, rec, opts, probes=False,
                           watch_latency=False)
        n = int(round((scn.fault.t_fault + window) / scn.sim.step))
        try:
            drive(loop, n, clock, stop_on_failure=True)
        finally:
            ep.finish(max(rec.meas) if rec.meas else 0)
        if rec.unanswered:
            raise Stop("unanswered", rec.unanswered[0][1], rec.unanswered[0][0])
        return loop.mon.stable


def grade_cct(ctl: Controller, scn: Scenario, opts: Options) -> Check:
    """The CCT with the controller against the uncontrolled one (same window, resolution)."""
    window = scn.study.window if opts.cct_window is None else opts.cct_window
    base = scn.replace(fault__enabled=True, control__devices=ctl.device)
    none = find_cct(base.replace(control__devices="none"), window=window, tol=opts.cct_tol)
    if ctl.law is not None:
        r = find_cct(base.replace(**{f"control__{ctl.device}": ctl.law}), window=window,
                     tol=opts.cct_tol)
        cct, bounded, evals, how = r.cct_s, r.bounded, r.evaluations, "in-process find_cct"
    else:
        try:
            cct, bounded, evals = bisect_cct(
                lambda c: lockstep_stable(ctl, base, c, window, opts), base.study.t_max,
                opts.cct_tol, guess=none.cct_s)
        except Stop as e:
            return check("cct", False, f"a CCT trajectory failed: {e.detail}",
                         uncontrolled_s=none.cct_s)
        except ExternalError as e:
            return check("cct", False, f"a CCT trajectory could not start: {e}",
                         uncontrolled_s=none.cct_s)
        how = "bisection on lockstep runs, a fresh process each"
    data = {"cct_s": cct, "uncontrolled_s": none.cct_s, "bounded": bounded,
            "tol_s": opts.cct_tol, "window_s": window, "evaluations": evals, "method": how}
    gain = (cct - none.cct_s) * 1e3
    more = "" if bounded else f" (stable even at t_max = {cct:g} s)"
    return check("cct", cct >= none.cct_s - opts.cct_tol,
                 f"CCT {cct:.4f} s{more} with the controller vs {none.cct_s:.4f} s "
                 f"uncontrolled ({gain:+.1f} ms; resolution {opts.cct_tol * 1e3:g} ms, window "
                 f"{window:g} s, {evals} runs, {how}; the last stable time on the "
                 f"{opts.cct_tol * 1e3:g} ms grid, as `swingloop cct --tol {opts.cct_tol:g}` "
                 "finds it); pass: at least the uncontrolled CCT minus the resolution", **data)
