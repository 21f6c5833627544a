"""The same Monte Carlo campaign on this machine's pool and on a local Dask cluster (a
scheduler and two single-threaded workers on 127.0.0.1), timed whole, in turn.

    python -m bench.cluster [--runs 60] [--repeat 3] [--write]
"""

from __future__ import annotations

import argparse
import contextlib
import socket
import statistics
import subprocess
import sys
import tempfile
import time
from collections.abc import Iterator
from pathlib import Path

from bench.common import ROOT, write_section


def _campaign(out: Path, runs: int, *extra: str) -> float:
    t0 = time.perf_counter()
    subprocess.run([sys.executable, "-m", "swingloop.cli", "montecarlo", "wams_smes", "--runs",
                    str(runs), "--vary", "link.delay=0.01:0.045", "--clears", "0.36,0.373",
                    "--out", str(out), "--no-progress", *extra], cwd=ROOT, check=True,
                   capture_output=True)
    return time.perf_counter() - t0


@contextlib.contextmanager
def local_cluster(folder: Path, workers: int = 2) -> Iterator[str]:
    """A Dask scheduler and ``workers`` single-threaded workers as processes on 127.0.0.1
    (logs in ``folder``); yields the scheduler's address; stops them by their pids."""
    from dask.distributed import Client

    with socket.socket() as s:
        s.bind(("127.0.0.1", 0))
        port = s.getsockname()[1]
    addr = f"tcp://127.0.0.1:{port}"
    logs = [open(folder / f"dask{i}.log", "wb") for i in range(workers + 1)]
    procs = [subprocess.Popen([sys.executable, "-m", "distributed.cli.dask_scheduler",
                               "--host", "127.0.0.1", "--port", str(port), "--no-dashboard"],
                              stdout=logs[0], stderr=subprocess.STDOUT, cwd=folder)]
    try:
        deadline = time.monotonic() + 60
        while time.monotonic() < deadline:  # bounded wait for the scheduler's port
            with socket.socket() as s:
                if s.connect_ex(("127.0.0.1", port)) == 0:
                    break
            time.sleep(0.2)
        procs += [subprocess.Popen([sys.executable, "-m", "distributed.cli.dask_worker", addr,
                                    "--host", "127.0.0.1", "--nthreads", "1", "--no-dashboard",
                                    "--name", f"w{i}"],
                                   stdout=logs[i], stderr=subprocess.STDOUT, cwd=ROOT)
                  for i in range(1, workers + 1)]
        with Client(addr, timeout=60) as c:
            c.wait_for_workers(workers, timeout=120)
        yield addr
    finally:
        for p in reversed(procs):
            p.terminate()
        for p in procs:
            try:
                p.wait(timeout=30)
            except subprocess.TimeoutExpired:
                p.kill()
                p.wait(timeout=10)
        for f in logs:
            f.close()


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--runs", type=int, default=60)
    ap.add_argument("--repeat", type=int, default=3)
    ap.add_argument("--write", action="store_true", help="update BENCHMARKS.md")
    a = ap.parse_args(argv)
    with tempfile.TemporaryDirectory() as d:
        tmp = Path(d)
        with local_cluster(tmp) as addr:
            local, dask = [], []
            for i in range(a.repeat):  # in turn, each campaign fresh (a new store)
                local.append(_campaign(tmp / f"l{i}", a.runs, "--jobs", "2"))
                dask.append(_campaign(tmp / f"d{i}", a.runs, "--scheduler", addr))
    ratios = [b / x for x, b in zip(local, dask, strict=True)]
    lines = [f"`swingloop montecarlo wams_smes --runs {a.runs}` (two clearing times: "
             f"{2 * a.runs} trajectories), {a.repeat} pairs in turn:", "",
             "| where | wall s (median) | all |", "|---|---|---|",
             f"| local pool, 2 processes | {statistics.median(local):.1f} | "
             + ", ".join(f"{x:.1f}" for x in local) + " |",
             f"| Dask, scheduler + 2 workers (1 thread each) on 127.0.0.1 | "
             f"{statistics.median(dask):.1f} | " + ", ".join(f"{x:.1f}" for x in dask) + " |",
             "", f"Dask / local, pair by pair: median {statistics.median(ratios):.3f} "
             f"(from {min(ratios):.3f} to {max(ratios):.3f})."]
    body = "\n".join(lines)
    print(body)
    if a.write:
        write_section("cluster", "## A campaign on a local Dask cluster\n\n" + body,
                      f"python -m bench.cluster --runs {a.runs} --repeat {a.repeat} --write")
    return 0


if __name__ == "__main__":
    sys.exit(main())
