"""The timing of a whole run's messages, for many lanes at once, before the run.

Every timing decision of the loop engine depends on the seeds and the message indices only,
never on the dynamics: when frame ``n`` (taken at ``t_n = n P``, ``P`` the reporting period)
reaches the controller, whether it is dropped as stale, when the command answering it
leaves (``s_n``, the frame's arrival) and arrives (``t_apply``), at which grid instant it is
applied and whether a newer one supersedes it. So the batched engine
(``swingloop.engine.trajectory``) computes the schedule of every lane first, here, in numpy over
(lanes, messages) arrays, and the run itself only moves numbers along it.

The rules are the scalar ones (``swingloop.bus.channel``):
:class:`~swingloop.bus.channel.Channel.transit`,
:class:`~swingloop.bus.channel.Uplink` and :class:`~swingloop.bus.channel.CommandQueue`, restated
on arrays;
``tests/test_lanes.py`` checks that every lane's schedule equals the scalar objects'
message by message, for every jitter distribution and loss model, slots, traces,
outages, reordering and FIFO hold. The draws are the channel's own
(:meth:`~swingloop.bus.channel.Channel.draws`).

With ``tol`` = ``APPLY_TOLERANCE``, a message arriving at ``a`` is taken at the first grid
instant ``k`` (``t = k h``) with ``k h + tol >= a``. Frames delivered at one instant are
handed over in (arrival, seq) order; a frame is stale when a newer one arrived before it::

    stale_n  <=>  a_n > min_{m > n} a_m           (FIFO keeps a monotone, to rounding)

Commands due at one instant: the newest wins if it is newer than the last applied; the
others are stale (older) or superseded.
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from typing import Any, NamedTuple

import numpy as np

from swingloop.bus.channel import (
    APPLY_TOLERANCE,
    UPLINK_SALT,
    Channel,
    ge_chain,
    is_ideal,
    load_trace,
    parse_outages,
)
from swingloop.bus.devices import device as device_row
from swingloop.bus.errors import ParameterError

NUMERIC = ("delay", "jitter", "drop", "slot")


class Transits(NamedTuple):
    """One direction's transits for (L, N) messages: NaN where not sent or lost."""

    tau: np.ndarray  # s
    sent: np.ndarray  # int (L,)
    lost: np.ndarray
    outage: np.ndarray
    held: np.ndarray


def channel_seed(scn: Any, device: str, direction: str) -> Any:
    """The seed :meth:`Channel.for_device` uses."""
    base = scn.channel(device, direction).seed + device_row(device).seed_offset
    return base if direction == "down" else [base, UPLINK_SALT]


def _signature(p: Any) -> tuple[Any, ...]:
    """What must be equal for lanes to share one array computation."""
    return (p.jitter_dist, p.loss, p.reorder, p.trace, p.trace_loop, p.outages)


def transits(tables: Sequence[Any], seeds: Sequence[Any], t_send: np.ndarray,
             send: np.ndarray, where: Sequence[str]) -> Transits:
    """:meth:`Channel.transit` of message ``n`` of lane ``i`` sent at ``t_send[i, n]`` when
    ``send[i, n]`` (messages drawn in index order), for lanes with tables ``tables[i]``."""
    L, N = t_send.shape
    tau = np.full((L, N), np.nan)
    counts = {k: np.zeros(L, dtype=np.int64) for k in ("sent", "lost", "outage", "held")}
    groups: dict[tuple[Any, ...], list[int]] = {}
    for i, p in enumerate(tables):
        groups.setdefault(_signature(p), []).append(i)
    for idx in groups.values():
        ix = np.asarray(idx)
        res = _group(
            [tables[i] for i in idx], [seeds[i] for i in idx], t_send[ix], send[ix],
            where[idx[0]])
        tau[ix] = res.tau
        for k in counts:
            counts[k][ix] = getattr(res, k)
    return Transits(tau, counts["sent"], counts["lost"], counts["outage"], counts["held"])


def _group(tables: list[Any], seeds: list[Any], t: np.ndarray, send: np.ndarray,
           where: str) -> Transits:
    p0 = tables[0]
    L, N = t.shape
    col = {k: np.array([getattr(p, k) for p in tables])[:, None] for k in NUMERIC}
    fixed = np.array([p.jitter == 0 and not p.trace and p.loss == "bernoulli" and p.drop == 0
                      for p in tables])
    lost = np.zeros((L, N), dtype=bool)
    if p0.trace:
        tr = load_trace(p0.trace, p0.trace_loop, f"{where}.trace")
        size = len(tr.delays)
        n_idx = np.arange(N)
        if not tr.loop and np.any(send[:, size:]):
            n = int(np.argmax(np.any(send[:, size:], axis=0))) + size
            raise ParameterError(f"{where}.trace = {tr.path!r} has {size} rows and message "
                                 f"{n} needs row {n + 1}: set trace_loop = true or give a "
                                 "longer trace")
        d = np.broadcast_to(tr.delays[n_idx % size], (L, N))
        lost = np.isnan(d)
        base = col["delay"] + np.where(lost, 0.0, d)
    else:
        base = np.broadcast_to(col["delay"], (L, N)).copy()
        random = ~fixed
        if random.any():
            u_loss = np.ones((L, N))
            var = np.zeros((L, N))
            u_state = np.zeros((L, N))
            for i in np.flatnonzero(random):
                dr = Channel.draws(tables[i], seeds[i], N)
                u_loss[i], var[i], u_state[i] = dr
            base = col["delay"] + col["jitter"] * var
            chains = [ge_chain(p) for p in tables]
            if chains[0] is None:
                lost = u_loss < col["drop"]
            else:
                g = np.array([[c.p, c.r, c.loss_good, c.loss_bad] for c in chains])
                bad = _chain_states(u_state, g[:, 0], g[:, 1])
                lost = u_loss < np.where(bad, g[:, 3:4], g[:, 2:3])
            lost &= random[:, None]
    out_mask = np.zeros((L, N), dtype=bool)
    for a, b in parse_outages(p0.outages, f"{where}.outages"):
        out_mask |= (a <= t) & (t < b)
    slot = col["slot"]
    if np.any(slot > 0):
        with np.errstate(invalid="ignore", divide="ignore"):
            wait = np.ceil(t / slot - 1e-9) * slot - t
        base = np.where(slot > 0, base + wait, base)
    tau = np.maximum(0.0, base)
    outage = send & out_mask
    lost = send & ~out_mask & lost
    ok = send & ~out_mask & ~lost
    held = np.zeros(L, dtype=np.int64)
    if not p0.reorder:
        tau, held = _fifo(t, tau, ok)
    tau = np.where(ok, tau, np.nan)
    return Transits(tau, send.sum(axis=1), lost.sum(axis=1), outage.sum(axis=1), held)


def _chain_states(u: np.ndarray, p: np.ndarray, r: np.ndarray) -> np.ndarray:
    """Gilbert-Elliott states (True = Bad) after each message's transition."""
    L, N = u.shape
    bad = np.zeros(L, dtype=bool)
    out = np.empty((L, N), dtype=bool)
    for n in range(N):
        un = u[:, n]
        bad = np.where(bad, un >= r, un < p)
        out[:, n] = bad
    return out


def _fifo(t: np.ndarray, tau: np.ndarray, ok: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """No overtaking: an arrival before the previous one is held back to it (as the scalar
    channel computes it: tau = last - t, then last = t + tau)."""
    L, N = t.shape
    last = np.full(L, -math.inf)
    tau = tau.copy()
    held = np.zeros(L, dtype=np.int64)
    for n in range(N):
        okn = ok[:, n]
        tn = t[:, n]
        hold = okn & (tn + tau[:, n] < last)
        if hold.any():
            held += hold
            tau[:, n] = np.where(hold, last - tn, tau[:, n])
        last = np.where(okn, tn + tau[:, n], last)
    return tau, held


def grid_instant(a: np.ndarray, h: float, floor: np.ndarray | None = None) -> np.ndarray:
    """The first grid instant k (>= floor) with ``k h + tol >= a`` (-1 where a is NaN)."""
    tol = APPLY_TOLERANCE
    with np.errstate(invalid="ignore"):
        k = np.ceil((a - tol) / h)
        k = np.where(np.isfinite(k), k, -1.0)
        for _ in range(2):  # the float expression decides, as the scalar comparison does
            k = np.where((k > 0) & ((k - 1) * h + tol >= a), k - 1, k)
            k = np.where((k >= 0) & (k * h + tol < a), k + 1, k)
    k = k.astype(np.int64)
    if floor is not None:
        k = np.where(k >= 0, np.maximum(k, floor), k)
    return k


class Schedule(NamedTuple):
    """One device's timing over L lanes and N frames (frame n taken at grid instant n spc).

    ``k_recv[i, n]``: the instant frame n reaches lane i's controller (-1: lost, stale or
    after the run); ``t_sent[i, n]``: when the command answering it leaves (its arrival);
    ``gap[i, n]``: seq gap to the frame that controller used before; ``k_apply[i, n]``: the
    instant the command is applied (-1: lost, superseded, stale or after the run).
    """

    k_recv: np.ndarray
    t_sent: np.ndarray
    gap: np.ndarray
    k_apply: np.ndarray
    k_due: np.ndarray  # the instant each command is due (-1: never sent or lost)
    frame_lost: np.ndarray  # (L, N) bool: lost on the uplink (loss model or outage)
    frame_stale: np.ndarray  # (L, N) bool: dropped at the controller as stale
    spc: int

    def counters(self, last: np.ndarray) -> dict[str, np.ndarray]:
        """What the scalar engine counts for lane i when it ran instants 0..last[i]."""
        last = np.asarray(last)[:, None]
        k_src = np.arange(self.k_recv.shape[1])[None, :] * self.spc
        due = np.where(self.k_due <= last, self.k_due, -1)
        _, applied, stale, superseded = _queue(due)
        return {"frames_sent": (k_src <= last).sum(axis=1),
                "frames_lost": (self.frame_lost & (k_src <= last)).sum(axis=1),
                "frames_stale": (self.frame_stale & (self.k_recv <= last)).sum(axis=1),
                "frames_delivered": ((self.k_recv >= 0) & (self.k_recv <= last)).sum(axis=1),
                "commands_lost": ((self.k_recv >= 0) & (self.k_recv <= last)
                                  & (self.k_due < 0)).sum(axis=1),
                "applied": applied, "stale": stale, "superseded": superseded}


def schedule(scns: Sequence[Any], device: str, n_steps: int, spc: int, h: float
             ) -> Schedule:
    """Frames 0..N-1 (N = n_steps // spc + 1) and their commands, lane i on ``scns[i]``."""
    L, N = len(scns), n_steps // spc + 1
    k_src = np.arange(N, dtype=np.int64) * spc
    t_src = np.broadcast_to(k_src.astype(float) * h, (L, N))  # m.t = k h
    ups = [s.channel(device, "up") for s in scns]
    ideal_up = all(is_ideal(p) for p in ups)
    frame_lost = np.zeros((L, N), dtype=bool)
    frame_stale = np.zeros((L, N), dtype=bool)
    if ideal_up:
        k_recv = np.broadcast_to(k_src, (L, N)).copy()
        arrival = t_src
    else:
        up = transits(ups, [channel_seed(s, device, "up") for s in scns], t_src,
                      np.ones((L, N), dtype=bool), [f"uplink.{device}"] * L)
        arrival = t_src + up.tau
        frame_lost = np.isnan(up.tau)
        k_recv = grid_instant(arrival, h, k_src[None, :])
        # stale even without reorder: a frame held back arrives at t + (last - t), which
        # rounding can put one ulp before the frame it was held behind (the scalar uplink
        # then drops the older one; so does this)
        with np.errstate(invalid="ignore"):
            a = np.where(np.isnan(arrival), np.inf, arrival)
            later = np.minimum.accumulate(a[:, ::-1], axis=1)[:, ::-1]
            nxt = np.concatenate([later[:, 1:], np.full((L, 1), np.inf)], axis=1)
            frame_stale = np.isfinite(a) & (a > nxt) & (k_recv <= n_steps)
        k_recv = np.where(frame_stale | (k_recv > n_steps), -1, k_recv)
    got = k_recv >= 0
    gap = np.zeros((L, N), dtype=np.int64)
    for i in range(L):
        seqs = np.flatnonzero(got[i])
        if len(seqs):
            gap[i, seqs] = np.diff(seqs, prepend=-1)
            gap[i, seqs[0]] = 1
    downs = [s.channel(device, "down") for s in scns]
    t_sent = np.where(got, arrival, np.nan)
    down = transits(downs, [channel_seed(s, device, "down") for s in scns],
                    np.where(got, t_sent, 0.0), got, [f"link.{device}"] * L)
    t_apply = t_sent + down.tau
    k_due = grid_instant(t_apply, h, np.where(got, k_recv, 0))
    k_due = np.where(got & (k_due <= n_steps), k_due, -1)
    k_apply = _queue(k_due)[0]
    return Schedule(k_recv, t_sent, gap, k_apply, k_due, frame_lost, frame_stale, spc)


def _queue(k_apply: np.ndarray) -> tuple[np.ndarray, ...]:
    """:class:`~swingloop.bus.channel.CommandQueue` per lane: of the commands due at one instant the
    newest wins when newer than the last applied; returns the winners' instants (-1
    elsewhere) and the applied, stale and superseded counts."""
    L, N = k_apply.shape
    out = np.full((L, N), -1, dtype=np.int64)
    applied = np.zeros(L, dtype=np.int64)
    stale = np.zeros(L, dtype=np.int64)
    superseded = np.zeros(L, dtype=np.int64)
    for i in range(L):
        seqs = np.flatnonzero(k_apply[i] >= 0)
        if not len(seqs):
            continue
        ks = k_apply[i, seqs]
        order = np.lexsort((seqs, ks))
        ks, seqs = ks[order], seqs[order]
        starts = np.flatnonzero(np.diff(ks, prepend=-1))
        ends = np.append(starts[1:], len(ks))
        winner = seqs[ends - 1]  # sorted by seq within an instant: the newest
        before = np.concatenate([[-1], np.maximum.accumulate(winner)[:-1]])
        fresh = np.add.reduceat((seqs > np.repeat(before, ends - starts)).astype(np.int64),
                                starts)
        win = winner > before
        out[i, winner[win]] = ks[starts[win]]
        applied[i] = win.sum()
        stale[i] = (ends - starts - fresh).sum()
        superseded[i] = (fresh[win] - 1).sum()
    return out, applied, stale, superseded
