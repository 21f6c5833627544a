"""A screenshot of the blueprint, rendered by the headless native viewer (no display).

Needs a Vulkan driver; on Debian `apt-get install mesa-vulkan-drivers` (lavapipe, CPU).
The viewer is started bound to 127.0.0.1 with analytics off, and stopped by its pid.
"""

from __future__ import annotations

import os
import signal
import subprocess
import tempfile
import time
from pathlib import Path

from recordings.rerun_env import analytics_off, rerun_bin
from swingloop.bus.session import free_port


def screenshot(rrd: str | Path, png: str | Path, *, size: str = "1600x900",
               settle_s: float = 3.0, timeout_s: float = 60.0) -> Path:
    """Open ``rrd`` in a headless viewer and save a PNG of the whole window."""
    from rerun.experimental import ViewerClient

    analytics_off()
    port = free_port()
    log = tempfile.NamedTemporaryFile(prefix="swingloop-viewer-", suffix=".log", delete=False)
    proc = subprocess.Popen([str(rerun_bin()), "--headless", "--bind", "127.0.0.1", "--port",
                             str(port), "--window-size", size], stdout=log,
                            stderr=subprocess.STDOUT, stdin=subprocess.DEVNULL,
                            start_new_session=True)
    try:
        url = f"rerun+http://127.0.0.1:{port}/proxy"
        deadline = time.monotonic() + timeout_s
        while True:
            try:
                client = ViewerClient.connect(url)
                break
            except Exception:
                if proc.poll() is not None or time.monotonic() > deadline:
                    raise RuntimeError(f"the headless viewer did not come up (exit "
                                       f"{proc.poll()}); see {log.name}") from None
                time.sleep(0.2)  # back-off while the viewer starts
        client.open(str(Path(rrd).resolve()))
        time.sleep(settle_s)  # let it load and lay out before painting (no readiness API)
        client.save_screenshot(str(Path(png).resolve()))
        return Path(png)
    finally:
        if proc.poll() is None:
            os.killpg(proc.pid, signal.SIGTERM)
            try:
                proc.wait(timeout=10)
            except subprocess.TimeoutExpired:
                os.killpg(proc.pid, signal.SIGKILL)
        log.close()
