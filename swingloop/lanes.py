"""The batched closed loop: plant, PMU, uplink, estimator, law, downlink and command queue
for L lanes in one numpy pass, lane i following the scalar engine (``plant_node.loop``) run
on lane i's scenario.

Lanes share everything but their channels and their fault: each lane has its own scenario,
and the lanes' scenarios may differ only in ``[link]``, ``[uplink]``, ``[pmu]`` (and their
per-device tables) and ``fault.clear`` (:func:`compatible`). That is what a Monte Carlo
campaign over seeds and impairments, a delay sweep or a CCT search varies.

Per grid instant k (``t = k h``), the scalar engine's order::

    frame n at its source (k = n spc): outputs, PMU stage, into the frame ring
    each device: the frames delivered now, in rounds (the r-th frame a lane receives at
    this instant is in round r), each round one batched law step on its lanes
    each device: the commands applied now (a lane's newest due one), clamped to the rating
    RK4 over [t, t + h) for the lanes still running; the swing monitor per lane

The timing (which frame reaches which controller when, which command is applied when)
does not depend on the dynamics, so it is computed first, for every lane, by
``bus.schedule``; the frames and commands in flight wait in rings indexed by ``seq mod K``.

Equality with the scalar path: the plant is the same code (``plant_node.plant`` with
``ArrayOps``), the estimator and the laws restate the scalar arithmetic on arrays, and the
schedule is the scalar channel's to the bit (its draws are the channel's own). What can
differ is the last bit of a few elementary functions (numpy's ``hypot`` against Python's,
a centroid summed by BLAS), so lanes agree with the scalar run to rounding:
``tests/test_lanes.py`` asserts the same status and state within 1e-9 for every built-in law
and channel model, with the phasor and ideal estimators (with the paper's q1/q2 estimator the
loop amplifies rounding itself, so there it asserts the status and the estimator's arithmetic
frame by frame).
"""

from __future__ import annotations

import dataclasses
import math
from collections.abc import Sequence
from dataclasses import dataclass, field, fields
from typing import Any

import numpy as np

from bus.devices import CLAMPS_MANY, DEVICES, SLICES, STATUS_FIELDS
from bus.errors import ParameterError
from bus.messages import Frames
from bus.scenario import Scenario
from bus.schedule import Schedule, schedule
from controller_node.law import BatchLaw, LawError, batch_law, make_law
from plant_node.loop import PMU_SALT, noisy_frame
from plant_node.machine import machine_constants
from plant_node.network import ArrayOps, network_constants, thevenin
from plant_node.output import LOST_SYNC, NON_FINITE, STABLE
from plant_node.plant import _select, advance, operating_point, plant_output

LANE_SECTIONS = ("link", "uplink", "pmu", "channels")  # what lanes may differ in (and clear)
RING_FIELDS = ("P_A", "P_B", "Q_A", "Q_B", "I_A", "I_B", "V_M")
PMU_BLOCK = 256  # frames of PMU noise drawn per lane at a time (any size: the same values)


def compatible(base: Scenario, other: Scenario) -> str | None:
    """Why ``other`` cannot be a lane beside ``base`` (None when it can)."""
    for f in fields(base):
        if f.name in LANE_SECTIONS or f.name in ("name", "description"):
            continue
        a, b = getattr(base, f.name), getattr(other, f.name)
        if f.name == "fault":
            a, b = dataclasses.replace(a, clear=0.0), dataclasses.replace(b, clear=0.0)
        if a != b:
            return f"[{f.name}] differs"
    return None


def unbatchable(scn: Scenario) -> str | None:
    """Why ``scn`` has no batched form (None when it has one)."""
    if scn.plant.model != "smib":
        return f"plant.model = {scn.plant.model!r} has no batched form"
    for d in scn.control.device_list:
        name, law = make_law(scn, d)
        if batch_law(law) is None:
            return f"law {name!r} for {d} (with these settings) has no batched form"
    return None


@dataclass
class LaneResult:
    """Per lane (arrays of shape (L,)): what :class:`~swingloop.inprocess.RunResult` says."""

    status: np.ndarray  # str: stable, lost_synchronism, non_finite
    max_excursion: np.ndarray  # rad
    first_swing_peak: np.ndarray  # rad (NaN if none)
    t_unstable: np.ndarray  # s (inf when stable)
    steps: np.ndarray  # grid steps simulated per lane
    delta0: float
    counters: dict[str, dict[str, np.ndarray]] = field(default_factory=dict)
    x: tuple[np.ndarray, ...] = ()  # the final state (rotor angle, speed, ...)

    @property
    def stable(self) -> np.ndarray:
        return self.status == STABLE


class _Monitor:
    """:class:`plant_node.output.SwingMonitor` over lanes."""

    def __init__(self, delta0: Any, t_fault: float, n: int) -> None:
        self.delta0, self.t_fault = delta0, t_fault
        self.max_exc = np.zeros(n)
        self.peak = np.full(n, np.nan)
        self.t_unstable = np.full(n, np.inf)
        self.t_non_finite = np.full(n, np.inf)
        self.prev = np.full(n, np.nan)

    def update(self, t: float, delta: np.ndarray, live: np.ndarray) -> np.ndarray:
        """Feed the live lanes' angles; returns the lanes that failed at this step."""
        bad = live & ~np.isfinite(delta)
        self.t_non_finite[bad] = t
        ok = live & ~bad
        prev = np.where(np.isnan(self.prev), self.delta0, self.prev)
        exc = delta - self.delta0
        if t > self.t_fault:
            self.max_exc = np.where(ok, np.maximum(self.max_exc, exc), self.max_exc)
            turn = ok & np.isnan(self.peak) & (delta < prev)
            self.peak = np.where(turn, prev, self.peak)
        self.prev = np.where(ok, delta, self.prev)
        lost = ok & (exc > math.pi) & np.isinf(self.t_unstable)
        self.t_unstable[lost] = t
        return bad | lost

    def status(self) -> np.ndarray:
        return np.where(np.isfinite(self.t_non_finite), NON_FINITE,
                        np.where(np.isinf(self.t_unstable), STABLE, LOST_SYNC))


def _take(state: Any, idx: Any) -> Any:
    if isinstance(state, tuple):
        return type(state)(*(_take(s, idx) for s in state)) if hasattr(state, "_fields") \
            else tuple(_take(s, idx) for s in state)
    return state[idx]


def _put(state: Any, idx: Any, sub: Any) -> Any:
    if isinstance(state, tuple):
        parts = [_put(s, idx, b) for s, b in zip(state, sub, strict=True)]
        return type(state)(*parts) if hasattr(state, "_fields") else tuple(parts)
    out = np.array(state, copy=True)
    out[idx] = sub
    return out


def _events(k: np.ndarray, order_key: np.ndarray | None) -> dict[int, list[tuple[Any, Any]]]:
    """{instant: [(lanes, seqs), ...] in rounds} for the (lane, seq) entries with k >= 0."""
    lanes, seqs = np.nonzero(k >= 0)
    if not len(lanes):
        return {}
    ks = k[lanes, seqs]
    sub = order_key[lanes, seqs] if order_key is not None else seqs.astype(float)
    order = np.lexsort((seqs, sub, lanes, ks))
    lanes, seqs, ks = lanes[order], seqs[order], ks[order]
    # round = rank within (instant, lane)
    new = np.ones(len(ks), dtype=bool)
    new[1:] = (ks[1:] != ks[:-1]) | (lanes[1:] != lanes[:-1])
    starts = np.flatnonzero(new)
    rnd = np.arange(len(ks)) - np.repeat(starts, np.diff(np.append(starts, len(ks))))
    order = np.lexsort((lanes, rnd, ks))
    lanes, seqs, ks, rnd = lanes[order], seqs[order], ks[order], rnd[order]
    cut = np.flatnonzero((ks[1:] != ks[:-1]) | (rnd[1:] != rnd[:-1])) + 1
    out: dict[int, list[tuple[Any, Any]]] = {}
    for a, b in zip(np.r_[0, cut], np.r_[cut, len(ks)], strict=True):
        out.setdefault(int(ks[a]), []).append((lanes[a:b], seqs[a:b]))
    return out


class _Device:
    """One device over lanes: its batched law, state, schedule and rings."""

    def __init__(self, scn: Scenario, name: str, sch: Schedule, n: int, ring: int) -> None:
        self.name, self.sch = name, sch
        self.spec, law = make_law(scn, name)
        bl: BatchLaw | None = batch_law(law)
        if bl is None:
            raise ParameterError(f"law {self.spec!r} for {name} has no batched form")
        self.law = bl
        self.state = bl.initial_state(n)
        self.width = len(DEVICES[name].fields)
        self.cmd = np.zeros((self.width, ring, n))
        self.period = scn.sim.control_period
        self.deliver = _events(sch.k_recv, sch.t_sent)
        self.apply = _events(sch.k_apply, None)
        self.u_max = DEVICES[name].u_max(scn)
        self.clamp = CLAMPS_MANY[DEVICES[name].rating]
        self.slice = SLICES[name]
        self.clamped = np.zeros(n, dtype=np.int64)


class _Pmu:
    """:class:`plant_node.loop.Pmu` over lanes (each lane its own ``[pmu]``)."""

    def __init__(self, scns: Sequence[Scenario]) -> None:
        ps = [s.pmu for s in scns]
        self.noisy = np.array([p.noisy for p in ps])
        self.mag = np.array([p.mag_noise for p in ps])
        self.phase = np.array([p.phase_noise for p in ps])
        self.q = np.array([p.quantum for p in ps])
        self.rngs = [np.random.default_rng([p.seed, PMU_SALT]) if p.noisy else None
                     for p in ps]
        self.block = np.zeros((len(ps), 0, 6))
        self.block_start = 0

    def _normals(self, n: int) -> np.ndarray:
        i = n - self.block_start
        if i >= self.block.shape[1]:
            self.block_start += self.block.shape[1]
            i = n - self.block_start
            self.block = np.stack([
                r.standard_normal(6 * PMU_BLOCK).reshape(PMU_BLOCK, 6) if r is not None
                else np.zeros((PMU_BLOCK, 6)) for r in self.rngs])
        return self.block[:, i, :]

    def frame(self, n: int, t: float, f: Any) -> tuple[tuple[Any, ...], Any]:
        """(the seven frame values, the timestamp) of frame n over lanes."""
        vals = tuple(f)
        if self.noisy.any():
            z = self._normals(n).T
            noisy = noisy_frame(vals, z, self.mag, self.phase, np.cos, np.sin)
            vals = tuple(np.where(self.noisy, a, b) for a, b in zip(noisy, vals, strict=True))
        stamp = np.full(len(self.q), t)
        if np.any(self.q > 0):
            with np.errstate(divide="ignore", invalid="ignore"):
                s = np.floor(t / self.q + 1e-9) * self.q
            stamp = np.where(self.q > 0, s, t)
        return vals, stamp


def run_lanes(scns: Sequence[Scenario], *, clears: Any, duration: float,
              stop_unstable: bool = True) -> LaneResult:
    """Run lane i on ``scns[i]`` with the fault cleared after ``clears[i]`` s, for
    ``duration`` s of simulated time (the scalar engine's ``run(scns[i], clear=clears[i],
    duration=duration, stop_unstable=...)``). Lanes that have failed stop moving; the run
    ends when every lane has failed (with ``stop_unstable``) or at ``duration``."""
    base = scns[0]
    for i, s in enumerate(scns):
        why = compatible(base, s)
        if why is not None:
            raise ParameterError(f"lane {i} cannot run beside lane 0: {why} (lanes may "
                                 "differ only in link, uplink, pmu and fault.clear)")
    why = unbatchable(base)
    if why is not None:
        raise ParameterError(why)
    L = len(scns)
    clears = np.broadcast_to(np.asarray(clears, dtype=float), (L,))
    h, spc = base.sim.step, base.sim.steps_per_control
    n_steps = int(round(duration / h))
    devices = base.control.device_list
    scheds = {d: schedule(scns, d, n_steps, spc, h) for d in devices}
    ring = 2
    for s in scheds.values():
        k_src = (np.arange(s.k_recv.shape[1]) * spc)[None, :]
        late = np.maximum(s.k_recv, s.k_apply) - k_src
        if late.size:
            ring = max(ring, int(late.max()) // spc + 2)
    dev = [_Device(base, d, scheds[d], L, ring) for d in devices]

    op = operating_point(base, np.full(L, base.network.P0))
    nc = network_constants(base.network, base.machine.xd_prime)
    mc = machine_constants(base, op.efd0, op.p0)
    f = base.fault
    t_on = np.full(L, f.t_fault if f.enabled else np.inf)
    t_off = t_on + clears if f.enabled else np.full(L, np.inf)
    events = np.concatenate([t_on, t_off])
    events = events[np.isfinite(events)]
    ev_k = np.floor(events / h).astype(np.int64)
    split_steps = {int(j) for j, e in zip(ev_k, events, strict=True) if e > j * h}
    x = op.x0
    u = [np.zeros(L) for _ in STATUS_FIELDS]

    def network() -> tuple[Any, Any]:
        u_p, u_q, u_s = u
        return (thevenin(nc, u_p, u_q, u_s, True, ArrayOps),
                thevenin(nc, u_p, u_q, u_s, False, ArrayOps))

    th_on, th_off = network()
    pmu = _Pmu(scns)
    frames = {k: np.zeros((ring, L)) for k in (*RING_FIELDS, *STATUS_FIELDS, "t", "truth_d",
                                                "truth_w")}
    truth = base.control.estimator == "ideal"
    mon = _Monitor(np.asarray(op.x0[0]), _t_fault(base), L)
    live = np.ones(L, dtype=bool)
    steps = np.zeros(L, dtype=np.int64)
    omega_s = base.machine.omega_s
    for k in range(n_steps + 1):
        t = k * h
        if k % spc == 0:
            n = k // spc
            mask = (t_on <= t) & (t < t_off)
            out = plant_output(t, x, _select(mask, th_on, th_off, ArrayOps), mc, ArrayOps)
            vals, stamp = pmu.frame(n, t, out.frame)
            slot = n % ring
            for name, v in zip(RING_FIELDS, vals, strict=True):
                frames[name][slot] = v
            for name, v in zip(STATUS_FIELDS, u, strict=True):
                frames[name][slot] = v
            frames["t"][slot] = stamp
            if truth:
                frames["truth_d"][slot] = out.delta_line
                frames["truth_w"][slot] = omega_s * (out.x[1] - 1.0)
        changed = False
        for d in dev:
            for lanes, seqs in d.deliver.get(k, ()):
                _answer(d, lanes, seqs, frames, ring, live, truth)
            for lanes, seqs in d.apply.get(k, ()):
                keep = live[lanes]
                lanes, seqs = lanes[keep], seqs[keep]
                if not len(lanes):
                    continue
                for j in range(d.width):
                    u[d.slice.start + j][lanes] = d.cmd[j, seqs % ring, lanes]
                changed = True
        if changed:
            for d in dev:
                vals, moved = d.clamp(tuple(u[d.slice]), d.u_max)
                d.clamped += moved
                u[d.slice] = [np.asarray(v, dtype=float) for v in vals]
            th_on, th_off = network()
        if k == n_steps:
            break
        with np.errstate(all="ignore"):
            x_new = advance(x, t, h, t_on, t_off, th_on, th_off, mc, ArrayOps,
                            k in split_steps)
        x = tuple(np.where(live, a, b) for a, b in zip(x_new, x, strict=True))
        steps += live
        failed = mon.update((k + 1) * h, x[0], live)
        if failed.any():
            nf = np.isfinite(mon.t_non_finite)
            live &= ~(failed if stop_unstable else (failed & nf))
            if not live.any():
                break
    # the scalar run processes instants 0..n, or up to the one before the failing step
    last = np.where(live, n_steps, steps - 1) if stop_unstable else np.where(
        np.isfinite(mon.t_non_finite), steps - 1, n_steps)
    counters = {d.name: {**d.sch.counters(last), "clamped": d.clamped} for d in dev}
    return LaneResult(mon.status(), mon.max_exc, mon.peak, mon.t_unstable, steps,
                      float(np.asarray(op.x0[0]).flat[0]), counters, x)


def _t_fault(scn: Scenario) -> float:
    f = scn.fault
    return f.t_fault if f.enabled else math.inf


def _answer(d: _Device, lanes: np.ndarray, seqs: np.ndarray, frames: dict[str, np.ndarray],
            ring: int, live: np.ndarray, truth: bool) -> None:
    """One round: the batched law on the frames (lanes[j], seqs[j]); commands into the ring."""
    keep = live[lanes]
    lanes, seqs = lanes[keep], seqs[keep]
    if not len(lanes):
        return
    slot = seqs % ring
    fr = Frames(seqs, frames["t"][slot, lanes],
                *(frames[f][slot, lanes] for f in RING_FIELDS),
                tuple(frames[f][slot, lanes] for f in STATUS_FIELDS),
                (frames["truth_d"][slot, lanes], frames["truth_w"][slot, lanes])
                if truth else None,
                d.sch.t_sent[lanes, seqs])
    dt = d.period * d.sch.gap[lanes, seqs]
    whole = len(lanes) == d.cmd.shape[2]
    sub = d.state if whole else _take(d.state, lanes)
    sub, values = d.law.step(sub, fr, dt)
    for j, v in enumerate(values):
        v = np.asarray(v, dtype=float)
        if not np.all(np.isfinite(v)):
            bad = int(np.flatnonzero(~np.isfinite(v))[0])
            raise LawError(f"law {d.spec!r} driving {d.name}: "
                           f"{DEVICES[d.name].field_names[j]} = {v[bad]!r} is not finite on "
                           f"measurement {int(seqs[bad])} of lane {int(lanes[bad])}")
        d.cmd[j, slot, lanes] = v
    d.state = sub if whole else _put(d.state, lanes, sub)
