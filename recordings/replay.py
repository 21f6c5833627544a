"""Replaying a recording: onto the bus at the recorded pace, or into a fresh controller.

- :func:`to_bus` republishes every recorded message (byte for byte) on a fresh run
  namespace, pacing by log time (divided by ``speed``) to absolute deadlines, and reports
  how late each publish was.
- :func:`rerun_controller` feeds the recorded measurement payloads to a fresh controller
  (given by the caller: a law built from the recorded scenario with the recorded link seed,
  or an external process) and compares its commands with the recorded ones: a lockstep
  recording gives identical commands, a realtime one reports its differences (measurements
  the controller missed, commands in flight at the end).
"""

from __future__ import annotations

import time
from collections.abc import Callable
from pathlib import Path
from typing import Any

from recordings.legacy import lost_in_v1, read
from recordings.mcapio import REJECTED_SUFFIX, iter_records, read_metadata
from swingloop.bus.channel import is_ideal
from swingloop.bus.clock import sleep_until
from swingloop.bus.keys import Keys
from swingloop.bus.messages import (
    Measurement,
    MessageError,
    command_type,
    command_values,
    decode,
    encode,
    version_of,
)
from swingloop.bus.scenario import Scenario, scenario_from_dict
from swingloop.bus.stats import Histogram


def recorded_scenario(path: str | Path) -> tuple[Scenario, str]:
    meta = read_metadata(path).get("swingloop.run", {})
    if "scenario" not in meta:
        raise MessageError("metadata", f"{path} has no recorded scenario")
    return scenario_from_dict(meta["scenario"], source=f"{path} metadata"), meta["run_id"]


def to_bus(path: str | Path, session: Any, new_run_id: str, *, speed: float = 1.0,
           progress: Any = None) -> dict[str, Any]:
    """Republish at the recorded pace; returns counts and the pacing error in ms."""
    old = None
    keys = Keys(new_run_id)
    pubs: dict[str, Any] = {}
    late_ns = Histogram()  # fixed memory, whatever the recording's length
    t0_wall = t0_log = None
    n = skipped = 0
    for r in iter_records(path):
        if r.topic.endswith(REJECTED_SUFFIX):
            skipped += 1
            continue
        parts = r.topic.split("/", 2)
        old = old or parts[1]
        topic = f"{keys.root}/{parts[2]}"
        pub = pubs.get(topic)
        if pub is None:
            from swingloop.bus.session import publisher

            pub = pubs[topic] = publisher(session, topic)
        if t0_wall is None:
            t0_wall, t0_log = time.monotonic_ns(), r.log_time
        due = t0_wall + int((r.log_time - t0_log) / speed)
        sleep_until(due)
        pub.put(r.data)
        late_ns.add(time.monotonic_ns() - due)
        n += 1
        if progress is not None and n % 1000 == 0:
            progress(n)
    return {"from_run": old, "to_run": new_run_id, "messages": n, "skipped_rejected": skipped,
            "pacing_error_ms": late_ns.percentiles(1e-6)}


Responder = Callable[[bytes], "bytes | None"]


def _current(payload: bytes) -> bytes:
    """A recorded measurement payload in the current version (a v1 one re-encoded), so a
    fresh controller, which speaks only the current version, can answer it."""
    if version_of(payload) == 1:
        return encode(read(Measurement, payload))
    return payload


def rerun_controller(path: str | Path, device: str,
                     responder: Callable[[Scenario], Responder]) -> dict[str, Any]:
    """Recorded measurement payloads -> a fresh controller; compare with the recorded
    commands of ``device``.

    ``responder(scenario)`` gives a function from a measurement payload to the command
    payload it answers with (or None): a Python law through the controller's own answer
    path, or an external process over the bus. Recording stays transport-level: this
    module knows no law.
    """
    scn, run_id = recorded_scenario(path)
    keys = Keys(run_id)
    frames_key = keys.frames_for(device, is_ideal(scn.channel(device, "up")))
    cls = command_type(device)
    respond = responder(scn)
    recorded: dict[int, Any] = {}
    fresh: dict[int, Any] = {}
    seen: set[int] = set()
    rejected = 0
    for r in iter_records(path):
        if r.topic == keys.command(device):
            if lost_in_v1(r.data):
                continue  # a v1 controller drew its own link and lost this one
            c = read(cls, r.data)
            recorded[c.answers] = c
        elif r.topic == frames_key:  # what this device's controller received
            m = read(Measurement, r.data)
            if m.seq in seen:
                continue  # lockstep re-publication of the same measurement
            seen.add(m.seq)
            out = respond(_current(r.data))
            if out is None:
                rejected += 1
                continue
            c = decode(cls, out)
            fresh[c.answers] = c
    same = diff = 0
    max_abs = 0.0
    first_diff = None
    for seq, c in fresh.items():
        rc = recorded.get(seq)
        if rc is None:
            continue
        u, ru = command_values(device, c), command_values(device, rc)
        d = max(abs(a - b) for a, b in zip(u, ru, strict=True))
        if d == 0.0:
            same += 1
        else:
            diff += 1
            max_abs = max(max_abs, d)
            first_diff = seq if first_diff is None else first_diff
    return {"device": device, "run": run_id, "measurements": len(seen),
            "answered": len(fresh), "not_answered": rejected,
            "recorded_commands": len(recorded),
            "compared": same + diff, "identical": same, "different": diff,
            "max_abs_difference": max_abs, "first_difference_seq": first_diff,
            "unanswered_in_recording": len(set(fresh) - set(recorded)),
            "commands_without_measurement": len(set(recorded) - seen)}
