"""The C37.118 stream's cost: latency to two PDCs, and the plant's overruns with and without.

    python -m bench.c37118 [--pairs 3] [--seconds 20] [--rate 50] [--scenario both]
                           [--set SECTION.KEY=VALUE] [--no-rt] [--write]

Paired realtime runs of ``--scenario`` (default ``both``) at 1 kHz (``--rt`` settings
unless ``--no-rt``), the order alternated within each pair: one without the server, one
with ``--c37118`` serving two PDCs at ``--rate`` frames/s (``--c37118-pdcs 2``: both read
from t = 0). Each PDC (a process of its own: a socket reader cutting frames by FRAMESIZE,
decoding them with swingloop.c37118.frames) notes its wall clock as each frame arrives;
the latency of a frame is that minus the plant's wall clock when it took the frame (the
recorded ``plant/phasors`` message's ``wall_ns``: the same machine's clock, so no offset).
The server's own figure (to the PDCs' sockets) comes from its summary. It prints, per
pair, the plant's overrun percentage, p99 lateness and its controllers' round trip p99
both ways, and the latency percentiles over all frames; ``--write`` puts the table into
BENCHMARKS.md (a section per scenario and overrides).

Goals (issue "Speak the field's own interfaces"): overruns unchanged within noise (paired
runs); p99 latency from the measurement instant <= 2 ms on loopback.
"""

from __future__ import annotations

import argparse
import math
import multiprocessing as mp
import os
import socket
import statistics
import struct
import tempfile
import time
from pathlib import Path
from typing import Any

from bench.common import write_section
from recordings.legacy import read as read_message
from recordings.mcapio import iter_records
from swingloop.bus.messages import Phasors
from swingloop.bus.rt import RT_SETTINGS
from swingloop.bus.scenario import apply_sets
from swingloop.bus.session import free_port
from swingloop.bus.stats import percentiles
from swingloop.c37118.frames import (
    CMD_CFG2,
    CMD_ON,
    command,
    decode_config,
    parse,
    split_time,
)
from swingloop.launch import launch
from swingloop.scenario import resolve

LATENCY_GOAL_MS = 2.0


def _ms(v: float) -> str:
    return "-" if math.isnan(v) else f"{v:.3f}"


def _pdc(port: int, out: Any, stop: Any, priority: int = 0) -> None:
    """A PDC in a process of its own: connect, ask for CFG-2, turn data on, note each data
    frame's arrival (wall ns); put {(SOC, FRACSEC): arrival} into ``out`` at the end.
    ``priority`` > 0: in SCHED_FIFO at that priority (a PDC with a CPU of its own)."""
    arrivals: dict[tuple[int, int], int] = {}
    try:
        if priority > 0:
            os.sched_setscheduler(0, os.SCHED_FIFO, os.sched_param(priority))
        deadline = time.monotonic() + 120
        while True:
            try:
                s = socket.create_connection(("127.0.0.1", port), timeout=120)
                break
            except OSError:
                if time.monotonic() > deadline:
                    raise
                time.sleep(0.05)
        buf = b""
        s.sendall(command(1, CMD_CFG2) + command(1, CMD_ON))
        with s:
            while not stop.is_set():
                got = s.recv(65536)
                now = time.time_ns()
                if not got:
                    break
                buf += got
                while len(buf) >= 4 and len(buf) >= struct.unpack_from(">H", buf, 2)[0]:
                    n = struct.unpack_from(">H", buf, 2)[0]
                    p = parse(buf[:n])
                    buf = buf[n:]
                    if p.kind == 0:
                        arrivals[(p.soc, p.fracsec & 0xFFFFFF)] = now
                    elif p.kind == 3:
                        decode_config(p)
    finally:  # whatever happened, the bench gets what arrived (empty: it says so)
        out.put(arrivals)


def one_run(seconds: float, rate: int, rt: bool, serve: bool, tmp: Path,
            scenario: str = "both", sets: list[str] | None = None,
            pdc_priority: int = 0) -> dict[str, Any]:
    scn = resolve(scenario).replace(sim__duration=seconds)
    if rt:
        scn = scn.replace(**RT_SETTINGS)
    scn = apply_sets(scn, sets)
    kw: dict[str, Any] = {}
    ctx = mp.get_context("spawn")  # each PDC a process of its own, as a real one is
    stop, got = ctx.Event(), ctx.Queue()
    procs = []
    if serve:
        port = free_port()
        kw = dict(c37118=("127.0.0.1", port), c37118_rate=rate, c37118_pdcs=2)
        procs = [ctx.Process(target=_pdc, args=(port, got, stop, pdc_priority), daemon=True)
                 for _ in range(2)]
    for pr in procs:
        pr.start()
    res = launch(scn, clock="realtime", runs_dir=tmp, log=lambda m: None, **kw)
    stop.set()
    pdcs = [got.get(timeout=60) for _ in procs]
    for pr in procs:
        pr.join(timeout=10)
    p = res.summaries["plant"]
    rtt = [v["p99"] for v in (p.get("rtt_ms") or {}).values() if v.get("n")]
    out = {"ok": res.ok, "overrun_pct": 100 * p.get("overrun_rate", 0.0),
           "rtt_p99_ms": max(rtt) if rtt else float("nan"),
           "late_p99_ms": (p.get("timing") or {}).get("late_ms", {}).get("p99", float("nan"))}
    if serve:
        s = res.summaries["c37118"]
        rec = [read_message(Phasors, r.data) for r in iter_records(res.run_dir / "run.mcap")
               if r.topic.endswith("plant/phasors")]
        wall = {}  # each frame's time tag, as the server writes it: the plant's schedule
        for m in rec:  # (stamp_ns) in realtime, the epoch plus simulated time otherwise
            ns = m.stamp_ns or s["epoch_ns"] + round(m.t * 1e9)
            wall[split_time(ns)] = m.wall_ns
        lat = [(arr[k] - wall[k]) / 1e6 for arr in pdcs for k in arr if k in wall]
        matched = sum(k in wall for arr in pdcs for k in arr)
        out.update(frames=len(rec), received=[len(a) for a in pdcs], latency_ms=lat,
                   matched=matched, node=s["latency_ms"]["sent"],
                   node_in=s["latency_ms"]["received"],
                   pmu_sched=(s.get("realtime") or {}).get("sched"))
    return out


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(prog="python -m bench.c37118", description=__doc__.split(
        "\n\n")[0], formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--pairs", type=int, default=3)
    ap.add_argument("--seconds", type=float, default=20.0)
    ap.add_argument("--rate", type=int, default=50)
    ap.add_argument("--no-rt", action="store_true")
    ap.add_argument("--scenario", default="both", help="bundled name or TOML (default both: "
                    "the plant and our two controllers; uncontrolled: the plant alone, as "
                    "when a PDC-fed controller is the one in the loop)")
    ap.add_argument("--pdc-priority", type=int, default=0, metavar="N",
                    help="run the two PDCs in SCHED_FIFO at N (default 0: the normal class); "
                         "as a PDC on a machine of its own would not wait for our nodes")
    ap.add_argument("--set", action="append", metavar="SECTION.KEY=VALUE",
                    help="scenario overrides, e.g. bus.priority_pmu=75")
    ap.add_argument("--write", action="store_true")
    a = ap.parse_args(argv)
    rows, lat = [], []
    with tempfile.TemporaryDirectory() as tmp:
        for i in range(a.pairs):
            order = (False, True) if i % 2 == 0 else (True, False)
            got = {serve: one_run(a.seconds, a.rate, not a.no_rt, serve, Path(tmp),
                                  a.scenario, a.set, a.pdc_priority)
                   for serve in order}
            off, on = got[False], got[True]
            lat += on["latency_ms"]
            rows.append((i + 1, off["overrun_pct"], on["overrun_pct"], off["late_p99_ms"],
                         on["late_p99_ms"], on["frames"], on["received"],
                         off["ok"] and on["ok"], on["node"].get("p99", float("nan")),
                         percentiles(on["latency_ms"]).get("p99", float("nan")),
                         off["rtt_p99_ms"], on["rtt_p99_ms"]))
            print(f"pair {i + 1}: overruns {off['overrun_pct']:.3f} % without, "
                  f"{on['overrun_pct']:.3f} % with; late p99 {off['late_p99_ms']:.3f} / "
                  f"{on['late_p99_ms']:.3f} ms; {on['frames']} frames, PDCs got "
                  f"{on['received']}, {on['matched']} matched to the recording", flush=True)
    pc = percentiles(lat) if lat else {}
    lines = ["| pair | overruns without | overruns with | late p99 without (ms) | "
             "late p99 with (ms) | frames | each PDC got | runs ok | latency p99 to the "
             "sockets (ms) | latency p99 to the PDCs (ms) | controllers' round trip p99 "
             "without / with (ms) |",
             "|---|---|---|---|---|---|---|---|---|---|---|"]
    lines += [f"| {r[0]} | {r[1]:.3f} % | {r[2]:.3f} % | {r[3]:.3f} | {r[4]:.3f} | {r[5]} | "
              f"{', '.join(map(str, r[6]))} | {r[7]} | {r[8]:.3f} | {r[9]:.3f} | "
              f"{_ms(r[10])} / {_ms(r[11])} |"
              for r in rows]
    med = (statistics.median(r[1] for r in rows), statistics.median(r[2] for r in rows))
    summary = (f"Latency from the plant's measurement instant to each PDC, {len(lat)} frames: "
               + (f"p50 {pc['p50']:.3f} ms, p90 {pc['p90']:.3f} ms, p99 {pc['p99']:.3f} ms, "
                  f"max {pc['max']:.3f} ms (goal p99 <= {LATENCY_GOAL_MS} ms: "
                  f"{'met' if pc['p99'] <= LATENCY_GOAL_MS else 'MISSED'})" if lat else "none")
               + f". Median overruns over the pairs: {med[0]:.3f} % without, {med[1]:.3f} % "
               "with.")
    text = "\n".join(lines) + "\n\n" + summary
    print(text)
    if not lat:  # statuses, not silence: a latency table over no frames says nothing
        print("no frame a PDC received matched a recorded phasor message: no latency figure")
        return 1
    if a.write:
        sets = "".join(f" --set {x}" for x in a.set or [])
        cmd = (f"python -m bench.c37118 --pairs {a.pairs} --seconds {a.seconds:g} --rate "
               f"{a.rate} --scenario {a.scenario}{sets}" + (" --no-rt" if a.no_rt else "")
               + (f" --pdc-priority {a.pdc_priority}" if a.pdc_priority else "")
               + " --write")
        what = {"both": "the plant and our two controllers",
                "uncontrolled": "the plant alone (as when a PDC-fed controller is the one in "
                                "the loop)"}.get(a.scenario, f"scenario `{a.scenario}`")
        write_section(f"c37118-{a.scenario}" + "".join(f"-{x}" for x in a.set or [])
                      + (f"-pdc{a.pdc_priority}" if a.pdc_priority else ""),
                      f"## The C37.118 stream: latency and the plant's overruns, {what}"
                      f"{sets and ' (' + sets.strip() + ')'}\n\n"
                      f"Paired {a.seconds:g} s realtime runs of `{a.scenario}` at 1 kHz"
                      f"{'' if a.no_rt else ' with --rt'}, two PDCs at {a.rate} frames/s. "
                      "Latency: from the plant's wall clock when it took the frame to the "
                      "server's handing the frame to both PDCs' sockets, and to each PDC's "
                      "reading it (the PDCs: two Python processes on the same 2 cores, "
                      + (f"SCHED_FIFO {a.pdc_priority}" if a.pdc_priority else
                         "in the normal scheduling class") + ").\n\n" + text, cmd)
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
