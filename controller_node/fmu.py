"""Controllers delivered as FMUs: ``[control] smes = "fmu:PATH.fmu"`` (FMI 2.0 or 3.0
co-simulation, through FMPy; PATH relative to the scenario file).

Every frame the law sets the FMU's inputs from the frame, advances it by one communication
step (``doStep(t, h)``: t the FMU's own time, h the control period, or the time since the
frame it last answered when frames were missed) and reads the device's command from its
outputs. The mapping is the scenario's ``[law.fmu]`` table::

    [law.fmu]
    inputs = "omega_in = P_A, v = V_M"    # FMU input = frame value
    outputs = "u_P = yP, u_Q = yQ"        # device field = FMU output
    parameters = "K = 2.5, T = 0.05"      # FMU parameter = value (before initialisation)

A frame value is ``t`` (s), a frame field (``P_A P_B Q_A Q_B I_A I_B V_M``, pu) or a status
field (the commands in force: ``u_P u_Q u_sssc``). Without ``inputs``, every FMU input named
like a frame value is fed; without ``outputs``, the device's fields are read from outputs of
the same names. Inputs and outputs are Real (FMI 2.0) or Float64 (FMI 3.0) variables. Both
devices driven by FMUs share the table.

An FMU keeps its own state (FMI has no pure step): ``initial_state()`` resets and
re-initialises it, so each run starts from the FMU's start values. An FMU whose call fails,
or whose output is not finite, raises a :class:`LawError` naming the FMU, the call or the
variable, and the simulated time (in-process the run fails; in a controller node the
failure is counted and every later frame too: FMI allows only a reset then, which the next
run does). FMU laws run on the step engine (in-process,
lockstep, realtime) and in ``check-controller``; they have no compiled form.
"""

from __future__ import annotations

import atexit
import ctypes
import functools
import math
import shutil
import weakref
from dataclasses import dataclass
from pathlib import Path
from typing import Any, ClassVar

from fmpy import extract, read_model_description
from fmpy.fmi2 import FMU2Slave
from fmpy.fmi3 import FMU3Slave

from controller_node.law import LawError, params
from swingloop.bus.devices import STATUS_FIELDS
from swingloop.bus.devices import device as device_row
from swingloop.bus.errors import ParameterError
from swingloop.bus.frame import FRAME_FIELDS
from swingloop.bus.params import Group, param
from swingloop.bus.scenario import Scenario

FRAME_VALUES = ("t", *FRAME_FIELDS, *STATUS_FIELDS)  # what an input may be fed
REAL_TYPES = ("Real", "Float64")


@dataclass(frozen=True)
class FmuParams(Group):
    """How an FMU law's variables meet the frame and the device (see controller_node.fmu)."""

    SECTION = "law.fmu"
    inputs: str = param("", unit="-", status="setting",
                        info="FMU input = frame value, comma separated (default: every input "
                             "named like t, a frame field or a status field)")
    outputs: str = param("", unit="-", status="setting",
                         info="device field = FMU output, comma separated (default: outputs "
                              "named like the device's fields)")
    parameters: str = param("", unit="-", status="setting",
                            info="FMU variable = number, comma separated: start values set "
                                 "before initialisation (default: the FMU's own)")


def pairs(text: str, key: str) -> list[tuple[str, str]]:
    """``"a = b, c = d"`` as [(a, b), (c, d)]; errors name ``law.fmu.KEY``."""
    out = []
    for item in filter(None, (s.strip() for s in text.split(","))):
        left, eq, right = (s.strip() for s in item.partition("="))
        if not eq or not left or not right:
            raise ParameterError(f"law.fmu.{key} = {text!r}: {item!r} is not NAME = VALUE")
        out.append((left, right))
    names = [a for a, _ in out]
    dup = sorted({n for n in names if names.count(n) > 1})
    if dup:
        raise ParameterError(f"law.fmu.{key} = {text!r}: {', '.join(dup)} given twice")
    return out


@dataclass(frozen=True)
class Variable:
    name: str
    vr: int
    causality: str
    variability: str
    type: str
    start: str | None
    unit: str | None
    description: str | None


@functools.cache
def describe(path: str) -> tuple[str, str, tuple[Variable, ...]]:
    """(FMI version, co-simulation model identifier, variables) of an FMU file; errors name
    the file."""
    try:
        md = read_model_description(path)
    except Exception as e:  # noqa: BLE001 - FMPy raises anything from zip and XML readers
        raise ParameterError(f"{path}: not a readable FMU ({type(e).__name__}: {e})") from None
    if md.coSimulation is None:
        raise ParameterError(f"{path}: FMI {md.fmiVersion} model exchange only; swingloop "
                             "runs co-simulation FMUs")
    if not (md.fmiVersion == "2.0" or md.fmiVersion.startswith("3.")):
        raise ParameterError(f"{path}: FMI {md.fmiVersion}; swingloop runs FMI 2.0 and 3.0")
    vs = tuple(Variable(v.name, v.valueReference, v.causality, v.variability, v.type,
                        None if v.start is None else str(v.start), v.unit, v.description)
               for v in md.modelVariables)
    return md.fmiVersion, md.coSimulation.modelIdentifier, vs


_UNZIPPED: dict[str, str] = {}  # FMU path -> its folder, extracted once per process


def unzipped(path: str) -> str:
    """The FMU's folder (extracted on first use; removed when the process exits)."""
    got = _UNZIPPED.get(path)
    if got is None:
        try:
            got = _UNZIPPED[path] = extract(path)
        except Exception as e:  # noqa: BLE001 - zipfile and OS errors
            raise ParameterError(f"{path}: cannot unpack it ({type(e).__name__}: {e})"
                                 ) from None
    return got


@atexit.register
def _remove_unzipped() -> None:
    for folder in _UNZIPPED.values():
        shutil.rmtree(folder, ignore_errors=True)


def _free(fmu: Any, live: list[bool]) -> None:
    """Terminate (if initialised) and free an instance: at close() or when its law is
    collected."""
    if live[0]:
        try:
            fmu.terminate()
        except Exception:  # noqa: BLE001 - freeing anyway
            pass
    try:
        fmu.freeInstance()
    except Exception:  # noqa: BLE001
        pass
    live[0] = False


class FmuInstance:
    """One instantiated FMU (FMI 2.0 or 3.0 co-simulation) with fixed input and output
    value references; the per-step calls go through prebuilt ctypes arrays."""

    def __init__(self, path: str, vr_in: list[int], vr_out: list[int],
                 start: dict[int, float], name: str) -> None:
        self.path = path
        version, ident, _ = describe(path)
        md = read_model_description(path)
        self.fmi3 = version.startswith("3.")
        cls = FMU3Slave if self.fmi3 else FMU2Slave
        self.fmu = self._call("loading its library", cls, guid=md.guid,
                              unzipDirectory=unzipped(path), modelIdentifier=ident,
                              instanceName=name)
        self.n_in, self.n_out = len(vr_in), len(vr_out)
        self.vr_in = (ctypes.c_uint32 * max(1, self.n_in))(*vr_in)
        self.vr_out = (ctypes.c_uint32 * max(1, self.n_out))(*vr_out)
        self.val_in = (ctypes.c_double * max(1, self.n_in))()
        self.val_out = (ctypes.c_double * max(1, self.n_out))()
        self.start = start
        self._flags = [ctypes.c_bool() for _ in range(3)]
        self._last = ctypes.c_double()
        self._live = [False]  # initialised (shared with the finaliser)
        self.failed: str | None = None  # why it may not be stepped again before a reset
        self._call("instantiate", self.fmu.instantiate)
        self._finalizer = weakref.finalize(self, _free, self.fmu, self._live)

    def _call(self, what: str, fn: Any, *args: Any, **kw: Any) -> Any:
        try:
            return fn(*args, **kw)
        except Exception as e:  # noqa: BLE001 - FMICallException, ctypes and load errors
            raise LawError(f"FMU {self.path}: {what} failed ({e})") from None

    @property
    def live(self) -> bool:
        return self._live[0]

    def begin(self) -> None:
        """(Re)initialise at t = 0 with the start values."""
        f = self.fmu
        if self.live:
            self._call("reset", f.reset)
        if self.start:
            vrs, vals = list(self.start), list(self.start.values())
            self._call("setting the parameters", f.setFloat64 if self.fmi3 else f.setReal,
                       vrs, vals)
        if self.fmi3:
            self._call("enterInitializationMode", f.enterInitializationMode, None, 0.0)
        else:
            self._call("setupExperiment", f.setupExperiment, None, 0.0)
            self._call("enterInitializationMode", f.enterInitializationMode)
        self._call("exitInitializationMode", f.exitInitializationMode)
        self._live[0], self.failed = True, None

    def fail(self, why: str) -> LawError:
        """Mark the instance failed (FMI allows only a reset or freeing it now)."""
        self.failed = why
        return LawError(why)

    def step(self, values: tuple[float, ...], t: float, h: float) -> tuple[float, ...]:
        """Set the inputs, advance from t by h, read the outputs."""
        if self.failed is not None:
            raise LawError(f"{self.failed}; it is not stepped again until the next run")
        f, c = self.fmu, self.fmu.component
        for i, v in enumerate(values):
            self.val_in[i] = v
        try:
            if self.fmi3:
                if self.n_in:
                    f.fmi3SetFloat64(c, self.vr_in, self.n_in, self.val_in, self.n_in)
                e, term, early = self._flags
                f.fmi3DoStep(c, t, h, True, ctypes.byref(e), ctypes.byref(term),
                             ctypes.byref(early), ctypes.byref(self._last))
                if term.value:
                    raise self.fail(f"FMU {self.path}: it asked to terminate at t = {t:.6f} s")
                f.fmi3GetFloat64(c, self.vr_out, self.n_out, self.val_out, self.n_out)
            else:
                if self.n_in:
                    f.fmi2SetReal(c, self.vr_in, self.n_in, self.val_in)
                f.fmi2DoStep(c, t, h, 1)
                f.fmi2GetReal(c, self.vr_out, self.n_out, self.val_out)
        except LawError:
            raise
        except Exception as e:  # noqa: BLE001 - FMICallException names the function
            raise self.fail(f"FMU {self.path}: the step at t = {t:.6f} s failed ({e})"
                            ) from None
        return tuple(self.val_out[:self.n_out])

    def close(self) -> None:
        """Terminate and free the instance now (else when it is collected)."""
        self._finalizer()


def mapping(path: str, scn: Scenario, device: str
            ) -> tuple[list[tuple[str, Variable]], list[Variable], dict[int, float]]:
    """(inputs as (frame value, FMU variable), the device's fields' FMU outputs in field
    order, start values by value reference) for ``device``; errors name the key."""
    _, _, variables = describe(path)
    by_name = {v.name: v for v in variables}
    p = params(FmuLaw, scn)
    fields = device_row(device).field_names

    def var(name: str, causality: tuple[str, ...], key: str) -> Variable:
        v = by_name.get(name)
        if v is None:
            raise ParameterError(f"law.fmu.{key}: {Path(path).name} has no variable {name!r}")
        if v.causality not in causality:
            raise ParameterError(f"law.fmu.{key}: {name!r} is a {v.causality} of "
                                 f"{Path(path).name}, not {' or '.join(causality)}")
        if key != "parameters" and v.type not in REAL_TYPES:
            raise ParameterError(f"law.fmu.{key}: {name!r} is {v.type}; inputs and outputs "
                                 "are Real (FMI 2.0) or Float64 (FMI 3.0)")
        return v

    if p.inputs:
        ins = [(src, var(name, ("input",), "inputs")) for name, src in pairs(p.inputs,
                                                                               "inputs")]
        for src, _ in ins:
            if src not in FRAME_VALUES:
                raise ParameterError(f"law.fmu.inputs: {src!r} is not a frame value "
                                     f"({', '.join(FRAME_VALUES)})")
    else:
        ins = [(v.name, v) for v in variables if v.causality == "input"
               and v.name in FRAME_VALUES and v.type in REAL_TYPES]
    outs_map = dict(pairs(p.outputs, "outputs")) if p.outputs else {f: f for f in fields}
    extra = sorted(set(outs_map) - set(fields))
    if extra and p.outputs:
        other = [f for f in extra if not any(f in device_row(d).field_names
                                             for d in ("smes", "sssc"))]
        if other:
            raise ParameterError(f"law.fmu.outputs: {', '.join(other)} is not a device field "
                                 f"({device}: {', '.join(fields)})")
    missing = [f for f in fields if f not in outs_map]
    if missing:
        raise ParameterError(f"law.fmu.outputs: the {device} needs {', '.join(missing)}")
    outs = [var(outs_map[f], ("output",), "outputs") for f in fields]
    start = {}
    for name, value in pairs(p.parameters, "parameters"):
        v = var(name, ("parameter", "input"), "parameters")
        if v.type not in REAL_TYPES:
            raise ParameterError(f"law.fmu.parameters: {name!r} is {v.type}; only Real "
                                 "(FMI 2.0) or Float64 (FMI 3.0) parameters can be set")
        try:
            start[v.vr] = float(value)
        except ValueError:
            raise ParameterError(f"law.fmu.parameters: {name} = {value!r} is not a number"
                                 ) from None
    return ins, outs, start


class FmuLaw:
    """A control law that is an FMU (see the module's text); ``PATH`` is set per file by
    :func:`fmu_law`."""

    PATH: ClassVar[str] = ""
    VERSION: ClassVar[str] = ""  # FMI version, co-simulation model identifier, variables
    IDENTIFIER: ClassVar[str] = ""
    VARIABLES: ClassVar[tuple[Variable, ...]] = ()
    FRAME_VALUES = FRAME_VALUES
    PARAMS = FmuParams

    def __init__(self, scenario: Scenario, device: str) -> None:
        self.device = device_row(device).name
        ins, outs, start = mapping(self.PATH, scenario, self.device)
        self.sources = tuple(FRAME_VALUES.index(src) for src, _ in ins)
        self.outputs = tuple(f"{v.name} ({f})" for v, f in
                             zip(outs, device_row(device).field_names, strict=True))
        self.dt = scenario.sim.control_period
        self.fmu = FmuInstance(self.PATH, [v.vr for _, v in ins], [v.vr for v in outs],
                               start, f"swingloop-{self.device}")

    def initial_state(self) -> float:
        """The FMU reset and initialised; the state is its time (s)."""
        self.fmu.begin()
        return 0.0

    def step(self, state: float, frame: Any, dt: float) -> tuple[float, tuple[float, ...]]:
        """One communication step from the FMU's time ``state`` by ``dt`` (the time since
        the frame it last answered: a control period, more after a missed frame)."""
        flat = (frame.t, *frame[2:9], *frame.u)
        out = self.fmu.step(tuple(flat[i] for i in self.sources), state, dt)
        for name, v in zip(self.outputs, out, strict=True):
            if not math.isfinite(v):
                raise self.fmu.fail(f"FMU {self.PATH}: output {name} = {v!r} at t = "
                                    f"{frame.t:.6f} s is not finite")
        return state + dt, out

    def close(self) -> None:
        self.fmu.close()


@functools.cache
def fmu_law(path: str) -> type:
    """The law class of one FMU file (``control.DEVICE = "fmu:PATH"``)."""
    version, ident, variables = describe(path)  # a bad file is an error now, naming it
    return type(f"Fmu_{Path(path).stem}", (FmuLaw,), {
        "PATH": path, "VERSION": version, "IDENTIFIER": ident, "VARIABLES": variables,
        "__doc__": f"The FMU {path}."})
