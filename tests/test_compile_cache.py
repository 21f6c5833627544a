"""The compile cache: an edited kernel never meets its old machine code (numba alone keys a
cache entry on the decorated function's own file, and misses an edit of a function it
inlines from another file), and nothing is written beside the package (a read-only
installation works; the cache goes to $NUMBA_CACHE_DIR or the user's cache)."""

from __future__ import annotations

import os
import shutil
import subprocess
import sys
from pathlib import Path

import numba
import pytest

from swingloop.bus.jit import COMPILED, on_first_compile
from tests.busutil import ROOT

# smes_command (controller_node/laws/fuzzy_smes.py) inlines bus.clamps.disc (another file)
PROBE = ("from controller_node.law import make_law\n"
         "from controller_node.laws.fuzzy_smes import smes_command\n"
         "from swingloop.scenario import resolve\n"
         "_, law = make_law(resolve('paper_smes'), 'smes')\n"
         "print(repr(smes_command(law.impl.data, 2.0, 2.0)[1]))\n")


def _copy(tmp: Path) -> Path:
    tree = tmp / "tree"
    for pkg in dict.fromkeys((*(c.split("/")[0] for c in COMPILED), "swingloop",
                              "recordings")):
        shutil.copytree(ROOT / pkg, tree / pkg, ignore=shutil.ignore_patterns("__pycache__"))
    return tree


def _probe(tree: Path, env: dict[str, str]) -> str:
    r = subprocess.run([sys.executable, "-c", PROBE], cwd=tree, capture_output=True, text=True,
                       timeout=600, env={**os.environ, "PYTHONPATH": str(tree), **env})
    assert r.returncode == 0, r.stderr
    return r.stdout.strip()


@pytest.mark.slow
def test_an_edited_kernel_is_compiled_again_not_loaded_stale(tmp_path):
    tree = _copy(tmp_path)
    env = {"NUMBA_CACHE_DIR": str(tmp_path / "cache")}
    before = _probe(tree, env)
    assert _probe(tree, env) == before  # the second run loads the cache
    clamps = tree / "swingloop" / "bus" / "clamps.py"
    text = clamps.read_text()
    edited = text.replace("    r = math.hypot(p, q)\n", "    p, q = 0.25 * p, 0.25 * q\n"
                                                          "    r = math.hypot(p, q)\n", 1)
    assert edited != text
    clamps.write_text(edited)
    after = _probe(tree, env)
    assert 0.0 < float(after) < float(before)  # the edit is seen through the law
    assert len(list((tmp_path / "cache").glob("kernels-*"))) == 2  # a folder per source


@pytest.mark.slow
def test_nothing_is_written_beside_the_package(tmp_path):
    tree = _copy(tmp_path)
    home = tmp_path / "home"
    env = {k: v for k, v in os.environ.items() if k not in ("NUMBA_CACHE_DIR", "XDG_CACHE_HOME")}
    r = subprocess.run([sys.executable, "-c", PROBE], cwd=tmp_path, capture_output=True,
                       text=True, timeout=600,
                       env={**env, "PYTHONPATH": str(tree), "HOME": str(home)})
    assert r.returncode == 0, r.stderr
    written = [p for p in tree.rglob("*") if p.suffix in (".nbi", ".nbc")]
    assert not written, written
    assert list((home / ".cache" / "swingloop").rglob("*.nbi"))  # it went to the user cache


def test_the_first_compile_a_cache_does_not_hold_is_said_once_by_name():
    """A partly warm cache (another plant, another law) compiles without the cold notice:
    the first compile in the process is named, once; a function already compiled is not."""
    said: list[str] = []
    on_first_compile(said.append)

    def first_piece(x):
        return x + 1.0

    def second_piece(x):
        return x * 2.0

    a, b = numba.njit(first_piece), numba.njit(second_piece)
    assert a(1.0) == 2.0 and a(2.0) == 3.0
    assert b(1.0) == 2.0
    assert said == [first_piece.__qualname__]
