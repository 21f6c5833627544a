"""The import rules and the device table hold: which package may import which, no import
cycles, and no infrastructure module spells a device name."""

from __future__ import annotations

import ast
import re
import tomllib
from pathlib import Path

ROOT = Path(__file__).resolve().parent.parent
# the units under the import rules: the top-level packages, and swingloop's own layers
# (a module belongs to the longest unit its name starts with)
PACKAGES = ("swingloop.bus", "measurement", "plant_node", "swingloop.pssenet", "controller_node",
            "swingloop.engine", "recordings", "swingloop", "swingloop.scenarios")
TOP = ("measurement", "plant_node", "controller_node", "recordings", "swingloop")


def _unit(module: str) -> str:
    return max((u for u in PACKAGES if module == u or module.startswith(u + ".")), key=len)


def test_every_package_is_under_the_rules():
    """The packages the wheel installs and the folders with an __init__.py are all under
    the rules (TOP, and each of swingloop's subpackages is a unit of PACKAGES or part of
    swingloop's own): a new package cannot escape them, and nothing generic lands at the top
    of site-packages."""
    meta = tomllib.loads((ROOT / "pyproject.toml").read_text())
    shipped = {p.rstrip("*") for p in meta["tool"]["setuptools"]["packages"]["find"]["include"]}
    folders = {p.parent.name for p in ROOT.glob("*/__init__.py")} - {"tests", "bench"}
    assert shipped == set(TOP) == folders
    assert set(PACKAGES) == set(ALLOWED)
    assert {u.split(".")[0] for u in PACKAGES} == set(TOP)
    for u in PACKAGES:
        assert (ROOT / u.replace(".", "/") / "__init__.py").is_file(), u

# what each unit may import of the project (besides itself)
ALLOWED = {
    "swingloop.bus": set(),
    "swingloop.scenarios": set(),  # the bundled scenario files (data)
    # compile settings, frame fields (MODULE_ONLY)
    "measurement": {"swingloop.bus.jit", "swingloop.bus.frame"},
    "plant_node": {"swingloop.bus", "measurement"},
    # PSS/E cases: readers, network, power flow, and a plant model behind plant_node.model
    "swingloop.pssenet": {"swingloop.bus", "measurement", "plant_node"},
    "controller_node": {"swingloop.bus", "measurement"},
    # the engines: below the application, above the nodes' compiled pieces
    "swingloop.engine": {"swingloop.bus", "measurement", "plant_node", "controller_node"},
    "recordings": {"swingloop.bus"},  # transport-level: no node, no law
    "swingloop": {"swingloop.bus", "measurement", "plant_node", "controller_node",
                  "swingloop.engine", "recordings", "swingloop.pssenet", "swingloop.scenarios"},
}

# modules that must derive every device from the table (swingloop/bus/devices.py); the device
# physics (plant_node/plant.py, network.py), the built-in laws, the estimators and the
# paper's own studies may name devices, and swingloop/bus/scenario.py declares the devices' sections
INFRASTRUCTURE = [
    *(f"swingloop/bus/{m}.py" for m in ("messages", "keys", "channel", "session", "cli")),
    "plant_node/loop.py", "plant_node/node.py", "plant_node/model.py", "plant_node/__main__.py",
    "controller_node/node.py", "controller_node/runner.py", "controller_node/law.py",
    "controller_node/__main__.py", "recordings/recorder.py", "recordings/replay.py",
    "recordings/mcapio.py", "recordings/viewer.py", "recordings/__main__.py",
    *(f"swingloop/engine/{m}.py" for m in ("inprocess", "dispatch", "trajectory", "lanes")),
    "swingloop/launch.py", "swingloop/external.py",
    "swingloop/controllers.py", "swingloop/commands/launch.py", "swingloop/commands/replay.py",
    "swingloop/commands/check_controller.py", *(f"swingloop/check/{m}.py" for m in (
        "__init__", "base", "endpoints", "records", "grades", "report", "kit")),
]


def _modules() -> dict[str, Path]:
    out = {}
    for pkg in TOP:
        for p in (ROOT / pkg).rglob("*.py"):
            rel = p.relative_to(ROOT).with_suffix("")
            parts = rel.parts[:-1] if rel.name == "__init__" else rel.parts
            out[".".join(parts)] = p
    return out


def _imports(path: Path, modules: dict[str, Path]) -> set[str]:
    """Project modules imported anywhere in the file (also inside functions)."""
    out = set()
    for node in ast.walk(ast.parse(path.read_text())):
        names = []
        if isinstance(node, ast.Import):
            names = [a.name for a in node.names]
        elif isinstance(node, ast.ImportFrom) and node.module and node.level == 0:
            names = [node.module] + [f"{node.module}.{a.name}" for a in node.names]
        for n in names:
            while n and n not in modules:
                n = n.rpartition(".")[0]
            if n:
                out.add(n)
    return out


def test_packages_import_only_what_they_may():
    modules = _modules()
    bad = []
    for name, path in modules.items():
        pkg = _unit(name)
        for dep in _imports(path, modules):
            dpkg = _unit(dep)
            if dpkg != pkg and not any(dep == a or dep.startswith(a + ".")
                                       for a in ALLOWED[pkg]):
                bad.append(f"{name} imports {dep}")
    assert not bad, "\n".join(bad)


def test_no_import_cycles():
    modules = _modules()
    graph = {m: {d for d in _imports(p, modules) if d != m} for m, p in modules.items()}
    # a package's __init__ importing its own modules is not a cycle of code
    for m in graph:
        graph[m] = {d for d in graph[m] if not m.startswith(d + ".")}
    index, low, stack, on, cycles = {}, {}, [], set(), []

    def visit(v: str) -> None:  # Tarjan's strongly connected components
        index[v] = low[v] = len(index)
        stack.append(v)
        on.add(v)
        for w in graph[v]:
            if w not in index:
                visit(w)
                low[v] = min(low[v], low[w])
            elif w in on:
                low[v] = min(low[v], index[w])
        if low[v] == index[v]:
            comp = []
            while True:
                w = stack.pop()
                on.discard(w)
                comp.append(w)
                if w == v:
                    break
            if len(comp) > 1:
                cycles.append(sorted(comp))

    for v in graph:
        if v not in index:
            visit(v)
    assert not cycles, cycles


def _device_names_in(tree: ast.AST, names: set[str]) -> list[tuple[int, str]]:
    """Where the syntax tree spells a device: a string that is a name or starts with one
    ("smes", "smes/command", "smes.u_max"), or an identifier with one as a word
    (``smes_cmd``, ``x.sssc``, ``def sssc_limits``, ``sssc=``)."""
    hits = []

    def ident(name: str | None) -> bool:
        return bool(name) and any(w in names for w in name.lower().split("_"))

    for node in ast.walk(tree):
        line = getattr(node, "lineno", 0)
        if isinstance(node, ast.Constant) and isinstance(node.value, str):
            head = re.split(r"[/.:\s]", node.value, maxsplit=1)[0]
            if head in names:
                hits.append((line, repr(node.value)))
        elif isinstance(node, ast.Name) and ident(node.id):
            hits.append((line, node.id))
        elif isinstance(node, ast.Attribute) and ident(node.attr):
            hits.append((line, "." + node.attr))
        elif isinstance(node, ast.FunctionDef | ast.ClassDef) and ident(node.name):
            hits.append((line, node.name))
        elif isinstance(node, ast.arg) and ident(node.arg):
            hits.append((line, node.arg))
        elif isinstance(node, ast.keyword) and ident(node.arg):
            hits.append((line, node.arg + "="))
    return hits


def test_infrastructure_names_no_device():
    from swingloop.bus.devices import NAMES

    bad = []
    for rel in INFRASTRUCTURE:
        tree = ast.parse((ROOT / rel).read_text())
        bad += [f"{rel}:{line}: {what}" for line, what in _device_names_in(tree, set(NAMES))]
    assert not bad, "\n".join(bad)


def test_the_rules_can_fail(tmp_path):
    """The checks above see a violation when there is one."""
    p = tmp_path / "m.py"
    p.write_text("from plant_node.node import PlantNode\nx = 'smes'\n")
    modules = {**_modules(), "plant_node.node": ROOT / "plant_node/node.py"}
    assert _imports(p, modules) == {"plant_node.node"}
    tree = ast.parse("a = 'smes/command'\nb = 'smesx'\nsssc_cmd = f(sssc=1)\nc = u.smes\n"
                     "def g(smes_limit): pass\n")
    assert sorted(_device_names_in(tree, {"smes", "sssc"})) == [
        (1, "'smes/command'"), (3, "sssc="), (3, "sssc_cmd"), (4, ".smes"), (5, "smes_limit")]


def test_nothing_points_outside_the_repository():
    """The working notes beside the checkout are not the product: no file may cite them."""
    bad = []
    names = re.compile(r"(PHYSICS|DESIGN|STACK|STYLE)\.md|\.\./shared")
    for p in ROOT.rglob("*"):
        rel = p.relative_to(ROOT)
        if (not p.is_file() or rel.parts[0] in (".git", ".venv", "build", "dist")
                or p.suffix not in (".py", ".md", ".toml", ".json5", ".txt", "")
                or rel.name == "test_structure.py"):
            continue
        for i, line in enumerate(p.read_text(errors="replace").splitlines(), 1):
            if names.search(line):
                bad.append(f"{rel}:{i}: {line.strip()[:100]}")
    assert not bad, "\n".join(bad)


def test_model_doc_parameter_table_is_current():
    from swingloop.docs import block, params_table

    assert block((ROOT / "docs" / "MODEL.md").read_text(), "params") == params_table()


def test_readme_results_come_from_the_reproduction_report():
    from swingloop.docs import block

    readme = block((ROOT / "README.md").read_text(), "results")
    assert readme.startswith("| claim | paper | swingloop |")
    assert readme == block((ROOT / "docs" / "REPRODUCTION.md").read_text(), "results")
