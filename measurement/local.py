"""Local measurements at the FACTS bus M, from the network phasors.

Conventions: ``I_A`` flows from bus S into bus M through section A, ``I_B`` flows from bus
M towards the infinite bus through section B. Both active and reactive powers are taken
*into* bus M, so with no device at M ``P_A = -P_B`` and ``Q_A = -Q_B``, and with an SMES
``P_A + P_B`` is the active power it absorbs and ``Q_A + Q_B`` the reactive power it
absorbs. :func:`frame_from_phasors` is compiled (numba) and takes complex scalars.
"""

from __future__ import annotations

import math
from typing import Any, NamedTuple

from swingloop.bus.frame import FRAME_FIELDS
from swingloop.bus.jit import njit

__all__ = ["FRAME_FIELDS", "LocalFrame", "frame_from_phasors", "phasors_of_frame"]


class LocalFrame(NamedTuple):
    """One measurement frame at bus M (per unit)."""

    P_A: Any
    P_B: Any
    Q_A: Any
    Q_B: Any
    I_A: Any
    I_B: Any
    V_M: Any


@njit
def frame_from_phasors(V_M: complex, I_A: complex, I_B: complex
                       ) -> tuple[float, float, float, float, float, float, float]:
    """Meter readings at bus M from its voltage and the two section currents (phasors, pu),
    in FRAME_FIELDS order."""
    s_a = V_M * I_A.conjugate()  # complex power flowing into M from section A
    s_b = -(V_M * I_B.conjugate())  # into M from section B
    return (s_a.real, s_b.real, s_a.imag, s_b.imag, abs(I_A), abs(I_B), abs(V_M))


def phasors_of_frame(p_a: float, p_b: float, q_a: float, q_b: float, v_m: float,
                     theta: float) -> tuple[complex, complex, complex]:
    """The inverse of :func:`frame_from_phasors` given the voltage's angle ``theta`` (rad):
    V = V_M exp(j theta), I_A = conj(S_A / V), I_B = -conj(S_B / V) (S_X the power into M
    from side X). Exact for the frame's own phasors, noise included (a PMU's common phase
    error does not show in the powers, so it does not show here either)."""
    v = complex(v_m * math.cos(theta), v_m * math.sin(theta))
    if v_m == 0.0:  # a bolted fault at M: no angle to refer the currents to
        return v, 0j, 0j
    return v, (complex(p_a, q_a) / v).conjugate(), -(complex(p_b, q_b) / v).conjugate()
