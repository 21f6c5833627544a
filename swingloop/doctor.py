"""`swingloop doctor`: what this machine grants a realtime run, and what its timing is.

Facts read from the kernel (no setting is changed in this process): the kernel and whether it
is PREEMPT_RT, CPUs and isolated CPUs, the frequency governor, the realtime throttle, the
realtime-priority and locked-memory limits. Then, per node role, the scenario's realtime
settings (``[bus] sched, priority_*, cpus_*, mlock, gc``; ``--rt`` turns them on) are
applied in a short-lived child process and what was granted is reported; and a pacing probe
sleeps to 1 ms absolute deadlines (the realtime plant's loop,
:func:`swingloop.bus.clock.sleep_until`)
with and without the plant's settings and reports how late it woke.
"""

from __future__ import annotations

import json
import os
import platform
import resource
import time
from pathlib import Path
from typing import Any

from swingloop.bus.clock import SPIN_NS, sleep_until
from swingloop.bus.rt import ROLES, configure
from swingloop.bus.scenario import BusParams
from swingloop.bus.stats import percentiles

PROBE_STEPS = 2000  # 1 ms deadlines: 2 s of pacing per probe


def _read(path: str) -> str | None:
    try:
        return Path(path).read_text(encoding="utf-8").strip()
    except OSError:
        return None


def _limit(res: int) -> str:
    soft, hard = resource.getrlimit(res)

    def text(v: int) -> str:
        return "unlimited" if v == resource.RLIM_INFINITY else str(v)

    return f"{text(soft)} (hard {text(hard)})"


def system_facts() -> dict[str, Any]:
    uname = os.uname()
    rt_kernel = _read("/sys/kernel/realtime") == "1" or "PREEMPT_RT" in uname.version
    return {
        "kernel": f"{uname.sysname} {uname.release}", "preempt_rt": rt_kernel,
        "python": platform.python_version(), "euid": os.geteuid(),
        "cpus": os.cpu_count(), "cpus_usable": sorted(os.sched_getaffinity(0)),
        "cpus_isolated": _read("/sys/devices/system/cpu/isolated") or "",
        "cpufreq_governor": _read("/sys/devices/system/cpu/cpu0/cpufreq/scaling_governor"),
        "sched_rt_runtime_us": _read("/proc/sys/kernel/sched_rt_runtime_us"),
        "rlimit_rtprio": _limit(resource.RLIMIT_RTPRIO),
        "rlimit_memlock": _limit(resource.RLIMIT_MEMLOCK),
    }


def _in_child(fn: Any) -> dict[str, Any]:
    """Run ``fn()`` (returning a JSON-able dict) in a forked child: the settings it applies
    die with the child."""
    r, w = os.pipe()
    pid = os.fork()
    if pid == 0:  # the child: never returns, whatever happens (Ctrl-C included)
        code = 1
        try:
            out = json.dumps(fn()).encode()
            code = 0
        except BaseException as e:  # noqa: BLE001 - reported to the parent, which names it
            out = json.dumps({"error": f"{type(e).__name__}: {e}"}).encode()
        finally:
            try:
                os.write(w, out)
            finally:
                os._exit(code)
    os.close(w)
    with os.fdopen(r, "rb") as f:
        data = f.read()
    _, status = os.waitpid(pid, 0)
    try:
        result: dict[str, Any] = json.loads(data)
    except ValueError:
        result = {"error": f"the probe process ended without a report (wait status {status})"}
    return result


def pacing_probe(steps: int = PROBE_STEPS, period_ns: int = 1_000_000,
                 spin_ns: int = SPIN_NS) -> dict[str, Any]:
    """Sleep to ``steps`` absolute deadlines ``period_ns`` apart; lateness percentiles (ms)
    and the count later than 1 ms (an overrun at the default threshold)."""
    late = []
    t0 = time.monotonic_ns() + period_ns
    for k in range(steps):
        d = t0 + k * period_ns
        sleep_until(d, spin_ns)
        late.append(time.monotonic_ns() - d)
    return {**percentiles(late, 1e-6), "over_1ms": sum(x > 1_000_000 for x in late)}


def diagnose(bus: BusParams, *, probe: bool = True) -> dict[str, Any]:
    roles = {}
    for role in ROLES:
        roles[role] = _in_child(lambda role=role: configure(role, bus).as_dict())
    out: dict[str, Any] = {"system": system_facts(), "roles": roles}
    if probe:
        out["pacing_default_ms"] = _in_child(pacing_probe)
        out["pacing_plant_settings_ms"] = _in_child(
            lambda: (configure("plant", bus), pacing_probe(spin_ns=int(bus.spin * 1e9)))[1])
    out["all_granted"] = all(not g.get("refused") and "error" not in g for g in roles.values())
    return out


def format_report(d: dict[str, Any], asked: str) -> str:
    s = d["system"]
    lines = [f"swingloop doctor ({asked})",
             f"  kernel {s['kernel']}" + (" (PREEMPT_RT)" if s["preempt_rt"] else
                                          " (not PREEMPT_RT: expect stalls of a few ms)"),
             f"  CPUs {s['cpus']} (usable {s['cpus_usable']}, isolated "
             f"{s['cpus_isolated'] or 'none'}), governor {s['cpufreq_governor'] or 'n/a'}",
             f"  realtime throttle {s['sched_rt_runtime_us']} us/s, RLIMIT_RTPRIO "
             f"{s['rlimit_rtprio']}, RLIMIT_MEMLOCK {s['rlimit_memlock']}, euid {s['euid']}"]
    for role, g in d["roles"].items():
        if "error" in g:
            lines.append(f"  {role:<10} probe failed: {g['error']}")
            continue
        lines.append(f"  {role:<10} {g['sched']}, cpus {g['cpus']}, mlock "
                     f"{'on' if g['mlock'] else 'off'}, gc {g['gc']}"
                     + (f"; NOT GRANTED: {'; '.join(g['refused'])}" if g["refused"] else ""))
    for key, label in (("pacing_default_ms", "pacing, default settings"),
                       ("pacing_plant_settings_ms", "pacing, the plant's settings")):
        p = d.get(key)
        if p and p.get("n"):
            lines.append(f"  {label}: late p50 {p['p50']:.3f} / p99 {p['p99']:.3f} / max "
                         f"{p['max']:.3f} ms; {p['over_1ms']} of {p['n']} steps > 1 ms late")
    lines.append("  verdict: " + ("every setting asked for was granted" if d["all_granted"]
                                  else "some settings were refused (above): a run goes on "
                                       "without them"))
    return "\n".join(lines)
