"""The measurement frame's fields, defined once: the wire contract (bus.messages), the
frame's physics (measurement.local), the plant models and the laws all read this tuple.

All per unit at the device bus M: P_A, P_B, Q_A, Q_B the active and reactive power flowing
*into* M from side A and from side B; I_A, I_B the current magnitudes on the two sides; V_M
the voltage magnitude at M.
"""

from __future__ import annotations

FRAME_FIELDS = ("P_A", "P_B", "Q_A", "Q_B", "I_A", "I_B", "V_M")
