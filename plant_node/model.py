"""The plant-model seam: what the loop engine, the nodes, the recorder and the viewer need of
a power system, and the registry that picks one by ``[plant] model``.

A plant model is a stateful stepper on Python floats over simulated time (grid step ``h``):

- ``devices``: the names (from ``swingloop.bus.devices``) of the actuators it has; its command
vector
  ``u`` has every table device's fields (devices it lacks are held at zero);
- ``output()`` -> outputs at the current grid instant ``t = k h`` (opaque to the engine);
- ``frame(out)`` -> the measurement frame values (``swingloop.bus.messages.FRAME_FIELDS`` order);
- ``truth(out)`` -> (line angle rad, speed deviation rad/s), for the in-process ``ideal``
  estimator only;
- ``TRUTH``: its truth message (``swingloop.bus.messages.truth_type``: PlantState's fields and the
  model's own), ``state(out)`` -> the model's own fields and ``fault`` (recording and
  viewing only; :func:`truth_fields` adds the rest);
- ``apply(u)`` -> holds ``u`` from the next step on, clamped to each device's rating;
  returns the devices that were clamped; ``step()`` advances by ``h``;
- ``angle``, ``t_fault``: what the swing monitor watches; ``fault_on()``: the fault now;
- ``describe(scn)`` (static) -> :class:`Description`: the operating point, the event and
  the monitored angle in words, for reports and the CCT definition;
  ``csv_columns`` and ``csv_row(out, u)``: the trajectory file; ``angle_column``: the
  column of the monitored angle (rad), which the studies and reports compare.

A model's own parameters are ``[plant.NAME]`` tables of the scenario: the class lists
their groups in ``SECTIONS`` (NAME -> group, each ``SECTION = "plant.NAME"``) and reads them
with :func:`plant_group`; a table the chosen model does not declare is an error.

The single-machine system (``smib``, :class:`plant_node.plant.Plant`) is the first
implementation, a PSS/E case (``psse``, :mod:`swingloop.pssenet.plant`) the second. Models are
found by name through the entry-point group ``swingloop.plants`` (``NAME = "module:Class"``,
this project's in its pyproject.toml), so a further one is a package with such a class and
one entry point; the class names its small-signal analysis in ``SMALL_SIGNAL``
(``"module:function"``, scn -> modes).
"""

from __future__ import annotations

import difflib
from collections.abc import Callable, Sequence
from typing import Any, NamedTuple, Protocol

from swingloop.bus import plugins
from swingloop.bus.errors import ParameterError
from swingloop.bus.params import Group
from swingloop.bus.scenario import Scenario


class Description(NamedTuple):
    """What a report says of a scenario's plant."""

    p0: float  # the loading figure, pu (smib: P0; psse: P_A, the power into M from side A)
    operating_point: str  # e.g. "P0 = 0.58 pu"
    event: str  # e.g. "bolted 3-phase fault at bus S, self-clearing"
    angle: str  # what the swing monitor watches, e.g. "delta"


class PlantKernel(NamedTuple):
    """A plant model's compiled form, for the trajectory engine (``swingloop.engine.kernel``): the
    module ``module`` defines the compiled ``kernel_network(pd, u, net, t, t_on, t_off)``
    (the network under the command vector u from grid time t on, into ``net``),
    ``kernel_outputs(pd, net, x, t, t_on, t_off, out)`` (the outputs row at t: ``K_CSV``
    values that are the CSV row between t and the commands, the frame at ``K_FRAME``, the
    truth at ``K_TRUTH``), ``kernel_advance(pd, net, x, t, h, t_on, t_off)`` (x in place
    over [t, t + h)) and ``kernel_angle(x)`` (the swing monitor's angle). The outputs and
    the advance return False when the model's network did not solve (a nonlinear one:
    the run stops there, and ``unsolved(t)`` is the error naming why). A model class
    with a ``kernel(scn, clear)`` classmethod returning one runs in the trajectory engine
    and the lanes; one without runs on the step engine."""

    module: str
    pd: tuple[Any, ...]  # the model's arrays
    net: Any  # the network array (a template: the engine copies it)
    x0: Any  # the pre-fault state, float64
    t_on: float
    t_off: float
    n_out: int  # the outputs row's length
    n_csv: int  # K_CSV
    angle0: float  # the monitor's reference angle at x0
    # the error of a network solution that failed at t (s); None: the network is linear
    unsolved: Callable[[float], Exception] | None = None


class PlantModel(Protocol):
    name: str
    TRUTH: Any  # its truth message, a bus.messages.PlantState
    devices: tuple[str, ...]
    z_th: float  # |Z_th| at the device bus before the fault, without devices (pu)
    csv_columns: tuple[str, ...]
    angle_column: str  # the CSV column of the monitored angle (rad)
    h: float
    k: int
    u: tuple[float, ...]
    counters: Any  # .steps, .clamped (per device)

    @property
    def t(self) -> float: ...
    @property
    def t_fault(self) -> float: ...
    @property
    def angle(self) -> float: ...
    def fault_on(self) -> bool: ...
    def output(self) -> Any: ...
    def frame(self, out: Any) -> tuple[float, ...]: ...
    def truth(self, out: Any) -> tuple[float, float]: ...
    def angle_m(self, out: Any) -> float: ...  # V_M's angle, network frame (synchrophasor)
    def state(self, out: Any) -> dict[str, Any]: ...  # the TRUTH message's own fields
    def apply(self, u: Sequence[float]) -> tuple[str, ...]: ...
    def step(self) -> None: ...
    def csv_row(self, out: Any, u: Sequence[float]) -> tuple[float, ...]: ...


PLANT_GROUP = plugins.PLANTS


def registered() -> dict[str, str]:
    """Registered plant-model names -> "module:Class" (entry points, read once a process)."""
    return plugins.registered(PLANT_GROUP)


_load = plugins.load


def small_signal(scn: Scenario) -> tuple[list[Any], Any, str]:
    """The scenario's plant linearised at its pre-fault equilibrium (no devices)."""
    cls = model_class(scn.plant.model)  # an unknown model is an error naming the key
    spec = getattr(cls, "SMALL_SIGNAL", None)
    if spec is None:
        raise ParameterError(f"plant.model = {scn.plant.model!r} has no small-signal analysis")
    return _load(spec)(scn)


def nominal_frequency(scn: Scenario) -> float:
    """The scenario's plant's nominal frequency (Hz): its class's ``nominal_hz(scn)``."""
    return float(model_class(scn.plant.model).nominal_hz(scn))


def model_class(name: str) -> Any:
    """The class registered as ``name``; an unknown name is an error naming the key."""
    models = registered()
    spec = models.get(name)
    if spec is None:
        close = difflib.get_close_matches(name, list(models), n=1)
        hint = f"did you mean {close[0]!r}? " if close else ""
        raise ParameterError(f"plant.model = {name!r} is not a plant model ({hint}known: "
                             f"{', '.join(sorted(models)) or 'none: is swingloop installed?'})")
    return _load(spec)


def plant_sections() -> dict[str, type[Group]]:
    """The ``[plant.NAME]`` groups of every registered model, by SECTION."""
    out: dict[str, type[Group]] = {}
    for name in registered():
        for group in getattr(model_class(name), "SECTIONS", {}).values():
            out[group.SECTION] = group
    return out


def check_tables(scn: Scenario) -> None:
    """Every ``[plant.NAME]`` table belongs to the chosen model and its values are valid."""
    sections = getattr(model_class(scn.plant.model), "SECTIONS", {})
    for name, _ in scn.plant_tables:
        if name not in sections:
            raise ParameterError(f"unknown table [plant.{name}] for plant.model = "
                                 f"{scn.plant.model!r} (its tables: "
                                 f"{', '.join(sections) or 'none'})")
        sections[name].from_mapping(scn.plant_table(name))


def plant_group(scn: Scenario, name: str) -> Any:
    """The scenario's ``[plant.NAME]`` group of its model, defaults filled in."""
    group = model_class(scn.plant.model).SECTIONS[name]
    return group.from_mapping(scn.plant_table(name))


def csv_columns(scn: Scenario) -> tuple[str, ...]:
    """The trajectory file's columns for the scenario's plant: the class's ``csv_columns``,
    or its ``columns(scn)`` where they depend on the case (a network read from files)."""
    cls = model_class(scn.plant.model)
    columns = getattr(cls, "columns", None)
    return tuple(columns(scn)) if columns is not None else tuple(cls.csv_columns)


# the truth fields of a model of several machines (its TRUTH declares them after its own
# name; :func:`machine_truth` fills them), which the viewer draws machine by machine
MACHINE_TRUTH: tuple[tuple[str, Any, str, str], ...] = (
    ("machines", tuple[str, ...], "-", "the machines' names, in the order of the next two"),
    ("delta_coi", tuple[float, ...], "rad",
     "each machine's rotor angle from the inertia centre, sum(M_i delta_i) / sum(M_i)"),
    ("omega", tuple[float, ...], "pu", "each machine's rotor speed"))


def machine_truth(names: tuple[str, ...], delta: Any, omega: Any, inertia: Any
                  ) -> dict[str, Any]:
    """The :data:`MACHINE_TRUTH` fields of machines with these names, rotor angles (rad),
    speeds (pu) and inertia weights (any common unit)."""
    d = [float(v) for v in delta]
    m = [float(v) for v in inertia]
    coi = sum(a * b for a, b in zip(d, m, strict=True)) / sum(m)
    return {"machines": names, "delta_coi": tuple(a - coi for a in d),
            "omega": tuple(float(w) for w in omega)}


def truth_fields(model: PlantModel, out: Any) -> dict[str, Any]:
    """Every field of the model's truth message (``model.TRUTH``) at ``out``: its name, the
    angle the swing monitor watches, the estimators' truth (``truth(out)``), and its own
    (``state(out)``)."""
    line, rate = model.truth(out)
    return {"model": model.name, "monitored": model.angle, "line_angle": line,
            "line_rate": rate, **model.state(out)}


def describe(scn: Scenario) -> Description:
    """The scenario's plant in words (operating point, event, monitored angle)."""
    return model_class(scn.plant.model).describe(scn)


def numerics_warnings(scn: Scenario) -> list[str]:
    """What the scenario's plant model says about the step (empty when it is fine)."""
    check = getattr(model_class(scn.plant.model), "numerics", None)
    return list(check(scn)) if check is not None else []


def make_model(scn: Scenario, *, clear: float | None = None) -> PlantModel:
    """The scenario's plant at its pre-fault equilibrium; ``clear`` overrides fault.clear."""
    check_tables(scn)
    model = model_class(scn.plant.model)(scn, clear=clear)
    for d in scn.control.device_list:
        if d not in model.devices:
            raise ParameterError(f"control.devices = {scn.control.devices!r}: the "
                                 f"{scn.plant.model} plant has no {d} (it has: "
                                 f"{', '.join(model.devices) or 'none'})")
    z = scn.network.z_th
    if z and abs(z - model.z_th) > 1e-6 * max(1.0, model.z_th):
        raise ParameterError(f"network.z_th = {z!r}: the {scn.plant.model} plant's |Z_th| "
                             f"at its device bus is {model.z_th!r} (the key is written by "
                             "swingloop for controllers: leave it out, or 0)")
    return model


def for_controllers(scn: Scenario) -> Scenario:
    """The scenario as controllers read it: ``network.z_th`` written from the plant, so a
    law can scale its output on any plant without the plant's code."""
    return scn.replace(network__z_th=make_model(scn.replace(network__z_th=0.0)).z_th)
