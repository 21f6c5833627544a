"""Generated blocks of the project's documents: text between ``<!-- NAME:start -->`` and
``<!-- NAME:end -->`` is rewritten from the code, so the documents stay true
(``python -m swingloop.docs`` rewrites those that need no study run; ``swingloop
reproduce`` the results)."""

from __future__ import annotations

from pathlib import Path
from typing import Any

from bus.params import markdown_table
from bus.scenario import Scenario, group_types
from controller_node.law import law_sections
from plant_node.model import model_class, plant_group, plant_sections, registered
from pssenet.declared import markdown as dyr_markdown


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


def truth_table() -> str:
    """Every plant model's truth message (``plant/state``): its schema name and fields
    after the common ones, from the models' own declarations."""
    rows = ["| model | message | its own fields (unit: meaning) |", "|---|---|---|"]
    for name in sorted(registered()):
        cls = model_class(name).TRUTH
        own = "; ".join(f"`{f}` ({unit}: {what})" for f, unit, what in cls.FIELDS)
        rows.append(f"| `{name}` | `{cls.__name__}` | {own} |")
    return "\n".join(rows)


def block(text: str, name: str) -> str:
    """The generated block ``name`` of a document (without its markers)."""
    a, b = f"<!-- {name}:start -->\n", f"<!-- {name}:end -->"
    i, j = text.index(a) + len(a), text.index(b)
    return text[i:j].rstrip("\n")


def replace_block(path: Path, name: str, body: str) -> None:
    """Rewrite block ``name`` of the file at ``path`` with ``body``."""
    text = path.read_text(encoding="utf-8")
    a, b = f"<!-- {name}:start -->\n", f"<!-- {name}:end -->"
    i, j = text.index(a) + len(a), text.index(b)
    path.write_text(text[:i] + body.rstrip("\n") + "\n" + text[j:], encoding="utf-8")


def main() -> None:
    """`python -m swingloop.docs`: rewrite the generated blocks that need no study run."""
    root = Path(__file__).resolve().parent.parent
    replace_block(root / "docs" / "MODEL.md", "params", params_table())
    replace_block(root / "docs" / "MODEL.md", "dyr-params", dyr_markdown())
    replace_block(root / "docs" / "WIRE.md", "truth", truth_table())
    print("docs/MODEL.md: parameter tables rewritten; docs/WIRE.md: the truth messages")


if __name__ == "__main__":
    main()
