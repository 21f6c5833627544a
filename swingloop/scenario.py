"""Finding scenarios by name or path (the declarations and TOML loading live in bus.scenario).

Bundled scenarios are package data of the ``scenarios`` package, read with
``importlib.resources``, so they are found the same way from a checkout, an editable install
or a wheel.
"""

from __future__ import annotations

import tomllib
from importlib import resources
from pathlib import Path
from typing import Any

from swingloop.bus.errors import ParameterError, ScenarioError
from swingloop.bus.scenario import Scenario, load_scenario, scenario_from_dict

BUNDLED = resources.files("swingloop.scenarios")


def available() -> list[str]:
    """Names of the bundled scenarios."""
    return sorted(p.name[:-5] for p in BUNDLED.iterdir() if p.name.endswith(".toml"))


def bundled_text(name: str) -> str:
    """The TOML text of a bundled scenario."""
    return BUNDLED.joinpath(f"{name}.toml").read_text(encoding="utf-8")


def resolve(name_or_path: str | None, default: str = "uncontrolled") -> Scenario:
    """A scenario from a file path, or the name of a bundled scenario."""
    spec = name_or_path or default
    p = Path(spec)
    if p.suffix == ".toml" or p.is_file():  # a directory of that name is not a scenario
        return load_scenario(p)
    if spec in available():
        data: dict[str, Any] = tomllib.loads(bundled_text(spec))
        data.setdefault("name", spec)
        try:
            # the bundled cases' files beside it (a wheel's package data is a folder)
            return scenario_from_dict(data, source=f"bundled scenario {spec}",
                                      base_dir=Path(str(BUNDLED)))
        except ParameterError as e:
            raise ScenarioError(str(e)) from None
    raise ScenarioError(f"no scenario file {spec!r} and no bundled scenario of that name "
                        f"(bundled: {', '.join(available()) or 'none'})")
