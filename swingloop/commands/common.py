"""What the command modules share: loading the scenario, the loop flags, progress bars."""



from __future__ import annotations

import argparse
import contextlib
import sys
from collections.abc import Iterator
from pathlib import Path
from typing import Any

from plant_node.model import numerics_warnings
from swingloop.bus.channel import JITTER_DISTS
from swingloop.bus.cli import check_interrupted
from swingloop.bus.devices import NAMES as DEVICE_NAMES
from swingloop.bus.errors import ParameterError
from swingloop.bus.rt import RT_SETTINGS
from swingloop.bus.scenario import Scenario, apply_sets, fmu_path, reporting_rates

EPILOG = """\
Scenarios: a path to a TOML file, or the name of a bundled one (see `swingloop scenarios`).
Override any parameter with --set SECTION.KEY=VALUE (repeatable), e.g. --set network.P0=0.6.

Exit codes: 0 ok; 1 run failed; 2 bad usage/scenario/parameter; 130 interrupted.
"""



CONTROL_FLAGS = {"controller": "control__devices", "estimator": "control__estimator",
                 "delay": "link__delay", "jitter": "link__jitter",
                 "jitter_dist": "link__jitter_dist", "drop": "link__drop", "seed": "link__seed",
                 "uplink_delay": "uplink__delay"}


def with_rate(scn: Scenario, fps: float) -> Scenario:
    """The scenario reporting ``fps`` frames/s: a C37.118 rate for its system frequency
    (``machine.f_nominal``); other periods through --set sim.control_period."""
    rates = reporting_rates(scn.machine.f_nominal)
    if fps not in rates:
        raise ParameterError(f"--rate {fps:g}: not a C37.118 reporting rate for "
                             f"{scn.machine.f_nominal:g} Hz (one of {', '.join(map(str, rates))}; "
                             "any other period: --set sim.control_period=S)")
    return scn.replace(sim__control_period=1.0 / fps)



def settled(scn: Scenario) -> Scenario:
    """The scenario with its controllers' equivalent fitted if it asks for it
    (``[plant.facts] equivalent = "fit"``), the fit said on stderr."""
    from swingloop.equivalent import settle

    scn, f = settle(scn)
    if f is not None:
        print(f"swingloop: the controllers' equivalent at bus {scn.plant_table('facts')['bus']}"
              f" fitted along the uncontrolled fault: {f.summary()}", file=sys.stderr)
    return scn


def load(args: argparse.Namespace, *, skip_laws: tuple[str, ...] = ()) -> Scenario:
    """The scenario named on the command line, with --set overrides and the loop flags
    applied, and its laws checked (each loads, drives its device, accepts its table)."""
    from controller_node.law import check_scenario
    from swingloop.scenario import resolve

    scn = resolve(getattr(args, "scenario", None))
    if getattr(args, "rt", False):
        scn = scn.replace(**RT_SETTINGS)
    scn = apply_sets(scn, getattr(args, "set", None))
    overrides = {key: getattr(args, flag) for flag, key in CONTROL_FLAGS.items()
                 if getattr(args, flag, None) is not None}
    for dev, law in getattr(args, "law", None) or []:
        overrides[f"control__{dev}"] = fmu_path(law, Path.cwd())  # fmu:PATH from here
    scn = scn.replace(**overrides) if overrides else scn
    if getattr(args, "rate", None) is not None:
        scn = with_rate(scn, args.rate)
    scn = settled(scn)
    check_scenario(scn, skip=skip_laws)
    for w in numerics_warnings(scn):
        print(f"swingloop: warning: {w}", file=sys.stderr)
    return scn



def add_rt(p: argparse.ArgumentParser) -> None:
    p.add_argument("--rt", action="store_true",
                   help="realtime settings for every node: SCHED_FIFO (plant 80, controllers "
                        "70; recorder and viewer stay in the normal class), locked memory, "
                        "the garbage collector frozen after set-up, no spinning (bus.sched, "
                        "bus.priority_*, bus.cpus_*, bus.mlock, bus.gc, bus.spin set each; "
                        "needs root or CAP_SYS_NICE, else each node says what it was refused "
                        "and runs on; see `swingloop doctor`)")


def add_study(p: argparse.ArgumentParser) -> None:
    """--jobs, --no-progress and --scheduler: where a study's tasks run, and its bar."""
    p.add_argument("--jobs", type=int, help="worker processes (default: one per core)")
    p.add_argument("--no-progress", action="store_true", help="no progress bar")
    add_cluster(p)


def add_cluster(p: argparse.ArgumentParser) -> None:
    p.add_argument("--scheduler", metavar="tcp://HOST:PORT",
                   help="run the study's tasks on this Dask scheduler's workers (default: "
                        "$DASK_SCHEDULER_ADDRESS, else every core of this machine; needs "
                        "swingloop[cluster] here and on the workers)")


MCAP_MAGIC = b"\x89MCAP0\r\n"  # how an MCAP file begins, and how a finished one ends


def recording(text: str, *, finished: bool = True) -> Path:
    """The MCAP file ``text`` names, checked before any reader sees it: it exists, it is an
    MCAP file, and (``finished``) it was closed, so a bad file is a usage error naming it
    (exit 2), never a reader's traceback; a cut one points to `swingloop recover`."""
    path = Path(text)
    if not path.is_file():
        raise ParameterError(f"no such recording: {path}")
    size = path.stat().st_size
    with open(path, "rb") as f:
        head = f.read(len(MCAP_MAGIC))
        f.seek(max(0, size - len(MCAP_MAGIC)))
        tail = f.read(len(MCAP_MAGIC))
    if head != MCAP_MAGIC:
        raise ParameterError(f"{path}: not an MCAP recording (it does not begin with the MCAP "
                             "magic bytes)")
    if finished and (size < 2 * len(MCAP_MAGIC) or tail != MCAP_MAGIC):
        raise ParameterError(f"{path}: the recording was cut (it does not end with the MCAP "
                             "footer: a recorder killed mid-run?); `swingloop recover "
                             f"{path}` rewrites its complete records into a valid file")
    return path


def law_arg(text: str) -> tuple[str, str]:
    dev, sep, law = text.partition("=")
    if not sep or dev not in DEVICE_NAMES or not law:
        raise argparse.ArgumentTypeError(f"{text!r}: expected DEVICE=LAW with DEVICE one of "
                                         f"{', '.join(DEVICE_NAMES)}")
    return dev, law



def add_control(p: argparse.ArgumentParser) -> None:
    g = p.add_argument_group("closed loop (defaults: the scenario's [control] and [link])")
    g.add_argument("--controller", choices=("none", *DEVICE_NAMES, "both", "all"),
                   help="devices in the loop (control.devices): none, one device, or "
                        "every device (both and all are the same: every one the plant has); "
                        "a list: --set control.devices=\"smes,sssc\"")
    g.add_argument("--law", action="append", type=law_arg, metavar="DEVICE=LAW",
                   help="the law driving DEVICE: a registered name (`swingloop laws`) or "
                        "package.module:Class (repeatable)")
    g.add_argument("--estimator", choices=("ideal", "paper", "phasor"),
                   help="delta/omega reconstruction from the bus-M frame (ideal = plant truth)")
    g.add_argument("--delay", type=float, metavar="S",
                   help="command delay in s, controller to plant (link.delay)")
    g.add_argument("--jitter", type=float, metavar="S", help="command jitter scale in s")
    g.add_argument("--jitter-dist", choices=JITTER_DISTS, help="command jitter distribution")
    g.add_argument("--drop", type=float, metavar="P", help="command loss probability")
    g.add_argument("--seed", type=int, help="link random seed")
    g.add_argument("--uplink-delay", type=float, metavar="S",
                   help="measurement delay in s, plant to controller (uplink.delay; the "
                        "rest of both channels, bursty loss, traces, outages: --set "
                        "link.KEY / uplink.KEY / link.DEVICE.KEY, see docs/CHANNEL.md)")
    g.add_argument("--rate", type=float, metavar="FPS",
                   help="PMU reporting rate in frames/s (a C37.118 rate for machine.f_nominal: "
                        "10, 25, 50 or 100 at 50 Hz); sets sim.control_period = 1/FPS")



@contextlib.contextmanager
def progress(total: int, desc: str, enabled: bool) -> Iterator[Any]:
    """A progress bar over a long study; leaving it is a safe point: a Ctrl-C that arrived
    during the work and was swallowed somewhere (a library catching BaseException, a
    thread) is raised here, before the command writes or prints any result."""
    from tqdm import tqdm

    # on a terminal only: redirected to a file or a CI log, a bar is only noise
    with tqdm(total=total, desc=desc, unit="run", file=sys.stderr,
              disable=not (enabled and sys.stderr.isatty()),
              dynamic_ncols=True) as bar:
        yield bar
    check_interrupted()



def add_scenario(p: argparse.ArgumentParser, default: str | None = None) -> None:
    p.add_argument("scenario", nargs="?", default=default,
                   help=f"scenario TOML path or bundled name (default: "
                        f"{default or 'uncontrolled'})")
    p.add_argument("--set", action="append", metavar="SECTION.KEY=VALUE",
                   help="override one parameter (repeatable)")



def controllers_arg(text: str) -> tuple[str, ...]:
    from swingloop.studies import CONTROLLERS

    names = tuple(x.strip() for x in text.split(",") if x.strip())
    for n in names:
        if n not in CONTROLLERS:
            raise ParameterError(f"--controllers: unknown controller {n!r} "
                                 f"(known: {', '.join(CONTROLLERS)})")
    return names


