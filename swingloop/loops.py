"""In-process controller loops: controller step + link model + the plant's command queue.

The same controller objects and the same ``LinkModel`` run inside the controller node over
the bus; here they are called directly, in simulated time.
"""

from __future__ import annotations

from typing import Any

from bus.link import CommandQueue, LinkModel
from bus.scenario import Scenario
from controller_node.base import SEED_OFFSET, make_controller
from plant_node.plant import Output

__all__ = ["ControllerLoop", "make_controller", "make_loops"]


class ControllerLoop:
    """One device's loop: measurement k -> command -> link -> queue -> applied at the plant."""

    def __init__(self, scn: Scenario, device: str, *, record: bool = False) -> None:
        self.device = device
        self.ctrl = make_controller(scn, device)
        self.link = LinkModel.from_params(scn.link, SEED_OFFSET[device])
        self.queue = CommandQueue()
        self.state = self.ctrl.initial_state()
        self.dt = scn.sim.control_period
        self.omega_s = scn.machine.omega_s
        self.history: list[tuple[float, float, float, bool]] | None = [] if record else None

    def on_measurement(self, k: int, out: Output, u_applied: tuple[float, float, float]) -> None:
        truth = (out.delta_line, self.omega_s * (out.x[1] - 1.0))
        self.state, cmd, est = self.ctrl.step(self.state, out.frame, self.dt,
                                              u_applied=u_applied, truth=truth)
        if self.history is not None:
            self.history.append((out.t, est.delta, est.omega, est.valid))
        transit = self.link.transit()
        if transit is not None:
            self.queue.push(out.t + transit, k, cmd)

    def due(self, t: float) -> Any | None:
        return self.queue.pop_due(t)

    def counters(self) -> dict[str, int]:
        d = self.device
        q = self.queue
        return {f"{d}_sent": self.link.sent, f"{d}_dropped": self.link.dropped,
                f"{d}_applied": q.applied, f"{d}_stale": q.stale}


def make_loops(scn: Scenario) -> list[ControllerLoop]:
    """The scenario's controller loops (a picklable LoopFactory for the studies)."""
    return [ControllerLoop(scn, d) for d in scn.control.device_list]
