from __future__ import annotations

import os
import subprocess
import sys
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parent.parent


@pytest.fixture(scope="session", autouse=True)
def _rerun_analytics_off():
    """Rerun's analytics are on by default: off before any test can start a viewer."""
    from recordings.rerun_env import analytics_off

    analytics_off()


@pytest.fixture
def run_cli():
    """Run the real `swingloop` CLI as a process; returns CompletedProcess."""

    def _run(*args: str, timeout: float = 300, check: bool = False):
        env = {**os.environ, "PYTHONUNBUFFERED": "1"}
        proc = subprocess.run([sys.executable, "-m", "swingloop.cli", *args], cwd=ROOT,
                              capture_output=True, text=True, timeout=timeout, env=env)
        if check and proc.returncode != 0:
            raise AssertionError(f"exit {proc.returncode}\n{proc.stdout}\n{proc.stderr}")
        return proc

    return _run
