"""The closed loop of one trajectory inside one compiled call (numba): plant, PMU stage,
uplink, estimator and law, downlink, command queue and swing monitor, with the channel's
timing computed beforehand (``swingloop.bus.schedule``) and passed in as arrays.

Per grid instant k (``t = k h``), the step engine's order (``plant_node.loop``)::

    frame n at its source (k = n spc): outputs, PMU stage, into the frame ring
    each device: the frames delivered now (arrival order), one law step each; the command
      into the command ring
    each device: the command applied now (the schedule's winner), then every device's
      clamp; the network rebuilt if the command vector changed
    the CSV row (outputs at t, commands held from t)
    RK4 over [t, t + h); the swing monitor

Every piece is the step engine's own compiled function, so both engines agree bit for bit
by construction; what remains to test is the orchestration (tests/test_engines.py).
Two device slots, in device-table order (SMES and SSSC). The plant is a model's compiled
form (``plant_node.model.PlantKernel``): its functions are the template's free names
``p_network``, ``p_outputs``, ``p_advance``, ``p_angle`` and its outputs row's layout
``P_FRAME``, ``P_TRUTH``, bound (with the laws ``law0`` and ``law1``) by the
module ``swingloop.engine.lanes`` generates for each plant and pair of laws.
"""

from __future__ import annotations

import math

import numpy as np

from controller_node.kernels import N_OUT, OUT_DELTA, OUT_OMEGA
from measurement.pmu import pmu_noise, pmu_stamp
from plant_node.output import M_T_NON_FINITE, monitor_update
from swingloop.bus.clamps import clamp_vector
from swingloop.bus.devices import STATUS_FIELDS
from swingloop.bus.jit import njit
from swingloop.bus.messages import FR_FRAME, FR_STATUS, FR_T, FR_TRUTH, N_FR

N_U = len(STATUS_FIELDS)  # the command vector (device table order)
# the result row: steps, last instant processed, error code (ERR_*), the device slot, the
# measurement and the field index of a law's error
R_STEPS, R_LAST, R_ERR, R_ERR_DEV, R_ERR_SEQ, R_ERR_FIELD = range(6)
N_RES = 6
# the error codes: none, a law's value not finite, the plant's network not solved (at
# resf[1], s)
ERR_NONE, ERR_LAW, ERR_NETWORK = range(3)

# the template's free names, bound in each generated module (engine.lanes)
law0 = law1 = p_network = p_outputs = p_advance = p_angle = None
P_FRAME = P_TRUTH = 0


def row_width(n_csv: int) -> int:
    """A CSV row's length: t, the plant's ``n_csv`` values, the commands held."""
    return 1 + n_csv + N_U


@njit
def idle_step(data: np.ndarray, state: np.ndarray, fr: np.ndarray, dt: float,
              out: np.ndarray) -> None:
    """The law of an empty device slot (never called: its schedule is empty)."""
    out[0] = 0.0


@njit
def bad_value(lout: np.ndarray, width: int) -> int:
    """The index of a law's first non-finite value (command fields, then delta, omega), or
    -1."""
    for j in range(width):
        if not math.isfinite(lout[j]):
            return j
    if not math.isfinite(lout[OUT_DELTA]):
        return width
    if not math.isfinite(lout[OUT_OMEGA]):
        return width + 1
    return -1


def run_lane(x0, pd, net0, n_out, t_on, t_off, h, n_steps, spc, stop_on_failure,  # noqa: C901
             pmu_z, pmu_mag, pmu_phase, pmu_q, clamps,
             data0, state0, data1, state1,
             active, starts, widths, period,
             dk, dseq, dcount, gap, ak, aseq, acount, ring_size,
             rows, mon, res, resf, clamped) -> None:
    """One trajectory (see the module docstring): the template ``swingloop.engine.lanes`` compiles
    once per plant and pair of laws, with the plant's functions and the laws' steps as its
    globals (a compiled function that took them as arguments could not be cached safely).
    The plant: its pre-fault state ``x0``, its arrays ``pd``, its network array ``net0``
    (copied), its outputs row's length ``n_out``, the fault on for ``t_on <= t < t_off``.
    Device slot
    j: ``active[j]``, its law's data and state (advanced in place), its fields ``starts[j]`` ..
    ``+ widths[j]`` in the command vector; its deliveries ``dk[j, :dcount[j]]`` (instant)
    and ``dseq`` (frame), sorted by instant then arrival; ``gap[j, n]`` the seq gap the law
    sees at frame n; its applications ``ak``/``aseq`` (``acount[j]`` of them) sorted by
    instant. ``rows`` (n_steps + 1 rows, or none) gets the CSV rows; ``mon`` is the swing
    monitor's array, ``res`` the result row (``resf``: a failing law's value and frame
    time; the plant's network not solved: its time), ``clamped[j]`` the commands
    clamped."""
    x = x0.copy()
    u = np.zeros(N_U)
    u_new = np.zeros(N_U)
    net = net0.copy()
    p_network(pd, u, net, 0.0, t_on, t_off)
    out = np.zeros(n_out)
    ring = np.zeros((ring_size, N_FR))
    cmd = np.zeros((2, ring_size, 2))
    lout = np.zeros(N_OUT)
    moved = np.zeros(clamps.shape[0], dtype=np.int64)
    noisy_f = np.zeros(7)
    dptr = np.zeros(2, dtype=np.int64)
    aptr = np.zeros(2, dtype=np.int64)
    record = rows.shape[0] > 0
    n_csv = rows.shape[1] - 1 - N_U  # the plant's part of a row (its length may be a case's)
    need_out = record or active[0] or active[1]
    res[R_ERR] = ERR_NONE
    k = 0
    for k in range(n_steps + 1):
        t = k * h
        if need_out and (record or k % spc == 0):
            if not p_outputs(pd, net, x, t, t_on, t_off, out):
                res[R_ERR], res[R_STEPS], res[R_LAST] = ERR_NETWORK, k, k
                resf[1] = t
                return
        if (active[0] or active[1]) and k % spc == 0:
            n = k // spc
            fr = ring[n % ring_size]
            f = out[P_FRAME:P_FRAME + 7]
            if pmu_z.shape[0] > 0:
                pmu_noise(f, pmu_z[n], pmu_mag, pmu_phase, noisy_f)
                f = noisy_f
            fr[FR_T] = pmu_stamp(t, pmu_q)
            for i in range(7):
                fr[FR_FRAME + i] = f[i]
            for i in range(N_U):
                fr[FR_STATUS + i] = u[i]
            fr[FR_TRUTH], fr[FR_TRUTH + 1] = out[P_TRUTH], out[P_TRUTH + 1]
        for j in range(2):
            if not active[j]:
                continue
            while dptr[j] < dcount[j] and dk[j, dptr[j]] == k:
                seq = dseq[j, dptr[j]]
                dt = period * gap[j, seq]
                if j == 0:
                    law0(data0, state0, ring[seq % ring_size], dt, lout)
                else:
                    law1(data1, state1, ring[seq % ring_size], dt, lout)
                for i in range(widths[j]):
                    cmd[j, seq % ring_size, i] = lout[i]
                bad = bad_value(lout, widths[j])
                if bad >= 0:
                    res[R_ERR], res[R_ERR_DEV], res[R_ERR_SEQ], res[R_ERR_FIELD] = (
                        ERR_LAW, j, seq, bad)
                    resf[0] = lout[bad] if bad < widths[j] else lout[OUT_DELTA + bad - widths[j]]
                    resf[1] = ring[seq % ring_size, FR_T]
                    res[R_STEPS], res[R_LAST] = k, k
                    return
                dptr[j] += 1
        changed = False
        u_new[:] = u
        for j in range(2):
            if active[j] and aptr[j] < acount[j] and ak[j, aptr[j]] == k:
                seq = aseq[j, aptr[j]]
                for i in range(widths[j]):
                    u_new[starts[j] + i] = cmd[j, seq % ring_size, i]
                aptr[j] += 1
                changed = True
        if changed:
            clamp_vector(u_new, clamps, moved)
            for j in range(clamps.shape[0]):
                clamped[j] += moved[j]
            same = True
            for i in range(N_U):
                if u_new[i] != u[i]:
                    same = False
            if not same:
                u[:] = u_new
                p_network(pd, u, net, t, t_on, t_off)
        if record:
            row = rows[k]
            row[0] = t
            for i in range(n_csv):
                row[1 + i] = out[i]
            for i in range(N_U):
                row[1 + n_csv + i] = u[i]
        if k == n_steps:
            break
        if not p_advance(pd, net, x, t, h, t_on, t_off):
            res[R_ERR], res[R_STEPS], res[R_LAST] = ERR_NETWORK, k, k
            resf[1] = t
            return
        failed = monitor_update(mon, (k + 1) * h, p_angle(x))
        if failed and (stop_on_failure or math.isfinite(mon[M_T_NON_FINITE])):
            res[R_STEPS], res[R_LAST] = k + 1, k
            return
    res[R_STEPS], res[R_LAST] = n_steps, n_steps
