"""The kit's report: the terminal table, JSON and JUnit XML."""

from __future__ import annotations

import json
import xml.etree.ElementTree as ET
from collections import Counter
from dataclasses import asdict, dataclass
from typing import Any

from swingloop.check.base import FAIL, PASS, SKIP, Check

# -- the kit -------------------------------------------------------------------------------------


@dataclass
class Report:
    device: str
    controller: str
    kind: str
    scenario: str
    duration_s: float
    measurements: int
    fault_s: tuple[float, float]
    checks: list[Check]
    wall_s: float = 0.0
    fault_note: str = ""  # why the graded run is not the scenario as given (fault, uplink)
    withheld: int = 0  # measurements taken but withheld on purpose (the gap probe)
    clock: str = "lockstep"

    @property
    def passed(self) -> bool:
        return all(c.passed for c in self.checks)

    def check(self, name: str) -> Check:
        for c in self.checks:
            if c.name == name:
                return c
        raise KeyError(name)

    def failed(self) -> list[str]:
        return [c.name for c in self.checks if c.status == FAIL]

    def to_dict(self) -> dict[str, Any]:
        d = asdict(self)
        d["passed"] = self.passed
        d["failed"] = self.failed()
        return d

    def table(self) -> str:
        """The terminal report: a header, one row per check, a verdict line."""
        w = max(len(c.name) for c in self.checks)
        on, off = self.fault_s
        held = f" ({self.withheld} more withheld: the gap probe)" if self.withheld else ""
        lines = [f"check-controller: {self.device} <- {self.controller}",
                 f"scenario {self.scenario}: {self.duration_s:g} s simulated, {self.clock}, "
                 f"{self.measurements} measurements published{held}, fault "
                 f"{on:.3f}-{off:.3f} s"]
        if self.fault_note:
            lines.append(f"  note: {self.fault_note}")
        lines += [f"  {c.status.upper():4}  {c.name:{w}}  {_one_line(c.detail)}"
                  for c in self.checks]
        n = Counter(c.status for c in self.checks)
        lines.append(f"{'PASS' if self.passed else 'FAIL'}: {len(self.checks)} checks, "
                     f"{n[PASS]} passed, {n[FAIL]} failed, {n[SKIP]} not evaluated "
                     f"[{self.wall_s:.1f} s]")
        return "\n".join(lines)

    def junit(self) -> str:
        """JUnit XML: one testcase per check; a failure or a skip carries the detail."""
        n = Counter(c.status for c in self.checks)
        suite = ET.Element("testsuite", name=f"swingloop.check-controller.{self.device}",
                           tests=str(len(self.checks)), failures=str(n[FAIL]), errors="0",
                           skipped=str(n[SKIP]), time=f"{self.wall_s:.3f}")
        props = ET.SubElement(suite, "properties")
        for k, v in (("controller", self.controller), ("scenario", self.scenario),
                     ("duration_s", self.duration_s), ("clock", self.clock),
                     ("measurements", self.measurements), ("withheld", self.withheld),
                     ("fault_note", self.fault_note)):
            ET.SubElement(props, "property", name=k, value=str(v))
        for c in self.checks:
            tc = ET.SubElement(suite, "testcase", name=c.name,
                               classname=f"swingloop.check_controller.{self.device}",
                               time=f"{c.wall_s:.6f}")
            if c.status == FAIL:
                ET.SubElement(tc, "failure", message=c.detail[:500],
                              type="CheckFailed").text = c.detail
            elif c.status == SKIP:
                ET.SubElement(tc, "skipped", message=c.detail[:500])
            else:
                ET.SubElement(tc, "system-out").text = c.detail
        root = ET.Element("testsuites", name="swingloop check-controller",
                          tests=str(len(self.checks)), failures=str(n[FAIL]))
        root.append(suite)
        ET.indent(root)
        return ET.tostring(root, encoding="unicode", xml_declaration=True) + "\n"


def _one_line(text: str) -> str:
    return " ".join(x.strip() for x in text.splitlines() if x.strip())


def write_json(report: Report, path: str) -> None:
    with open(path, "w", encoding="utf-8") as f:
        json.dump(report.to_dict(), f, indent=1, default=str)
        f.write("\n")


def write_junit(report: Report, path: str) -> None:
    with open(path, "w", encoding="utf-8") as f:
        f.write(report.junit())
