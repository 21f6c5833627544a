"""Compiled laws: the kernel protocol, the estimator step every built-in law shares, and
the adapter that gives a compiled law its Python ``step``.

A law may offer a compiled form: ``kernel()`` returning a :class:`Kernel`, whose ``step``
is a numba function ``step(data, state, fr, dt, out) -> None`` that reads the frame row
``fr`` (``swingloop.bus.messages.FR_*``: t, the frame, the commands in force, the truth), advances
``state`` (a float64 array) in place and writes ``out``: the device's command fields from
``out[0]``, then the estimate (delta rad, omega the speed deviation in rad/s, valid as
1.0/0.0) at ``OUT_DELTA``, ``OUT_OMEGA``, ``OUT_VALID``. ``data`` is whatever the step
reads (an array or a tuple of arrays), ``state`` the initial state. The trajectory engine
and the lanes (``swingloop.engine.trajectory``) call that step inside their compiled loop; the step
engine calls the same step through :class:`CompiledLaw`, so every mode runs one
implementation.
"""

from __future__ import annotations

from typing import Any, NamedTuple

import numpy as np

from controller_node.estimation import estimator_setup, initial_tracker, require_truth
from controller_node.law import params
from measurement.reconstruct import E_KIND, E_LEAD, IDEAL, T_DELTA, T_OMEGA, estimate_k, valid_k
from swingloop.bus.devices import STATUS_FIELDS
from swingloop.bus.jit import njit
from swingloop.bus.messages import FR_FRAME, FR_STATUS, FR_TRUTH, Frame, frame_row
from swingloop.bus.scenario import Scenario

OUT_DELTA, OUT_OMEGA, OUT_VALID = 2, 3, 4
N_OUT = 5
U_SSSC = FR_STATUS + STATUS_FIELDS.index("u_sssc")  # the compensation the estimator sees


class Kernel(NamedTuple):
    """A law's compiled form (see the module docstring)."""

    step: Any  # numba function (data, state, fr, dt, out) -> None
    data: Any
    state: np.ndarray


@njit
def estimate_frame_k(es: np.ndarray, ts: np.ndarray, fr: np.ndarray, dt: float,
                     out: np.ndarray) -> bool:
    """The estimator step on a frame row: ``ts`` advanced in place, the estimate (delta
    extrapolated by the lead, omega, valid) into ``out``; returns valid."""
    if es[E_KIND] == IDEAL:
        out[OUT_DELTA], out[OUT_OMEGA], out[OUT_VALID] = fr[FR_TRUTH], fr[FR_TRUTH + 1], 1.0
        return True
    f = FR_FRAME
    estimate_k(es, ts, fr[f], fr[f + 1], fr[f + 2], fr[f + 3], fr[f + 4], fr[f + 5],
               fr[f + 6], fr[U_SSSC], dt)
    valid = valid_k(ts)
    out[OUT_DELTA] = ts[T_DELTA] + ts[T_OMEGA] * es[E_LEAD]
    out[OUT_OMEGA] = ts[T_OMEGA]
    out[OUT_VALID] = 1.0 if valid else 0.0
    return valid


class CompiledLaw:
    """Base of a law written as a kernel: ``initial_state`` and ``step`` call the kernel
    (the state is copied, so a step stays pure). Subclasses set ``self.es`` (the
    estimator setup), ``self.width`` (command fields) and ``self._kernel``."""

    es: Any
    width: int
    _kernel: Kernel

    def kernel(self) -> Kernel:
        return self._kernel

    def initial_state(self) -> np.ndarray:
        return self._kernel.state.copy()

    def step(self, state: np.ndarray, frame: Frame, dt: float) -> tuple[Any, ...]:
        require_truth(self.es, frame.truth)
        k = self._kernel
        s = state.copy()
        out = np.zeros(N_OUT)
        k.step(k.data, s, np.array(frame_row(frame)), dt, out)
        o = out.tolist()
        return s, tuple(o[:self.width]), (o[OUT_DELTA], o[OUT_OMEGA], o[OUT_VALID] != 0.0)


class EstimatorLaw(CompiledLaw):
    """Base of a compiled law on the scenario's estimator and a few constants (the built-in
    ``damping``, ``bangbang`` and ``modulation``): the kernel's ``data`` is ``(es,
    constants)``, its state the estimator's tracker seeded on the pre-fault steady state.

    A subclass sets ``DEVICES``, ``PARAMS`` (its ``[law.NAME]`` group), ``width`` (command
    fields), ``STEP = staticmethod(step)`` (the ``@njit`` step) and :meth:`constants`.
    """

    STEP: Any

    def __init__(self, scenario: Scenario, device: str) -> None:
        self.es = estimator_setup(scenario)
        constants = np.array(self.constants(scenario, params(type(self), scenario)))
        self._kernel = Kernel(self.STEP, (self.es.array, constants),
                              initial_tracker(self.es).array())

    def constants(self, scenario: Scenario, p: Any) -> tuple[float, ...]:
        """The step's constants (``data[1]``), from the scenario and the law's own
        parameters ``p`` (None without ``PARAMS``)."""
        raise NotImplementedError
