"""The parameter table: every group's declarations as Markdown (what `swingloop params`
prints and docs/MODEL.md holds)."""

from __future__ import annotations

from bus.params import markdown_table
from bus.scenario import Scenario, group_types
from controller_node.law import law_sections
from plant_node.model import plant_sections


def params_table() -> str:
    """Every parameter group, the plant models' and the laws' own groups included (what
    `swingloop params` prints)."""
    return markdown_table([*group_types().values(), *plant_sections().values(),
                           *law_sections(Scenario()).values()])
