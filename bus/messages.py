"""The wire contract: msgspec Structs for every message, their strict codecs and JSON schemas.

Every message carries the schema version ``v``, the sender's sequence number ``seq``,
simulated time ``t`` (s) and the sender's wall clock ``wall_ns`` (ns since the epoch).
A command also carries the ``seq`` and ``t`` of the measurement it answers. Decoding is
strict: wrong types, missing or unknown fields, a wrong schema version, negative counters
and non-finite numbers are all rejected with a :class:`MessageError` that names the field
and value. Payloads larger than :data:`MAX_PAYLOAD` are rejected before parsing.

Nodes and the recorder never build payloads by hand: they call :func:`encode` and the
decoders here.
"""

from __future__ import annotations

import math
import time
from typing import Annotated, Any, ClassVar, TypeVar

import msgspec

from bus.errors import SwingloopError

SCHEMA_VERSION = 1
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


class Measurement(Message, frozen=True, kw_only=True):
    """The local frame at bus M, every control period (plant -> controllers).

    Powers in pu into bus M; currents and voltage magnitudes in pu. ``u_*`` report the
    device commands in force when the frame was taken (the devices' own status).
    """

    KIND: ClassVar[str] = "measurement"
    P_A: float
    P_B: float
    Q_A: float
    Q_B: float
    I_A: float
    I_B: float
    V_M: float
    u_P: float
    u_Q: float
    u_sssc: float


class PlantState(Message, frozen=True, kw_only=True):
    """The plant's true state, for recording and viewing only (controllers never read it)."""

    KIND: ClassVar[str] = "state"
    delta: float  # rotor angle relative to the infinite bus, rad
    omega: float  # speed, pu
    eqp: float
    edp: float
    efd: float
    pm: float
    pe: float
    delta_line: float  # angle of E' (line power angle), rad
    fault: bool


class Command(Message, frozen=True, kw_only=True):
    """A controller's answer to measurement ``answers``.

    ``t_apply`` is the simulated time from which the link delivers it (lockstep); in realtime
    the link delay is spent in wall time before publishing and ``t_apply`` is informative.
    ``delivered`` false means the link model lost it: in lockstep the message still travels,
    so the plant knows the controller answered, but is never applied; in realtime a lost
    command is simply not sent. ``injected_ns`` is the wall delay the link added.
    """

    answers: NonNeg
    t_meas: Time
    meas_wall_ns: NonNeg
    t_apply: Time
    delivered: bool = True
    injected_ns: NonNeg = 0
    delta_hat: float = 0.0  # the controller's estimate, rad (for recording)
    omega_hat: float = 0.0  # rad/s
    valid: bool = True


class SmesCommand(Command, frozen=True, kw_only=True):
    KIND: ClassVar[str] = "smes_command"
    u_P: float
    u_Q: float


class SsscCommand(Command, frozen=True, kw_only=True):
    KIND: ClassVar[str] = "sssc_command"
    u: float


class Event(Message, frozen=True, kw_only=True):
    """Something worth knowing: fault on/off, overrun, watchdog, rejected input, end of run."""

    KIND: ClassVar[str] = "event"
    source: str
    kind: str
    detail: str = ""
    value: float = 0.0


# Event kinds the nodes publish: started, fault_on, fault_off, overrun, watchdog, resumed,
# rejected, clamped, silent, summary (detail: the plant's summary JSON), end.

MESSAGE_TYPES: tuple[type[Message], ...] = (Measurement, PlantState, SmesCommand, SsscCommand,
                                            Event)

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
    dec = _DECODERS.get(cls)
    if dec is None:
        dec = _DECODERS[cls] = msgspec.json.Decoder(cls)
    try:
        return dec.decode(payload)
    except msgspec.ValidationError as e:
        text = str(e)
        reason = ("version" if "schema version" in text else
                  "non_finite" if "not finite" in text else "schema")
        raise MessageError(reason, f"{cls.__name__}: {text}") from None
    except msgspec.DecodeError as e:
        raise MessageError("json", f"{cls.__name__}: {e}") from None


def json_schema(cls: type[Message]) -> dict[str, Any]:
    """The JSON schema of one message type (self-contained, for MCAP channels)."""
    return msgspec.json.schema(cls)
