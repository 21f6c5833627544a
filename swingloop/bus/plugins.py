"""Plug-ins found through entry points: control laws (``swingloop.controllers``) and plant
models (``swingloop.plants``). A package adds one by naming ``NAME = "module:Attribute"`` in
its own ``pyproject.toml`` under the group; nothing in swingloop lists them by hand."""

from __future__ import annotations

import functools
import importlib
from importlib.metadata import entry_points
from typing import Any

LAWS = "swingloop.controllers"
PLANTS = "swingloop.plants"


@functools.cache
def registered(group: str) -> dict[str, str]:
    """The group's names -> "module:Attribute" (installed packages' entry points, read once
    a process)."""
    return {ep.name: ep.value for ep in entry_points(group=group)}


def load(spec: str) -> Any:
    """The object ``spec`` ("module:Attribute", the attribute may be dotted) names; its
    import errors propagate (the callers name the key that asked for it)."""
    module, _, attr = spec.partition(":")
    obj: Any = importlib.import_module(module)
    for part in attr.split("."):
        obj = getattr(obj, part)
    return obj
