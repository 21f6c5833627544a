"""Bus benchmarks: lockstep steps per second; realtime loop round trip and overruns at 1 kHz.

Run: python -m bench.bus   (writes the `bus` section of BENCHMARKS.md; about 1 minute)
"""

from __future__ import annotations

import tempfile
from pathlib import Path

from bench.common import write_section
from swingloop.launch import launch
from swingloop.scenario import resolve


def main() -> None:
    rows_ls, rows_rt = [], []
    with tempfile.TemporaryDirectory() as d:
        for record in (False, True):
            rec = "yes" if record else "no"
            for name in ("paper_smes", "both"):
                for _ in range(2):
                    r = launch(resolve(name), clock="lockstep", runs_dir=Path(d),
                               record=record)
                    p = r.summaries["plant"]
                    rows_ls.append(f"| {name} | {rec} | {p['steps']} | {p['wall_s']:.2f} | "
                                   f"{p['steps_per_s']:.0f} |")
            for i in range(3):
                r = launch(resolve("both").replace(sim__duration=10.0, link__delay=0.0),
                           clock="realtime", runs_dir=Path(d), record=record)
                p = r.summaries["plant"]
                for dev, q in p["rtt_ms"].items():
                    rows_rt.append(f"| {i + 1} | {rec} | {dev} | {q['p50']:.3f} | "
                                   f"{q['p90']:.3f} | {q['p99']:.3f} | {q['max']:.1f} | "
                                   f"{100 * p['overrun_rate']:.3f} % | "
                                   f"{p['max_late_ms']:.1f} |")
    body = ["## Bus (issue 4)", "",
            "Lockstep: plant and controllers as processes over Zenoh on 127.0.0.1, every step "
            "waits for every controller's answer (goal >= 2,000 steps/s).", "",
            "| scenario | recorder | steps | wall (s) | steps/s |", "|---|---|---|---|---|",
            *rows_ls, "",
            "Realtime at 1 kHz, 10 s, SMES and SSSC controllers (scenario `both` with no "
            "injected delay): round trip from the plant's measurement publish to its receipt "
            "of the answering command, controller step included. Overrun: a step starting "
            "more than 1 ms after its deadline (goals: p50 < 0.5 ms, overruns < 0.5 %).", "",
            "| run | recorder | loop | p50 (ms) | p90 (ms) | p99 (ms) | max (ms) | overruns | "
            "worst late (ms) |", "|---|---|---|---|---|---|---|---|---|", *rows_rt, "",
            "With the recorder a fourth process shares the 2 cores (it decodes, validates and "
            "compresses every message): lockstep slows and the round trip grows. "
            "p99 and max are set by VM scheduling stalls of tens of ms on this 2-core machine "
            "; a stall makes the plant run late steps back to back, which is what the "
            "overrun count measures."]
    text = "\n".join(body)
    print(text)
    write_section("bus", text, "python -m bench.bus")


if __name__ == "__main__":
    main()
