"""The C37.118 stream's cost: latency to two PDCs, and the plant's overruns with and without.

    python -m bench.c37118 [--pairs 3] [--seconds 20] [--rate 50] [--no-rt] [--write]

Paired realtime runs of ``both`` at 1 kHz (``--rt`` settings unless ``--no-rt``), the order
alternated within each pair: one without the server, one with ``--c37118`` serving two PDCs
at ``--rate`` frames/s (``--c37118-pdcs 2``: both read from t = 0). Each PDC (a socket
reader cutting frames by FRAMESIZE, decoding them with swingloop.c37118.frames) notes its
wall clock as each frame arrives; the latency of a frame is that minus the plant's wall
clock when it took the frame (the recorded ``plant/phasors`` message's ``wall_ns``: the
same machine's clock, so no offset). It prints, per pair, the plant's overrun percentage
and p99 lateness both ways, and the PDCs' latency percentiles over all frames;
``--write`` puts the table into BENCHMARKS.md.

Goals (issue "Speak the field's own interfaces"): overruns unchanged within noise (paired
runs); p99 latency from the measurement instant <= 2 ms on loopback.
"""

from __future__ import annotations

import argparse
import socket
import statistics
import struct
import tempfile
import threading
import time
from pathlib import Path
from typing import Any

from bench.common import write_section
from bus.messages import Phasors
from bus.rt import RT_SETTINGS
from bus.session import free_port
from bus.stats import percentiles
from recordings.legacy import read as read_message
from recordings.mcapio import iter_records
from swingloop.c37118.frames import CMD_CFG2, CMD_ON, command, decode_config, parse
from swingloop.launch import launch
from swingloop.scenario import resolve

LATENCY_GOAL_MS = 2.0


def _pdc(port: int, arrivals: dict[tuple[int, int], int], stop: threading.Event) -> None:
    """Connect, ask for CFG-2, turn data on, note each data frame's arrival (wall ns)."""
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
                return
            buf += got
            while len(buf) >= 4 and len(buf) >= struct.unpack_from(">H", buf, 2)[0]:
                n = struct.unpack_from(">H", buf, 2)[0]
                p = parse(buf[:n])
                buf = buf[n:]
                if p.kind == 0:
                    arrivals[(p.soc, p.fracsec & 0xFFFFFF)] = now
                elif p.kind == 3:
                    decode_config(p)


def one_run(seconds: float, rate: int, rt: bool, serve: bool, tmp: Path) -> dict[str, Any]:
    scn = resolve("both").replace(sim__duration=seconds)
    if rt:
        scn = scn.replace(**RT_SETTINGS)
    kw: dict[str, Any] = {}
    pdcs: list[dict] = []
    stop = threading.Event()
    threads = []
    if serve:
        port = free_port()
        kw = dict(c37118=("127.0.0.1", port), c37118_rate=rate, c37118_pdcs=2)
        for _ in range(2):
            arr: dict = {}
            pdcs.append(arr)
            threads.append(threading.Thread(target=_pdc, args=(port, arr, stop), daemon=True))
    for t in threads:
        t.start()
    res = launch(scn, clock="realtime", runs_dir=tmp, log=lambda m: None, **kw)
    stop.set()
    for t in threads:
        t.join(timeout=10)
    p = res.summaries["plant"]
    out = {"ok": res.ok, "overrun_pct": 100 * p.get("overrun_rate", 0.0),
           "late_p99_ms": (p.get("timing") or {}).get("late_ms", {}).get("p99", float("nan"))}
    if serve:
        s = res.summaries["c37118"]
        rec = [read_message(Phasors, r.data) for r in iter_records(res.run_dir / "run.mcap")
               if r.topic.endswith("plant/phasors")]
        wall = {}
        for m in rec:
            ns = s["epoch_ns"] + round(m.t * 1e9)
            wall[(ns // 10**9, min(999_999, round(ns % 10**9 / 1e3)))] = m.wall_ns
        lat = [(arr[k] - wall[k]) / 1e6 for arr in pdcs for k in arr if k in wall]
        out.update(frames=len(rec), received=[len(a) for a in pdcs], latency_ms=lat)
    return out


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(prog="python -m bench.c37118", description=__doc__.split(
        "\n\n")[0], formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--pairs", type=int, default=3)
    ap.add_argument("--seconds", type=float, default=20.0)
    ap.add_argument("--rate", type=int, default=50)
    ap.add_argument("--no-rt", action="store_true")
    ap.add_argument("--write", action="store_true")
    a = ap.parse_args(argv)
    rows, lat = [], []
    with tempfile.TemporaryDirectory() as tmp:
        for i in range(a.pairs):
            order = (False, True) if i % 2 == 0 else (True, False)
            got = {serve: one_run(a.seconds, a.rate, not a.no_rt, serve, Path(tmp))
                   for serve in order}
            off, on = got[False], got[True]
            lat += on["latency_ms"]
            rows.append((i + 1, off["overrun_pct"], on["overrun_pct"], off["late_p99_ms"],
                         on["late_p99_ms"], on["frames"], on["received"],
                         off["ok"] and on["ok"]))
            print(f"pair {i + 1}: overruns {off['overrun_pct']:.3f} % without, "
                  f"{on['overrun_pct']:.3f} % with; late p99 {off['late_p99_ms']:.3f} / "
                  f"{on['late_p99_ms']:.3f} ms; {on['frames']} frames, PDCs got "
                  f"{on['received']}", flush=True)
    pc = percentiles(lat) if lat else {}
    lines = ["| pair | overruns without | overruns with | late p99 without (ms) | "
             "late p99 with (ms) | frames | each PDC got | runs ok |",
             "|---|---|---|---|---|---|---|---|"]
    lines += [f"| {r[0]} | {r[1]:.3f} % | {r[2]:.3f} % | {r[3]:.3f} | {r[4]:.3f} | {r[5]} | "
              f"{', '.join(map(str, r[6]))} | {r[7]} |" for r in rows]
    med = (statistics.median(r[1] for r in rows), statistics.median(r[2] for r in rows))
    summary = (f"Latency from the plant's measurement instant to each PDC, {len(lat)} frames: "
               + (f"p50 {pc['p50']:.3f} ms, p90 {pc['p90']:.3f} ms, p99 {pc['p99']:.3f} ms, "
                  f"max {pc['max']:.3f} ms (goal p99 <= {LATENCY_GOAL_MS} ms: "
                  f"{'met' if pc['p99'] <= LATENCY_GOAL_MS else 'MISSED'})" if lat else "none")
               + f". Median overruns over the pairs: {med[0]:.3f} % without, {med[1]:.3f} % "
               "with.")
    text = "\n".join(lines) + "\n\n" + summary
    print(text)
    if a.write:
        cmd = f"python -m bench.c37118 --pairs {a.pairs} --seconds {a.seconds:g} --rate " \
              f"{a.rate}" + (" --no-rt" if a.no_rt else "") + " --write"
        write_section("c37118", "## The C37.118 stream: latency and the plant's overruns "
                      "(issue 24)\n\n" + f"Paired {a.seconds:g} s realtime runs of `both` at 1 "
                      f"kHz{'' if a.no_rt else ' with --rt'}, two PDCs at {a.rate} frames/s.\n\n"
                      + text, cmd)
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
