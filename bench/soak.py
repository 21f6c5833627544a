"""A long real-time run, watched from outside: memory, file descriptors and timing over time.

    python -m bench.soak [--minutes 60] [--scenario both] [--write]

Launches ``swingloop launch SCENARIO --clock realtime --rt`` (both controllers and the
recorder at 1 kHz) for ``--minutes``; every 10 s it samples each node's resident set
(``/proc/PID/status`` VmRSS) and open file descriptors (``/proc/PID/fd``). Afterwards it
reads the plant's timing per trust window from the recording (``plant/timing``) and sums it
per minute, and checks the recording: messages per channel against the plant's steps,
sequence gaps, bytes per simulated second. It prints a table; ``--write`` puts it and a
plot (RSS and overruns against time, docs/figures/soak.png) into BENCHMARKS.md.

The goals it reports against (issue "Hours, not seconds"): every node's RSS grows by less
than 5 MB after the first minute; no watchdog trip, no measurement missed; the recording
complete (its measurements = the plant's, 0 gaps), its size linear in time.
"""

from __future__ import annotations

import argparse
import json
import os
import signal
import subprocess
import sys
import time
from collections import defaultdict
from pathlib import Path
from typing import Any

from bench.common import ROOT, write_section

SAMPLE_S = 10.0
NODE_OF = (("plant_node", "plant"), ("controller_node smes", "smes"),
           ("controller_node sssc", "sssc"), ("recordings record", "recorder"))
GROWTH_GOAL_MB = 5.0


def _node_pids(launcher: int) -> dict[str, int]:
    """The launcher's children that are our nodes, by name."""
    out = {}
    try:
        kids = Path(f"/proc/{launcher}/task/{launcher}/children").read_text().split()
    except OSError:
        return out
    for pid in map(int, kids):
        try:
            cmd = Path(f"/proc/{pid}/cmdline").read_bytes().replace(b"\0", b" ").decode()
        except OSError:
            continue
        for needle, name in NODE_OF:
            if f"-m {needle}" in cmd:
                out[name] = pid
    return out


def _sample(pid: int) -> tuple[float, int] | None:
    """(RSS MB, open fds) of ``pid``, or None once it is gone."""
    try:
        for line in Path(f"/proc/{pid}/status").read_text().splitlines():
            if line.startswith("VmRSS:"):
                rss = int(line.split()[1]) / 1024
                break
        else:
            return None
        return rss, len(os.listdir(f"/proc/{pid}/fd"))
    except OSError:
        return None


def soak(minutes: float, scenario: str, runs_dir: Path) -> dict[str, Any]:
    duration = minutes * 60
    argv = [sys.executable, "-m", "swingloop", "launch", scenario, "--clock", "realtime",
            "--rt", "--duration", f"{duration:g}", "--runs-dir", str(runs_dir)]
    log = open(runs_dir / "launch.log", "w")  # noqa: SIM115 - closed below
    t0 = time.monotonic()
    p = subprocess.Popen(argv, cwd=ROOT, stdout=log, stderr=subprocess.STDOUT,
                         stdin=subprocess.DEVNULL)
    samples: dict[str, list[tuple[float, float, int]]] = defaultdict(list)
    pids: dict[str, int] = {}
    try:
        next_at = time.monotonic()
        while p.poll() is None:
            pids.update({k: v for k, v in _node_pids(p.pid).items() if k not in pids})
            now = time.monotonic()
            if now >= next_at:
                for name, pid in pids.items():
                    s = _sample(pid)
                    if s is not None:
                        samples[name].append((now - t0, *s))
                next_at += SAMPLE_S
            time.sleep(min(1.0, max(0.05, next_at - time.monotonic())))
    except KeyboardInterrupt:
        p.send_signal(signal.SIGINT)  # the launcher stops its nodes
        p.wait(timeout=60)
        raise
    finally:
        log.close()
    run_dir = max((d for d in runs_dir.iterdir() if d.is_dir()), key=lambda d: d.stat().st_mtime)
    return {"exit": p.returncode, "wall_s": time.monotonic() - t0, "samples": dict(samples),
            "run_dir": str(run_dir), "minutes": minutes}


def _timing_per_minute(mcap: Path) -> list[dict[str, Any]]:
    """Per minute of simulated time: steps, overruns, the worst step (ms), untrustworthy
    windows; from the trust windows on plant/timing."""
    from recordings.legacy import read
    from recordings.mcapio import iter_raw
    from swingloop.bus.messages import Timing

    per: dict[int, dict[str, Any]] = {}
    for topic, _, data in iter_raw(mcap):
        if not topic.endswith("plant/timing"):
            continue
        for w in read(Timing, data).windows or ():
            m = per.setdefault(int(w.t0 // 60), {"minute": int(w.t0 // 60), "steps": 0,
                                                 "overruns": 0, "worst_ms": 0.0, "bad": 0})
            m["steps"] += w.steps
            m["overruns"] += w.overruns
            m["worst_ms"] = max(m["worst_ms"], w.worst_late_us / 1e3)
            m["bad"] += not w.trustworthy
    return [per[k] for k in sorted(per)]


def report(res: dict[str, Any]) -> dict[str, Any]:
    run = Path(res["run_dir"])
    plant = json.loads((run / "plant.json").read_text())
    rec = json.loads((run / "recorder.json").read_text())
    growth = {}
    for name, xs in res["samples"].items():  # from a minute after the node's first sample
        after = [r for t, r, _ in xs if t >= xs[0][0] + 60.0] or [r for _, r, _ in xs]
        growth[name] = {"first_mb": after[0], "last_mb": after[-1],
                        "growth_mb": after[-1] - after[0], "max_mb": max(after),
                        "fds_first": xs[0][2], "fds_last": xs[-1][2], "fds_max": max(
                            f for _, _, f in xs)}
    chans = rec.get("channels") or {}
    meas = sum(c["messages"] for t, c in chans.items() if t.endswith("plant/measurement"))
    size = (run / "run.mcap").stat().st_size if (run / "run.mcap").exists() else 0
    return {"plant": plant, "recorder": rec, "growth": growth,
            "per_minute": _timing_per_minute(run / "run.mcap"),
            "measurements_recorded": meas, "mcap_bytes": size,
            "watchdog": sum((plant.get("watchdog") or {}).values()),
            "answer_gaps": sum((plant.get("answer_gaps") or {}).values())}


def plot(res: dict[str, Any], rep: dict[str, Any], path: Path) -> None:
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    fig, (a, b) = plt.subplots(2, 1, figsize=(8, 5.5), sharex=True)
    for name, xs in res["samples"].items():
        a.plot([t / 60 for t, _, _ in xs], [r for _, r, _ in xs], label=name)
    a.set_ylabel("RSS (MB)")
    a.legend(loc="upper left", fontsize=8)
    a.grid(alpha=0.3)
    pm = rep["per_minute"]
    b.bar([m["minute"] + 0.5 for m in pm], [m["overruns"] for m in pm], width=0.8,
          color="tab:red")
    b.set_ylabel("overruns per minute")
    b.set_xlabel("minutes")
    b.grid(alpha=0.3)
    fig.suptitle(f"soak: {res['minutes']:g} min realtime, --rt, both controllers + recorder")
    fig.tight_layout()
    path.parent.mkdir(parents=True, exist_ok=True)
    fig.savefig(path, dpi=90)
    plt.close(fig)


def table(res: dict[str, Any], rep: dict[str, Any]) -> str:
    p, tm = rep["plant"], rep["plant"].get("timing") or {}
    win = tm.get("windows") or {}
    lines = [f"## Soak: {res['minutes']:g} minutes in real time (issue 27)", "",
             "| node | RSS 1 min after its start (MB) | at the end (MB) | growth (MB) | goal "
             "| open fds first / last / max |", "|---|---|---|---|---|---|"]
    for name, g in rep["growth"].items():
        ok = "met" if g["growth_mb"] < GROWTH_GOAL_MB else "MISSED"
        lines.append(f"| {name} | {g['first_mb']:.1f} | {g['last_mb']:.1f} | "
                     f"{g['growth_mb']:+.2f} | < {GROWTH_GOAL_MB:g} MB: {ok} | "
                     f"{g['fds_first']} / {g['fds_last']} / {g['fds_max']} |")
    steps = p.get("steps", 0)
    mcap_mb = rep["mcap_bytes"] / 1e6
    lines += ["", f"Plant: {steps:,} steps, {p.get('overruns', 0)} overruns "
              f"({100 * p.get('overrun_rate', 0):.3f} %), worst step "
              f"{p.get('max_late_ms', 0):.2f} ms late; watchdog trips {rep['watchdog']}; "
              f"measurements skipped by a controller {rep['answer_gaps']}; timing "
              + ("trustworthy" if tm.get("trustworthy") else "NOT trustworthy")
              + f"; trust windows: {win.get('text', '-')}.",
              f"Recording: {rep['measurements_recorded']:,} measurements of "
              f"{p.get('measurements_published', 0):,} published, "
              f"{rep['recorder'].get('gaps', 0)} gaps, {rep['recorder'].get('messages', 0):,} "
              f"messages, {mcap_mb:.1f} MB ({mcap_mb / max(p.get('sim_time_s', 1), 1e-9) * 60:.2f} "
              "MB per minute).", "",
              "| minute | steps | overruns | worst step (ms) | untrustworthy windows |",
              "|---|---|---|---|---|"]
    lines += [f"| {m['minute']} | {m['steps']:,} | {m['overruns']} | {m['worst_ms']:.2f} | "
              f"{m['bad']} |" for m in rep["per_minute"]]
    lines += ["", "![RSS and overruns against time](docs/figures/soak.png)"]
    return "\n".join(lines)


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--minutes", type=float, default=60.0)
    ap.add_argument("--scenario", default="both")
    ap.add_argument("--runs-dir", default="runs/bench-soak")
    ap.add_argument("--write", action="store_true", help="into BENCHMARKS.md (and the PNG)")
    a = ap.parse_args(argv)
    runs_dir = Path(a.runs_dir)
    runs_dir.mkdir(parents=True, exist_ok=True)
    res = soak(a.minutes, a.scenario, runs_dir)
    rep = report(res)
    text = table(res, rep)
    print(text)
    (runs_dir / "soak.json").write_text(json.dumps({"samples": res["samples"], **{
        k: v for k, v in rep.items() if k not in ("plant", "recorder")}}, indent=1))
    if a.write:
        plot(res, rep, ROOT / "docs/figures/soak.png")
        write_section("soak", text, f"python -m bench.soak --minutes {a.minutes:g} --write")
    return 0 if res["exit"] == 0 else 1


if __name__ == "__main__":
    sys.exit(main())
