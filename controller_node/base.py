"""What both controllers share: building the estimator from a scenario, one estimation step."""

from __future__ import annotations

from pathlib import Path
from typing import Any, NamedTuple

from measurement.local import LocalFrame
from measurement.reconstruct import (
    INITIAL_TRACKER,
    LineModel,
    SteadyState,
    TrackerConfig,
    TrackerState,
    estimate,
    line_model,
    seeded_tracker,
    steady_state,
)

RULES_DIR = Path(__file__).resolve().parent / "rules"
SEED_OFFSET = {"smes": 0, "sssc": 1}  # the SSSC link draws from seed + 1


def make_controller(scn: Any, device: str) -> Any:
    """The controller object of ``device`` for a scenario (the same in every mode)."""
    if device == "smes":
        from controller_node.smes import SmesController, smes_setup

        return SmesController(smes_setup(scn))
    if device == "sssc":
        from controller_node.sssc import SsscController, sssc_setup

        return SsscController(sssc_setup(scn))
    raise ValueError(f"unknown device {device!r} (known: smes, sssc)")


class Estimation(NamedTuple):
    """The controller's view of the line: delta (rad), omega = d(delta)/dt (rad/s)."""

    delta: float
    omega: float
    valid: bool  # False while blanked (fault on) or re-seeding: the controller idles


class EstimatorSetup(NamedTuple):
    kind: str
    line: LineModel
    tracker: TrackerConfig
    steady: SteadyState
    lead: float = 0.0  # s: the law sees the state extrapolated this far ahead


def estimator_setup(scn: Any) -> EstimatorSetup:
    """The controller's knowledge of the line, derived from the scenario's line data."""
    m, n, c = scn.machine, scn.network, scn.control
    line = line_model(xd_prime=m.xd_prime, X_t=n.X_t, x_A=n.x_A, x_B=n.x_B)
    ss = steady_state(P0=n.P0, V_t0=n.V_t0, V_inf=n.V_inf, xd_prime=m.xd_prime, X_t=n.X_t,
                      x_A=n.x_A, x_B=n.x_B)
    inertia = 2.0 * m.H / m.omega_s if c.predictor else 0.0
    cfg = TrackerConfig(c.T_f, c.v_fault, c.max_jump, inertia, n.P0, ss.E)
    return EstimatorSetup(c.estimator, line, cfg, ss, c.lead)


def estimation_step(es: EstimatorSetup, s: TrackerState, frame: LocalFrame, dt: float,
                    u_sssc: float, truth: tuple[float, float] | None
                    ) -> tuple[TrackerState, Estimation]:
    """One sample: ``truth`` (line angle, rotor speed in rad/s) is used by ``ideal`` only."""
    if es.kind == "ideal":
        if truth is None:
            raise ValueError("the ideal estimator needs the plant's true state")
        return s, Estimation(truth[0], truth[1], True)
    s = estimate(es.kind, s, frame, dt, es.line, es.tracker, u_sssc)
    return s, Estimation(s.delta + s.omega * es.lead, s.omega, s.valid)


def initial_tracker(es: EstimatorSetup) -> TrackerState:
    """Controllers start as if they had tracked the pre-fault steady state."""
    return seeded_tracker(es.steady.delta_s)


__all__ = ["INITIAL_TRACKER", "Estimation", "EstimatorSetup", "estimator_setup",
           "estimation_step", "RULES_DIR", "SEED_OFFSET", "make_controller"]
