"""Parameter declarations: every parameter once, with unit, allowed range, status and meaning.

A parameter group is a frozen dataclass whose fields are made with :func:`param`. The
declaration drives validation (type, finiteness, range), the consistency checks of the
group, scenario TOML loading (unknown keys are errors) and the tables in the docs and in
the recording's metadata.

Status (docs/MODEL.md): ``legible`` (read in the paper), ``inferred`` (from garbled
text), ``calibrated`` (a knob set to reproduce the paper's uncontrolled CCT), ``assumed``
(the paper is silent) and ``setting`` (a numerical or study setting, not physics).
"""

from __future__ import annotations

import dataclasses
import math
from collections.abc import Mapping
from dataclasses import dataclass, field
from typing import Any, ClassVar

from swingloop.bus.errors import ParameterError

STATUSES = ("legible", "inferred", "calibrated", "assumed", "setting", "derived")


def param(
    default: Any,
    *,
    unit: str,
    status: str,
    info: str,
    lo: float | None = None,
    hi: float | None = None,
    lo_open: bool = False,
    hi_open: bool = False,
    allow_inf: bool = False,
    choices: tuple[str, ...] | None = None,
) -> Any:
    """Declare one parameter (a dataclass field carrying its metadata)."""
    if status not in STATUSES:
        raise ValueError(f"unknown status {status!r}")
    meta = dict(unit=unit, status=status, info=info, lo=lo, hi=hi, lo_open=lo_open,
                hi_open=hi_open, allow_inf=allow_inf, choices=choices)
    return field(default=default, metadata=meta)


def _range_text(m: Mapping[str, Any]) -> str:
    lo = "-inf" if m["lo"] is None else f"{m['lo']:g}"
    hi = "inf" if m["hi"] is None else f"{m['hi']:g}"
    return f"{'(' if m['lo_open'] or m['lo'] is None else '['}{lo}, {hi}" \
           f"{')' if m['hi_open'] or m['hi'] is None else ']'}"


def _check_number(where: str, value: Any, m: Mapping[str, Any], kind: type) -> float | int:
    if isinstance(value, bool) or not isinstance(value, (int, float)):
        raise ParameterError(f"{where} = {value!r} has the wrong type: expected a number "
                             f"({kind.__name__}), got {type(value).__name__}")
    if kind is int and not isinstance(value, int):
        raise ParameterError(f"{where} = {value!r} has the wrong type: expected an integer")
    value = kind(value)
    if not math.isfinite(value) and not (m["allow_inf"] and math.isinf(value)):
        raise ParameterError(f"{where} = {value!r} is not finite")
    lo, hi = m["lo"], m["hi"]
    bad_lo = lo is not None and (value <= lo if m["lo_open"] else value < lo)
    bad_hi = hi is not None and (value >= hi if m["hi_open"] else value > hi)
    if bad_lo or bad_hi:
        unit = f" {m['unit']}" if m["unit"] != "-" else ""
        raise ParameterError(f"{where} = {value!r} is out of range {_range_text(m)}{unit}")
    return value


@dataclass(frozen=True)
class Group:
    """Base of a parameter group; ``SECTION`` is its TOML table name."""

    SECTION: ClassVar[str] = ""

    def __post_init__(self) -> None:
        for f in dataclasses.fields(self):
            m = f.metadata
            where = f"{self.SECTION}.{f.name}"
            value = getattr(self, f.name)
            if m.get("choices") is not None:
                if not isinstance(value, str) or value not in m["choices"]:
                    raise ParameterError(f"{where} = {value!r} is not one of "
                                         f"{', '.join(m['choices'])}")
                continue
            if isinstance(f.default, str):
                if not isinstance(value, str):
                    raise ParameterError(f"{where} = {value!r} has the wrong type: "
                                         "expected a string")
                continue
            if isinstance(f.default, bool):
                if not isinstance(value, bool):
                    raise ParameterError(f"{where} = {value!r} has the wrong type: "
                                         "expected true or false")
                continue
            kind = int if isinstance(f.default, int) else float
            object.__setattr__(self, f.name, _check_number(where, value, m, kind))
        self.check()

    def check(self) -> None:
        """Consistency checks across fields; raise ParameterError naming keys and values."""

    def fail(self, msg: str) -> None:
        raise ParameterError(f"[{self.SECTION}] {msg}")

    @classmethod
    def from_mapping(cls, data: Any) -> Group:
        """Build from a TOML table; unknown keys are errors naming the key."""
        if not isinstance(data, dict):
            raise ParameterError(f"[{cls.SECTION}] must be a table, got {data!r}")
        names = {f.name for f in dataclasses.fields(cls)}
        for key in data:
            if key not in names:
                raise ParameterError(f"unknown key {cls.SECTION}.{key} = {data[key]!r} "
                                     f"(known keys: {', '.join(sorted(names))})")
        return cls(**data)

    def to_dict(self) -> dict[str, Any]:
        return {f.name: getattr(self, f.name) for f in dataclasses.fields(self)}

    @classmethod
    def describe(cls) -> list[dict[str, Any]]:
        """One row per parameter: key, default, unit, range, status, meaning."""
        rows = []
        for f in dataclasses.fields(cls):
            m = f.metadata
            rng = ", ".join(m["choices"]) if m.get("choices") else (
                "" if isinstance(f.default, (bool, str)) else _range_text(m))
            rows.append(dict(key=f"{cls.SECTION}.{f.name}", default=f.default, unit=m["unit"],
                             range=rng, status=m["status"], info=m["info"]))
        return rows


def markdown_table(groups: list[type[Group]], values: dict[str, Any] | None = None,
                   label: str = "value") -> str:
    """The parameter table of the docs, generated from the declarations; with ``values``
    (key -> value, as ``SECTION.name``) a column ``label`` beside the default, in bold
    where it differs from it ("-" for a key it lacks)."""
    extra = values is not None
    lines = ["| key | default | " + (f"{label} | " if extra else "")
             + "unit | range | status | meaning |",
             "|---|---|" + ("---|" if extra else "") + "---|---|---|---|"]
    for g in groups:
        for r in g.describe():
            cell = "" if values is None else f"{_value_cell(r, values)} | "
            lines.append(f"| `{r['key']}` | {r['default']} | {cell}{r['unit']} | "
                         f"{r['range']} | {r['status']} | {r['info']} |")
    return "\n".join(lines)


def _value_cell(row: dict[str, Any], values: dict[str, Any]) -> str:
    if row["key"] not in values:
        return "-"
    v = values[row["key"]]
    return str(v) if v == row["default"] else f"**{v}**"
