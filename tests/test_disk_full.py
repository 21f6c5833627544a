"""A full disk under a recorded run: one clear message (what stopped, where, when, what was
kept), never a traceback; the policy decides whether the run goes on; the file recovers.
Needs root (the test mounts a small tmpfs of its own)."""

from __future__ import annotations

import contextlib
import os
import re
import subprocess
import sys
from collections.abc import Iterator
from pathlib import Path

import pytest

from recordings.mcapio import iter_records, recover
from tests.busutil import ROOT


@contextlib.contextmanager
def small_tmpfs(path: Path, size: str = "300k") -> Iterator[Path]:
    if os.geteuid() != 0:
        pytest.skip("needs root to mount a tmpfs")
    path.mkdir()
    r = subprocess.run(["mount", "-t", "tmpfs", "-o", f"size={size}", "tmpfs", str(path)],
                       capture_output=True, text=True)
    if r.returncode != 0:
        pytest.skip(f"cannot mount a tmpfs here: {r.stderr.strip()}")
    try:
        yield path
    finally:
        subprocess.run(["umount", "-l", str(path)], check=False)


def _launch(runs: Path, *extra: str) -> subprocess.CompletedProcess[str]:
    return subprocess.run([sys.executable, "-m", "swingloop.cli", "launch", "paper_smes",
                           "--clock", "lockstep", "--duration", "5", "--runs-dir", str(runs),
                           *extra], cwd=ROOT, capture_output=True, text=True, timeout=300,
                          env={**os.environ, "PYTHONUNBUFFERED": "1"})


def test_full_disk_stops_the_run_with_one_clear_message(tmp_path):
    with small_tmpfs(tmp_path / "full") as disk:
        r = _launch(disk)
        out = r.stdout + r.stderr
        mcap = next(disk.glob("*/run.mcap"))
        recovered = recover(mcap, tmp_path / "fixed.mcap")
    print(r.stdout)
    assert r.returncode == 1
    assert "Traceback" not in out
    m = re.search(r"recording stopped at t = ([\d.]+) s: No space left on device on (\S+) "
                  r"\(([\d,]+) messages kept", r.stdout)
    assert m, out
    assert 0.0 < float(m.group(1)) < 5.0 and m.group(2).endswith("run.mcap")
    assert "the run was stopped" in r.stdout
    kept = int(m.group(3).replace(",", ""))
    assert recovered.messages >= kept > 0
    assert sum(1 for _ in iter_records(tmp_path / "fixed.mcap")) == recovered.messages


def test_full_disk_run_goes_on_without_recording_when_asked(tmp_path):
    with small_tmpfs(tmp_path / "full") as disk:
        r = _launch(disk, "--set", 'bus.record_failure="continue"')
    out = r.stdout + r.stderr
    assert "Traceback" not in out
    assert r.returncode == 0, out
    assert "recording stopped at t = " in r.stdout
    assert "the run went on without it" in r.stdout
    assert "STABLE" in r.stdout and "5000 steps" in r.stdout


def test_unwritable_run_folder_is_named(tmp_path, run_cli):
    target = tmp_path / "ro"
    target.mkdir()
    (target / "runs").write_text("a file where the run folder should be")
    r = run_cli("launch", "paper_smes", "--clock", "lockstep", "--duration", "1",
                "--runs-dir", str(target / "runs"))
    assert r.returncode in (1, 2) and "Traceback" not in r.stdout + r.stderr
    assert "runs" in r.stderr
