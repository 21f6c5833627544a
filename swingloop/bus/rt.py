"""Realtime settings of a node: scheduling class and priority, CPU affinity, memory locking,
the garbage collector and timer slack. ``launch --rt`` turns them on together; ``[bus]``
keys set each (``sched``, ``priority_*``, ``cpus_*``, ``mlock``, ``gc``).

Each node applies its role's settings once it is set up (its Zenoh session open, so every
thread of the process is there: the policy is set per thread, on every thread in
``/proc/self/task``; threads created later inherit it from their creator). What the kernel
refuses (no CAP_SYS_NICE, RLIMIT_RTPRIO 0, a container without the capability, a CPU that
does not exist) is said once, with the reason, and the node runs on without it. The result,
:class:`Granted`, goes into the node's summary and into ``swingloop doctor``.

Roles and their default priorities (SCHED_FIFO 1..99, higher preempts lower): the plant 80
(it owns the deadlines), the controllers 70, the C37.118 server 60 (a PDC waits for its
frames; BENCHMARKS.md has its latency at 60 and at 75); the recorder and the viewer 0, which
keeps them in the normal class (a late write costs nothing in the loop, and at FIFO 40 the
recorder was measured pushing the loop into the kernel's realtime throttling). Under
SCHED_FIFO a busy loop of a normal process can no longer delay a node; the kernel still
keeps 5 % of each second for normal processes (``/proc/sys/kernel/sched_rt_runtime_us``), so
a runaway node cannot lock up the machine.

``gc = "frozen"``: after set-up, :func:`gc.freeze` moves every object alive to a permanent
generation and automatic collection is disabled; :func:`safe_point` collects (the youngest
generation, every 10th time also the next, every 100th time all) only where the caller says
a pause costs nothing (a realtime step finished with slack, a lockstep step, a controller
after it published, the recorder between flushes), so a collection never lands in the
middle of a step.
"""

from __future__ import annotations

import contextlib
import ctypes
import gc
import os
from dataclasses import asdict, dataclass, field
from typing import Any

from swingloop.bus.errors import ParameterError

ROLES = {"plant": "plant", "controller": "controller", "pmu": "pmu", "recorder": "recorder",
         "viewer": "recorder"}  # role -> the [bus] key suffix of its priority and CPUs
POLICIES = {"fifo": "SCHED_FIFO", "rr": "SCHED_RR"}
MCL_CURRENT, MCL_FUTURE = 1, 2
M_MMAP_THRESHOLD = -3  # glibc's mallopt parameter
# the roles whose memory grew after stalls (bench/soak.py: the controllers and the recorder;
# the plant +0.7 MB in an hour, and there a mapped block would cost a system call pair per
# step: its receive threads take a 52 kB block for each command)
MMAP_ROLES = ("controller", "recorder", "pmu")
PR_SET_TIMERSLACK = 29
# what `--rt` turns on (the user's --set still wins: it is applied after)
RT_SETTINGS = {"bus__sched": "fifo", "bus__mlock": True, "bus__gc": "frozen", "bus__spin": 0.0}
GC_SAFE_POINT_COUNT = 2000  # young objects allocated before a safe point collects


@dataclass
class Granted:
    """What a node asked for and what it got."""

    role: str
    sched: str = "other"  # e.g. "fifo 80", or "other" (the normal time-sharing class)
    cpus: str = "any"
    mlock: bool = False
    gc: str = "auto"  # "frozen" when gc.freeze + safe-point collections are in force
    mmap_threshold_kb: float | None = None  # what mallopt was given (None: glibc's own)
    timer_slack_us: float | None = None
    refused: list[str] = field(default_factory=list)  # what was asked for and not granted

    def as_dict(self) -> dict[str, Any]:
        return asdict(self)



def parse_cpus(text: str, where: str = "cpus") -> set[int]:
    """'' (any CPU) -> empty set; '0', '0,1', '0-3,6' -> the CPU numbers."""
    out: set[int] = set()
    for part in filter(None, (p.strip() for p in text.split(","))):
        lo, sep, hi = part.partition("-")
        try:
            a, b = int(lo), int(hi) if sep else int(lo)
        except ValueError:
            raise ParameterError(f"{where} = {text!r}: expected CPU numbers such as "
                                 "'1', '0,1' or '0-3'") from None
        if a < 0 or b < a:
            raise ParameterError(f"{where} = {text!r}: {part!r} is not a CPU range")
        out.update(range(a, b + 1))
    return out


def _threads() -> list[int]:
    try:
        return sorted(int(t) for t in os.listdir("/proc/self/task"))
    except OSError:
        return [0]


def _libc() -> Any:
    return ctypes.CDLL(None, use_errno=True)


def timer_slack(ns: int = 1000) -> bool:
    """prctl(PR_SET_TIMERSLACK): halves sleep overshoot on Linux (measured here)."""
    try:
        return bool(_libc().prctl(PR_SET_TIMERSLACK, ns, 0, 0, 0) == 0)
    except (OSError, AttributeError):
        return False


def configure(role: str, bus: Any) -> Granted:
    """Apply ``role``'s settings from ``bus`` (a BusParams) to this process; never raises
    for what the kernel refuses: that lands in ``Granted.refused``."""
    tier = ROLES[role]
    g = Granted(role)
    g.timer_slack_us = 1.0 if timer_slack() else None
    cpus = parse_cpus(getattr(bus, f"cpus_{tier}"), f"bus.cpus_{tier}")
    if cpus:
        _set_affinity(g, cpus)
    prio = int(getattr(bus, f"priority_{tier}"))
    if bus.sched != "other" and prio > 0:  # 0: this role stays in the normal class
        _set_sched(g, bus.sched, prio)
    if bus.mmap_threshold > 0 and role in MMAP_ROLES:
        _set_mmap_threshold(g, bus.mmap_threshold)
    if bus.mlock:
        if _libc().mlockall(MCL_CURRENT | MCL_FUTURE) == 0:
            g.mlock = True
        else:
            g.refused.append(f"mlockall ({os.strerror(ctypes.get_errno())})")
    if bus.gc == "frozen":
        gc.collect()
        gc.freeze()
        gc.disable()
        g.gc = "frozen"
    return g


def _set_mmap_threshold(g: Granted, kb: float) -> None:
    """Blocks of ``kb`` kB and more mapped on their own by glibc, so their pages go back to
    the system when they are freed. Why: after a stall (the node descheduled, its socket
    full) a node works off the backlog holding a few hundred 48-64 kB buffers at once; in a
    thread's arena those pages stayed the node's for the rest of the run (+12 MB after a
    2 s stall, measured with SIGSTOP; MALLOC_MMAP_THRESHOLD_ at 48 kB or less released
    them, 64 kB did not). Fixing the threshold also ends glibc's own raising of it."""
    try:
        ok = _libc().mallopt(M_MMAP_THRESHOLD, int(kb * 1024)) == 1
    except AttributeError:  # not glibc
        ok = False
    if ok:
        g.mmap_threshold_kb = kb
    else:
        g.refused.append(f"mallopt(M_MMAP_THRESHOLD, {kb:g} kB) (not glibc's allocator?)")


def _set_affinity(g: Granted, cpus: set[int]) -> None:
    have = os.sched_getaffinity(0)
    use = cpus & have
    if not use:
        g.refused.append(f"CPUs {sorted(cpus)} (this process may use {sorted(have)})")
        return
    if use != cpus:
        g.refused.append(f"CPUs {sorted(cpus - use)} (not available)")
    try:
        for tid in _threads():
            with contextlib.suppress(ProcessLookupError):  # a thread that just ended
                os.sched_setaffinity(tid, use)
        g.cpus = ",".join(map(str, sorted(use)))
    except OSError as e:
        g.refused.append(f"CPU affinity {sorted(use)} ({e.strerror})")


def _set_sched(g: Granted, policy: str, priority: int) -> None:
    pol = getattr(os, POLICIES[policy])
    try:
        for tid in _threads():
            with contextlib.suppress(ProcessLookupError):
                os.sched_setscheduler(tid, pol, os.sched_param(priority))
        g.sched = f"{policy} {priority}"
    except OSError as e:
        g.refused.append(f"{POLICIES[policy]} priority {priority} ({e.strerror})")


def for_child(role: str, bus: Any) -> Any:
    """A ``preexec_fn`` giving a child process (an external controller, in any language)
    what it can inherit of ``role``'s settings: the scheduling class and priority and the
    CPU affinity (what an exec keeps; mlock and the garbage collector are the program's
    own). None when there is nothing to set. What the kernel refuses is left as it was:
    :func:`child_report` tells what the child got."""
    tier = ROLES[role]
    cpus = parse_cpus(getattr(bus, f"cpus_{tier}"), f"bus.cpus_{tier}")
    prio = int(getattr(bus, f"priority_{tier}"))
    sched = bus.sched != "other" and prio > 0
    if not (cpus or sched):
        return None
    pol = getattr(os, POLICIES[bus.sched]) if sched else None

    def preexec() -> None:  # in the child, before exec: must never raise
        with contextlib.suppress(OSError):
            if cpus:
                os.sched_setaffinity(0, cpus & os.sched_getaffinity(0) or os.sched_getaffinity(0))
            if pol is not None:
                os.sched_setscheduler(0, pol, os.sched_param(prio))

    return preexec


def child_report(pid: int) -> str:
    """The scheduling class, priority and CPUs a running process has."""
    try:
        pol = os.sched_getscheduler(pid)
        prio = os.sched_getparam(pid).sched_priority
        cpus = sorted(os.sched_getaffinity(pid))
    except OSError as e:
        return f"unknown ({e.strerror})"
    name = {getattr(os, v): k for k, v in POLICIES.items()}.get(pol, "other")
    return f"{name}{f' {prio}' if prio else ''}, cpus {','.join(map(str, cpus))}"


_collections = [0]  # safe-point collections so far (every 10th also collects generation 1,
# every 100th is a full collection: with the set-up frozen these stay short)


def safe_point() -> None:
    """Collect now, if automatic collection is off and enough has piled up; call it only
    where a pause costs nothing (slack before the next deadline, after an answer)."""
    if not gc.isenabled() and gc.get_count()[0] > GC_SAFE_POINT_COUNT:
        _collections[0] += 1
        n = _collections[0]
        gc.collect(2 if n % 100 == 0 else 1 if n % 10 == 0 else 0)


def report(log: Any, node: str, g: Granted) -> None:
    """Say once what was not granted (the node runs on without it)."""
    for r in g.refused:
        log(f"{node}: realtime setting not granted: {r}; running on without it")
