"""The conformance kit (`swingloop check-controller`): correct controllers pass, each broken
one fails with the right check named. Counts and check names only, never timings: these
tests must pass on a loaded machine."""

from __future__ import annotations

import json
import re
import sys
import xml.etree.ElementTree as ET
from pathlib import Path

import pytest

from swingloop.check import (
    CHECKS,
    PASS,
    Controller,
    Options,
    Report,
    bisect_cct,
    run_kit,
)
from swingloop.check.realtime import RT_CHECKS, grade_realtime
from swingloop.commands.check_controller import shell_command
from swingloop.scenario import resolve

ROOT = Path(__file__).resolve().parent.parent
EXAMPLE = ("examples/external_smes.py",)
BROKEN = str(ROOT / "tests" / "controllers" / "broken_smes.py")
GRADED = tuple(c for c in CHECKS if c != "cct")  # an external process's checks
LAW_GRADED = tuple(c for c in GRADED if c != "exits")  # a law has no process to exit


def external(defect: str) -> Controller:
    return Controller("smes", command=shell_command([sys.executable, BROKEN, defect]))


def grade(ctl: Controller, **opts: object) -> Report:
    return run_kit(ctl, resolve("paper_smes"), Options(**opts))  # type: ignore[arg-type]


def failed(report: Report) -> set[str]:
    return set(report.failed())


def test_a_single_machine_controller_passes_on_a_network_unchanged():
    """The example controller, written for the single-machine system (it reads the frame
    and the scenario's [machine] and [network] tables, nothing of swingloop), graded on
    IEEE 39's SMES at bus 16 with no change: every check passes, and with it in the loop
    the CCT is at least the uncontrolled one, by as much as docs/NETWORKS.md says."""
    ctl = Controller("smes", command=shell_command([sys.executable, str(ROOT / EXAMPLE[0])]))
    rep = run_kit(ctl, resolve("ieee39_smes"), Options(cct=True, cct_tol=0.001))
    assert rep.failed() == [] and [c.name for c in rep.checks] == list(CHECKS), rep.table()
    assert all(c.status == PASS for c in rep.checks), rep.table()
    doc = " ".join((ROOT / "docs" / "NETWORKS.md").read_text(encoding="utf-8").split())
    (none, with_it), = re.findall(r"raises the CCT from (\d\.\d{3}) s to (\d\.\d{3}) s", doc)
    cct = next(c for c in rep.checks if c.name == "cct").data
    assert (f"{cct['uncontrolled_s']:.3f}", f"{cct['cct_s']:.3f}") == (none, with_it), cct


def test_example_controller_passes_with_reports(run_cli, tmp_path):
    js, xml = tmp_path / "check.json", tmp_path / "check.xml"
    r = run_cli("check-controller", "smes", "--json", str(js), "--junit", str(xml), "--",
                sys.executable, *EXAMPLE, timeout=180)
    assert r.returncode == 0, r.stdout + r.stderr
    for name in GRADED:
        assert f"PASS  {name}" in r.stdout
    d = json.loads(js.read_text())
    assert d["passed"] is True and d["failed"] == []
    assert [c["name"] for c in d["checks"]] == list(GRADED)
    assert all(c["status"] == PASS for c in d["checks"])
    by = {c["name"]: c for c in d["checks"]}
    answers = by["answers-every-measurement"]["data"]
    # the header's count is the check's: published (the gap probe's one withheld apart)
    assert answers["published"] == answers["valid"] == d["measurements"] == 1000
    assert d["withheld"] == 1
    assert by["one-answer-each"]["data"]["extra_answers"] == 0
    assert by["wire-contract"]["data"]["violations"] == {}
    assert by["within-rating"]["data"]["beyond_rating"] == 0
    assert by["republish"]["data"]["fault_probe"] is not None
    split = by["answers-in-time"]["data"]
    assert {"latency_ms", "compute_ms", "transport_ms"} <= split.keys()
    assert split["transport_ms"]["n"] > 0  # measured by an echo
    assert split["compute_ms"]["mean"] > 0  # measured: the process's CPU time per answer
    root = ET.parse(xml).getroot()
    cases = root.findall(".//testcase")
    assert [c.get("name") for c in cases] == list(GRADED)
    assert not root.findall(".//failure") and not root.findall(".//skipped")
    assert root.find("testsuite").get("failures") == "0"
    assert all(float(c.get("time")) > 0 for c in cases)  # each testcase timed
    props = {p.get("name"): p.get("value") for p in root.iter("property")}
    assert props["measurements"] == "1000" and props["withheld"] == "1"


def test_builtin_fuzzy_law_passes(run_cli):
    r = run_cli("check-controller", "smes", "--law", "fuzzy", timeout=120)
    assert r.returncode == 0, r.stdout + r.stderr
    assert "PASS: 11 checks, 11 passed" in r.stdout


def test_fuzzy_law_latency_split_and_cct():
    rep = grade(Controller("smes", law="fuzzy"), cct=True, cct_tol=0.005, cct_window=1.0)
    assert rep.passed, rep.table()
    assert rep.check("answers-every-measurement").data["answered"] == 1000
    t = rep.check("answers-in-time").data
    assert t["compute_ms"]["n"] == t["latency_ms"]["n"] == 2000  # two runs
    c = rep.check("cct").data
    assert c["cct_s"] > c["uncontrolled_s"] and c["method"].startswith("in-process")


@pytest.mark.parametrize("defect, check, words", [
    ("wrong_answers", "wire-contract", "answers measurement 1, never published"),
    ("nan", "wire-contract", "non_finite"),
    ("version", "wire-contract", "wire contract v1: this plant speaks v2"),
    ("wrong_t", "wire-contract", "t = 0.0, not the measurement's t"),
    ("twice", "one-answer-each", "answered 2 times, published 1 time"),
    ("silent", "answers-every-measurement", "3 unanswered in a row"),
    ("slow", "answers-in-time", "exceeds twice the p90 bound"),
    ("stale_crash", "late-republish", "exited with code 3"),
    ("fresh_repeat", "republish", "not the cached reply byte for byte"),
    ("answer_stale", "late-republish", "is stale, to be ignored"),
    ("no_exit", "exits", "still running 5 s after the end event"),
])
def test_broken_external_controller_fails_the_right_check(defect, check, words):
    rep = grade(external(defect))
    assert not rep.passed
    assert check in failed(rep), rep.table()
    assert words in rep.check(check).detail
    assert rep.check("starts").passed


def test_broken_defects_are_isolated():
    """A controller wrong in one way fails that check only (no cascade)."""
    for defect, only in (("wrong_t", {"wire-contract", "answers-every-measurement"}),
                         ("twice", {"one-answer-each"})):
        rep = grade(external(defect))
        assert failed(rep) == only, rep.table()


def test_every_answer_invalid_fails_and_judges_nothing_on_nothing():
    """No valid answer: the checks that judge answers skip, with the reason; nothing
    passes on what it did not see, and the controller fails."""
    rep = grade(external("all_invalid"))
    assert not rep.passed
    assert failed(rep) == {"wire-contract", "answers-every-measurement"}, rep.table()
    a = rep.check("answers-every-measurement")
    assert a.data["valid"] == 0 and a.data["invalid"] == a.data["published"] == 1000
    for name in ("republish", "deterministic", "within-rating", "fault-frames",
                 "sequence-gap", "late-republish"):
        c = rep.check(name)
        assert c.status == "skip", (name, c.detail)
        assert "wire-contract" in c.detail
    assert "PASS " not in rep.table().replace("PASS  starts", "").replace(
        "PASS  one-answer-each", "").replace("PASS  answers-in-time", "").replace(
        "PASS  exits", "")


def test_a_slow_run_says_its_payloads_were_late():
    rep = grade(external("slow"), timeout=0.1)
    c = rep.check("wire-contract")
    assert rep.check("answers-every-measurement").status == "fail"
    assert c.status == "pass" and "after their measurement's timeout" in c.detail, c.detail
    assert rep.check("within-rating").status == "skip"


def test_a_moved_fault_is_said_with_its_instant_and_why():
    from swingloop.check.records import fault_note, kit_scenario

    scn = resolve("twoarea_smes")
    k = kit_scenario(scn, Controller("smes", law="fuzzy"), 1.0)
    note = fault_note(scn, k)
    assert f"fault moved to {k.fault.t_fault:g}" in note and "does not fit" in note
    assert fault_note(resolve("paper_smes"), kit_scenario(
        resolve("paper_smes"), Controller("smes", law="fuzzy"), 1.0)) == ""
    # an impaired uplink is not silently ignored: made ideal for the probes, and said
    lossy = resolve("paper_smes").replace(uplink__delay=0.01, uplink__drop=0.05)
    k = kit_scenario(lossy, Controller("smes", law="fuzzy"), 1.0)
    assert k.channel("smes", "up").delay == 0 and k.channel("smes", "down").delay == 0.028
    assert "uplink made ideal" in fault_note(lossy, k)
    kept = kit_scenario(lossy, Controller("smes", law="fuzzy"), 1.0, keep_uplink=True)
    assert kept.channel("smes", "up").delay == 0.01  # the realtime run keeps it


def test_ignoring_a_republish_fails_republish():
    rep = grade(external("no_repeat"), timeout=0.5)
    assert failed(rep) == {"republish"}, rep.table()
    assert "no answer within 0.5 s" in rep.check("republish").detail


def test_silent_controller_is_bounded_and_skips_the_rest():
    rep = grade(external("silent"), timeout=0.5)
    a = rep.check("answers-every-measurement")
    assert a.data["answered"] == 0 and a.data["published"] == 3
    assert rep.check("deterministic").status == "skip"


def test_nan_fails_on_fault_frames_too():
    rep = grade(external("nan"))
    assert {"wire-contract", "fault-frames"} <= failed(rep)
    assert rep.check("wire-contract").data["violations"]["non_finite"] > 0


def test_raising_law_is_named():
    rep = grade(Controller("smes", law="tests.laws:Raises"))
    assert "answers-every-measurement" in failed(rep)
    detail = rep.check("answers-every-measurement").detail
    assert "tests.laws:Raises" in detail and "ZeroDivisionError" in detail
    assert rep.check("answers-every-measurement").data["answered"] == 300  # t <= 0.3 s


def test_broken_controller_cli_exit_1_and_junit_failure(run_cli, tmp_path):
    xml = tmp_path / "check.xml"
    r = run_cli("check-controller", "smes", "paper_smes", "--junit", str(xml), "--",
                sys.executable, BROKEN, "version", timeout=120)
    assert r.returncode == 1, r.stdout + r.stderr
    assert "FAIL  wire-contract" in r.stdout
    fails = ET.parse(xml).getroot().findall(".//testcase/failure/..")
    assert [c.get("name") for c in fails] == ["answers-every-measurement", "wire-contract"]
    assert "wire contract v1" in fails[1].find("failure").text


def test_external_cct_by_bisection(run_cli, tmp_path):
    js = tmp_path / "cct.json"
    r = run_cli("check-controller", "smes", "--cct", "--tol", "0.02", "--window", "1",
                "--json", str(js), "--", sys.executable, *EXAMPLE, timeout=240)
    assert r.returncode == 0, r.stdout + r.stderr
    c = {c["name"]: c for c in json.loads(js.read_text())["checks"]}["cct"]["data"]
    assert c["cct_s"] >= c["uncontrolled_s"] - 0.02
    assert c["method"].startswith("bisection") and c["evaluations"] >= 3


@pytest.mark.parametrize("args, words", [
    ((), "name the controller"),
    (("--law", "fuzzy", "--", "true"), "one controller at a time"),
    (("--law", "no_such_law"), "'no_such_law' is not a registered law"),
    (("--law", "fuzzy", "--duration", "0.01"), "need at least 50"),
    (("--law", "fuzzy", "no_such_scenario"), "no scenario file"),
])
def test_bad_usage_exit_2(run_cli, args, words):
    r = run_cli("check-controller", "smes", *args, timeout=60)
    assert r.returncode == 2, r.stdout + r.stderr
    assert words in r.stderr


def test_unknown_device_exit_2(run_cli):
    r = run_cli("check-controller", "statcom", "--law", "fuzzy", timeout=60)
    assert r.returncode == 2 and "invalid choice: 'statcom'" in r.stderr


def test_shell_command_words():
    assert shell_command([]) is None
    assert shell_command(["python x.py --k 1"]) == "python x.py --k 1"
    assert shell_command(["python", "my file.py"]) == "python 'my file.py'"


def test_bisect_cct():
    assert bisect_cct(lambda t: t <= 0.3, 1.0, 1e-3)[:2] == (pytest.approx(0.3, abs=1e-3),
                                                           True)
    assert bisect_cct(lambda t: True, 1.0, 1e-3) == (1.0, False, 1)
    cct, bounded, evals = bisect_cct(lambda t: t <= 0.3, 1.0, 1e-3, guess=0.29)
    assert bounded and abs(cct - 0.3) <= 1e-3


def _plant_summary(**over: object) -> dict:
    p = {"completed": True, "measurements_published": 1001, "overruns": 0,
         "max_late_ms": 0.2, "timing": {"trustworthy": True, "why": "within"},
         "rtt_ms": {"smes": {"n": 1000, "p50": 0.3, "p90": 0.4, "p99": 0.6, "max": 0.9}},
         "answer_gaps": {}, "downlink": {"smes": {"sent": 1000, "dropped": 10}},
         "applied": {"smes": 950}, "superseded": {"smes": 30}, "stale_at_device": {},
         "pending_at_end": {"smes": 10}, "forged": {}, "stale": {}, "watchdog": {},
         "ignored_while_held": {}}
    p.update(over)
    return p


def test_realtime_grades_from_the_plants_summary():
    by = {c.name: c for c in grade_realtime(_plant_summary(), "smes", 0.001)}
    assert list(by) == list(RT_CHECKS) and all(c.passed for c in by.values()), by
    late = _plant_summary(rtt_ms={"smes": {"n": 1000, "p50": 0.3, "p90": 0.9, "p99": 1.4,
                                           "max": 3.0}})
    by = {c.name: c for c in grade_realtime(late, "smes", 0.001)}
    assert by["rt-answers-in-period"].status == "fail" and by["rt-jitter"].status == "fail"
    # an answer unaccounted for (taken in, then neither applied nor held nor lost) fails
    by = {c.name: c for c in grade_realtime(_plant_summary(applied={"smes": 949}), "smes",
                                            0.001)}
    assert by["rt-applied-as-held"].status == "fail"
    # an impaired uplink: graded against the frames it delivered, not all that were taken
    lossy = _plant_summary(uplink={"smes": {"delivered": 950}},
                           rtt_ms={"smes": {"n": 948, "p50": 0.3, "p90": 0.4, "p99": 0.6,
                                            "max": 0.9}})
    by = {c.name: c for c in grade_realtime(lossy, "smes", 0.001)}
    assert by["rt-answers-in-period"].passed, by["rt-answers-in-period"].detail
    assert "948 of 950 measurements its uplink delivered" in by["rt-answers-in-period"].detail
    # an untrustworthy plant judges nobody: the rest skip, with the reason
    bad = _plant_summary(timing={"trustworthy": False, "why": "2 % of steps overran"})
    by = {c.name: c for c in grade_realtime(bad, "smes", 0.001)}
    assert by["rt-timing"].status == "fail"
    assert all(by[n].status == "skip" and "not trustworthy" in by[n].detail
               for n in RT_CHECKS[1:])
    # a stall in one window of three: the round trips are judged over the other two, from
    # the plant's per-window tally (a late answer there fails), the rest skip
    stretch = {"from_s": 10.0, "to_s": 20.0, "windows": 1, "steps": 10000, "overruns": 90,
               "worst_late_ms": 243.0}
    timing = {"trustworthy": False, "why": "a step woke 243 ms late",
              "windows": {"count": 3, "trustworthy": 2, "untrustworthy": 1,
                          "stretches": [stretch], "text": "untrustworthy: 10-20 s, ..."}}
    for p99, passed in ((0.6, True), (1.4, False)):
        tally = {"windows": 3, "windows_trustworthy": 2, "devices": {"smes": {
            "frames": 20000, "gaps": 0,
            "rtt_ms": {"n": 19998, "p50": 0.3, "p90": 0.4, "p99": p99, "max": 2.0}}}}
        by = {c.name: c for c in grade_realtime(_plant_summary(
            timing=timing, trusted_windows=tally), "smes", 0.001)}
        assert by["rt-timing"].status == "fail" and "10-20 s" in by["rt-timing"].detail
        assert by["rt-answers-in-period"].passed is passed
        assert "over the 2 trustworthy windows of 3" in by["rt-answers-in-period"].detail
        assert "19998 of 20000" in by["rt-answers-in-period"].detail
        assert by["rt-applied-as-held"].status == "skip"


def test_realtime_kit_run_is_graded_and_accounts_for_every_answer():
    rep = grade(Controller("smes", law="fuzzy"), clock="realtime")
    names = [c.name for c in rep.checks]
    assert names == [*LAW_GRADED, *RT_CHECKS]
    assert "realtime" in rep.clock
    timing = rep.check("rt-timing")
    held = rep.check("rt-applied-as-held")
    if timing.passed:  # a loaded machine may make the plant's own timing untrustworthy
        d = held.data
        assert held.passed, held.detail
        assert d["applied"] + d["superseded"] + d["overtaken"] + d["pending"] + d["lost"] \
            == d["taken"] >= 995
    else:
        assert held.status == "skip"
