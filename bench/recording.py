"""Recording benchmarks: recorder throughput with no loss, MCAP -> .rrd conversion speed,
bytes per simulated second.

Run: python -m bench.recording   (writes the `recording` section of BENCHMARKS.md)
"""

from __future__ import annotations

import tempfile
import threading
import time
from pathlib import Path

from bench.common import write_section
from recordings.mcapio import iter_raw, iter_records
from recordings.recorder import record
from swingloop.bus.keys import Keys
from swingloop.bus.messages import Measurement, encode, make
from swingloop.bus.session import config, free_port, open_session, publisher
from swingloop.launch import launch
from swingloop.scenario import resolve

N = 100_000  # bounded: one burst of this many messages


def throughput(d: Path) -> tuple[float, int, int]:
    """Offered rate of one burst, and how many of its messages reached the file."""
    port = free_port()
    keys = Keys("bench")
    path = d / "burst.mcap"
    with open_session(config("router", port=port)) as router, \
            open_session(config("client", port=port), retry_for=10) as client:
        box: dict = {}
        ready = threading.Event()
        stop = threading.Event()

        def on_ready(rec: object) -> None:
            box["rec"] = rec
            ready.set()

        th = threading.Thread(target=lambda: box.setdefault("summary", record(
            client, path, "bench", metadata={}, stop=stop, on_ready=on_ready)))
        th.start()
        ready.wait(10)
        pub = publisher(router, keys.measurement)
        payloads = [encode(make(Measurement, seq=i, t=i * 1e-3, P_A=0.5, P_B=-0.5, Q_A=0.1,
                                Q_B=-0.1, I_A=0.6, I_B=0.6, V_M=1.0, u_P=0.0, u_Q=0.0,
                                u_sssc=0.0)) for i in range(N)]
        t0 = time.perf_counter()
        for b in payloads:
            pub.put(b)
        sent = time.perf_counter() - t0
        rec = box["rec"]
        deadline = time.monotonic() + 30
        while time.monotonic() < deadline:
            st = rec.stats.get(keys.measurement)
            if st is not None and st.messages >= N:
                break
            time.sleep(0.05)  # bounded poll of the recorder's counter
        stop.set()
        th.join(30)
    return N / sent, sum(1 for _ in iter_records(path)), N


def main() -> None:
    with tempfile.TemporaryDirectory() as d:
        d = Path(d)
        rate, got, n = throughput(d)
        r = launch(resolve("both").replace(sim__duration=10.0), clock="realtime", runs_dir=d)
        mcap = r.run_dir / "run.mcap"
        size = mcap.stat().st_size
        msgs = r.summaries["recorder"]["messages"]
        from recordings.viewer import convert, open_recording

        t_init = time.perf_counter()
        rec = open_recording("bench", save=str(d / "x.rrd"))
        t0 = time.perf_counter()
        init = t0 - t_init
        convert(iter_raw(mcap), rec)
        rec.flush()
        conv = time.perf_counter() - t0
    body = ["## Recording (issue 5)", "",
            "| what | measured | goal |", "|---|---|---|",
            f"| recorder, one burst of {n:,} measurement messages (~200 B) published as fast "
            f"as possible | {rate:,.0f} msg/s offered, {got:,} of {n:,} recorded | >= 20,000 "
            "msg/s with no loss |",
            f"| MCAP -> .rrd conversion, 10 s realtime run with both controllers ({msgs:,} "
            f"messages), after {init:.2f} s of Rerun start-up | {conv:.2f} s = "
            f"{10.0 / conv:.0f}x real time | >= 50x |",
            f"| file size, 1 kHz, plant + 2 controllers, zstd | {size / 10.0 / 1024:.0f} KiB "
            f"per simulated second ({size / msgs:.0f} B/message) | - |", "",
            "The conversion reads chunks directly (`mcapio.iter_raw`): `make_reader` costs "
            "about 13 us a message in pure Python, the direct walk about 2 us."]
    text = "\n".join(body)
    print(text)
    write_section("recording", text, "python -m bench.recording")


if __name__ == "__main__":
    main()
