"""Grading under real time: one realtime bus run of the controller (``launch``: the plant
node, the controller as our node with the law or as the external process) and checks read
from the plant's own summary, which times everything from its own clock.

- ``rt-answers-in-period``: every published measurement is answered, and the round trip
  (the plant's publication of a frame to the arrival of the first valid answer) stays
  within one control period at p99: an answer later than that misses the next frame;
- ``rt-jitter``: the spread of that round trip (p99 - p50: the controller's computing and
  the transport, as the plant sees them) at most ``RT_JITTER_SHARE`` of the period;
- ``rt-applied-as-held``: every answer taken in crossed the plant's downlink and was
  applied or superseded as the zero-order hold says, none forged, stale or ignored, no
  watchdog trip;
- ``rt-timing``: the plant's own timing was trustworthy. When it was not, the two
  round-trip checks are judged over the trust windows (``bus.trust_window``) whose timing
  held, from the plant's per-window tally, and say so, and ``rt-applied-as-held`` is SKIP
  (the plant's watchdog answers to its own lateness); when no window held, all three are
  SKIP with the reason (a late plant makes any controller look late): run again with
  ``--rt`` or on a quieter machine.
"""

from __future__ import annotations

import tempfile
import time
from pathlib import Path
from typing import Any

from swingloop.bus.rt import RT_SETTINGS
from swingloop.bus.scenario import Scenario
from swingloop.check.base import Check, Options, check, skipped
from swingloop.check.endpoints import Controller
from swingloop.launch import launch

RT_CHECKS = ("rt-timing", "rt-answers-in-period", "rt-jitter", "rt-applied-as-held")
RT_JITTER_SHARE = 0.5  # p99 - p50 of the round trip, as a share of the control period
END_SLACK = 5  # answers to the last frames may still be on the way when the plant stops


def realtime_checks(ctl: Controller, scn: Scenario, opts: Options,
                    log: Any = None) -> list[Check]:
    """One realtime run of ``ctl`` on ``scn`` (the kit's scenario), graded."""
    run_scn = scn.replace(**RT_SETTINGS) if opts.rt else scn
    if ctl.law is not None:
        run_scn = run_scn.replace(**{f"control__{ctl.device}": ctl.law})
    external = {ctl.device: ctl.command} if ctl.command is not None else None
    t0 = time.perf_counter()
    with tempfile.TemporaryDirectory(prefix="swingloop-check-rt-") as d:
        res = launch(run_scn, clock="realtime", runs_dir=Path(d), record=False,
                     external=external, log=log or (lambda m: None))
    wall = time.perf_counter() - t0
    p = res.summaries.get("plant") or {}
    if not p.get("completed"):
        why = p.get("error") or ", ".join(res.died) or "the run did not complete"
        out = [check("rt-timing", False, f"the realtime run failed: {why}")]
        out += [skipped(n, "the realtime run failed") for n in RT_CHECKS[1:]]
        return _timed(out, wall)
    return _timed(grade_realtime(p, ctl.device, scn.sim.control_period), wall)


def _timed(checks: list[Check], wall: float) -> list[Check]:
    checks[0].wall_s = wall  # the run is the timing check's; the rest are read from it
    return checks


def grade_realtime(p: dict[str, Any], device: str, period: float) -> list[Check]:
    """The realtime checks from a plant summary (``period``: the control period, s)."""
    tm = p.get("timing") or {}
    trusted = bool(tm.get("trustworthy"))
    win = tm.get("windows") or {}
    out = [check("rt-timing", trusted, ("the plant's timing was trustworthy: " if trusted
                                        else "the plant's timing was NOT trustworthy: ")
                 + str(tm.get("why")) + (f"; {win['text']}" if win.get("text") else "")
                 + ("" if trusted else "; run again with --rt or on a quieter machine"),
                 overruns=p.get("overruns"), max_late_ms=p.get("max_late_ms"))]
    ms = period * 1e3
    up = (p.get("uplink") or {}).get(device)
    tally = p.get("trusted_windows") or {}
    if trusted:
        rtt = (p.get("rtt_ms") or {}).get(device) or {"n": 0}
        # the frames this device had: all of them, or what its impaired uplink delivered
        published = up["delivered"] if up else p.get("measurements_published", 0)
        gaps = (p.get("answer_gaps") or {}).get(device, 0)
        slack, where = END_SLACK, ""
    elif tally.get("windows_trustworthy"):
        d = (tally.get("devices") or {}).get(device) or {}
        rtt, published, gaps = d.get("rtt_ms") or {"n": 0}, d.get("frames", 0), d.get("gaps", 0)
        # an answer counts in the window it arrived in: one may cross each edge of a stretch
        slack = END_SLACK + 2 * len(win.get("stretches") or ())
        where = (f"over the {tally['windows_trustworthy']} trustworthy windows of "
                 f"{tally['windows']} ({win.get('text')}): ")
        up = None
    else:
        return out + [skipped(n, "the plant's own timing was not trustworthy (rt-timing), "
                                 "in no window either: a late plant makes any controller "
                                 "look late") for n in RT_CHECKS[1:]]
    if not rtt.get("n"):
        out.append(check("rt-answers-in-period", False, f"none of {published} measurements "
                         "answered", published=published))
        out.append(skipped("rt-jitter", "no answer"))
    else:
        n, p99 = rtt["n"], rtt["p99"]
        missing = published - n
        # judged over windows: a skip noticed on a stretch's edge may be the stall's
        ok = gaps <= slack - END_SLACK and missing <= slack and p99 <= ms
        out.append(check("rt-answers-in-period", ok, where + f"{n} of {published} "
                         "measurements " + ("its uplink delivered " if up else "") +
                         f"answered ({gaps} skipped, {missing} without an answer when the "
                         f"plant stopped); round trip p50 {rtt['p50']:.3f} / p99 {p99:.3f} / "
                         f"max {rtt['max']:.3f} ms against the {ms:g} ms period (pass: p99 "
                         f"<= period, none skipped, at most {slack} in flight at the "
                         "end" + (" and the stretches' edges" if where else "") + ")",
                         **rtt))
        spread = p99 - rtt["p50"]
        out.append(check("rt-jitter", spread <= RT_JITTER_SHARE * ms, where +
                         f"round-trip spread p99 - p50 = {spread:.3f} ms (its computing "
                         "and the transport, as the plant sees them); bound "
                         f"{RT_JITTER_SHARE * ms:g} ms ({RT_JITTER_SHARE:g} period)",
                         spread_ms=spread))
    out.append(_applied(p, device) if trusted else skipped(
        "rt-applied-as-held", "the plant's own timing was not trustworthy (rt-timing): its "
        "watchdog and queues answer to its own lateness"))
    return out


def _applied(p: dict[str, Any], device: str) -> Check:
    down = (p.get("downlink") or {}).get(device) or {}
    taken = down.get("sent", 0)
    bad = {k: (p.get(k) or {}).get(device, 0)
           for k in ("forged", "stale", "watchdog", "ignored_while_held")}
    def of(key: str) -> int:
        return int((p.get(key) or {}).get(device, 0))

    applied, superseded, pending = of("applied"), of("superseded"), of("pending_at_end")
    overtaken = of("stale_at_device")  # overtaken in the channel by a newer one (jitter)
    lost = down.get("dropped", 0)
    if not taken:
        return skipped("rt-applied-as-held", "no answer was taken in")
    ok = not any(bad.values()) and applied + superseded + overtaken + pending + lost == taken
    return check("rt-applied-as-held", ok, f"{taken} answers taken in: {applied} applied, "
                 f"{superseded} superseded by a newer one due at once, {overtaken} overtaken "
                 f"in the channel, {pending} not yet due when the run ended, {lost} lost by the "
                 "channel; " + ", ".join(f"{k} {v}" for k, v in bad.items()),
                 taken=taken, applied=applied, superseded=superseded, overtaken=overtaken,
                 pending=pending, lost=lost, **bad)
