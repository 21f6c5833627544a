"""Ctrl-C is never lost: SIGINT delivered at 20 instants, from the process's start (the
command line still loading) through the pool's start to the middle of the run, ends
`delay-sweep` and `montecarlo` with exit 130 every time, no process of the study left, and
a campaign's store consistent (every stored run is the uninterrupted campaign's own) and
resumable to the same result.

The instants are fractions of the command's own uninterrupted wall time, measured first in
the same test, so they span the same phases on a quiet and on a loaded machine."""

from __future__ import annotations

import json
import os
import signal
import sqlite3
import subprocess
import sys
import time
from collections.abc import Callable
from pathlib import Path

import pytest

from tests.busutil import ROOT

N_INSTANTS = 20
CAMPAIGN = ["montecarlo", "wams_smes", "--vary", "link.delay=0.01:0.045", "--clears",
            "0.35,0.373", "--set", "study.window=2.0", "--runs", "16", "--no-progress",
            "--json"]
# the campaign on the step engine: a task per run and clearing time, so the store fills run
# by run and the instants find it part full (the lanes would store all runs at once)
STEP = {"SWINGLOOP_ENGINE": "step"}
SWEEP = ["delay-sweep", "paper_smes", "--no-progress"]


def _default_sigint() -> None:
    """In the child before exec: SIGINT at its default, as a terminal's foreground command
    has it. A suite started in the background by a non-interactive shell inherits SIGINT
    ignored, and an ignored disposition survives exec: a signal sent before our handlers
    are installed would then be dropped by the kernel, which is not what a user's Ctrl-C
    meets (seen: a study run to its end after SIGINT at 0 s)."""
    signal.signal(signal.SIGINT, signal.SIG_DFL)


def _start(argv: list[str], env: dict[str, str] | None = None) -> subprocess.Popen:
    return subprocess.Popen([sys.executable, "-m", "swingloop", *argv], cwd=ROOT,
                            stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True,
                            start_new_session=True, env={**os.environ, **(env or {})},
                            preexec_fn=_default_sigint)


def _full_run(argv: list[str], env: dict[str, str] | None = None) -> tuple[float, str]:
    t0 = time.monotonic()
    p = _start(argv, env)
    out, err = p.communicate(timeout=600)
    assert p.returncode == 0, err
    return time.monotonic() - t0, out


def _group_left(pgid: int) -> bool:
    try:
        os.killpg(pgid, 0)
    except ProcessLookupError:
        return False
    return True


def _interrupt_at(argv: list[str], after: float, env: dict[str, str] | None = None, *,
                  whole: Callable[[str], bool]) -> tuple[int | None, str]:
    """SIGINT ``after`` s after the start: the exit status as a shell reports it and stderr.
    In the first tenth of a second the interpreter itself is starting, before any code of
    ours runs: Python's own default ends the process by the signal (the shell's 130, 128 +
    SIGINT). (None, "") when the study was over before the instant came (a machine faster
    than when it was timed: no signal was sent), or when its whole result was already out
    when the signal came (the process was ending: nothing left to interrupt); a part of a
    result (``whole(stdout)`` false) is a failure."""
    p = _start(argv, env)
    time.sleep(after)
    if p.poll() is not None:
        p.communicate(timeout=60)
        return None, ""
    os.kill(p.pid, signal.SIGINT)
    out, err = p.communicate(timeout=300)
    if out.strip():  # the signal came after the result was out, while the process exited
        assert whole(out), f"a part of a result after SIGINT at {after} s: {out!r}"
        return None, ""  # (seen on a loaded machine)
    deadline = time.monotonic() + 30  # the pool was joined before the CLI exited; bounded
    while _group_left(p.pid) and time.monotonic() < deadline:
        time.sleep(0.1)
    assert not _group_left(p.pid), f"a process of the study outlived it (SIGINT at {after} s)"
    if p.returncode == -signal.SIGINT:
        return 128 + signal.SIGINT, "interrupted by the signal itself: " + err
    return p.returncode, err


def _rows(out: Path) -> list[tuple]:
    """The store's runs; a store the interrupt left before its schema holds none (sqlite
    creates the file when it opens it; the schema comes in one transaction after)."""
    with sqlite3.connect(out / "campaign.sqlite") as db:
        assert db.execute("PRAGMA integrity_check").fetchone() == ("ok",)
        tables = {r[0] for r in db.execute("SELECT name FROM sqlite_master")}
        if not tables:
            return []
        assert {"meta", "runs"} <= tables, tables  # the whole schema or none of it
        return list(db.execute("SELECT idx, params, results FROM runs ORDER BY idx"))


@pytest.mark.slow
def test_ctrl_c_at_any_instant_of_a_delay_sweep_exits_130():
    (t1, whole_out), (t2, again) = _full_run(SWEEP), _full_run(SWEEP)
    assert again == whole_out
    full = min(t1, t2)  # the first may load kernels
    ours = signalled = 0
    for i in range(N_INSTANTS):
        code, err = _interrupt_at(SWEEP, 0.4 * full * i / N_INSTANTS,
                                  whole=lambda o: o == whole_out)
        if code is None:
            continue  # over before the instant: nothing sent
        signalled += 1
        assert code == 130 and "interrupted" in err, (i, code, err[-2000:])
        ours += "swingloop: interrupted" in err
    # most instants are signalled and land in our handlers, not in the interpreter's own
    # start (a larger share of the run on a loaded machine: 17 of 20 seen there, 19-20
    # quiet)
    assert signalled >= N_INSTANTS - 2 and ours >= N_INSTANTS // 2


@pytest.mark.slow
def test_ctrl_c_at_any_instant_of_a_campaign_exits_130_and_the_store_resumes(tmp_path):
    ref_dir = tmp_path / "ref"
    full, out = _full_run([*CAMPAIGN, "--out", str(ref_dir)], STEP)
    ref, ref_rows = json.loads(out), set(_rows(ref_dir))
    assert len(ref_rows) == 16
    again, out = _full_run([*CAMPAIGN, "--out", str(tmp_path / "again")], STEP)
    assert json.loads(out)["by_clearing_time"] == ref["by_clearing_time"]
    full = min(full, again)  # the first run may load what the second finds ready
    stored = []
    ours = 0
    for i in range(N_INSTANTS):
        d = tmp_path / f"cut{i}"
        # up to 0.8 of the run: the pool's start takes its first part, and some instants
        # must fall after runs were stored (the resume below needs one)
        code, err = _interrupt_at([*CAMPAIGN, "--out", str(d)], 0.8 * full * i / N_INSTANTS,
                                  STEP, whole=lambda o: json.loads(o)["by_clearing_time"]
                                  == ref["by_clearing_time"])
        if code is None:
            continue  # over before the instant: nothing sent
        assert code == 130 and "interrupted" in err, (i, code, err[-2000:])
        ours += "swingloop: interrupted" in err
        rows = set(_rows(d)) if (d / "campaign.sqlite").exists() else set()
        assert rows <= ref_rows, i  # what was stored is the campaign's own, whole rows
        stored.append((len(rows), d))
    assert len(stored) >= N_INSTANTS - 2 and ours >= N_INSTANTS // 2
    n, most = max(stored, key=lambda s: s[0])
    assert n > 0  # some instant fell mid-run, with runs stored (the resume below means it)
    r = subprocess.run([sys.executable, "-m", "swingloop", *CAMPAIGN, "--out", str(most)],
                       cwd=ROOT, capture_output=True, text=True, timeout=600,
                       env={**os.environ, **STEP})
    assert r.returncode == 0, r.stderr
    res = json.loads(r.stdout)
    assert res["resumed_from_store"] == n
    assert res["by_clearing_time"] == ref["by_clearing_time"]
    assert set(_rows(most)) == ref_rows


POOL_CUT = r'''
import atexit, time
atexit.register(time.sleep, 1.0)  # runs after multiprocessing's exit hook: a slow exit, as
import multiprocessing.pool, os, signal, sys, threading  # on a loaded machine
from swingloop.bus.cli import install_signal_handlers
from swingloop.tasks import run_tasks
install_signal_handlers()
# a thread that does not block SIGINT: the kernel may hand it a process-directed signal even
# while the main thread holds it back, and Python then runs the handler in the main thread
threading.Thread(target=time.sleep, args=(60,), daemon=True).start()
finalize = multiprocessing.pool.util.Finalize
def cut(obj, callback, *a, **k):  # SIGINT when the pool's constructor, its workers and
    if getattr(callback, "__name__", "") != "_terminate_pool":  # threads started, ends
        return finalize(obj, callback, *a, **k)
    signal.pthread_sigmask(signal.SIG_BLOCK, {signal.SIGINT})
    os.kill(os.getpid(), signal.SIGINT)
    time.sleep(0.5)  # the other thread takes it
    signal.pthread_sigmask(signal.SIG_UNBLOCK, {signal.SIGINT})
    return finalize(obj, callback, *a, **k)
multiprocessing.pool.util.Finalize = cut
try:
    run_tasks([(i, time.sleep, (5,)) for i in range(4)], jobs=2)
except KeyboardInterrupt:
    sys.exit(130)
sys.exit(0)
'''


def test_an_interrupt_inside_the_pools_constructor_leaves_no_worker():
    """Deterministic: SIGINT at the end of the pool's constructor, its workers and threads
    started (taken by another thread, so blocking it in the main thread does not hold it).
    Before the fix the constructor raised before the pool was returned, so nothing stopped
    the pool; at exit, multiprocessing's hook terminated the workers and the pool's still
    running worker-handler thread forked new ones, which stayed, orphaned and blocked on
    their task queue, holding the study's pipes (seen in a loaded suite's Ctrl-C test; this
    test then times out). Now: exit 130, no worker left."""
    p = subprocess.Popen([sys.executable, "-c", POOL_CUT], cwd=ROOT, stdout=subprocess.PIPE,
                         stderr=subprocess.PIPE, text=True, start_new_session=True,
                         preexec_fn=_default_sigint)
    try:
        _, err = p.communicate(timeout=60)
    except subprocess.TimeoutExpired:  # a worker left behind holds our pipes open
        os.killpg(p.pid, signal.SIGKILL)
        p.communicate()
        pytest.fail("a worker of the pool outlived the study (its pipes stayed open)")
    assert p.returncode == 130, err
    deadline = time.monotonic() + 10  # SIGTERM'd workers are reaped by then
    while _group_left(p.pid) and time.monotonic() < deadline:
        time.sleep(0.1)
    left = _group_left(p.pid)
    if left:
        os.killpg(p.pid, signal.SIGKILL)  # ours: do not leave it to the next test
    assert not left, "a worker of the pool outlived the study"


IN_COMPILER = r'''
import os, signal, sys, threading, time, traceback
import numba
from swingloop.bus.cli import install_signal_handlers
install_signal_handlers()
main = threading.get_ident()
sent = threading.Event()

def in_numba() -> bool:
    f = sys._current_frames().get(main)
    while f is not None:
        if f.f_globals.get("__name__", "").startswith(("numba", "llvmlite")):
            return True
        f = f.f_back
    return False

def cut():  # SIGINT at the first instant the main thread is seen inside the compiler
    deadline = time.monotonic() + 60
    while not in_numba() and time.monotonic() < deadline:
        time.sleep(0.0005)
    os.kill(os.getpid(), signal.SIGINT)
    sent.set()

def kernel(x):
    s = 0.0
    for i in range(x.shape[0]):
        s += x[i] * x[i] - 0.5 * x[i]
    return s

threading.Thread(target=cut, daemon=True).start()
jitted = numba.njit(cache=False)(kernel)
import numpy as np
try:
    jitted(np.ones(3))
    deadline = time.monotonic() + 30  # compiled: the interrupt is raised here, soon
    while time.monotonic() < deadline:
        time.sleep(0.01)
    print("no interrupt")
    sys.exit(1)
except KeyboardInterrupt as e:
    frames = [f.f_globals.get("__name__", "") for f, _ in traceback.walk_tb(e.__traceback__)]
    bad = [n for n in frames if n.startswith(("numba", "llvmlite"))]
    print("sent" if sent.is_set() else "not sent", "compiled" if jitted.signatures else
          "not compiled", "raised in", bad or "ours")
    sys.exit(130)
'''


def test_ctrl_c_inside_the_compiler_lands_after_it():
    """SIGINT while numba compiles a kernel (sent the instant the main thread is seen in
    numba's code) is not raised there: llvmlite calls back into Python from C, where an
    exception is dropped and the compiler goes on with what it did not get (seen in CI: a
    segmentation fault, exit -11, after Ctrl-C during a campaign's kernel load). It is
    raised just after the compiler returns: the kernel compiled, the traceback free of
    numba's and llvmlite's frames, exit 130."""
    r = subprocess.run([sys.executable, "-c", IN_COMPILER], cwd=ROOT, capture_output=True,
                       text=True, timeout=120, preexec_fn=_default_sigint)
    assert r.returncode == 130, (r.returncode, r.stdout, r.stderr[-2000:])
    assert r.stdout.split() == ["sent", "compiled", "raised", "in", "ours"], r.stdout
    assert "Exception ignored" not in r.stderr, r.stderr[-2000:]
