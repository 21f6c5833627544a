"""`swingloop fidelity`'s comparison on trajectories whose answer is known (the bus runs
themselves are exercised by the launch tests)."""

from __future__ import annotations

import math

from plant_node.model import csv_columns, model_class
from plant_node.output import csv_header, format_row
from swingloop.engine.inprocess import run
from swingloop.fidelity import compare
from swingloop.scenario import resolve

SCN = resolve("paper_smes").replace(sim__duration=2.5)


def _csv(path, scn, **changes):
    rows = []
    run(scn.replace(**changes) if changes else scn, on_row=rows.append)
    path.write_text(csv_header(csv_columns(scn))
                    + "".join(map(format_row, rows)))
    return path


def _summary(verdict: str, trustworthy: bool = True, rtt_ms: float = 0.0) -> dict:
    return {"verdict": verdict, "rtt_ms": {"smes": {"n": 10, "p50": rtt_ms}},
            "timing": {"trustworthy": trustworthy, "why": "test", "overruns_by_cause": {}}}


def test_identical_runs_are_trustworthy(tmp_path):
    ls = _csv(tmp_path / "l.csv", SCN)
    f = compare(SCN, lockstep_csv=ls, realtime_csv=ls, realtime_summary=_summary("STABLE"))
    assert f.lockstep_equals_inprocess and f.trustworthy
    assert f.max_diff_deg == 0.0 and f.peak_diff_deg == 0.0 and f.timing_deg == 0.0


def test_a_different_realtime_run_is_named_and_split(tmp_path):
    ls = _csv(tmp_path / "l.csv", SCN)
    # a "realtime" run with 5 ms more loop delay, as if the bus had added it
    rt = _csv(tmp_path / "r.csv", SCN, link__delay=SCN.link.delay + 0.005)
    f = compare(SCN, lockstep_csv=ls, realtime_csv=rt,
                realtime_summary=_summary("STABLE", trustworthy=False, rtt_ms=5.0))
    assert not f.trustworthy and "timing was not trustworthy" in f.why
    assert f.max_diff_deg > 0.0 and math.isfinite(f.peak_diff_deg)
    # the whole difference is a steady extra delay: transport explains it, timing nothing
    assert f.transport_deg == f.max_diff_deg and f.timing_deg == 0.0
    assert f.transport_ms == 5.0


def test_a_different_verdict_is_not_trustworthy(tmp_path):
    ls = _csv(tmp_path / "l.csv", SCN)
    f = compare(SCN, lockstep_csv=ls, realtime_csv=ls,
                realtime_summary=_summary("UNSTABLE (lost synchronism at t = 1 s)"))
    assert not f.trustworthy and "verdicts differ" in f.why


def test_the_two_area_system_is_compared_on_its_own_angle(tmp_path):
    """Each model names the angle the comparison reads (the two-area system's inter-area
    angle ``delta_AB``; it has no column ``delta``): fidelity on it compares, plots, does
    not fail."""
    from swingloop.fidelity import plot

    scn = resolve("twoarea_smes").replace(sim__duration=1.0)
    assert model_class(scn.plant.model).angle_column == "delta_AB"
    ls = _csv(tmp_path / "l.csv", scn)
    f = compare(scn, lockstep_csv=ls, realtime_csv=ls, realtime_summary=_summary("STABLE"))
    assert f.lockstep_equals_inprocess and f.max_diff_deg == 0.0
    assert plot(tmp_path / "f.png", scn, ls, ls).exists()
