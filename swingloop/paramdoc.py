"""The parameter table: every group's declarations as Markdown (what `swingloop params`
prints and docs/MODEL.md holds), with one scenario's values beside them on request."""

from __future__ import annotations

from typing import Any

from controller_node.law import law_sections
from plant_node.model import model_class, plant_group, plant_sections
from swingloop.bus.params import markdown_table
from swingloop.bus.scenario import Scenario, group_types


def params_table(scn: Scenario | None = None) -> str:
    """Every parameter group, the plant models' and the laws' own groups included (what
    `swingloop params` prints); with ``scn``, a column of its values beside the defaults
    (:func:`scenario_values`)."""
    groups = [*group_types().values(), *plant_sections().values(),
              *law_sections(scn or Scenario()).values()]
    if scn is None:
        return markdown_table(groups)
    return markdown_table(groups, scenario_values(scn), label=f"in {scn.name}")


def scenario_values(scn: Scenario) -> dict[str, Any]:
    """Every parameter's value in ``scn`` (key ``SECTION.name``): its groups, its plant
    model's ``[plant.NAME]`` tables and every law's ``[law.NAME]`` table, defaults filled in
    (another model's tables are absent: that scenario cannot set them)."""
    groups = [getattr(scn, sec) for sec in group_types()]
    groups += [plant_group(scn, name) for name in getattr(model_class(scn.plant.model),
                                                          "SECTIONS", {})]
    groups += [g.from_mapping(scn.law_table(name)) for name, g in law_sections(scn).items()]
    return {f"{g.SECTION}.{k}": v for g in groups for k, v in g.to_dict().items()}
