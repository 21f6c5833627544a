"""The network as the machines see it, for one configuration (fault, trip, device commands).

Everything but the generators is linear: loads (constant admittance from the power flow),
capacitors, the fault ``y_f = 1 / (r_f + j x_f)`` at its bus, the SMES admittance at bus 8
and the SSSC's series reactance in circuit 7-8b. With ``Y`` that network's admittance
matrix and ``Z = Y^-1``, the generator currents ``I`` (injected at buses 1-4) give every
bus voltage, ``V = Z[:, gen] I``, so the terminal voltages are ``V_T = Z_T I`` and each bus-8
quantity is a row times ``I``::

    V_8 = z_8 I,    I_A = sum_(7-8 circuits) y_s (V_7 - V_8) - j b/2 V_8   (into bus 8)
                    I_B = sum_(8-9 circuits) y_s (V_8 - V_9) + j b/2 V_8   (out of bus 8)

SMES: ``Y_s = (u_P + j u_Q) / |Z_th,8|`` with ``|Z_th,8|`` the pre-fault Thevenin impedance
at bus 8 (generators behind R_a + j x'd, no devices), the single-machine model's definition.
SSSC: circuit 7-8b's reactance is ``x - u_s`` (capacitive compensation ``0 <= u_s < x``),
lumped into its series branch.
"""

from __future__ import annotations

from typing import NamedTuple

import numpy as np

from twoarea.grid import BUS_7, BUS_8, BUS_9, GEN_BUS, N_BUS, Branch
from twoarea.machines import Network

SSSC_CIRCUIT = "7-8b"


class Config(NamedTuple):
    """One network configuration in the form the stepper uses."""

    net: Network  # what the machines need: Z_T, W = (Z_T + z_gen I)^-1, the real form of Z_T
    rows: list[list[complex]]  # V_8, I_A, I_B = rows @ I


def real_form(z: np.ndarray) -> np.ndarray:
    """(n, n) complex -> (2n, 2n) real acting on [Re x_1, Im x_1, Re x_2, ...]."""
    n = z.shape[0]
    a = np.empty((2 * n, 2 * n))
    a[0::2, 0::2] = z.real
    a[0::2, 1::2] = -z.imag
    a[1::2, 0::2] = z.imag
    a[1::2, 1::2] = z.real
    return a


def admittance(y_base: np.ndarray, brs: tuple[Branch, ...], *, tripped: str | None,
               fault_bus: int | None, y_f: complex, y_s: complex, u_sssc: float) -> np.ndarray:
    """The network's admittance matrix (loads included, generators not)."""
    y = y_base.copy()
    for br in brs:
        if br.name == tripped or (br.name == SSSC_CIRCUIT and u_sssc != 0.0):
            old = 1.0 / complex(br.r, br.x)
            y[br.f, br.f] -= old
            y[br.t, br.t] -= old
            y[br.f, br.t] += old
            y[br.t, br.f] += old
            if br.name == tripped:
                y[br.f, br.f] -= 0.5j * br.b
                y[br.t, br.t] -= 0.5j * br.b
                continue
            new = 1.0 / complex(br.r, br.x - u_sssc)
            y[br.f, br.f] += new
            y[br.t, br.t] += new
            y[br.f, br.t] -= new
            y[br.t, br.f] -= new
    if fault_bus is not None:
        y[fault_bus, fault_bus] += y_f
    y[BUS_8, BUS_8] += y_s
    return y


def configure(y_base: np.ndarray, brs: tuple[Branch, ...], *, tripped: str | None,
              fault_bus: int | None, y_f: complex, y_s: complex, u_sssc: float,
              z_gen: complex | None = None) -> Config:
    """The configuration's terminal impedance matrix and bus-8 rows."""
    y = admittance(y_base, brs, tripped=tripped, fault_bus=fault_bus, y_f=y_f, y_s=y_s,
                   u_sssc=u_sssc)
    gen = list(GEN_BUS)
    z = np.linalg.inv(y)[:, gen]  # (11, 4): bus voltages per unit generator current
    z_t = z[gen, :]
    i_a = np.zeros(4, dtype=complex)
    i_b = np.zeros(4, dtype=complex)
    for br in brs:
        if br.name == tripped:
            continue
        x = br.x - (u_sssc if br.name == SSSC_CIRCUIT else 0.0)
        ys = 1.0 / complex(br.r, x)
        if (br.f, br.t) == (BUS_7, BUS_8):
            i_a += ys * (z[BUS_7] - z[BUS_8]) - 0.5j * br.b * z[BUS_8]
        elif (br.f, br.t) == (BUS_8, BUS_9):
            i_b += ys * (z[BUS_8] - z[BUS_9]) + 0.5j * br.b * z[BUS_8]
    w = None if z_gen is None else _lists(np.linalg.inv(z_t + z_gen * np.eye(len(gen))))
    net = Network(_lists(z_t), w, real_form(z_t))
    return Config(net, _lists(np.array([z[BUS_8], i_a, i_b])))


def _lists(a: np.ndarray) -> list[list[complex]]:
    return [[complex(v) for v in row] for row in a]


def thevenin_8(y_base: np.ndarray, y_gen: np.ndarray) -> float:
    """|Z_th| at bus 8 before the fault: generators behind their transient impedance."""
    y = y_base.copy()
    for i, yg in zip(GEN_BUS, y_gen, strict=True):
        y[i, i] += yg
    return float(abs(np.linalg.inv(y)[BUS_8, BUS_8]))


__all__ = ["N_BUS", "SSSC_CIRCUIT", "Config", "admittance", "configure", "real_form",
           "thevenin_8"]
