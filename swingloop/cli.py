"""The ``swingloop`` command line: a thin shell over the studies and runners.

Exit codes: 0 success; 1 the run failed (a node died, a check failed); 2 bad usage, bad
scenario or bad parameter (the message names the key and value); 130 interrupted (Ctrl-C).
"""

from __future__ import annotations

import argparse
import json
import math
import sys
import time
from collections.abc import Sequence
from pathlib import Path
from typing import Any

import numpy as np

from bus.cli import EXIT_FAIL, EXIT_INTERRUPTED, EXIT_OK, EXIT_USAGE
from bus.devices import NAMES as DEVICE_NAMES
from bus.errors import ParameterError, SwingloopError
from bus.scenario import Scenario, apply_sets

EPILOG = """\
Scenarios: a path to a TOML file, or the name of a bundled one (see `swingloop scenarios`).
Override any parameter with --set SECTION.KEY=VALUE (repeatable), e.g. --set network.P0=0.6.

Exit codes: 0 ok; 1 run failed; 2 bad usage/scenario/parameter; 130 interrupted.
"""


def load(args: argparse.Namespace) -> Scenario:
    """The scenario named on the command line, with --set overrides and the loop flags
    applied, and its laws checked (each loads, drives its device, accepts its table)."""
    from controller_node.law import check_scenario
    from swingloop.scenario import resolve

    scn = apply_sets(resolve(getattr(args, "scenario", None)), getattr(args, "set", None))
    overrides = {key: getattr(args, flag) for flag, key in CONTROL_FLAGS.items()
                 if getattr(args, flag, None) is not None}
    for dev, law in getattr(args, "law", None) or []:
        overrides[f"control__{dev}"] = law
    scn = scn.replace(**overrides) if overrides else scn
    check_scenario(scn)
    return scn


CONTROL_FLAGS = {"controller": "control__devices", "estimator": "control__estimator",
                 "delay": "link__delay", "jitter": "link__jitter",
                 "jitter_dist": "link__jitter_dist", "drop": "link__drop", "seed": "link__seed"}


def _law_arg(text: str) -> tuple[str, str]:
    dev, sep, law = text.partition("=")
    if not sep or dev not in DEVICE_NAMES or not law:
        raise argparse.ArgumentTypeError(f"{text!r}: expected DEVICE=LAW with DEVICE one of "
                                         f"{', '.join(DEVICE_NAMES)}")
    return dev, law


def _add_control(p: argparse.ArgumentParser) -> None:
    g = p.add_argument_group("closed loop (defaults: the scenario's [control] and [link])")
    g.add_argument("--controller", choices=("none", *DEVICE_NAMES, "both", "all"),
                   help="devices in the loop (control.devices; a list: --set "
                        "control.devices=\"smes,sssc\")")
    g.add_argument("--law", action="append", type=_law_arg, metavar="DEVICE=LAW",
                   help="the law driving DEVICE: a registered name (`swingloop laws`) or "
                        "package.module:Class (repeatable)")
    g.add_argument("--estimator", choices=("ideal", "paper", "phasor"),
                   help="delta/omega reconstruction from the bus-M frame (ideal = plant truth)")
    g.add_argument("--delay", type=float, metavar="S", help="loop delay in s")
    g.add_argument("--jitter", type=float, metavar="S", help="jitter scale in s")
    g.add_argument("--jitter-dist", choices=("uniform", "normal", "exponential"),
                   help="jitter distribution")
    g.add_argument("--drop", type=float, metavar="P", help="command loss probability")
    g.add_argument("--seed", type=int, help="link random seed")


def _progress(total: int, desc: str, enabled: bool):
    from tqdm import tqdm

    return tqdm(total=total, desc=desc, unit="run", disable=not enabled, file=sys.stderr,
                dynamic_ncols=True)


def _add_scenario(p: argparse.ArgumentParser) -> None:
    p.add_argument("scenario", nargs="?", default=None,
                   help="scenario TOML path or bundled name (default: uncontrolled)")
    p.add_argument("--set", action="append", metavar="SECTION.KEY=VALUE",
                   help="override one parameter (repeatable)")


def cmd_simulate(args: argparse.Namespace) -> int:
    from swingloop.runs import simulate_to_csv

    scn = load(args)
    res = simulate_to_csv(scn, clear=args.clear, duration=args.duration, csv=args.csv,
                          plot=args.plot)
    if args.csv != "-":
        print(res.summary())
    return EXIT_OK if res.result.status != "non_finite" else EXIT_FAIL


def cmd_cct(args: argparse.Namespace) -> int:
    from swingloop.studies import CCT_DEFINITION, find_cct

    scn = load(args)
    t0 = time.perf_counter()
    r = find_cct(scn, window=args.window, tol=args.tol)
    wall = time.perf_counter() - t0
    c, lk = scn.control, scn.link
    if args.json:
        print(json.dumps({**r.to_dict(), "scenario": scn.name, "controller": c.devices,
                          "estimator": c.estimator, "delay_s": lk.delay, "jitter_s": lk.jitter,
                          "drop": lk.drop, "seed": lk.seed, "wall_s": wall}))
    else:
        bound = "" if r.bounded else f" (stable even at t_max = {r.cct_s} s: CCT is larger)"
        ctl = "no control" if not c.device_list else (
            f"controller {c.devices}, estimator {c.estimator}, delay {lk.delay * 1e3:g} ms")
        print(f"CCT = {r.cct_s:.4f} s{bound}  [scenario {scn.name}, {ctl}, P0 = {r.p0} pu, "
              f"window {r.window_s} s, step {r.step_s * 1e3:g} ms, resolution "
              f"{r.tol_s * 1e3:g} ms, {r.evaluations} runs, {wall:.2f} s]")
        print(f"definition: {CCT_DEFINITION}")
    return EXIT_OK


def _controllers(text: str) -> tuple[str, ...]:
    from swingloop.studies import CONTROLLERS

    names = tuple(x.strip() for x in text.split(",") if x.strip())
    for n in names:
        if n not in CONTROLLERS:
            raise ParameterError(f"--controllers: unknown controller {n!r} "
                                 f"(known: {', '.join(CONTROLLERS)})")
    return names


def cmd_loadability(args: argparse.Namespace) -> int:
    from swingloop.studies import loadability

    scn = load(args)
    ctrls = _controllers(args.controllers)
    with _progress(0, "CCT vs P0", not args.no_progress) as bar:
        res = loadability(scn, controllers=ctrls, jobs=args.jobs, progress=bar)
    if args.plot:
        from swingloop.plots import xy_curves

        xy_curves(Path(args.plot), [(c, v.p0, v.cct_s) for c, v in res.curves.items()],
                  title="CCT versus pre-fault transfer", xlabel="P0 (pu)",
                  ylabel="CCT (s)", hline=res.cct_target_s)
    if args.json:
        print(json.dumps(res.to_dict()))
        return EXIT_OK
    for c, v in res.curves.items():
        print(f"{c}:  " + "  ".join(f"{p:.3f}:{t:.4f}" for p, t in zip(v.p0, v.cct_s,
                                                                      strict=True)))
    print(f"largest P0 with CCT >= {res.cct_target_s} s:")
    imp = res.improvement_pct
    for c, v in res.curves.items():
        extra = f"  ({imp[c]:+.1f} % vs none)" if c in imp else ""
        print(f"  {c:5s} {v.max_p0:.4f} pu{extra}")
    return EXIT_OK


def _floats(text: str) -> list[float]:
    """'0:0.2:0.02' (start:stop:step, stop included) or '0,0.01,0.028'."""
    try:
        if ":" in text:
            a, b, c = (float(x) for x in text.split(":"))
            return [float(v) for v in np.arange(a, b + 0.5 * c, c)]
        return [float(x) for x in text.split(",")]
    except ValueError:
        raise ParameterError(f"--delays {text!r}: expected START:STOP:STEP or a,b,c") from None


def cmd_delay_sweep(args: argparse.Namespace) -> int:
    from swingloop.delay import delay_sweep

    scn = load(args)
    ctrls = tuple(c for c in _controllers(args.controllers) if c != "none")
    delays = _floats(args.delays)
    if any(not math.isfinite(d) or d < 0 for d in delays):
        raise ParameterError(f"--delays {args.delays!r}: delays must be finite and >= 0")
    with _progress(0, "delay sweep", not args.no_progress) as bar:
        res = delay_sweep(scn, controllers=ctrls, delays=delays, jobs=args.jobs, progress=bar)
    if args.plot:
        from swingloop.plots import xy_curves

        xy_curves(Path(args.plot), [(c, np.array(v.delays_s) * 1e3, v.cct_s)
                                    for c, v in res.curves.items()],
                  title="CCT versus loop delay", xlabel="loop delay (ms)", ylabel="CCT (s)")
    if args.json:
        print(json.dumps(res.to_dict()))
        return EXIT_OK
    for c, v in res.curves.items():
        print(f"{c}: CCT (s) at delay (ms): " + "  ".join(
            f"{d * 1e3:g}:{t:.4f}" for d, t in zip(v.delays_s, v.cct_s, strict=True)))
        lim = (f">= {v.max_delay_s * 1e3:g} ms (every delay swept survives)" if v.all_survive
               else f"{v.max_delay_s * 1e3:g} ms")
        print(f"  largest delay surviving a fault cleared at {v.clear_ref_s} s: {lim}")
    return EXIT_OK


def cmd_reproduce(args: argparse.Namespace) -> int:
    from swingloop.reproduce import reproduce

    scn = load(args)
    with _progress(0, "reproduce", not args.no_progress) as bar:
        path, res = reproduce(scn, Path(args.out), jobs=args.jobs, progress=bar)
    c = res.cct
    print(f"wrote {path} and its figures in {res.wall_s:.0f} s of studies")
    print(f"  CCT: uncontrolled {c['none'].cct_s:.4f} s, SMES {c['smes'].cct_s:.4f} s, "
          f"SSSC {c['sssc'].cct_s:.4f} s (paper 0.294 / 0.373 / 0.330)")
    return EXIT_OK


def cmd_launch(args: argparse.Namespace) -> int:
    from swingloop.launch import format_summary, launch

    scn = load(args)
    if not (args.speed > 0):
        raise ParameterError(f"--speed {args.speed!r} must be > 0")
    res = launch(scn, clock=args.clock, speed=args.speed, csv=args.csv,
                 runs_dir=Path(args.runs_dir), run_id=args.run_id, port=args.port,
                 router_config=args.zenoh_router_config,
                 client_config=args.zenoh_client_config, duration=args.duration,
                 keep_going=args.keep_going, record=not args.no_record, view=args.view)
    print(format_summary(res))
    return res.exit_code


def cmd_record(args: argparse.Namespace) -> int:
    from recordings.__main__ import run_record

    return run_record(args)


def cmd_recover(args: argparse.Namespace) -> int:
    from recordings.mcapio import recover

    src = Path(args.file)
    if not src.exists():
        raise ParameterError(f"no such file: {src}")
    dst = Path(args.output) if args.output else src.with_name(src.stem + ".recovered.mcap")
    r = recover(src, dst)
    span = (r.last_log_ns - r.first_log_ns) / 1e9 if r.first_log_ns is not None else 0.0
    print(f"recovered {r.messages} messages on {r.channels} channels ({span:.3f} s of log "
          f"time, {r.metadata} metadata records) into {dst}"
          + ("; the input was cut inside a record (killed writer): everything before the cut "
             "is kept" if r.truncated else "; the input was complete"))
    return EXIT_OK


def cmd_replay(args: argparse.Namespace) -> int:
    from recordings.replay import recorded_scenario, rerun_controller, to_bus

    path = Path(args.file)
    if not path.exists():
        raise ParameterError(f"no such recording: {path}")
    if args.rerun_controller:
        r = rerun_controller(path, args.rerun_controller)
        if args.json:
            print(json.dumps(r))
        else:
            print(f"{r['device']} re-run on {r['measurements']} recorded measurements of run "
                  f"{r['run']}: {r['identical']} of {r['compared']} commands identical, "
                  f"{r['different']} different (max |difference| {r['max_abs_difference']:g}); "
                  f"{r['unanswered_in_recording']} measurements without a recorded answer")
        return EXIT_OK if r["compared"] > 0 else EXIT_FAIL
    if args.to_rerun:
        return _convert(path, args.to_rerun)
    from bus.keys import new_run_id
    from bus.session import config, free_port, open_session

    if not args.speed > 0:
        raise ParameterError(f"--speed {args.speed!r} must be > 0")
    scn, old = recorded_scenario(path)
    port = args.port or free_port()
    run_id = args.run_id or new_run_id()
    print(f"replaying run {old} as run {run_id} on tcp/127.0.0.1:{port} at x{args.speed:g}",
          file=sys.stderr, flush=True)
    with open_session(config("router", port=port, file=args.zenoh_config)) as s:
        r = to_bus(path, s, run_id, speed=args.speed)
    if args.json:
        print(json.dumps(r))
    else:
        pe = r["pacing_error_ms"]
        print(f"replayed {r['messages']} messages ({r['skipped_rejected']} rejected payloads "
              f"not replayed); pacing error p50 {pe.get('p50', 0):.3f} ms, p90 "
              f"{pe.get('p90', 0):.3f} ms, max {pe.get('max', 0):.1f} ms")
    return EXIT_OK


def _convert(path: Path, out: str) -> int:
    from recordings.mcapio import iter_raw
    from recordings.replay import recorded_scenario
    from recordings.viewer import convert, open_recording

    scn, run = recorded_scenario(path)
    t0 = time.perf_counter()
    rec = open_recording(run, save=out)
    r = convert(iter_raw(path), rec, omega_s=scn.machine.omega_s)
    rec.flush()
    wall = time.perf_counter() - t0
    print(f"{out}: {r['rows']} rows from {r['messages']} messages in {wall:.2f} s")
    return EXIT_OK


def cmd_view(args: argparse.Namespace) -> int:
    from bus.cli import install_signal_handlers
    from recordings.viewer import convert, live, open_recording, start_viewer

    install_signal_handlers()  # SIGTERM runs the finally below: the viewer is stopped too
    modes = sum(bool(x) for x in (args.save, args.spawn, args.serve_web))
    if modes != 1:
        raise ParameterError("choose one of --save FILE.rrd, --spawn, --serve-web")
    if bool(args.file) == bool(args.live):
        raise ParameterError("give a recording (RUN.mcap) or --live RUN-ID, not both")
    if args.save and not args.live:
        return _convert(Path(args.file), args.save)
    proc = url = None
    if not args.save:
        proc, url, page = start_viewer(web=args.serve_web)
        print(f"viewer: logging to {url}" + (f"; open {page}" if page else ""), flush=True)
    try:
        rec = open_recording(args.live, save=args.save, connect=url)
        omega_s = 2 * math.pi * 50.0
        if args.scenario:
            from bus.scenario import load_scenario

            omega_s = load_scenario(args.scenario).machine.omega_s
        elif args.file:
            from recordings.replay import recorded_scenario

            omega_s = recorded_scenario(args.file)[0].machine.omega_s
        if args.live:
            import threading

            from bus.session import config, open_session

            with open_session(config("client", port=args.port, file=args.zenoh_config),
                              retry_for=args.connect_timeout) as s:
                r = live(s, args.live, rec, stop=threading.Event(), omega_s=omega_s)
        else:
            from recordings.mcapio import iter_raw

            r = convert(iter_raw(args.file), rec, omega_s=omega_s)
        rec.flush()
        print(f"viewer: {r['messages']} messages logged")
        if args.summary:
            from bus.cli import write_summary

            write_summary(args.summary, {"node": "viewer", **r})
        if proc is not None and args.detach:
            print(f"viewer left running (pid {proc.pid}); close its window to end it",
                  flush=True)
            proc = None
        elif proc is not None:
            print("viewer running; Ctrl-C to close it", flush=True)
            proc.wait()
    finally:
        if proc is not None and proc.poll() is None:
            import os
            import signal

            os.killpg(proc.pid, signal.SIGTERM)
    return EXIT_OK


def cmd_modes(args: argparse.Namespace) -> int:
    from plant_node.linear import electromechanical_mode, modes

    scn = load(args)
    em = electromechanical_mode(scn)
    for m in modes(scn):
        tag = "  <- electromechanical" if m.eigenvalue == em.eigenvalue else ""
        print(f"lambda = {m.eigenvalue.real:+.4f} {m.eigenvalue.imag:+.4f}j  "
              f"f = {m.freq_hz:.4f} Hz  zeta = {m.damping_ratio:.4f}{tag}")
    return EXIT_OK


def cmd_params(args: argparse.Namespace) -> int:
    from bus.params import markdown_table
    from bus.scenario import group_types

    print(markdown_table(list(group_types().values())))
    return EXIT_OK


def cmd_scenarios(args: argparse.Namespace) -> int:
    from swingloop.scenario import SCENARIO_DIR, available, resolve

    for name in available():
        print(f"{name:20s} {resolve(name).description}")
    print(f"(in {SCENARIO_DIR})")
    return EXIT_OK


def cmd_demo(args: argparse.Namespace) -> int:
    from swingloop.runs import demo

    return demo(Path(args.out))


def build_parser() -> argparse.ArgumentParser:
    p = argparse.ArgumentParser(
        prog="swingloop", epilog=EPILOG, formatter_class=argparse.RawDescriptionHelpFormatter,
        description="Controller-in-the-loop emulator for transient stability: a generator, a "
                    "long line, fuzzy SMES and SSSC controllers at an intermediate bus.")
    sub = p.add_subparsers(dest="command", required=True, metavar="COMMAND")

    def add(name: str, func: Any, help_: str) -> argparse.ArgumentParser:
        sp = sub.add_parser(name, help=help_, description=help_, epilog=EPILOG,
                            formatter_class=argparse.RawDescriptionHelpFormatter)
        sp.set_defaults(func=func)
        return sp

    sp = add("demo", cmd_demo, "the README's main job: run the paper's case, print the "
             "results, write the figures")
    sp.add_argument("--out", default="runs/demo", help="output folder (default runs/demo)")

    sp = add("simulate", cmd_simulate, "one trajectory from the pre-fault equilibrium; "
             "writes a CSV of states, bus-M measurements and device commands")
    _add_scenario(sp)
    sp.add_argument("--clear", type=float, help="fault duration in s (default: scenario)")
    sp.add_argument("--duration", type=float, help="simulated seconds (default: scenario)")
    sp.add_argument("--csv", help="CSV output file ('-' for stdout)")
    sp.add_argument("--plot", help="write the swing curve to this PNG")
    _add_control(sp)

    sp = add("cct", cmd_cct, "critical clearing time by bisection on the fault duration")
    _add_scenario(sp)
    sp.add_argument("--json", action="store_true", help="print one JSON object")
    sp.add_argument("--window", type=float, help="seconds after the fault (default 5)")
    sp.add_argument("--tol", type=float, help="resolution in s (default 1e-4)")
    _add_control(sp)

    sp = add("loadability", cmd_loadability, "CCT versus pre-fault transfer P0 and the "
             "largest P0 whose CCT reaches the target (0.2 s)")
    _add_scenario(sp)
    sp.add_argument("--json", action="store_true", help="print one JSON object")
    sp.add_argument("--plot", help="write CCT versus P0 to this PNG")
    sp.add_argument("--controllers", default="none,smes,sssc",
                    help="comma-separated controllers to compare (default none,smes,sssc)")
    sp.add_argument("--jobs", type=int, help="worker processes (default: one per core)")
    sp.add_argument("--no-progress", action="store_true", help="no progress bar")
    _add_control(sp)

    sp = add("delay-sweep", cmd_delay_sweep, "CCT versus loop delay for each controller, and "
             "the largest delay that survives the paper's controlled CCT (0.373 s SMES, "
             "0.330 s SSSC)")
    _add_scenario(sp)
    sp.add_argument("--controllers", default="smes,sssc", help="default smes,sssc")
    sp.add_argument("--delays", default="0:0.2:0.02", help="START:STOP:STEP in s, or a,b,c "
                    "(default 0:0.2:0.02)")
    sp.add_argument("--json", action="store_true", help="print one JSON object")
    sp.add_argument("--plot", help="write CCT versus delay to this PNG")
    sp.add_argument("--jobs", type=int, help="worker processes (default: one per core)")
    sp.add_argument("--no-progress", action="store_true", help="no progress bar")
    _add_control(sp)

    sp = add("reproduce", cmd_reproduce, "regenerate every result of the paper into "
             "docs/REPRODUCTION.md with PNG figures (Figs 9a-c, 10, 13, 14 analogues)")
    _add_scenario(sp)
    sp.add_argument("--out", default="docs", help="output folder (default docs)")
    sp.add_argument("--jobs", type=int, help="worker processes (default: one per core)")
    sp.add_argument("--no-progress", action="store_true", help="no progress bar")

    sp = add("launch", cmd_launch, "run plant and controllers as separate processes over "
             "Zenoh on loopback, supervise them, print a summary")
    p_scn = sp.add_argument("scenario", help="scenario TOML path or bundled name")
    del p_scn
    sp.add_argument("--set", action="append", metavar="SECTION.KEY=VALUE",
                    help="override one parameter (repeatable)")
    sp.add_argument("--clock", choices=("lockstep", "realtime"), default="realtime",
                    help="lockstep: deterministic, equals `simulate` bit for bit; realtime: "
                         "wall-clock deadlines (default)")
    sp.add_argument("--speed", type=float, default=1.0,
                    help="realtime: simulated seconds per wall second (default 1)")
    sp.add_argument("--duration", type=float, help="simulated seconds (default: scenario)")
    sp.add_argument("--csv", help="the plant's trajectory in the `simulate` CSV format")
    sp.add_argument("--runs-dir", default="runs", help="parent of the run folder (default runs)")
    sp.add_argument("--run-id", help="run namespace (default: a new id)")
    sp.add_argument("--port", type=int, help="router port on 127.0.0.1 (default: a free one)")
    sp.add_argument("--zenoh-router-config", metavar="FILE",
                    help="full Zenoh config for the plant (the router), e.g. TLS")
    sp.add_argument("--zenoh-client-config", metavar="FILE",
                    help="full Zenoh config for the controllers (clients)")
    sp.add_argument("--view", choices=("spawn", "web", "save"),
                    help="also show the run live in Rerun: the native viewer, the web viewer "
                         "(127.0.0.1), or save RUN_FOLDER/run.rrd")
    sp.add_argument("--no-record", action="store_true",
                    help="do not start the recorder (default: RUN_FOLDER/run.mcap)")
    sp.add_argument("--keep-going", action="store_true",
                    help="a dead controller does not stop the run: the plant's watchdog "
                         "holds its device at zero")
    _add_control(sp)

    sp = add("record", cmd_record, "record every key of a run namespace into one MCAP file "
             "(stops when the plant ends the run, or on Ctrl-C)")
    from recordings.__main__ import add_record_args

    add_record_args(sp)

    sp = add("recover", cmd_recover, "rewrite every complete record of a cut MCAP file (a "
             "killed recorder) into a valid file")
    sp.add_argument("file", help="the MCAP file to recover")
    sp.add_argument("-o", "--output", help="output file (default FILE.recovered.mcap)")

    sp = add("replay", cmd_replay, "republish a recording on a fresh run namespace at the "
             "recorded pace, convert it for Rerun, or re-run a controller on its frames")
    sp.add_argument("file", help="the run's MCAP file")
    sp.add_argument("--speed", type=float, default=1.0, help="pace factor (default 1)")
    sp.add_argument("--port", type=int, help="router port on 127.0.0.1 (default: a free one)")
    sp.add_argument("--run-id", help="the fresh run namespace (default: a new id)")
    sp.add_argument("--zenoh-config", metavar="FILE", help="full Zenoh config (router)")
    sp.add_argument("--to-rerun", metavar="FILE.rrd", help="convert to a Rerun file instead")
    sp.add_argument("--rerun-controller", choices=("smes", "sssc"),
                    help="feed the recorded measurements to a fresh controller and diff its "
                         "commands against the recorded ones")
    sp.add_argument("--json", action="store_true", help="print one JSON object")

    sp = add("view", cmd_view, "show a recording or a live run in Rerun (viewer bound to "
             "127.0.0.1, analytics off)")
    sp.add_argument("file", nargs="?", help="a run's MCAP file")
    sp.add_argument("--live", metavar="RUN_ID", help="subscribe to a live run instead")
    sp.add_argument("--save", metavar="FILE.rrd", help="write a Rerun file")
    sp.add_argument("--spawn", action="store_true", help="start the native viewer")
    sp.add_argument("--serve-web", action="store_true", help="serve the web viewer")
    sp.add_argument("--port", type=int, default=7447, help="--live: the plant's port")
    sp.add_argument("--zenoh-config", metavar="FILE", help="--live: full Zenoh config")
    sp.add_argument("--connect-timeout", type=float, default=10.0, help="--live: seconds")
    sp.add_argument("--scenario", help="--live: the run's scenario TOML (nominal frequency)")
    sp.add_argument("--detach", action="store_true",
                    help="with --spawn/--serve-web: leave the viewer running at the end")
    sp.add_argument("--summary", help="write a summary JSON here")

    sp = add("modes", cmd_modes, "eigenvalues of the linearised pre-fault system")
    _add_scenario(sp)

    add("params", cmd_params, "every parameter with unit, range, status and meaning")
    add("scenarios", cmd_scenarios, "list the bundled scenarios")
    return p


def main(argv: Sequence[str] | None = None) -> int:
    parser = build_parser()
    args = parser.parse_args(argv)
    for name in ("clear", "duration", "window", "tol", "delay", "jitter"):
        v = getattr(args, name, None)
        if v is not None and (not math.isfinite(v) or v < 0):
            print(f"swingloop: error: --{name} = {v!r} must be a finite number >= 0",
                  file=sys.stderr)
            return EXIT_USAGE
    try:
        return int(args.func(args))
    except ParameterError as e:
        print(f"swingloop: error: {e}", file=sys.stderr)
        return EXIT_USAGE
    except SwingloopError as e:
        print(f"swingloop: error: {e}", file=sys.stderr)
        return EXIT_FAIL
    except KeyboardInterrupt:
        print("swingloop: interrupted", file=sys.stderr)
        return EXIT_INTERRUPTED
    except BrokenPipeError:
        return EXIT_OK


if __name__ == "__main__":
    sys.exit(main())
