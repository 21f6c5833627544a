"""Generated blocks of the project's documents: text between ``<!-- NAME:start -->`` and
``<!-- NAME:end -->`` is rewritten from the code, so the documents stay true
(``python -m swingloop.docs`` rewrites those that need no study run; ``swingloop
reproduce`` and ``swingloop twoarea-results`` the results; docs/contributing.md lists them
all)."""

from __future__ import annotations

import ast
import re
from pathlib import Path

from plant_node.model import csv_columns, model_class, registered
from swingloop.blocks import block, replace_block  # noqa: F401 (block: re-exported)
from swingloop.bus.devices import DEVICES
from swingloop.bus.frame import FRAME_FIELDS
from swingloop.bus.rt import RT_SETTINGS
from swingloop.bus.scenario import BusParams, Scenario
from swingloop.clidoc import commands_markdown
from swingloop.paramdoc import params_table  # noqa: F401 (re-exported)
from swingloop.pssenet.declared import markdown as dyr_markdown


def truth_table() -> str:
    """Every plant model's truth message (``plant/state``): its schema name and fields
    after the common ones, from the models' own declarations."""
    rows = ["| model | message | its own fields (unit: meaning) |", "|---|---|---|"]
    for name in sorted(registered()):
        cls = model_class(name).TRUTH
        own = "; ".join(f"`{f}` ({unit}: {what})" for f, unit, what in cls.FIELDS)
        rows.append(f"| `{name}` | `{cls.__name__}` | {own} |")
    return "\n".join(rows)


# the frame's fields, per unit at the device bus (swingloop/bus/frame.py); csv_table refuses to run
# when they and FRAME_FIELDS differ
FRAME_MEANING = {
    "P_A": "active power flowing into M from side A (the machine's side)",
    "P_B": "active power flowing into M from side B (the infinite bus's side)",
    "Q_A": "reactive power flowing into M from side A",
    "Q_B": "reactive power flowing into M from side B",
    "I_A": "current magnitude on side A",
    "I_B": "current magnitude on side B",
    "V_M": "voltage magnitude at M",
}


def csv_table() -> str:
    """The single-machine plant's trajectory columns (``simulate --csv``, ``launch --csv``)
    with their units, from the plant's own declarations."""
    from plant_node.plant import CSV_COLUMNS, Plant

    if tuple(FRAME_MEANING) != FRAME_FIELDS:
        raise ValueError(f"FRAME_MEANING names {tuple(FRAME_MEANING)}, the frame has "
                         f"{FRAME_FIELDS}: describe every field")
    truth = {f: (unit, what) for f, unit, what in Plant.TRUTH.FIELDS}
    status = {f.status: (f.unit, f"{d.name.upper()} command in force: {f.meaning}")
              for d in DEVICES.values() for f in d.fields}
    rows = ["| column | unit | meaning |", "|---|---|---|"]
    for c in CSV_COLUMNS:
        if c == "t":
            unit, what = "s", "simulated time"
        elif c in truth:
            unit, what = truth[c]
        elif c in FRAME_MEANING:
            unit, what = "pu", FRAME_MEANING[c]
        else:
            unit, what = status[c]
        rows.append(f"| `{c}` | {unit} | {cell(what)} |")
    return "\n".join(rows)


def rt_table() -> str:
    """The realtime settings: each ``[bus]`` key, its default, what ``--rt`` sets it to."""
    rt = {k.partition("__")[2]: v for k, v in RT_SETTINGS.items()}
    keys = ("sched", "priority_plant", "priority_controller", "priority_pmu",
            "priority_recorder", "cpus_plant", "cpus_controller", "cpus_pmu", "cpus_recorder",
            "mlock", "gc", "spin")
    rows = {r["key"].partition(".")[2]: r for r in BusParams.describe()}
    out = ["| key | default | with `--rt` | unit | meaning |", "|---|---|---|---|---|"]
    for k in keys:
        r = rows[k]
        out.append(f"| `bus.{k}` | `{_toml(r['default'])}` | "
                   + (f"`{_toml(rt[k])}`" if k in rt else "the same")
                   + f" | {r['unit']} | {cell(r['info'])} |")
    return "\n".join(out)


def cell(text: str) -> str:
    """Text for a table cell: its pipes escaped (``|V_M|``)."""
    return text.replace("|", "\\|")


def _toml(v: object) -> str:
    if isinstance(v, bool):
        return str(v).lower()
    return f'"{v}"' if isinstance(v, str) else repr(v)


def study_settings() -> str:
    """The settings behind the README's results, from the declarations' defaults (what
    ``swingloop reproduce`` runs with)."""
    scn = Scenario()
    return (f"Controllers see only the bus-M frame; CCT to {scn.study.tol * 1e3:g} ms over a "
            f"{scn.study.window:g} s window after the fault, RK4 steps of "
            f"{scn.sim.step * 1e3:g} ms.")


Z_TH_CASES = (("uncontrolled", "the single-machine system's default line"),
              ("twoarea", "bus 8 of the two-area system (`twoarea*`, detailed machines)"),
              ("kundur_psse_smes", "bus 8 of `kundur_psse_smes` (classical machines)"),
              ("ieee39_smes", "bus 16 of the IEEE 39-bus scenarios"))


def z_th_text() -> str:
    """|Z_th,M| (``network.z_th``) of the bundled systems, as their plants compute it."""
    from plant_node.model import model_class
    from swingloop.scenario import resolve

    parts = []
    for name, where in Z_TH_CASES:
        scn = resolve(name)
        parts.append(f"{model_class(scn.plant.model)(scn).z_th:.4f} pu at {where}")
    return "The bundled systems' `network.z_th`: " + "; ".join(parts) + "."


def _v_m_on_and_after(name: str) -> tuple[float, float, float, int, int]:
    """(fault-on |V_M| min, max, post-fault min, post-fault frames, of them below 0.6 pu)
    of the scenario's own run, in-process (the CSV's V_M at every step)."""
    from swingloop.api import scenario
    from swingloop.runs import simulate_to_csv

    scn = scenario(name)
    rows = simulate_to_csv(scn, duration=scn.sim.duration).rows
    t, v = rows[:, 0], rows[:, csv_columns(scn).index("V_M")]
    t_clear = scn.fault.t_fault + scn.fault.clear
    on, post = (t >= scn.fault.t_fault) & (t < t_clear), t >= t_clear
    return (float(v[on].min()), float(v[on].max()), float(v[post].min()), int(post.sum()),
            int((v[post] < 0.6).sum()))


def v_m_blanking_text() -> str:
    """docs/MODEL.md's figures on blanking by |V_M|: paper_smes's and twoarea_smes's own
    runs (two in-process trajectories)."""
    lo, hi, post_min, n, below = _v_m_on_and_after("paper_smes")
    lo8, hi8, post8, _, _ = _v_m_on_and_after("twoarea_smes")
    return (f"Measured on `paper_smes` (in-process, the built-in laws): while the fault is on, "
            f"the SMES holds `|V_M|` between {lo:.3f} and {hi:.3f} pu, so frames above 0.6 are "
            f"taken as healthy; after clearing, the healthy swing drives `|V_M|` down to "
            f"{post_min:.3f} pu, and {below} of {n} post-fault frames "
            f"({100 * below / n:.1f} %) fall below 0.6 and are blanked although they describe "
            f"the machine. On the two-area system (`twoarea_smes`) the fault-on `|V_8|` is "
            f"{lo8:.3f}-{hi8:.3f} pu and post-fault frames stay above {post8:.2f} pu, but other "
            "faults and operating points move both.")


# docs/NETWORKS.md's IEEE 39 table: (row, scenario, --set items) by (column, --set items)
IEEE39_ROWS = (
    ("no device", "ieee39", ()),
    ("damping (`ieee39_smes`)", "ieee39_smes", ()),
    ("fuzzy SMES (rule table of the two-area system)", "ieee39_smes",
     ('control.smes="fuzzy"',)),
    ("fuzzy SMES, ideal estimator", "ieee39_smes",
     ('control.smes="fuzzy"', 'control.estimator="ideal"')),
    ("SSSC in 16-24, bang-bang (`ieee39_sssc`)", "ieee39_sssc", ()),
    ("SSSC in 16-24, modulation law", "ieee39_sssc", ('control.sssc="modulation"',)),
    ("SSSC in 16-17 (45 % of its reactance), bang-bang", "ieee39_sssc",
     ('plant.facts.sssc="16-17:1"', "sssc.u_max=0.004")),
    ("SSSC in 16-19 (0.004 pu), bang-bang", "ieee39_sssc",
     ('plant.facts.sssc="16-19:1"', "sssc.u_max=0.004")),
    ("both: SMES damping, SSSC bang-bang (`ieee39_both`)", "ieee39_both", ()),
)
IEEE39_EVENTS = (
    ("bus-21 fault, 21-22 opened", ()),
    ("bus-17 fault, 17-27 opened", ("plant.event.bus=17", 'plant.event.trip="17-27:1"')),
)


def ieee39_ccts() -> dict[tuple[str, str], float]:
    """The CCT (s, `swingloop cct`'s bisection) of every row and event of the table."""
    from swingloop.bus.scenario import apply_sets
    from swingloop.scenario import resolve
    from swingloop.studies import find_cct

    return {(row, event): find_cct(apply_sets(resolve(name), [*sets, *ev])).cct_s
            for row, name, sets in IEEE39_ROWS for event, ev in IEEE39_EVENTS}


def ieee39_table(ccts: dict[tuple[str, str], float] | None = None) -> str:
    """docs/NETWORKS.md's table of the bundled IEEE 39 scenarios' CCTs (a study run)."""
    ccts = ieee39_ccts() if ccts is None else ccts
    head = "| law at bus 16 (`swingloop cct`, 0.1 ms) | " + " | ".join(
        e for e, _ in IEEE39_EVENTS) + " |"
    rows = [head, "|---|" + "---|" * len(IEEE39_EVENTS)]
    for row, _, _ in IEEE39_ROWS:
        rows.append(f"| {row} | " + " | ".join(f"{ccts[(row, e)]:.4f} s"
                                             for e, _ in IEEE39_EVENTS) + " |")
    return "\n".join(rows)


def scenarios_table() -> str:
    """The bundled scenarios with their descriptions (what ``swingloop scenarios`` lists)."""
    from swingloop.scenario import available, resolve

    return "\n".join(["| scenario | what it is |", "|---|---|",
                      *(f"| `{n}` | {resolve(n).description} |" for n in available())])


# the packages, in the order of their import rules (tests/test_structure.py), then the
# benchmarks (`python -m bench.NAME`, each writing its section of BENCHMARKS.md)
PACKAGES = ("bus", "measurement", "plant_node", "pssenet", "controller_node", "engine",
            "recordings", "swingloop", "bench")


def _first_sentence(doc: str | None) -> str:
    """Up to the first full stop, colon or semicolon outside brackets."""
    first = re.sub(r":\w+:`([^`]+)`", r"`\1`", " ".join((doc or "").split("\n\n")[0].split()))
    depth = 0
    for i, c in enumerate(first):
        depth += (c in "([") - (c in ")]")
        if c in ".:;" and depth == 0 and (i + 1 == len(first) or first[i + 1] == " "):
            return first[:i]
    return first


def layout() -> str:
    """Every package and module of the project with the first sentence of its docstring
    (how it is built: where the code is)."""
    root = Path(__file__).resolve().parent.parent
    out = []
    for pkg in PACKAGES:
        out.append(f"**`{pkg}/`**\n")
        for path in sorted((root / pkg).rglob("*.py")):
            rel = path.relative_to(root / pkg).as_posix()
            doc = _first_sentence(ast.get_docstring(ast.parse(path.read_text("utf-8"))))
            if rel == "__init__.py" and not doc:
                continue
            out.append(f"- `{rel}`: {cell(doc)}" if doc else f"- `{rel}`")
        out.append("")
    return "\n".join(out).rstrip()


def main(argv: list[str] | None = None) -> None:
    """`python -m swingloop.docs`: rewrite the generated blocks that need no study run;
    with ``--studies`` also those that do (docs/NETWORKS.md's IEEE 39 CCTs)."""
    import sys

    root = Path(__file__).resolve().parent.parent
    if "--studies" in (sys.argv[1:] if argv is None else argv):
        replace_block(root / "docs" / "NETWORKS.md", "ieee39", ieee39_table())
        print("docs/NETWORKS.md: the IEEE 39 CCTs")
    replace_block(root / "docs" / "MODEL.md", "params", params_table())
    replace_block(root / "docs" / "MODEL.md", "dyr-params", dyr_markdown())
    replace_block(root / "docs" / "MODEL.md", "v-m-blanking", v_m_blanking_text())
    replace_block(root / "docs" / "WIRE.md", "truth", truth_table())
    replace_block(root / "docs" / "WIRE.md", "z-th", z_th_text())
    replace_block(root / "README.md", "study-settings", study_settings())
    guide, ref = root / "docs" / "guide", root / "docs" / "reference"
    replace_block(guide / "commands.md", "csv-columns", csv_table())
    replace_block(guide / "realtime.md", "rt-settings", rt_table())
    replace_block(guide / "scenarios.md", "scenarios", scenarios_table())
    replace_block(guide / "architecture.md", "layout", layout())
    replace_block(ref / "commands.md", "commands", commands_markdown())
    print("docs/MODEL.md: parameter tables; docs/WIRE.md: the truth messages, |Z_th|; "
          "docs/guide: the CSV columns, the realtime settings, the bundled scenarios; "
          "docs/reference/commands.md: every command")


if __name__ == "__main__":
    main()
