"""The ``swingloop`` command (and ``python -m swingloop``): the command line of
:mod:`swingloop.cli`, with Ctrl-C and SIGTERM handled from the first instant. Loading the
command line takes about a second (numba); a signal in that second ends the command with
"swingloop: interrupted" and exit 130, as it does later, never with a traceback."""

from __future__ import annotations

import sys

from swingloop.bus.cli import EXIT_INTERRUPTED, install_signal_handlers, interrupted


def main() -> int:
    install_signal_handlers()
    try:
        from swingloop.cli import main as cli_main  # the heavy import, interruptible
    except BaseException:
        # the interrupt itself, or what it became where it was raised (Python 3.11 turns
        # an exception inside a class body's __set_name__ into a RuntimeError)
        if not interrupted():
            raise
        print("swingloop: interrupted", file=sys.stderr)
        return EXIT_INTERRUPTED
    return cli_main()


if __name__ == "__main__":
    sys.exit(main())
