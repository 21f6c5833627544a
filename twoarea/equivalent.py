"""What a controller at bus 8 knows of the two-area system: a two-machine equivalent.

The controllers (``controller_node``) rebuild "delta" from the local frame as
``angle(V_8 + j X_A I_A) - angle(V_8 - j X_B I_B)`` with ``X_A = x'd + X_t + x_A`` and
``X_B = x_B`` read from the scenario's ``[machine]`` and ``[network]`` tables (the
single-machine model's line). On the two-area system those tables hold this equivalent,
and the twoarea plant itself never reads them:

- ``X_A`` (bus 8 to area 1's inertia centre) and ``X_B`` (to area 2's): the reactances for
  which the controllers' estimate follows the inter-area angle ``delta_12`` and its rate
  best along three uncontrolled fault trajectories (bus 7 with 7-8a opened, bus 8
  self-clearing, bus 9 with 8-9a opened), on a 0.005 pu grid, by the worse of the angle RMS
  after its constant offset over 2 deg and the speed RMS over 5 % of the swing
  (``swingloop twoarea-results --fit``): 0.115 and 0.11 pu;
- ``x_A``: the 7-8 pair (the part the SSSC's circuit belongs to), ``X_t = 0``,
  ``x'd = X_A - x_A``;
- ``V_t0 = |V_8 + j x_A I_A|``, ``V_inf = |V_8 - j X_B I_B|``, ``P0 = P_A``, all at the
  pre-fault operating point, so the equivalent's power flow puts the laws' operating point
  ``delta_s`` exactly where the rebuilt angle sits before the fault: the constant offset
  between the rebuilt and the true inter-area angle never reaches a law (the breakpoints
  are recalibrated around ``delta_s`` in the rebuilt angle's own frame);
- ``H = H_1 H_2 / (H_1 + H_2)`` with ``H_k`` each area's inertia on the system base: the
  inertia of the relative motion, ``f_nominal`` the grid's.
"""

from __future__ import annotations

from typing import Any

from bus.scenario import Scenario
from plant_node.model import plant_group
from twoarea.grid import BUS_7, BUS_8
from twoarea.plant import TwoAreaPlant

X_A = 0.115  # bus 8 to area 1's inertia centre, pu on 100 MVA (fitted, see above)
X_B = 0.11  # bus 8 to area 2's


def bus8_equivalent(scn: Scenario, x_a_total: float = X_A, x_b: float = X_B
                    ) -> dict[str, dict[str, Any]]:
    """The [machine] and [network] values of the two-machine equivalent at bus 8."""
    base = scn.replace(fault__enabled=False)
    p = TwoAreaPlant(base)
    f = p.frame(p.output())
    v8 = f.V_M
    i_a = complex(f.P_A, -f.Q_A) / v8
    i_b = -complex(f.P_B, -f.Q_B) / v8
    pair = [br for br in p.brs if (br.f, br.t) == (BUS_7, BUS_8)]
    x_pair = 1.0 / sum(1.0 / br.x for br in pair)
    m, g = plant_group(scn, "machines"), plant_group(scn, "grid")
    k = m.S_n / g.S_base
    h1, h2 = 2 * m.H_1 * k, 2 * m.H_2 * k  # each area: two machines, system base
    return {
        "machine": {"xd_prime": round(x_a_total - x_pair, 6), "H": round(h1 * h2 / (h1 + h2), 4),
                    "D": 0.0, "f_nominal": g.f_nominal},
        "network": {"X_t": 0.0, "x_A": round(x_pair, 6), "x_B": x_b,
                    "V_t0": round(abs(v8 + 1j * x_pair * i_a), 6),
                    "V_inf": round(abs(v8 - 1j * x_b * i_b), 6), "P0": round(f.P_A, 6)},
    }
