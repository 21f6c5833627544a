"""The wire contract: msgspec Structs for every message, their strict codecs and JSON schemas.

Every message carries the schema version ``v``, the sender's sequence number ``seq``,
simulated time ``t`` (s) and the sender's wall clock ``wall_ns`` (ns since the epoch).
A command also carries the ``seq`` of the measurement it answers (``answers``; its ``t`` is
that measurement's ``t``), the device's fields and, optionally, the controller's estimate.
Version 2: the plant owns both directions of the channel, so a command carries nothing
about links or timing (v1's ``t_meas``, ``meas_wall_ns``, ``t_apply``, ``delivered`` and
``injected_ns`` are gone, and v1 payloads are rejected with :data:`V1_CHANGES` as the
reason). Decoding is strict: wrong types, missing or unknown fields, a wrong schema version,
negative counters and non-finite numbers are all rejected with a :class:`MessageError` that
names the field and value; an optional field is absent or a value, never ``null``. Payloads
larger than :data:`MAX_PAYLOAD` are rejected before parsing.

Nodes and the recorder never build payloads by hand: they call :func:`encode` and the
decoders here.
"""

from __future__ import annotations

import math
import operator
import time
from typing import Annotated, Any, ClassVar, NamedTuple, TypeVar

import msgspec
from msgspec import UNSET, UnsetType

from swingloop.bus import plugins
from swingloop.bus.devices import DEVICES, STATUS_FIELDS, Device
from swingloop.bus.devices import device as device_row
from swingloop.bus.errors import SwingloopError
from swingloop.bus.frame import FRAME_FIELDS

SCHEMA_VERSION = 2
# What a version-1 sender must change (the reason a v1 payload is rejected with).
V1_CHANGES = ("wire contract v1: this plant speaks v2, where the plant draws the downlink "
              "and times the loop itself; a command is v, seq, t, wall_ns, answers, the "
              "device's fields and an optional estimate {delta, omega, valid}: drop "
              "t_meas, meas_wall_ns, t_apply, delivered, injected_ns and move delta_hat, "
              "omega_hat, valid into estimate (docs/WIRE.md, 'What v2 changed')")
MAX_PAYLOAD = 64 * 1024  # bytes; every message here is well under 1 KiB

NonNeg = Annotated[int, msgspec.Meta(ge=0)]
Time = Annotated[float, msgspec.Meta(ge=0.0)]


class MessageError(SwingloopError, ValueError):
    """A payload that is not a valid message of the expected type."""

    def __init__(self, reason: str, detail: str) -> None:
        super().__init__(f"{reason}: {detail}")
        self.reason = reason  # a short category for counters: json, schema, version, ...


class Message(msgspec.Struct, frozen=True, forbid_unknown_fields=True, kw_only=True):
    """Common header."""

    v: int
    seq: NonNeg
    t: Time
    wall_ns: NonNeg

    KIND: ClassVar[str] = ""

    def __post_init__(self) -> None:
        if self.v != SCHEMA_VERSION:
            raise ValueError(f"schema version v = {self.v!r}, this build speaks "
                             f"{SCHEMA_VERSION}")
        for val in msgspec.structs.astuple(self):
            if val.__class__ is float and val - val != 0.0:  # inf or nan
                for name in self.__struct_fields__:
                    v = getattr(self, name)
                    if isinstance(v, float) and not math.isfinite(v):
                        raise ValueError(f"field {name!r} = {v!r} is not finite")



# The local frame at bus M, every control period (plant -> controllers). Powers in pu *into*
# bus M, current and voltage magnitudes in pu; then each device's commands in force when the
# frame was taken (the ``status`` fields of the device table, in table order).
Measurement: Any = msgspec.defstruct(
    "Measurement", [(f, float) for f in FRAME_FIELDS + STATUS_FIELDS]
    + [("t_recv", float | UnsetType, UNSET)], bases=(Message,),
    module=__name__, frozen=True, kw_only=True, forbid_unknown_fields=True,
    omit_defaults=True,
    namespace={"KIND": "measurement", "__doc__": "The local frame at bus M (plant -> "
               "controllers): P, Q into M from sides A and B, |I_A|, |I_B|, |V_M| (pu), and "
               "the device commands in force when the frame was taken; t_recv: when the uplink "
               "channel delivered it (simulated s; absent: at t, exact timestamp; never null)."})


class Frame(NamedTuple):
    """What a control law sees of one measurement (the same in every mode).

    ``t`` is the frame's timestamp (simulated s); the frame and status fields are the
    Measurement's; ``truth`` is (line angle rad, speed deviation rad/s) in-process only (the
    ``ideal`` estimator), None on the bus; ``t_recv`` is when the uplink channel delivered
    it (None: at once, and with an exact timestamp).
    """

    seq: int
    t: float
    P_A: float
    P_B: float
    Q_A: float
    Q_B: float
    I_A: float
    I_B: float
    V_M: float
    u: tuple[float, ...]  # the command vector in force (device table order)
    truth: tuple[float, float] | None = None
    t_recv: float | None = None  # simulated arrival at the controller (None: at t)

    @property
    def received(self) -> float:
        """Simulated time the controller had the frame (s): its arrival, or its t."""
        return self.t if self.t_recv is None else self.t_recv

    def status(self, name: str) -> float:
        """A status field by name (``u_P``, ``u_Q``, ``u_sssc``)."""
        return self.u[STATUS_FIELDS.index(name)]


_STATUS = operator.attrgetter(*STATUS_FIELDS)

# A frame as the compiled laws see it: one float64 row (simulated s, pu, rad; the truth is
# NaN where the frame has none): t, the FRAME_FIELDS, the STATUS_FIELDS, the truth pair.
FR_T = 0
FR_FRAME = 1
FR_STATUS = FR_FRAME + len(FRAME_FIELDS)
FR_TRUTH = FR_STATUS + len(STATUS_FIELDS)
N_FR = FR_TRUTH + 2
_NO_TRUTH = (math.nan, math.nan)


def frame_row(f: Frame) -> list[float]:
    """The frame's row (see ``FR_*``), as a list (``np.array`` of it is the row)."""
    return [f.t, f.P_A, f.P_B, f.Q_A, f.Q_B, f.I_A, f.I_B, f.V_M, *f.u,
            *(_NO_TRUTH if f.truth is None else f.truth)]


def frame_of(m: Any, truth: tuple[float, float] | None = None) -> Frame:
    """The law's view of a Measurement message."""
    u = _STATUS(m)
    return Frame(m.seq, m.t, m.P_A, m.P_B, m.Q_A, m.Q_B, m.I_A, m.I_B, m.V_M,
                 u if isinstance(u, tuple) else (u,), truth,
                 None if m.t_recv is UNSET else m.t_recv)


def measurement_of(f: Frame) -> Any:
    """The Measurement message of a frame (the inverse of :func:`frame_of`, truth aside)."""
    values = dict(zip(FRAME_FIELDS + STATUS_FIELDS, (*f[2:9], *f.u), strict=True))
    return make(Measurement, seq=f.seq, t=f.t, t_recv=UNSET if f.t_recv is None else f.t_recv,
                **values)


def measurement_payload(f: Frame) -> bytes:
    return encode(measurement_of(f))


class PlantState(Message, frozen=True, kw_only=True):
    """The plant's truth, for recording and viewing only (controllers never read it): the
    fields every plant model's carries. Each model declares its own message, these fields
    and its own after them (:func:`truth_type`), named by ``model``; decoding a PlantState
    reads ``model`` first and then decodes strictly as that model's message."""

    KIND: ClassVar[str] = "state"
    model: str  # the plant model ([plant] model) whose truth this is
    monitored: float  # rad: the angle the swing monitor watches
    line_angle: float  # rad: the angle the estimators rebuild (their ``ideal``)
    line_rate: float  # rad/s: its rate
    fault: bool  # the fault is on

    # the model's own fields after these: (name, unit, meaning)
    FIELDS: ClassVar[tuple[tuple[str, str, str], ...]] = ()

    def __post_init__(self) -> None:
        super().__post_init__()
        if TRUTH_TYPES.get(self.model) is not type(self):
            raise ValueError(f"model = {self.model!r} is not the model of "
                             f"{type(self).__name__}")


# plant model -> its truth message (each model's module declares it with truth_type)
TRUTH_TYPES: dict[str, type[PlantState]] = {}


def truth_type(model: str, name: str, fields: tuple[tuple[str, Any, str, str], ...],
               doc: str) -> type[PlantState]:
    """Declare the truth message of plant model ``model``: :class:`PlantState`'s fields,
    then ``fields`` as (name, type, unit, meaning); ``name`` is its schema's name."""
    if model in TRUTH_TYPES:
        raise ValueError(f"plant model {model!r} has declared its truth message already")
    cls: type[PlantState] = msgspec.defstruct(  # type: ignore[assignment]
        name, [(f, typ) for f, typ, _, _ in fields], bases=(PlantState,), module=__name__,
        frozen=True, kw_only=True, forbid_unknown_fields=True,
        namespace={"__doc__": doc, "FIELDS": tuple((f, unit, what)
                                                   for f, _, unit, what in fields)})
    TRUTH_TYPES[model] = cls
    return cls


class _Modelled(msgspec.Struct):
    model: str


_MODEL = msgspec.json.Decoder(_Modelled)


def truth_of(model: str) -> type[PlantState]:
    """The truth message of plant model ``model``, its package imported through the
    plug-in registry if it has not been yet; MessageError names a model this build lacks."""
    if model not in TRUTH_TYPES:
        known = plugins.registered(plugins.PLANTS)
        spec = known.get(model)
        if spec is None:
            raise MessageError("schema", f"PlantState: model = {model!r} is not a plant "
                               f"model this build knows ({', '.join(sorted(known))})")
        plugins.load(spec)
        if model not in TRUTH_TYPES:
            raise MessageError("schema", f"PlantState: plant model {model!r} ({spec}) "
                               "declares no truth message")
    return TRUTH_TYPES[model]


class Phasors(Message, frozen=True, kw_only=True):
    """The bus-M phasors of measurement ``frame`` (pu, in the plant's network frame: a
    reference turning at the nominal frequency, so their angles are synchrophasor angles),
    published only for the synchrophasor server (``launch --c37118``), every
    ``plant --phasors-every`` frames. They are the frame's own (noisy) readings with the
    voltage's angle: V = V_M exp(j theta_M), I_A = conj(S_A / V) flowing into M from side A,
    I_B = -conj(S_B / V) flowing out of M towards side B. Controllers never read them."""

    KIND: ClassVar[str] = "phasors"
    frame: NonNeg  # seq of the measurement they belong to
    v_re: float
    v_im: float
    ia_re: float
    ia_im: float
    ib_re: float
    ib_im: float
    fault: bool  # the plant's fault is on (the server's trigger bit)
    stamp_ns: NonNeg  # realtime: the wall-clock instant (ns since 1970) the plant's schedule
    # gives the frame (its deadline); lockstep: 0 (the server stamps simulated time)


class Estimate(msgspec.Struct, frozen=True, forbid_unknown_fields=True, kw_only=True):
    """A controller's estimate of the swing, for recording and viewing (the plant ignores
    it): the line angle ``delta`` (rad), its rate ``omega`` (rad/s), and whether it is
    usable (``valid`` false while, say, a fault hides the machine; the viewer hides it)."""

    delta: float
    omega: float
    valid: bool = True


class Command(Message, frozen=True, kw_only=True):
    """A controller's answer to measurement ``answers`` (``t`` is that measurement's ``t``).

    Only the answer: the plant draws the downlink channel for it (delay, jitter, loss, in
    simulated time in lockstep and in-process, held in wall time in realtime) and times the
    round trip from its own clock. ``estimate`` is optional (absent, never null)."""

    answers: NonNeg
    estimate: Estimate | UnsetType = UNSET

    def __post_init__(self) -> None:
        super().__post_init__()
        e = self.estimate
        if e is not UNSET and not (math.isfinite(e.delta) and math.isfinite(e.omega)):
            raise ValueError(f"estimate {e!r} is not finite")


def _command_type(d: Device) -> type[Command]:
    doc = (f"{d.title}. Fields: " + "; ".join(f"{f.name} ({f.unit}, positive: {f.meaning})"
                                              for f in d.fields) + f". Rating: {d.rating_text}.")
    return msgspec.defstruct(d.message_name, [(f.name, float) for f in d.fields],  # type: ignore[return-value]
                             bases=(Command,), module=__name__, frozen=True, kw_only=True,
                             forbid_unknown_fields=True,
                             namespace={"KIND": f"{d.name}_command", "__doc__": doc})


# One command message type per device of the table (SmesCommand, SsscCommand, ...)
COMMAND_TYPES: dict[str, type[Command]] = {d.name: _command_type(d) for d in DEVICES.values()}


def command_type(device: str) -> type[Command]:
    """The command message type of a device (an unknown name is a ParameterError)."""
    return COMMAND_TYPES[device_row(device).name]


def command_values(device: str, cmd: Any) -> tuple[float, ...]:
    """A command message's device fields, in table order."""
    return tuple(getattr(cmd, f) for f in DEVICES[device].field_names)


class Event(Message, frozen=True, kw_only=True):
    """Something worth knowing: fault on/off, overrun, watchdog, rejected input, end of run."""

    KIND: ClassVar[str] = "event"
    source: str
    kind: str
    detail: str = ""
    value: float = 0.0


Micros = Annotated[float, msgspec.Meta(ge=0.0)]


class TimingWindow(msgspec.Struct, frozen=True, forbid_unknown_fields=True, kw_only=True):
    """One closed trust window of the run (``bus.trust_window`` of simulated time; the last
    may be shorter): steps ``t0 .. t1`` (simulated s), their overruns, the latest wake-up
    and whether the window's timing held (the run's trust thresholds)."""

    index: NonNeg
    t0: Time
    t1: Time
    steps: NonNeg
    overruns: NonNeg
    worst_late_us: Micros
    trustworthy: bool


class Timing(Message, frozen=True, kw_only=True):
    """The plant's wall timing of steps ``k0 .. k0 + len(late_us) - 1`` (observational: for
    the recording, the viewer and ``swingloop fidelity``; no controller reads it). ``t`` is
    the simulated time of step ``k0``. Per step, in microseconds: how late the step woke
    against its deadline (0 in lockstep), the plant's own computing (outputs, commands
    applied, CSV, the integration step) and the bus (publishing, taking in commands; in
    lockstep this includes waiting for every answer)."""

    KIND: ClassVar[str] = "timing"
    k0: NonNeg
    step: Annotated[float, msgspec.Meta(gt=0.0)]  # simulated s from one entry to the next
    late_us: list[Micros]
    work_us: list[Micros]
    bus_us: list[Micros]
    overruns: NonNeg  # overruns so far in the run
    # the trust windows closed since the previous Timing message (absent: none)
    windows: list[TimingWindow] | UnsetType = UNSET

    def __post_init__(self) -> None:
        super().__post_init__()
        if not len(self.late_us) == len(self.work_us) == len(self.bus_us):
            raise ValueError(f"late_us, work_us and bus_us have {len(self.late_us)}, "
                             f"{len(self.work_us)} and {len(self.bus_us)} entries: one per "
                             "step each")


# Event kinds the nodes publish (docs/WIRE.md lists each; a test holds the two together).
EVENT_KINDS = ("started", "fault_on", "fault_off", "overrun", "watchdog", "resumed",
               "rejected", "clamped", "silent", "summary", "uplink_end", "end")

MESSAGE_TYPES: tuple[type[Message], ...] = (Measurement, PlantState, *COMMAND_TYPES.values(),
                                            Event, Timing, Phasors)

M = TypeVar("M", bound=Message)
_ENCODER = msgspec.json.Encoder()
_DECODERS: dict[type, msgspec.json.Decoder] = {}


def wall_ns() -> int:
    return time.time_ns()


def make(cls: type[M], **fields: Any) -> M:
    """Build a message with the header filled in (``wall_ns`` now unless given)."""
    fields.setdefault("v", SCHEMA_VERSION)
    fields.setdefault("wall_ns", wall_ns())
    return cls(**fields)


def encode(msg: Message) -> bytes:
    """JSON bytes; refuses non-finite numbers (they would decode as null)."""
    for name in msg.__struct_fields__:
        val = getattr(msg, name)
        if isinstance(val, float) and not math.isfinite(val):
            raise MessageError("non_finite", f"{type(msg).__name__}.{name} = {val!r}")
    return _ENCODER.encode(msg)


def decode(cls: type[M], payload: bytes | bytearray | memoryview) -> M:
    """Strictly decode one message of type ``cls``; MessageError names what is wrong."""
    if len(payload) > MAX_PAYLOAD:
        raise MessageError("too_large", f"{len(payload)} bytes > {MAX_PAYLOAD}")
    if cls is PlantState:  # a model's own: which one, first
        try:
            cls = truth_of(_MODEL.decode(payload).model)  # type: ignore[assignment]
        except msgspec.ValidationError as e:
            if version_of(payload) not in (None, SCHEMA_VERSION):
                raise MessageError("version", f"PlantState: schema version "
                                   f"v = {version_of(payload)!r}") from None
            raise MessageError("schema", f"PlantState: {e} (a state recorded before each "
                               "plant model declared its own reads with "
                               "recordings.legacy)") from None
        except msgspec.DecodeError as e:
            raise MessageError("json", f"PlantState: {e}") from None
    dec = _DECODERS.get(cls)
    if dec is None:
        dec = _DECODERS[cls] = msgspec.json.Decoder(cls)
    try:
        return dec.decode(payload)
    except msgspec.ValidationError as e:
        text = str(e)
        v = version_of(payload)
        if v is not None and v != SCHEMA_VERSION:
            why = V1_CHANGES if v == 1 else (f"schema version v = {v!r}, this build speaks "
                                             f"{SCHEMA_VERSION}")
            raise MessageError("version", f"{cls.__name__}: {why}") from None
        reason = ("version" if "schema version" in text else
                  "non_finite" if "not finite" in text else "schema")
        raise MessageError(reason, f"{cls.__name__}: {text}") from None
    except msgspec.DecodeError as e:
        raise MessageError("json", f"{cls.__name__}: {e}") from None


class _Versioned(msgspec.Struct):
    v: int


_VERSION = msgspec.json.Decoder(_Versioned)


def version_of(payload: bytes | bytearray | memoryview) -> int | None:
    """The ``v`` of a JSON object payload, whatever else it holds (None: no integer ``v``)."""
    try:
        return _VERSION.decode(payload).v
    except (msgspec.ValidationError, msgspec.DecodeError):
        return None


def json_schema(cls: type[Message]) -> dict[str, Any]:
    """The JSON schema of one message type (self-contained, for MCAP channels)."""
    return msgspec.json.schema(cls)
