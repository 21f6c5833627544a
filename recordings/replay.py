"""Replaying a recording: onto the bus at the recorded pace, or into a fresh controller.

- :func:`to_bus` republishes every recorded message (byte for byte) on a fresh run
  namespace, pacing by log time (divided by ``speed``) to absolute deadlines, and reports
  how late each publish was.
- :func:`rerun_controller` feeds the recorded measurement frames to a fresh controller
  built from the recorded scenario, with the recorded link seed, and compares its commands
  with the recorded ones: a lockstep recording gives identical commands, a realtime one
  reports its differences (measurements the controller missed, commands in flight at the
  end).
"""

from __future__ import annotations

import time
from pathlib import Path
from typing import Any

from bus.clock import sleep_until
from bus.keys import Keys
from bus.link import LinkModel
from bus.messages import Measurement, MessageError, SmesCommand, SsscCommand, decode
from bus.scenario import Scenario, scenario_from_dict
from bus.stats import percentiles
from measurement.local import LocalFrame
from recordings.mcapio import REJECTED_SUFFIX, iter_records, read_metadata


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
    late_ns: list[int] = []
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
            from bus.session import publisher

            pub = pubs[topic] = publisher(session, topic)
        if t0_wall is None:
            t0_wall, t0_log = time.monotonic_ns(), r.log_time
        due = t0_wall + int((r.log_time - t0_log) / speed)
        sleep_until(due)
        pub.put(r.data)
        late_ns.append(time.monotonic_ns() - due)
        n += 1
        if progress is not None and n % 1000 == 0:
            progress(n)
    return {"from_run": old, "to_run": new_run_id, "messages": n, "skipped_rejected": skipped,
            "pacing_error_ms": percentiles(late_ns, 1e-6)}


def rerun_controller(path: str | Path, device: str) -> dict[str, Any]:
    """Recorded frames -> fresh controller; compare with the recorded commands."""
    from controller_node.base import SEED_OFFSET, make_controller

    scn, run_id = recorded_scenario(path)
    keys = Keys(run_id)
    ctrl = make_controller(scn, device)
    state = ctrl.initial_state()
    link = LinkModel.from_params(scn.link, SEED_OFFSET[device])
    cls = SmesCommand if device == "smes" else SsscCommand
    recorded: dict[int, Any] = {}
    fresh: dict[int, tuple[tuple[float, ...], bool, float]] = {}
    for r in iter_records(path):
        if r.topic == keys.command(device):
            c = decode(cls, r.data)
            recorded[c.answers] = c
        elif r.topic == keys.measurement:
            m = decode(Measurement, r.data)
            if m.seq in fresh:
                continue  # lockstep re-publication of the same measurement
            f = LocalFrame(m.P_A, m.P_B, m.Q_A, m.Q_B, m.I_A, m.I_B, m.V_M)
            state, cmd, _ = ctrl.step(state, f, scn.sim.control_period,
                                      u_applied=(m.u_P, m.u_Q, m.u_sssc))
            tr = link.transit()
            fresh[m.seq] = (tuple(cmd), tr is not None, m.t + (tr or 0.0))
    same = diff = 0
    max_abs = 0.0
    first_diff = None
    for seq, (u, delivered, t_apply) in fresh.items():
        c = recorded.get(seq)
        if c is None:
            continue
        ru = (c.u_P, c.u_Q) if device == "smes" else (c.u,)
        d = max(abs(a - b) for a, b in zip(u, ru, strict=True))
        if d == 0.0 and c.delivered == delivered and (not delivered or c.t_apply == t_apply):
            same += 1
        else:
            diff += 1
            max_abs = max(max_abs, d)
            first_diff = seq if first_diff is None else first_diff
    return {"device": device, "run": run_id, "measurements": len(fresh),
            "recorded_commands": len(recorded),
            "compared": same + diff, "identical": same, "different": diff,
            "max_abs_difference": max_abs, "first_difference_seq": first_diff,
            "unanswered_in_recording": len(set(fresh) - set(recorded)),
            "commands_without_measurement": len(set(recorded) - set(fresh))}
