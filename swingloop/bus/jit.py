"""How every compiled piece is compiled: ``@njit`` is numba's, with the disk cache on, no
fastmath, and a cache folder no stale entry can come from.

numba keys a cache entry on the decorated function's own source file only: a kernel that
inlines a function of another file (every law inlines the estimator and the fuzzy engine)
would keep its old machine code after that other file changed. So the cache lives in a
folder named after a hash of every source file of the compiled packages (and the numba
version): an edit anywhere gives a new folder, and a stale entry is never found. The
folder is under ``$NUMBA_CACHE_DIR`` when it is set, else under the user's cache
(``$XDG_CACHE_HOME`` or ``~/.cache``)/``swingloop``, never beside the package, so a
read-only installation works. Importing this module sets numba's cache folder, so it is
imported before any kernel is defined (every kernel module imports ``njit`` from here).
"""

from __future__ import annotations

import hashlib
import os
from collections.abc import Callable
from pathlib import Path
from typing import Any

import numba
from numba.core import config, event

ROOT = Path(__file__).resolve().parent.parent.parent  # the folder the packages are in
# the folders of compiled source, relative to ROOT
COMPILED = ("swingloop/bus", "measurement", "plant_node", "controller_node", "swingloop/engine",
            "swingloop/pssenet")


def source_hash() -> str:
    """A hash of the compiled packages' source files and the numba version."""
    h = hashlib.sha256(numba.__version__.encode())
    for pkg in COMPILED:
        for p in sorted((ROOT / pkg).rglob("*.py")):
            h.update(p.relative_to(ROOT).as_posix().encode())
            h.update(p.read_bytes())
    return h.hexdigest()[:16]


def cache_root() -> Path:
    """Where the compiled cache lives (before the source hash)."""
    env = os.environ.get("NUMBA_CACHE_DIR")
    if env:
        return Path(env)
    base = os.environ.get("XDG_CACHE_HOME") or str(Path.home() / ".cache")
    return Path(base) / "swingloop"


CACHE_DIR = cache_root() / f"kernels-{source_hash()}"
config.CACHE_DIR = str(CACHE_DIR)


def njit(fn: Any) -> Any:
    """``numba.njit(cache=True)`` (no fastmath: results equal in every engine and run)."""
    return numba.njit(cache=True, error_model="numpy")(fn)


class _FirstCompile(event.Listener):
    """Calls ``say`` with the name of the first function numba compiles (a cache miss;
    a load from the cache is no compile and says nothing), then stays quiet."""

    def __init__(self, say: Callable[[str], None]) -> None:
        self.say: Callable[[str], None] | None = say

    def on_start(self, ev: event.Event) -> None:
        if self.say is not None:
            say, self.say = self.say, None
            disp = (ev.data or {}).get("dispatcher")
            say(getattr(getattr(disp, "py_func", None), "__qualname__", "a kernel"))

    def on_end(self, ev: event.Event) -> None:
        pass


def on_first_compile(say: Callable[[str], None]) -> None:
    """Have ``say(name)`` called once, when this process first compiles a kernel that the
    cache does not hold (a partly warm cache: another plant, another law)."""
    event.register("numba:compile", _FirstCompile(say))
