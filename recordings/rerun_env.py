"""The Rerun CLI/viewer binary, and keeping its analytics off."""

from __future__ import annotations

import functools
import subprocess
from pathlib import Path


def rerun_bin() -> Path:
    """The real viewer binary (not the Python wrapper, whose SIGTERM orphans the viewer)."""
    import rerun_cli

    return Path(rerun_cli.__file__).resolve().parent / "rerun"


@functools.cache
def analytics_off() -> None:
    """`rerun analytics disable` (idempotent): run before any viewer or CLI use."""
    subprocess.run([str(rerun_bin()), "analytics", "disable"], check=True,
                   stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL, timeout=60)
