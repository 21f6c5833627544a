"""Finding scenarios by name or path (the declarations and TOML loading live in bus.scenario)."""

from __future__ import annotations

from pathlib import Path

from bus.errors import ScenarioError
from bus.scenario import Scenario, load_scenario

SCENARIO_DIR = Path(__file__).resolve().parent.parent / "scenarios"


def available() -> list[str]:
    """Names of the bundled scenarios."""
    return sorted(p.stem for p in SCENARIO_DIR.glob("*.toml"))


def resolve(name_or_path: str | None, default: str = "uncontrolled") -> Scenario:
    """A scenario from a file path, or the name of a bundled scenario."""
    spec = name_or_path or default
    p = Path(spec)
    if p.suffix == ".toml" or p.exists():
        return load_scenario(p)
    bundled = SCENARIO_DIR / f"{spec}.toml"
    if bundled.exists():
        return load_scenario(bundled)
    raise ScenarioError(f"no scenario file {spec!r} and no bundled scenario of that name "
                        f"(bundled: {', '.join(available()) or 'none'})")
