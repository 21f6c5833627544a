"""Reading recordings made under an older wire contract.

A live node speaks exactly one version and rejects the others (docs/WIRE.md). A recording
outlives its version, so the readers here (replay, the viewer, ``swingloop inspect``) take a
version-1 payload too: :func:`read` upgrades it to the current message, field by field, and
decodes that strictly. What v2 changed (docs/WIRE.md, "What v2 changed"):

- every message: ``v`` is 2;
- a measurement: unchanged (``t_recv`` was optional and is still);
- a command: ``t_meas``, ``meas_wall_ns``, ``t_apply``, ``delivered`` and ``injected_ns``
  are gone (the plant owns the channel and its own clock), and ``delta_hat``, ``omega_hat``
  and ``valid`` became the optional ``estimate`` {delta, omega, valid}. A v1 command that
  its controller's link model lost (``delivered`` false) has no v2 equivalent: it reads as
  the answer it was, :func:`lost_in_v1` tells it apart, and replay leaves it out of the
  comparison (it never reached the plant).

And, within v2: the plant's truth (``plant/state``) was one message with the single
machine's fields, whatever the model (``delta``, ``omega``, ``eqp``, ``edp``, ``efd``,
``pm``, ``pe``, ``delta_line``, ``fault``; the multi-machine models filled them with their
inter-area angle and first machine); each model now declares its own
(``swingloop.bus.messages.truth_type``). Such a state reads as :class:`RecordedState`.

A plant model that was retired keeps its truth message here, so its recordings still read:
``twoarea`` (the hand-written two-area plant, replaced by Kundur's system read from its PSS/E
files, ``model = "psse"``) as :data:`TwoAreaState`.
"""

from __future__ import annotations

import json
from typing import Any, ClassVar, TypeVar

import msgspec

from swingloop.bus.messages import (
    SCHEMA_VERSION,
    Command,
    Message,
    MessageError,
    PlantState,
    decode,
    truth_type,
    version_of,
)

M = TypeVar("M", bound=Message)


class RecordedState(Message, frozen=True, kw_only=True):
    """A plant/state recorded before each plant model declared its truth message."""

    KIND: ClassVar[str] = "state"
    delta: float  # the monitored angle (rad)
    omega: float  # pu
    eqp: float
    edp: float
    efd: float
    pm: float
    pe: float
    delta_line: float  # the estimators' line angle (rad)
    fault: bool

# the retired two-area plant's truth, as it was declared
TwoAreaState = truth_type("twoarea", "TwoAreaState", (
    ("machines", tuple[str, ...], "-", "the machines' names, in the order of the next two"),
    ("delta_coi", tuple[float, ...], "rad", "each machine's rotor angle from the inertia centre"),
    ("omega", tuple[float, ...], "pu", "each machine's rotor speed"),
    ("p_tie", float, "pu", "the tie flow into bus 8 from side A (P_A)")),
    "The retired hand-written two-area plant's truth (reading its recordings only).")

V1_COMMAND_ONLY = ("t_meas", "meas_wall_ns", "t_apply", "delivered", "injected_ns")


def read(cls: type[M], payload: bytes) -> M | RecordedState:
    """A recorded payload as the current ``cls``: decoded strictly, a v1 payload upgraded
    first; a plant state of the older shape as :class:`RecordedState`. MessageError as
    :func:`swingloop.bus.messages.decode` for anything else."""
    try:
        return decode(cls, payload)
    except MessageError as e:
        v = version_of(payload)
        if cls is PlantState and v in (1, SCHEMA_VERSION) and _unmodelled(payload):
            return decode(RecordedState, payload if v == SCHEMA_VERSION else
                          upgrade_v1(cls, payload))
        if e.reason != "version" or v != 1:
            raise
    return decode(cls, upgrade_v1(cls, payload))


class _Shape(msgspec.Struct):
    model: str | None = None


def _unmodelled(payload: bytes) -> bool:
    """True for a JSON object without a ``model`` (a state of the older shape)."""
    try:
        return msgspec.json.decode(payload, type=_Shape).model is None
    except (msgspec.ValidationError, msgspec.DecodeError):
        return False


def upgrade_v1(cls: type[Message], payload: bytes) -> bytes:
    """The current-version JSON of a v1 payload of type ``cls``."""
    d: dict[str, Any] = json.loads(payload)
    d["v"] = SCHEMA_VERSION
    if issubclass(cls, Command):
        for k in V1_COMMAND_ONLY:
            d.pop(k, None)
        est = {k: d.pop(f"{k}_hat") for k in ("delta", "omega") if f"{k}_hat" in d}
        if "valid" in d:
            est["valid"] = d.pop("valid")
        if "delta" in est and "omega" in est:
            d["estimate"] = est
    return json.dumps(d).encode()


def lost_in_v1(payload: bytes) -> bool:
    """True for a v1 command its controller's link model lost (``delivered`` false)."""
    try:
        d = json.loads(payload)
    except ValueError:
        return False
    return isinstance(d, dict) and d.get("v") == 1 and d.get("delivered") is False
