"""The docs' pictures of a run, made again from the code as it is: the viewer's screenshot
(``docs/figures/viewer.png``) of the demo's scenario run in real time with the recorder,
converted for Rerun and painted by the headless native viewer
(:func:`recordings.screenshot.screenshot`), so the picture cannot predate the viewer.

    python -m swingloop.figures [--out docs/figures] [--scenario paper_smes]

Needs a Vulkan driver for the headless viewer (lavapipe on a machine without a GPU; on
Debian ``apt-get install mesa-vulkan-drivers``); the run and the viewer stay on 127.0.0.1.
The other figures come from the studies that compute them: ``swingloop reproduce``
(docs/figures/fig*.png, cct_vs_delay.png, sssc_control.png) and ``swingloop
twoarea-results`` (docs/figures/twoarea/).
"""

from __future__ import annotations

import argparse
import tempfile
from pathlib import Path

from recordings.screenshot import screenshot
from swingloop.bus.errors import SwingloopError
from swingloop.commands.replay import convert_to_rerun
from swingloop.launch import launch
from swingloop.runs import DEMO_SCENARIO
from swingloop.scenario import resolve

ROOT = Path(__file__).resolve().parent.parent


def viewer_png(out: Path, scenario: str = DEMO_SCENARIO) -> Path:
    """The viewer's window over a real-time run of ``scenario`` (its timing panel filled),
    saved as ``out/viewer.png``."""
    with tempfile.TemporaryDirectory(prefix="swingloop-figures-") as d:
        res = launch(resolve(scenario), clock="realtime", runs_dir=Path(d), record=True,
                     log=lambda m: None)
        mcap = res.run_dir / "run.mcap"
        if not res.ok or not mcap.is_file():
            raise SwingloopError(f"the {scenario} run for the picture did not complete "
                                 f"(exit {res.exit_code}; {res.run_dir})")
        rrd = Path(d) / "run.rrd"
        convert_to_rerun(mcap, str(rrd))
        out.mkdir(parents=True, exist_ok=True)
        return screenshot(rrd, out / "viewer.png")


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(prog="python -m swingloop.figures",
                                 description=__doc__.split("\n\n")[0])
    ap.add_argument("--out", type=Path, default=ROOT / "docs" / "figures",
                    help="the folder the picture goes in (default: docs/figures)")
    ap.add_argument("--scenario", default=DEMO_SCENARIO,
                    help=f"the run to show (default: {DEMO_SCENARIO}, the demo's)")
    a = ap.parse_args(argv)
    print(f"wrote {viewer_png(a.out, a.scenario)}")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
