"""Many trajectories of the uncontrolled two-area plant in one numpy pass: lanes that differ
in the fault's clearing time, for CCT sweeps.

The machines' equations are ``twoarea.machines``' own, run with ``ops = ArrayOps`` (every state
entry an array over lanes). Each lane is in one of the plant's three network
configurations (before, during, after the fault); the currents use each lane's own
``W = (Z_T + z I)^-1``, entry by entry. A step that holds a lane's switching instant is
split for that lane as the scalar plant splits it (sub-steps of per-lane length); until
the fault every lane is the same trajectory, stepped once on the scalar plant. Loss of
synchronism as the swing monitor decides it: the spread (largest rotor-angle difference)
more than pi above its pre-fault value. One-reactance stators only (subtransient,
classical): the salient two-axis stator solves an 8 x 8 system per lane.
"""

from __future__ import annotations

import math
from typing import Any, NamedTuple

import numpy as np

from bus.errors import ParameterError
from bus.scenario import Scenario
from twoarea.machines import N_GEN, Network, rk4
from twoarea.ops import ArrayOps
from twoarea.plant import TwoAreaPlant


class Sweep(NamedTuple):
    clears: np.ndarray  # s, per lane
    stable: np.ndarray  # bool
    t_unstable: np.ndarray  # s (inf when stable)
    cct: float  # the largest stable clearing time below the first unstable one (grid)
    resolution: float  # s between lanes


def _networks(p: TwoAreaPlant, phase: np.ndarray) -> Network:
    """Each lane's network: phase 0 before the fault, 1 during, 2 after."""
    nets = [p.config_phase(k).net for k in range(3)]
    if (phase == phase[0]).all():
        return nets[int(phase[0])]
    w = [[np.choose(phase, [n.W[i][j] for n in nets]) for j in range(N_GEN)]
         for i in range(N_GEN)]
    return Network(nets[0].Z_T, w, nets[0].A)


def lanes(scn: Scenario, clears: Any, *, window: float | None = None) -> Sweep:
    """Every clearing time in ``clears`` as a lane, from the pre-fault equilibrium to
    ``window`` s after the fault (default study.window)."""
    clears = np.asarray(clears, dtype=float)
    p = TwoAreaPlant(scn)
    if p.c.z_gen is None:
        raise ParameterError("plant.machines.level = 'two_axis' has no batched form (its "
                             "salient stator solves a system per lane): use subtransient or "
                             "classical")
    if not math.isfinite(p.t_on):
        raise ParameterError("fault.enabled = false: a CCT sweep needs the fault")
    n = len(clears)
    h = p.h
    window = scn.study.window if window is None else window
    n_steps = round((p.t_on + window) / h)
    spread0 = p.angle
    t_uns = np.full(n, np.inf)
    live = np.arange(n)  # the lanes still in synchronism (finished lanes are dropped)
    t_on = p.t_on
    k0 = 0
    while (k0 + 1) * h <= t_on and k0 < n_steps:  # every lane alike until the fault: one
        p.step()  # trajectory (the scalar plant's own steps) stands for all of them
        k0 += 1
    x: list[Any] = [np.full(n, v) for v in p.x]
    for k in range(k0, n_steps):
        t_off = t_on + clears[live]
        m = len(live)
        t0 = k * h
        t1 = t0 + h
        if not (((t_on > t0) & (t_on < t1)) or ((t_off > t0) & (t_off < t1)).any()):
            phase = np.where(t0 < t_on, 0, np.where(t0 < t_off, 1, 2))
            x = rk4(x, _networks(p, phase), p.c, h, None, ArrayOps)
        else:
            b1 = np.full(m, min(max(t_on, t0), t1))
            b2 = np.clip(t_off, t0, t1)
            for lo, hi in ((np.full(m, t0), b1), (b1, b2), (b2, np.full(m, t1))):
                seg = hi - lo
                if not np.any(seg > 0):
                    continue
                mid = 0.5 * (lo + hi)
                phase = np.where(mid < t_on, 0, np.where(mid < t_off, 1, 2))
                new = rk4(x, _networks(p, phase), p.c, seg, None, ArrayOps)
                x = [np.where(seg > 0, a, b) for a, b in zip(new, x, strict=True)]
        d = np.stack(x[:N_GEN])
        lost = ~(d.max(axis=0) - d.min(axis=0) - spread0 <= math.pi)  # NaN counts as lost
        if lost.any():
            t_uns[live[lost]] = t1
            keep = ~lost
            live = live[keep]
            if not len(live):
                break
            x = [v[keep] for v in x]
    stable = np.isinf(t_uns)
    order = np.argsort(clears)
    first_bad = next((i for i in order if not stable[i]), None)
    ok = [clears[i] for i in order if stable[i] and (first_bad is None
                                                      or clears[i] < clears[first_bad])]
    res = float(np.min(np.diff(np.sort(clears)))) if n > 1 else math.nan
    return Sweep(clears, stable, t_uns, max(ok) if ok else 0.0, res)
