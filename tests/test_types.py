"""The public modules type-check (mypy, configured in pyproject.toml)."""

from __future__ import annotations

import subprocess
import sys

from tests.busutil import ROOT


def test_public_modules_type_check():
    r = subprocess.run([sys.executable, "-m", "mypy", "--no-error-summary"], cwd=ROOT,
                       capture_output=True, text=True, timeout=600)
    assert r.returncode == 0, r.stdout + r.stderr
