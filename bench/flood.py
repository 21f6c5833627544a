"""A hostile client: adversarial payloads on every key the nodes subscribe to, during a run.

    python -m bench.flood [--payloads 4000] [--seconds 4] [--rt] [--repeat 3]

Starts a realtime ``paper_smes``-with-both-devices run (both controllers and the recorder,
``launch``), connects one more client to its router and publishes ``--payloads`` payloads
over ``--seconds``, spread over the four subscribed keys (the two command keys, the
measurement key, the events key): random bytes, 100 KB nested arrays, NaN tokens,
duplicate keys, wrong types, replays of old commands and measurements, and 5 % blobs of
3 MB. Then reports what the loop paid (overruns, round trip) and what the plant and the
controllers counted, as a table for BENCHMARKS.md (``--write``).

:func:`payloads` and :func:`flood` are shared with ``tests/test_flood.py``.
"""

from __future__ import annotations

import argparse
import json
import random
import threading
import time
from collections.abc import Iterator
from pathlib import Path
from typing import Any

BLOB = 3_000_000
KINDS = ("random", "nested", "nan", "duplicate_keys", "wrong_types", "replay", "blob")


def nested(depth: int = 60_000) -> bytes:
    """About 100 KB of nested arrays: '[[[[...]]]]'."""
    return b"[" * depth + b"]" * depth


def payloads(n: int, replays: list[bytes], seed: int = 0, blob_share: float = 0.05
             ) -> Iterator[tuple[str, bytes]]:
    """``n`` (kind, payload) pairs; ``replays``: old valid payloads to send again."""
    rng = random.Random(seed)
    deep = nested()
    blob = bytes(rng.getrandbits(8) for _ in range(4096)) * (BLOB // 4096)
    for i in range(n):
        if rng.random() < blob_share:
            yield "blob", blob
            continue
        kind = rng.choice(KINDS[:-1])
        if kind == "random":
            yield kind, bytes(rng.getrandbits(8) for _ in range(rng.randint(1, 512)))
        elif kind == "nested":
            yield kind, deep
        elif kind == "nan":
            yield kind, b'{"v":2,"seq":1,"t":NaN,"wall_ns":1,"u_P":NaN,"u_Q":Infinity}'
        elif kind == "duplicate_keys":
            yield kind, b'{"v":2,"v":2,"seq":3,"seq":4,"t":0.0,"t":1.0}'
        elif kind == "wrong_types":
            yield kind, b'{"v":"1","seq":-1,"t":"now","wall_ns":[],"answers":{}}'
        else:
            yield "replay", replays[i % len(replays)] if replays else b"{}"


def flood(session: Any, keys: list[str], n: int, seconds: float, replays: list[bytes],
          seed: int = 0, blob_share: float = 0.05) -> dict[str, Any]:
    """Publish ``n`` payloads over ``seconds`` (evenly paced), round-robin over ``keys``,
    with BLOCK congestion control (every payload reaches the router). Returns what was
    sent, per key and per kind."""
    import zenoh

    pubs = [session.declare_publisher(k, congestion_control=zenoh.CongestionControl.BLOCK)
            for k in keys]
    sent: dict[str, dict[str, int]] = {k: {} for k in keys}
    nbytes = {k: 0 for k in keys}
    t0 = time.monotonic()
    for i, (kind, b) in enumerate(payloads(n, replays, seed, blob_share)):
        due = t0 + seconds * i / n
        delay = due - time.monotonic()
        if delay > 0:
            time.sleep(delay)  # pacing of the flood itself, not synchronisation
        k = keys[i % len(keys)]
        pubs[i % len(keys)].put(b)
        sent[k][kind] = sent[k].get(kind, 0) + 1
        nbytes[k] += len(b)
    return {"sent": sent, "bytes": nbytes, "wall_s": time.monotonic() - t0}


def run_flooded(n: int, seconds: float, *, rt: bool, runs_dir: Path,
                duration: float = 8.0, blob_share: float = 0.05) -> dict[str, Any]:
    """One realtime run with both controllers and the recorder, flooded after 1 s."""
    from swingloop.bus.keys import Keys, new_run_id
    from swingloop.bus.rt import RT_SETTINGS
    from swingloop.bus.session import client_config_dict, free_port, open_session
    from swingloop.launch import launch
    from swingloop.scenario import resolve

    scn = resolve("both").replace(sim__duration=duration)
    if rt:
        scn = scn.replace(**RT_SETTINGS)
    port, run_id = free_port(), new_run_id()
    keys = Keys(run_id)
    result: dict[str, Any] = {}

    def attack() -> None:
        import zenoh

        cfg = zenoh.Config.from_json5(json.dumps(client_config_dict(port)))
        with open_session(cfg, retry_for=20.0) as s:
            old: list[bytes] = []
            started = threading.Event()  # set once 50 measurements (to replay) arrived

            def keep(smp: Any) -> None:
                if len(old) < 50:
                    old.append(smp.payload.to_bytes())
                else:
                    started.set()

            sub = s.declare_subscriber(keys.measurement, keep)
            started.wait(30.0)  # the run has started (bounded)
            sub.undeclare()
            result["started_s"] = time.monotonic() - t_launch
            result.update(flood(s, [keys.command("smes"), keys.command("sssc"),
                                    keys.measurement, keys.events], n, seconds, old,
                                blob_share=blob_share))
            result["ended_s"] = time.monotonic() - t_launch

    t_launch = time.monotonic()
    th = threading.Thread(target=attack, daemon=True)
    th.start()
    res = launch(scn, clock="realtime", runs_dir=runs_dir, run_id=run_id, port=port,
                 log=lambda m: None)
    th.join(timeout=60)
    return {"launch": res, **result}


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--payloads", type=int, default=4000)
    ap.add_argument("--seconds", type=float, default=4.0)
    ap.add_argument("--rt", action="store_true")
    ap.add_argument("--repeat", type=int, default=1)
    ap.add_argument("--runs-dir", default="runs/bench-flood")
    ap.add_argument("--write", action="store_true", help="update BENCHMARKS.md")
    a = ap.parse_args(argv)
    rows = []
    for i in range(a.repeat):
        r = run_flooded(a.payloads, a.seconds, rt=a.rt, runs_dir=Path(a.runs_dir))
        p = r["launch"].summaries["plant"] or {}
        rtt = {d: v.get("p99", float("nan")) for d, v in (p.get("rtt_ms") or {}).items()}
        ctl = {d: (r["launch"].summaries.get(d) or {}) for d in ("smes", "sssc")}
        row = {"run": i, "overrun_pct": 100 * p.get("overrun_rate", 0), "rtt_p99_ms": rtt,
               "watchdog": p.get("watchdog"), "ingress": p.get("ingress"),
               "plant_rejected": p.get("rejected_total"),
               "gaps": {d: c.get("gaps") for d, c in ctl.items()},
               "verdict": p.get("verdict"), "flood_s": r.get("wall_s")}
        rows.append(row)
        print(json.dumps(row))
    if a.write:
        from bench.common import write_section

        lines = ["| run | --rt | overruns | round trip p99 smes / sssc | watchdog trips | "
                 "measurements missed by controllers | plant: payloads refused unread "
                 "(too large / rate) |", "|---|---|---|---|---|---|---|"]
        for row in rows:
            ing = row["ingress"] or {}
            big = sum(v.get("too_large", 0) for v in ing.values())
            rl = sum(v.get("rate_limited", 0) for v in ing.values())
            lines.append(f"| {row['run']} | {'yes' if a.rt else 'no'} | "
                         f"{row['overrun_pct']:.2f} % | "
                         f"{row['rtt_p99_ms'].get('smes', 0):.2f} / "
                         f"{row['rtt_p99_ms'].get('sssc', 0):.2f} ms | "
                         f"{sum((row['watchdog'] or {}).values())} | {row['gaps']} | "
                         f"{big} / {rl} |")
        write_section(f"flood{'-rt' if a.rt else ''}", "\n".join(lines),
                      f"python -m bench.flood --payloads {a.payloads} --seconds {a.seconds}"
                      f"{' --rt' if a.rt else ''} --repeat {a.repeat} --write")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
