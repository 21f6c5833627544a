"""The estimator library every law may use: the controller's view of the line from the
scenario, and one estimation step per frame (delta in rad, omega = d(delta)/dt in rad/s).

``ideal`` reads the plant's truth (``frame.truth``), which only the in-process mode
provides; ``paper`` and ``phasor`` rebuild delta from the bus-M frame alone (see
``measurement.reconstruct``, whose compiled step these functions call; a compiled law calls
it through ``controller_node.kernels.estimate_frame_k``).
"""

from __future__ import annotations

from typing import Any, NamedTuple

import numpy as np

from measurement.local import LocalFrame
from measurement.reconstruct import (
    INITIAL_TRACKER,
    LineModel,
    SteadyState,
    TrackerConfig,
    TrackerState,
    estimate_k,
    line_model,
    seeded_tracker,
    setup_array,
    steady_state,
)
from swingloop.bus.errors import ParameterError
from swingloop.bus.messages import Frame


class Estimation(NamedTuple):
    """The controller's view of the line, what :func:`estimate_frame` gives a law.

    ``delta``: the line power angle in rad (E' against the infinite bus; on a network
    model, the angle between the two sides' inertia centres), extrapolated by
    ``control.lead`` s. ``omega``: its rate d(delta)/dt in rad/s, the machine's speed
    *deviation* from synchronous speed, omega_s (omega_pu - 1), 0 in steady state (the
    ``ideal`` estimator reads exactly that from the plant; not the rotor speed in pu of the
    trajectory CSV's ``omega`` column). ``valid``: False while blanked (fault on) or
    re-seeding, when the controller idles.
    """

    delta: float  # rad
    omega: float  # rad/s: the speed deviation d(delta)/dt
    valid: bool  # False while blanked (fault on) or re-seeding: the controller idles


class EstimatorSetup(NamedTuple):
    kind: str
    line: LineModel
    tracker: TrackerConfig
    steady: SteadyState
    lead: float = 0.0  # s: the law sees the state extrapolated this far ahead

    @property
    def array(self) -> np.ndarray:
        """The compiled estimator's ``es`` array."""
        return setup_array(self.kind, self.line, self.tracker, self.lead, self.steady.delta_s)


def estimator_setup(scn: Any) -> EstimatorSetup:
    """The controller's knowledge of the line, derived from the scenario's line data."""
    m, n, c = scn.machine, scn.network, scn.control
    line = line_model(xd_prime=m.xd_prime, X_t=n.X_t, x_A=n.x_A, x_B=n.x_B, sssc=n.sssc)
    ss = steady_state(P0=n.P0, V_t0=n.V_t0, V_inf=n.V_inf, xd_prime=m.xd_prime, X_t=n.X_t,
                      x_A=n.x_A, x_B=n.x_B)
    inertia = 2.0 * m.H / m.omega_s if c.predictor else 0.0
    cfg = TrackerConfig(c.T_f, c.v_fault, c.max_jump, inertia, n.P0, ss.E)
    return EstimatorSetup(c.estimator, line, cfg, ss, c.lead)


def require_truth(es: EstimatorSetup, truth: tuple[float, float] | None) -> None:
    """The ``ideal`` estimator without the plant's truth is an error naming the key."""
    if es.kind == "ideal" and truth is None:
        raise ParameterError("control.estimator = 'ideal' reads the plant's truth: it "
                             "exists in-process only (use phasor or paper on the bus)")


def estimation_step(es: EstimatorSetup, s: TrackerState, frame: LocalFrame | Frame,
                    dt: float, u_sssc: float, truth: tuple[float, float] | None
                    ) -> tuple[TrackerState, Estimation]:
    """One sample: ``truth`` (line angle, speed deviation in rad/s) is used by ``ideal`` only;
    ``u_sssc`` is the series compensation in force (it changes the line the estimator sees)."""
    if es.kind == "ideal":
        require_truth(es, truth)
        assert truth is not None
        return s, Estimation(truth[0], truth[1], True)
    ts = s.array()
    f = frame
    estimate_k(es.array, ts, f.P_A, f.P_B, f.Q_A, f.Q_B, f.I_A, f.I_B, f.V_M, u_sssc, dt)
    s = TrackerState.of(ts)
    return s, Estimation(s.delta + s.omega * es.lead, s.omega, s.valid)


def initial_tracker(es: EstimatorSetup) -> TrackerState:
    """Controllers start as if they had tracked the pre-fault steady state."""
    return seeded_tracker(es.steady.delta_s)


def estimate_frame(es: EstimatorSetup, s: TrackerState, frame: Frame, dt: float
                   ) -> tuple[TrackerState, Estimation]:
    """One estimation step on a law's frame (the SSSC compensation in force read from it):
    the new tracker state and the estimate, ``est.delta`` in rad and ``est.omega`` the speed
    deviation in rad/s (:class:`Estimation`); ``dt`` the control period in s."""
    return estimation_step(es, s, frame, dt, frame.status("u_sssc"), frame.truth)


__all__ = ["INITIAL_TRACKER", "Estimation", "EstimatorSetup", "estimate_frame",
           "estimation_step", "estimator_setup", "initial_tracker"]
