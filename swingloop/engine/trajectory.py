"""The whole-trajectory engine and the lanes: ``swingloop.engine.kernel.run_lane`` driven from
scenarios, lane i on ``scns[i]`` cleared at ``clears[i]``, each lane one compiled call.

Lanes share everything but their channels and their fault: the lanes' scenarios may differ
only in ``[link]``, ``[uplink]``, ``[pmu]`` (and their per-device tables) and
``fault.clear`` (:func:`compatible`), which is what a Monte Carlo campaign over seeds and
impairments, a delay sweep or a CCT search varies. The timing of every lane (which frame
reaches which controller when, which command is applied when) does not depend on the
dynamics, so ``swingloop.bus.schedule`` computes it first for all lanes at once; the lanes then run
one after the other in compiled code (``prange`` was measured and not taken: see
BENCHMARKS.md "The compiled core").

A lane equals the step engine's run of its scenario bit for bit (the same compiled pieces,
tests/test_engines.py), and a lane alone equals the same lane among others.
"""

from __future__ import annotations

import dataclasses
from collections.abc import Sequence
from dataclasses import dataclass, field, fields
from typing import Any

import numpy as np

from controller_node.kernels import Kernel
from controller_node.law import LawError, make_law
from plant_node.loop import PMU_SALT
from plant_node.model import PlantKernel, model_class
from plant_node.output import M_MAX_EXC, M_PEAK, M_T_UNSTABLE, SwingMonitor, monitor_array
from swingloop.bus.devices import DEVICES, NAMES, SLICES, clamp_table
from swingloop.bus.errors import ParameterError
from swingloop.bus.scenario import Scenario
from swingloop.bus.schedule import Schedule, schedule
from swingloop.engine.kernel import (
    ERR_NETWORK,
    N_RES,
    R_ERR,
    R_ERR_DEV,
    R_ERR_FIELD,
    R_ERR_SEQ,
    R_LAST,
    R_STEPS,
    idle_step,
    row_width,
)
from swingloop.engine.lanes import EngineError, run_lane_for, where

LANE_SECTIONS = ("link", "uplink", "pmu", "channels")  # what lanes may differ in (and clear)
SLOTS = NAMES  # the kernel's device slots: the device table, in order
assert len(SLOTS) == 2, "engine.kernel.run_lane has two device slots"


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


def kernels(scn: Scenario) -> tuple[dict[str, tuple[str, Kernel]], str | None]:
    """The compiled laws of the scenario's loop ({device: (law name, kernel)}) and why the
    trajectory engine cannot run it (None when it can)."""
    if not callable(getattr(model_class(scn.plant.model), "kernel", None)):
        return {}, f"plant.model = {scn.plant.model!r} has no compiled form"
    out = {}
    for d in scn.control.device_list:
        name, law = make_law(scn, d)
        make = getattr(law, "kernel", None)
        k = make() if callable(make) else None
        if k is None:
            return {}, f"law {name!r} for {d} (with these settings) has no compiled form"
        try:
            where(k.step)
        except EngineError as e:
            return {}, f"law {name!r} for {d}: {e}"
        out[d] = (name, k)
    return out, None


def unbatchable(scn: Scenario) -> str | None:
    """Why ``scn`` has no compiled closed loop (None when it has one)."""
    return kernels(scn)[1]


@dataclass
class LaneResult:
    """Per lane (arrays of shape (L,)): what :class:`~swingloop.engine.inprocess.RunResult` says."""

    status: np.ndarray  # str: stable, lost_synchronism, non_finite
    max_excursion: np.ndarray  # rad
    first_swing_peak: np.ndarray  # rad (NaN if none)
    t_unstable: np.ndarray  # s (inf when stable)
    steps: np.ndarray  # grid steps simulated per lane
    delta0: float
    counters: dict[str, dict[str, np.ndarray]] = field(default_factory=dict)
    rows: list[np.ndarray] = field(default_factory=list)  # CSV rows per lane (if asked)
    monitors: np.ndarray = field(default_factory=lambda: np.zeros((0, 7)))  # (L, 7)

    def monitor(self, i: int) -> SwingMonitor:
        """Lane i's swing monitor (its verdict, its instants)."""
        return SwingMonitor(0.0, 0.0, self.monitors[i])

    @property
    def stable(self) -> np.ndarray:
        return self.status == "stable"


def _deliveries(sch: Schedule, i: int) -> tuple[np.ndarray, np.ndarray]:
    """Lane i's (instant, frame) deliveries sorted by instant, then arrival, then seq."""
    seqs = np.flatnonzero(sch.k_recv[i] >= 0)
    ks = sch.k_recv[i, seqs]
    order = np.lexsort((seqs, sch.t_sent[i, seqs], ks))
    return ks[order], seqs[order]


def _applications(sch: Schedule, i: int) -> tuple[np.ndarray, np.ndarray]:
    seqs = np.flatnonzero(sch.k_apply[i] >= 0)
    ks = sch.k_apply[i, seqs]
    order = np.argsort(ks, kind="stable")
    return ks[order], seqs[order]


def _pad(parts: list[np.ndarray]) -> tuple[np.ndarray, np.ndarray]:
    n = max([len(p) for p in parts] + [1])
    out = np.zeros((len(parts), n), dtype=np.int64)
    for j, p in enumerate(parts):
        out[j, :len(p)] = p
    return out, np.array([len(p) for p in parts], dtype=np.int64)


def _pmu_normals(scn: Scenario, n_frames: int) -> np.ndarray:
    """The six normals of every frame, as the step engine's PMU draws them (in order)."""
    p = scn.pmu
    if not p.noisy:
        return np.zeros((0, 6))
    rng = np.random.default_rng([p.seed, PMU_SALT])
    return rng.standard_normal(6 * n_frames).reshape(n_frames, 6)


def run_lanes(scns: Sequence[Scenario], *, clears: Any, duration: float,
              stop_unstable: bool = True, rows: bool = False) -> LaneResult:
    """Run lane i on ``scns[i]`` with the fault cleared after ``clears[i]`` s, for
    ``duration`` s of simulated time (the step engine's ``run(scns[i], clear=clears[i],
    duration=duration, stop_unstable=...)``). A law's non-finite value raises LawError
    naming the law, the device, the measurement and the lane."""
    base = scns[0]
    for i, s in enumerate(scns):
        why = compatible(base, s)
        if why is not None:
            raise ParameterError(f"lane {i} cannot run beside lane 0: {why} (lanes may "
                                 "differ only in link, uplink, pmu and fault.clear)")
    laws, why = kernels(base)
    if why is not None:
        raise ParameterError(why)
    L = len(scns)
    clears = np.broadcast_to(np.asarray(clears, dtype=float), (L,))
    h, spc = base.sim.step, base.sim.steps_per_control
    n_steps = int(round(duration / h))
    n_frames = n_steps // spc + 1
    devices = base.control.device_list
    scheds = {d: schedule(scns, d, n_steps, spc, h) for d in devices}
    ring = 2
    for s in scheds.values():
        k_src = (np.arange(s.k_recv.shape[1]) * spc)[None, :]
        late = np.maximum(s.k_recv, s.k_apply) - k_src
        if late.size:
            ring = max(ring, int(late.max()) // spc + 2)
    active = np.array([d in laws for d in SLOTS])
    starts = np.array([SLICES[d].start for d in SLOTS], dtype=np.int64)
    widths = np.array([len(DEVICES[d].fields) for d in SLOTS], dtype=np.int64)
    idle = (idle_step, np.zeros(1), np.zeros(1))  # an empty slot's law
    slot_law = [(laws[d][1].step, laws[d][1].data, laws[d][1].state) if d in laws else idle
                for d in SLOTS]
    clamps = clamp_table(base, SLOTS)
    pk: PlantKernel = model_class(base.plant.model).kernel(base)
    run_lane = run_lane_for(pk.module, slot_law[0][0], slot_law[1][0])
    empty = np.zeros(0, dtype=np.int64)
    out = _Collect(L, devices, rows)
    width = row_width(pk.n_csv)
    for i in range(L):
        t_off = pk.t_on + float(clears[i])  # the plant's own fault window (inf: no fault)
        dk, dseq, ak, aseq, gap = [], [], [], [], []
        for d in SLOTS:
            if d in scheds:
                a, b = _deliveries(scheds[d], i)
                c, e = _applications(scheds[d], i)
                g = scheds[d].gap[i]
            else:
                a = b = c = e = empty
                g = np.zeros(n_frames, dtype=np.int64)
            dk.append(a), dseq.append(b), ak.append(c), aseq.append(e), gap.append(g)
        dk_a, dcount = _pad(dk)
        ak_a, acount = _pad(ak)
        mon = monitor_array(pk.angle0, pk.t_on)
        res = np.zeros(N_RES, dtype=np.int64)
        resf = np.zeros(2)
        clamped = np.zeros(len(SLOTS), dtype=np.int64)
        rws = np.zeros((n_steps + 1 if rows else 0, width))
        p = scns[i].pmu
        (_, d0, s0), (_, d1, s1) = slot_law
        run_lane(pk.x0, pk.pd, pk.net, pk.n_out, pk.t_on, t_off, h, n_steps, spc, stop_unstable,
                 _pmu_normals(scns[i], n_frames), p.mag_noise, p.phase_noise, p.quantum,
                 clamps, d0, s0.copy(), d1, s1.copy(), active, starts, widths,
                 base.sim.control_period, dk_a, _pad(dseq)[0], dcount, np.stack(gap),
                 ak_a, _pad(aseq)[0], acount, ring, rws, mon, res, resf, clamped)
        if res[R_ERR] == ERR_NETWORK:
            assert pk.unsolved is not None, "a linear network reported a failed solution"
            err = pk.unsolved(float(resf[1]))
            raise type(err)(f"{err} (lane {i})") if L > 1 else err
        if res[R_ERR]:
            dev = SLOTS[int(res[R_ERR_DEV])]
            names = (*DEVICES[dev].field_names, "delta", "omega")
            raise LawError(f"law {laws[dev][0]!r} driving {dev}: "
                           f"{names[int(res[R_ERR_FIELD])]} = {float(resf[0])!r} is not finite on "
                           f"measurement {int(res[R_ERR_SEQ])} (t = {resf[1]:.6f} s)"
                           + (f" of lane {i}" if L > 1 else ""))
        out.add(i, mon, int(res[R_STEPS]), int(res[R_LAST]), clamped, rws)
    return out.result(pk.angle0, scheds)


class _Collect:
    """The lanes' results as they come."""

    def __init__(self, n: int, devices: tuple[str, ...], rows: bool) -> None:
        self.status = np.empty(n, dtype=object)
        self.max_exc, self.peak, self.t_uns = np.zeros(n), np.zeros(n), np.zeros(n)
        self.steps = np.zeros(n, dtype=np.int64)
        self.last = np.zeros(n, dtype=np.int64)
        self.clamped = np.zeros((n, len(SLOTS)), dtype=np.int64)
        self.devices, self.want_rows = devices, rows
        self.rows: list[np.ndarray] = []
        self.monitors = np.zeros((n, 7))

    def add(self, i: int, mon: np.ndarray, steps: int, last: int, clamped: np.ndarray,
            rows: np.ndarray) -> None:
        self.status[i] = SwingMonitor(0.0, 0.0, mon).status
        self.monitors[i] = mon
        self.max_exc[i], self.peak[i] = mon[M_MAX_EXC], mon[M_PEAK]
        self.t_uns[i] = mon[M_T_UNSTABLE]
        self.steps[i], self.last[i] = steps, last
        self.clamped[i] = clamped
        if self.want_rows:
            self.rows.append(rows[:last + 1])

    def result(self, delta0: float, scheds: dict[str, Schedule]) -> LaneResult:
        counters = {d: {**scheds[d].counters(self.last),
                        "clamped": self.clamped[:, SLOTS.index(d)]} for d in self.devices}
        return LaneResult(self.status.astype(str), self.max_exc, self.peak, self.t_uns,
                          self.steps, delta0, counters, self.rows, self.monitors)


__all__ = ["LaneResult", "compatible", "kernels", "run_lanes", "unbatchable"]
