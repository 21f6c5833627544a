"""The documentation is true: the site builds strictly (no broken link or anchor, no page
left out), every generated block is what its generator writes now, and every code block of
the README and the docs runs, or says why it cannot and is checked as far as it can be
(docs/contributing.md, "Code blocks")."""

from __future__ import annotations

import ast
import contextlib
import importlib
import importlib.util
import io
import json
import math
import os
import re
import subprocess
import sys
import tomllib
from pathlib import Path

import pytest

from tests.docblocks import ROOT, Block, all_blocks, blocks, commands

BLOCKS = all_blocks()
BIN = Path(sys.executable).parent  # the project's virtual environment


def _ids(b: Block) -> str:
    return b.id


def _runs(b: Block) -> bool:
    """Run (not merely checked): every block but text, unrunnable, CI's and saved Python."""
    if b.lang == "text" or b.needs or b.ci or b.problems:
        return False
    return not (b.file and b.lang == "python")


QUICK = [b for b in BLOCKS if _runs(b) and not b.slow]
SLOW = [b for b in BLOCKS if _runs(b) and b.slow]
UNRUN = [b for b in BLOCKS if b.needs and not b.problems]


# --- the site -------------------------------------------------------------------------

def test_the_site_builds_strictly(tmp_path):
    """mkdocs build --strict: a warning (a broken link or anchor, a page not in nav, a
    docstring the API page cannot render) fails it."""
    r = subprocess.run([sys.executable, "-m", "mkdocs", "build", "--strict", "-f",
                        str(ROOT / "mkdocs.yml"), "-d", str(tmp_path / "site")],
                       capture_output=True, text=True, timeout=300, cwd=ROOT)
    log = r.stdout + r.stderr
    assert r.returncode == 0 and "WARNING" not in log, log
    assert (tmp_path / "site" / "index.html").exists()
    assert (tmp_path / "site" / "reference" / "api" / "index.html").read_text().count(
        "swingloop.api.simulate") > 0


def test_every_page_is_in_the_nav():
    """Every page under docs/ (and the README and BENCHMARKS.md, which the hook adds) is
    in mkdocs.yml's nav (the strict build also says so; this names the page)."""
    import yaml

    class Loader(yaml.SafeLoader):
        pass

    Loader.add_multi_constructor("", lambda loader, suffix, node: None)
    cfg = yaml.load((ROOT / "mkdocs.yml").read_text(), Loader=Loader)  # noqa: S506

    def pages(nav):
        for item in nav:
            v = next(iter(item.values())) if isinstance(item, dict) else item
            yield from (pages(v) if isinstance(v, list) else [v])

    nav = set(pages(cfg["nav"]))
    docs = {p.relative_to(ROOT / "docs").as_posix() for p in (ROOT / "docs").rglob("*.md")}
    assert docs | {"index.md", "BENCHMARKS.md"} == nav


def test_links_are_rewritten_for_the_site():
    from swingloop.docsite import rewrite_links

    readme = "see [x](docs/guide/a.md#b), [y](BENCHMARKS.md), `[z](docs/c.md)`, [w](http://h)"
    assert rewrite_links(readme, "README.md") == (
        "see [x](guide/a.md#b), [y](BENCHMARKS.md), `[z](docs/c.md)`, [w](http://h)")
    page = "[r](../../README.md#q) [b](../../BENCHMARKS.md) [m](../MODEL.md) [s](../../bus/x.py)"
    assert rewrite_links(page, "docs/guide/p.md") == (
        "[r](../index.md#q) [b](../BENCHMARKS.md) [m](../MODEL.md) [s](../../bus/x.py)")
    assert rewrite_links("```\n[a](docs/x.md)\n```\n", "README.md") == "```\n[a](docs/x.md)\n```\n"


# --- generated blocks -----------------------------------------------------------------

GENERATED = [
    ("README.md", "study-settings", "study_settings"),
    ("docs/guide/scenarios.md", "scenarios", "scenarios_table"),
    ("docs/guide/commands.md", "csv-columns", "csv_table"),
    ("docs/guide/realtime.md", "rt-settings", "rt_table"),
    ("docs/guide/architecture.md", "layout", "layout"),
    ("docs/WIRE.md", "z-th", "z_th_text"),
    ("docs/MODEL.md", "v-m-blanking", "v_m_blanking_text"),
]


@pytest.mark.parametrize(("page", "name", "func"), GENERATED, ids=[g[1] for g in GENERATED])
def test_generated_block_is_current(page, name, func):
    import swingloop.docs as docs

    text = (ROOT / page).read_text(encoding="utf-8")
    assert docs.block(text, name) == getattr(docs, func)(), (
        f"{page}: the {name} block is stale: run `python -m swingloop.docs`")


def test_the_command_reference_is_current():
    """docs/reference/commands.md is what the argument parsers say now."""
    from swingloop.clidoc import commands_markdown
    from swingloop.docs import block

    text = (ROOT / "docs" / "reference" / "commands.md").read_text(encoding="utf-8")
    assert block(text, "commands") == commands_markdown().rstrip("\n"), (
        "docs/reference/commands.md is stale: run `python -m swingloop.docs`")


def test_the_command_reference_has_every_command():
    from swingloop.cli import COMMANDS

    text = (ROOT / "docs" / "reference" / "commands.md").read_text(encoding="utf-8")
    for mod in COMMANDS:
        assert f"\n## swingloop {mod.NAME}\n" in text, mod.NAME
    for prog in ("python -m plant_node", "python -m controller_node",
                 "python -m swingloop.c37118"):
        assert f"\n## {prog}\n" in text, prog


def test_the_reproduction_reports_parameter_table_is_current():
    """REPRODUCTION.md is written whole by `swingloop reproduce`; its parameter table must
    still be what the declarations say (a changed declaration means: rerun it)."""
    from swingloop.reproduce import parameter_table
    from swingloop.scenario import resolve

    report = (ROOT / "docs" / "REPRODUCTION.md").read_text()
    assert parameter_table(resolve("uncontrolled")) in report, (
        "docs/REPRODUCTION.md's parameter table is stale: run `swingloop reproduce`")


@pytest.mark.slow
def test_the_ieee39_table_is_current():
    """docs/NETWORKS.md's IEEE 39 CCTs rerun: every cell the same to its last printed digit
    but one (0.1 ms: a bisection's end can land either side of a rounding boundary on
    another CPU); the phasor-estimator rows are the ones a change of the code moves."""
    from swingloop.docs import IEEE39_EVENTS, IEEE39_ROWS, block, ieee39_ccts

    table = block((ROOT / "docs" / "NETWORKS.md").read_text(), "ieee39")
    printed = {ln.split(" | ")[0].lstrip("| "): ln.strip("| ").split(" | ")[1:]
               for ln in table.splitlines()[2:]}
    ccts = ieee39_ccts()
    for row, _, _ in IEEE39_ROWS:
        for k, (event, _) in enumerate(IEEE39_EVENTS):
            shown = float(printed[row][k].removesuffix(" s"))
            assert abs(float(f"{ccts[(row, event)]:.4f}") - shown) <= 1e-4 + 1e-9, (
                f"{row}, {event}: {ccts[(row, event)]:.4f} s now, {shown} s in NETWORKS.md: "
                "run `python -m swingloop.docs --studies`")


def test_the_two_area_table_comes_from_the_two_area_results():
    """Every row of the guide's two-area table is a row of TWOAREA_RESULTS.md (the same
    run of `swingloop twoarea-results` wrote both)."""
    from swingloop.docs import block

    table = block((ROOT / "docs" / "guide" / "power-systems.md").read_text(), "twoarea")
    report = (ROOT / "docs" / "TWOAREA_RESULTS.md").read_text()
    rows = [ln for ln in table.splitlines() if ln.startswith("| ") and " s | " in ln]
    assert len(rows) >= 5
    for row in rows:
        label, cct, zeta = (c.strip() for c in row.strip("| ").split(" | "))
        assert any(ln.startswith(f"| {label} | {cct.removesuffix(' s')} |")
                   and ln.rstrip().endswith(f"| {zeta} |") for ln in report.splitlines()), row


# --- code blocks ----------------------------------------------------------------------

def test_every_code_block_says_what_it_is():
    """A language the test knows, and only known markers; every page has its blocks."""
    bad = [f"{b.id}: {p}" for b in BLOCKS for p in b.problems]
    assert not bad, "\n".join(bad)
    assert len(BLOCKS) > 50 and QUICK and SLOW and UNRUN


def test_the_quickstart_is_what_ci_runs():
    """The README's quickstart lines are in .ci/run as written."""
    ci = {ln.strip() for ln in (ROOT / ".ci" / "run").read_text().splitlines()}
    marked = [b for b in BLOCKS if b.ci]
    assert marked and all(b.page.name == "README.md" for b in marked)
    for b in marked:
        for line in b.text.splitlines():
            if line.strip() and not line.startswith("#"):
                assert line.strip() in ci, f"{b.id}: not in .ci/run: {line}"


class Pages:
    """One working folder per page, shared by its blocks in order."""

    def __init__(self, base: Path) -> None:
        self.base, self.dirs, self.done = base, {}, set()

    def folder(self, page: Path) -> Path:
        if page not in self.dirs:
            d = self.base / page.relative_to(ROOT).as_posix().replace("/", "_")
            d.mkdir()
            bundled = ROOT / "swingloop" / "scenarios"
            (d / "swingloop").mkdir()  # no __init__.py: it never shadows the package
            for name, target in (("examples", ROOT / "examples"), ("scenarios", bundled),
                                 ("cases", bundled / "cases"),
                                 ("swingloop/scenarios", bundled)):
                (d / name).symlink_to(target)
            for b in blocks(page):
                if b.file:
                    (d / b.file).write_text(b.text, encoding="utf-8")
            self.dirs[page] = d
        return self.dirs[page]

    def before(self, block: Block, *, slow: bool) -> None:
        """Run the page's earlier blocks first (once), so that a block can be run alone."""
        for b in blocks(block.page):
            if b.line >= block.line:
                break
            if _runs(b) and (slow or not b.slow) and b.id not in self.done:
                run_block(b, self)


@pytest.fixture(scope="session")
def pages(tmp_path_factory):
    return Pages(tmp_path_factory.mktemp("docs"))


def _env(folder: Path) -> dict[str, str]:
    return {**os.environ, "PATH": f"{BIN}{os.pathsep}{os.environ.get('PATH', '')}",
            "PYTHONUNBUFFERED": "1", "SWINGLOOP_DOCS_TEST": str(folder)}


def run_block(b: Block, pages: Pages, timeout: float = 240) -> None:
    folder = pages.folder(b.page)
    pages.done.add(b.id)
    if b.lang in ("bash", "python"):
        if b.lang == "bash":
            argv = ["bash", "-e", "-o", "pipefail", "-c", b.text]
        else:
            script = folder / f"_block_{b.line}.py"
            script.write_text(b.text, encoding="utf-8")
            argv = [sys.executable, str(script)]
        r = subprocess.run(argv, cwd=folder, env=_env(folder), capture_output=True,
                           text=True, timeout=timeout)
        assert r.returncode == 0, f"{b.id}: exit {r.returncode}\n{r.stdout[-3000:]}\n" \
                                  f"{r.stderr[-3000:]}"
    elif b.lang == "toml":
        data = tomllib.loads(b.text)
        if b.file != "pyproject.toml":
            _validate_scenario(b, folder, data)
    elif b.lang == "json":
        json.loads(b.text)
    elif b.lang == "json5":
        import zenoh

        zenoh.Config.from_json5(b.text)


def _validate_scenario(b: Block, folder: Path, data: dict) -> None:
    """What `swingloop validate FILE` does, in this process (the page's folder on the path,
    for a law of the page)."""
    from swingloop.cli import main

    path = folder / (b.file or f"_block_{b.line}.toml")
    path.write_text(b.text, encoding="utf-8")
    out, old = io.StringIO(), os.getcwd()
    sys.path.insert(0, str(folder))
    try:
        os.chdir(folder)
        with contextlib.redirect_stdout(out), contextlib.redirect_stderr(out):
            code = main(["validate", str(path)])
    finally:
        os.chdir(old)
        sys.path.remove(str(folder))
    assert code == 0, f"{b.id}: swingloop validate exits {code}\n{out.getvalue()[-3000:]}"


@pytest.mark.parametrize("block", QUICK, ids=_ids)
def test_code_block_runs(block, pages):
    pages.before(block, slow=False)
    run_block(block, pages)


@pytest.mark.slow
@pytest.mark.parametrize("block", SLOW, ids=_ids)
def test_slow_code_block_runs(block, pages):
    pages.before(block, slow=True)
    run_block(block, pages, timeout=600)


@pytest.mark.parametrize("block", UNRUN, ids=_ids)
def test_code_block_that_cannot_run_is_checked(block):
    """It parses: its commands with the real argument parsers, its Python with the
    compiler and its imports, its TOML and JSON with their parsers."""
    if block.lang == "bash":
        for words in commands(block.text):
            _parse_command(block, words)
    elif block.lang == "python":
        _check_python(block)
    elif block.lang == "toml":
        tomllib.loads(block.text)
    elif block.lang == "json":
        json.loads(block.text)


def test_saved_python_files_compile():
    for b in BLOCKS:
        if b.lang == "python" and b.file:
            compile(b.text, b.id, "exec")


def _parser(words: list[str]):
    """(parser, arguments) of a command a page names, or None for another program."""
    from controller_node.__main__ import parser as controller
    from plant_node.__main__ import parser as plant
    from swingloop.c37118.__main__ import parser as c37118
    from swingloop.cli import build_parser

    name = Path(words[0]).name
    if name == "swingloop":
        return build_parser(), words[1:]
    if name.startswith("python") and words[1:2] == ["-m"] and len(words) > 2:
        mods = {"plant_node": plant, "controller_node": controller,
                "swingloop.c37118": c37118, "swingloop.cli": build_parser,
                "swingloop": build_parser}
        if words[2] in mods:
            return mods[words[2]](), words[3:]
    return None


def _parse_command(b: Block, words: list[str]) -> None:
    got = _parser(words)
    if got is None:
        return
    parser, args = got
    err = io.StringIO()
    try:
        with contextlib.redirect_stderr(err):
            parser.parse_args(args)
    except SystemExit:
        raise AssertionError(f"{b.id}: `{' '.join(words)}` does not parse: "
                             f"{err.getvalue().strip()}") from None


def _check_python(b: Block) -> None:
    tree = ast.parse(b.text, b.id)
    compile(tree, b.id, "exec")
    for node in ast.walk(tree):
        if isinstance(node, ast.Import):
            for a in node.names:
                importlib.import_module(a.name)
        elif isinstance(node, ast.ImportFrom) and node.module and node.level == 0:
            mod = importlib.import_module(node.module)
            for a in node.names:
                assert hasattr(mod, a.name) or importlib.util.find_spec(
                    f"{node.module}.{a.name}"), f"{b.id}: {node.module}.{a.name} not found"


@pytest.mark.slow
def test_the_guides_own_ieee39_file_is_the_bundled_one(tmp_path):
    """docs/guide/power-systems.md says its `my_ieee39.toml` (the equivalent fitted on
    loading) gives the CCT of the bundled `ieee39_smes` (the fit written out)."""
    from swingloop.api import scenario
    from swingloop.studies import find_cct

    page = ROOT / "docs" / "guide" / "power-systems.md"
    (b,) = [b for b in blocks(page) if b.file == "my_ieee39.toml"]
    (tmp_path / "cases").symlink_to(ROOT / "swingloop" / "scenarios" / "cases")
    (tmp_path / b.file).write_text(b.text, encoding="utf-8")
    mine = scenario(str(tmp_path / b.file))
    assert mine.control.smes == "damping" and mine.sim.control_period == 0.01
    assert find_cct(mine).cct_s == find_cct(scenario("ieee39_smes")).cct_s


@pytest.mark.slow
def test_the_two_area_cct_table_of_networks_md_is_what_the_files_give():
    """docs/NETWORKS.md's table of the two-area CCTs (measured against the retired
    hand-written plant): its "the files" column is `swingloop cct` on the bundled files now,
    and its last column that rounded down to TWOAREA_RESULTS.md's 1 ms."""
    from swingloop.scenario import resolve
    from swingloop.studies import find_cct
    from swingloop.twoarea_study import CASES, ROLES

    text = (ROOT / "docs" / "NETWORKS.md").read_text(encoding="utf-8")
    body = text.split("| case | the files | the hand-written plant |", 1)[1].split("\n\n", 1)[0]
    rows = {r[0]: r[1:] for r in ([c.strip() for c in line.strip("|").split("|")]
                                  for line in body.strip().splitlines()[1:])
            if r[0] != "---"}
    checked = 0
    for label, role, changes in CASES:
        row = rows[label.split(" (")[0]]
        name, base = ROLES[role]
        cct = find_cct(resolve(name).replace(**base, **changes), tol=1e-4).cct_s
        assert row[0] == f"{cct:.4f} s", (label, row, cct)
        assert row[2] == f"{math.floor(cct * 1e3 + 1e-9) / 1e3:.3f} s", (label, row)
        checked += 1
    assert checked == len(rows) == 8


def test_every_cct_in_a_bundled_scenarios_comments_is_in_a_generated_table():
    """A scenario's comments quote CCTs (0.1 ms) to say what it shows; each of them is in
    docs/NETWORKS.md's generated IEEE 39 table, which a study run writes, so a comment
    cannot keep a number the code no longer gives (the paper's own three-digit figures
    excepted)."""
    text = (ROOT / "docs" / "NETWORKS.md").read_text(encoding="utf-8")
    table = text.split("<!-- ieee39:start -->", 1)[1].split("<!-- ieee39:end -->", 1)[0]
    generated = set(re.findall(r"\d\.\d{4} s", table))
    quoted = {(p.name, n) for p in (ROOT / "swingloop" / "scenarios").glob("*.toml")
              for n in re.findall(r"\d\.\d{4} s", "".join(
                  line for line in p.read_text(encoding="utf-8").splitlines(True)
                  if line.startswith("#")))}
    assert len(quoted) >= 10
    assert {q for q in quoted if q[1] not in generated} == set()


def _cct_of(name: str, *sets: str) -> float:
    from swingloop.api import scenario
    from swingloop.bus.scenario import apply_sets
    from swingloop.studies import find_cct

    return find_cct(apply_sets(scenario(name), list(sets))).cct_s


def _flat(path: str) -> str:
    return " ".join((ROOT / path).read_text(encoding="utf-8").split())


@pytest.mark.slow
def test_the_ccts_written_in_the_prose_are_what_the_commands_give(capsys):
    """The CCTs a page writes in a sentence rather than a generated table, each run again:
    MODEL.md's EMF band (control.v_fault = 0) and NETWORKS.md's two definitions of the CCT
    (`swingloop cct` against `swingloop case --cct`)."""
    from swingloop.cli import main

    smes, smes_band = _cct_of("paper_smes"), _cct_of("paper_smes", "control.v_fault=0")
    two, two_band = _cct_of("twoarea_smes"), _cct_of("twoarea_smes", "control.v_fault=0")
    assert smes == smes_band
    assert (f"the same CCT on `paper_smes` ({smes:.4f} s) and "
            f"{(two - two_band) * 1e3:.1f} ms less on `twoarea_smes` ({two_band:.4f} against "
            f"{two:.4f} s") in _flat("docs/MODEL.md")
    cases = ROOT / "swingloop" / "scenarios" / "cases"
    assert main(["case", str(cases / "ieee39.raw"), str(cases / "ieee39.dyr"), "--fault", "21",
                 "--trip", "21-22:1", "--cct", "--json"]) == 0
    by_case = json.loads(capsys.readouterr().out)["cct"]
    assert (f"IEEE 39's bus-21 event: {_cct_of('ieee39'):.4f} s by the first, {by_case:.3f} s "
            "by the second") in _flat("docs/NETWORKS.md")
