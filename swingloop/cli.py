"""The ``swingloop`` command line: a thin shell over the studies and runners.

One module per command under ``swingloop.commands`` (``NAME``, ``HELP``,
``add_arguments(parser)``, ``run(args) -> exit code``); this module builds the parser from
them and maps errors to exit codes: 0 success; 1 the run failed (a node died, a check
failed, a numerical failure); 2 bad usage, bad scenario, bad parameter or unknown law (the
message names the key and value); 130 interrupted (Ctrl-C).
"""

from __future__ import annotations

import argparse
import math
import os
import sys
from collections.abc import Sequence
from importlib import metadata

from swingloop.bus.cli import (
    EXIT_FAIL,
    EXIT_INTERRUPTED,
    EXIT_OK,
    EXIT_USAGE,
    check_interrupted,
    install_signal_handlers,
    interrupted,
)
from swingloop.bus.errors import CaseError, ParameterError, SwingloopError
from swingloop.commands import (
    case,
    cct,
    channel,
    check_controller,
    delay_sweep,
    demo,
    doctor,
    equivalent,
    fidelity,
    fmu_info,
    launch,
    laws,
    loadability,
    margin,
    modes,
    montecarlo,
    params,
    prepare,
    record,
    recover,
    replay,
    reproduce,
    scenarios,
    schema,
    simulate,
    twoarea_results,
    validate,
    view,
)
from swingloop.commands.common import EPILOG
from swingloop.tasks import SCHEDULER_ENV


def version() -> str:
    try:
        return metadata.version("swingloop")
    except metadata.PackageNotFoundError:
        return "unknown (not installed)"


COMMANDS = (demo, simulate, cct, loadability, delay_sweep, margin, montecarlo, reproduce,
            twoarea_results,
            launch, check_controller, record, recover, replay, view, modes, params, scenarios,
            laws, schema, validate, channel, doctor, fidelity, prepare, case, equivalent,
            fmu_info)


# commands that never run a kernel (no notice about compiling)
NO_KERNELS = {"scenarios", "laws", "schema", "params", "validate", "record", "recover", "view",
              "prepare", "doctor", "case", "fmu-info"}


def cold_notice(command: str) -> None:
    """One line on stderr when kernels are compiled now: at the start when this source's
    compile cache is still empty, else at the first kernel the cache does not hold (another
    plant, another law), naming it. Later commands load them; `swingloop prepare` does
    them all ahead."""
    from swingloop.bus.jit import on_first_compile
    from swingloop.prepare import is_warm

    if command in NO_KERNELS:
        return
    if not is_warm():
        print("swingloop: compiling the numerical kernels once (a minute or two here; later "
              "commands load them; `swingloop prepare` does it ahead)", file=sys.stderr)
        return
    on_first_compile(lambda name: print(
        f"swingloop: compiling kernels the cache does not hold yet (first: {name}; seconds to "
        "a minute, once; later commands load them; `swingloop prepare` does them all ahead)",
        file=sys.stderr, flush=True))


def build_parser() -> argparse.ArgumentParser:
    p = argparse.ArgumentParser(
        prog="swingloop", epilog=EPILOG, formatter_class=argparse.RawDescriptionHelpFormatter,
        description="Controller-in-the-loop emulator for transient stability: a generator, a "
                    "long line, FACTS devices (SMES, SSSC) at an intermediate bus, your "
                    "controllers in the loop over Zenoh.")
    p.add_argument("--version", action="version", version=f"swingloop {version()}")
    sub = p.add_subparsers(dest="command", required=True, metavar="COMMAND")
    for mod in COMMANDS:
        sp = sub.add_parser(mod.NAME, help=mod.HELP.replace("%", "%%"), description=mod.HELP,
                            epilog=EPILOG,
                            formatter_class=argparse.RawDescriptionHelpFormatter)
        mod.add_arguments(sp)
        sp.set_defaults(func=mod.run)
    return p


def main(argv: Sequence[str] | None = None) -> int:
    parser = build_parser()
    args = parser.parse_args(argv)
    install_signal_handlers()  # Ctrl-C and SIGTERM: the clean path, exit 130
    if getattr(args, "scheduler", None):  # every study task of this command on that cluster
        os.environ[SCHEDULER_ENV] = args.scheduler
    for name in ("clear", "duration", "window", "tol", "delay", "jitter", "t_fault",
                 "longest"):
        v = getattr(args, name, None)
        if v is not None and (not math.isfinite(v) or v < 0):
            print(f"swingloop: error: --{name.replace('_', '-')} = {v!r} must be a finite "
                  "number >= 0", file=sys.stderr)
            return EXIT_USAGE
    cold_notice(args.command)
    try:
        code = int(args.func(args))
        if code != EXIT_INTERRUPTED:
            check_interrupted()  # a Ctrl-C that was swallowed somewhere still ends in 130
        return code
    except (ParameterError, CaseError) as e:  # the input is wrong: exit 2 naming it
        print(f"swingloop: error: {e}", file=sys.stderr)
        return EXIT_USAGE
    except SwingloopError as e:
        print(f"swingloop: error: {e}", file=sys.stderr)
        return EXIT_FAIL
    except KeyboardInterrupt:
        return _interrupted()
    except BrokenPipeError:
        return EXIT_OK
    except OSError as e:  # a file the command needed: named, never a traceback
        if interrupted():
            return _interrupted()
        where = f" ({e.filename})" if e.filename else ""
        print(f"swingloop: error: {e.strerror or e}{where}", file=sys.stderr)
        return EXIT_FAIL
    except Exception:
        if interrupted():  # what the interrupt became where it was raised: still Ctrl-C
            return _interrupted()
        raise


def _interrupted() -> int:
    print("swingloop: interrupted", file=sys.stderr)
    return EXIT_INTERRUPTED


if __name__ == "__main__":
    sys.exit(main())
