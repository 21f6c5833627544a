"""Control laws as plug-ins: the protocol, the registry, and building a law for a device.

A law is a class constructed with ``(scenario, device)`` that has::

    initial_state() -> state
    step(state, frame, dt) -> (state, command)  or  (state, command, estimate)

``frame`` is a :class:`swingloop.bus.messages.Frame` (the bus-M measurement, the command vector in
force, simulated time ``t`` in s), ``dt`` the control period in s, ``command`` the device's
fields in device-table order (``(u_P, u_Q)`` for the SMES, ``(u,)`` for the SSSC; pu), and
``estimate`` an optional ``(delta rad, omega rad/s, valid)`` for recording and viewing. A
step must be pure: everything it remembers lives in ``state``. The estimators of
``controller_node.estimation`` are there to use: ``estimate_frame`` gives an ``est`` with
``est.delta`` the line power angle in rad and ``est.omega`` its rate, the machine's speed
deviation from synchronous speed in rad/s (0 in steady state; the trajectory CSV's
``omega`` column is instead the rotor speed in pu, 1.0 synchronous).

Optional class attributes: ``DEVICES`` (the device names the law can drive; default any)
and ``PARAMS`` (a :class:`swingloop.bus.params.Group` whose ``SECTION`` is ``"law.NAME"``: the law's
own parameters, read from the scenario's ``[law.NAME]`` table, validated like every other
group and listed by ``swingloop params``). A law reads them with :func:`params`.

Optional: ``kernel()`` returning a compiled form (``controller_node.kernels.Kernel``, or
None for settings that have none); a law with one runs in the trajectory engine and the
lanes as well as on the step engine, one without runs on the step engine only.

A law is found by its registered name (entry point group ``swingloop.controllers``; the
built-ins are registered in this project's pyproject.toml), by ``"package.module:Class"``,
or by a factory prefix: ``"fmu:PATH.fmu"`` (controller_node.fmu).
"""

from __future__ import annotations

import difflib
import importlib
import traceback
from typing import Any, Protocol

from swingloop.bus import plugins
from swingloop.bus.devices import device as device_row
from swingloop.bus.errors import ParameterError, SwingloopError
from swingloop.bus.params import Group
from swingloop.bus.scenario import Scenario

ENTRY_POINT_GROUP = plugins.LAWS


class Law(Protocol):
    def __init__(self, scenario: Scenario, device: str) -> None: ...
    def initial_state(self) -> Any: ...
    def step(self, state: Any, frame: Any, dt: float) -> tuple[Any, ...]: ...


class LawError(SwingloopError):
    """A law that cannot be loaded, or whose step failed (the message names the law)."""


def registered() -> dict[str, str]:
    """Registered law names -> "module:Class" (installed packages' entry points, read once
    per process)."""
    return plugins.registered(ENTRY_POINT_GROUP)


def _import(spec: str, where: str) -> type:
    try:
        obj: Any = plugins.load(spec)
    except (ImportError, AttributeError) as e:
        hint = ""
        if isinstance(e, ModuleNotFoundError) and e.name == spec.partition(":")[0]:
            hint = ("; a module of your own is found on the path Python searches: run from "
                    "its folder with PYTHONPATH=. (or install it)")
        raise ParameterError(f"{where} = {spec!r}: cannot load it ({type(e).__name__}: {e})"
                             + hint) from None
    except SyntaxError as e:  # the module is there but is no Python: where
        raise ParameterError(f"{where} = {spec!r}: cannot load it: {e.msg} in {e.filename}, "
                             f"line {e.lineno}") from None
    except Exception as e:  # the module raised while it was imported: what and where
        last = traceback.extract_tb(e.__traceback__)[-1]
        raise ParameterError(f"{where} = {spec!r}: cannot load it: importing it raised "
                             f"{type(e).__name__}: {e} ({last.filename}, line {last.lineno})"
                             ) from None
    if not isinstance(obj, type):
        raise ParameterError(f"{where} = {spec!r} is not a class")
    return obj


# law factories by prefix: "fmu:PATH" is the law class of that FMU file (an optional extra:
# the module, and FMPy, are imported only when a scenario names one)
FACTORIES = {"fmu": "controller_node.fmu:fmu_law"}


def from_factory(spec: str, where: str) -> type:
    """The law class a factory prefix makes (``fmu:PATH``); a missing extra is named."""
    prefix, _, arg = spec.partition(":")
    module, _, attr = FACTORIES[prefix].partition(":")
    try:
        make = getattr(importlib.import_module(module), attr)
    except ImportError as e:
        raise ParameterError(f"{where} = {spec!r}: {prefix} laws need the swingloop[{prefix}] "
                             f"extra ({e})") from None
    return make(arg)


def load(spec: str, where: str = "law") -> type:
    """The law class of a registered name, of ``"package.module:Class"``, or of a factory
    prefix (``"fmu:PATH"``)."""
    if spec.partition(":")[0] in FACTORIES:
        return from_factory(spec, where)
    if ":" in spec:
        return _import(spec, where)
    names = registered()
    if spec not in names:
        close = difflib.get_close_matches(spec, list(names), n=1)
        hint = f"did you mean {close[0]!r}? " if close else ""
        raise ParameterError(f"{where} = {spec!r} is not a registered law ({hint}known: "
                             f"{', '.join(sorted(names)) or 'none'}; or package.module:Class)")
    return _import(names[spec], where)


def params_group(cls: type) -> type[Group] | None:
    group = getattr(cls, "PARAMS", None)
    if group is None:
        return None
    if not (isinstance(group, type) and issubclass(group, Group)
            and group.SECTION.startswith("law.")):
        raise ParameterError(f"law {cls.__name__}: PARAMS must be a bus.params.Group whose "
                             "SECTION is 'law.NAME'")
    return group


def params(cls: type, scn: Scenario) -> Any:
    """A law's own parameters from the scenario's ``[law.NAME]`` table (defaults otherwise);
    errors name ``law.NAME.key``."""
    group = params_group(cls)
    if group is None:
        return None
    return group.from_mapping(scn.law_table(group.SECTION[4:]))


def make_law(scn: Scenario, device: str, spec: str | None = None) -> tuple[str, Law]:
    """(name, law instance) driving ``device``: ``spec`` or the scenario's ``control.<device>``."""
    row = device_row(device)
    where = f"control.{device}"
    spec = scn.control.law(device) if spec is None else spec
    cls = load(spec, where)
    can = getattr(cls, "DEVICES", None)
    if can is not None and row.name not in can:
        raise ParameterError(f"{where} = {spec!r}: this law drives {', '.join(can)}, "
                             f"not {row.name}")
    params(cls, scn)  # validate its table before building it
    try:
        law = cls(scn, row.name)
    except SwingloopError:
        raise
    except (TypeError, ValueError, ArithmeticError) as e:
        raise LawError(f"law {spec!r} for {row.name} could not be built: "
                       f"{type(e).__name__}: {e}") from None
    return spec, law


def law_sections(scn: Scenario) -> dict[str, type[Group]]:
    """The parameter groups of every registered law and of the scenario's chosen ones."""
    out: dict[str, type[Group]] = {}
    specs = set(registered()) | {scn.control.law(d) for d in scn.control.device_list}
    for spec in sorted(specs):
        group = params_group(load(spec))
        if group is not None:
            out[group.SECTION[4:]] = group
    return out


def check_scenario(scn: Scenario, *, skip: tuple[str, ...] = ()) -> None:
    """Every law in the loop loads, can drive its device and accepts its parameters; every
    ``[law.NAME]`` table belongs to a known law. Devices in ``skip`` (driven by an external
    controller) are not checked."""
    known = law_sections(scn)
    for name, _ in scn.law:
        if name not in known:
            raise ParameterError(f"unknown table [law.{name}] (laws with parameters: "
                                 f"{', '.join(sorted(known)) or 'none'})")
        known[name].from_mapping(scn.law_table(name))
    for d in scn.control.device_list:
        if d not in skip:
            make_law(scn, d)
