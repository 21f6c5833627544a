"""`swingloop reproduce`: every claim of the paper into docs/REPRODUCTION.md.

All studies run in-process on the same core as the bus modes, in parallel on every core,
behind one progress bar. Figures are PNG analogues of the paper's Figs 9a, 9b, 9c, 10, 13
and 14. The report is a template with named fields (``swingloop/templates/reproduction.md``)
filled from :func:`report_values`, a dict of the numbers, statuses and generated tables.
"""

from __future__ import annotations

import math
import time
from dataclasses import dataclass
from importlib.resources import files
from pathlib import Path
from typing import Any

import numpy as np

from swingloop.bus.params import markdown_table
from swingloop.bus.scenario import Scenario
from swingloop.channel_study import ChannelResults
from swingloop.channel_study import compute as channel_compute
from swingloop.channel_study import section as channel_section
from swingloop.delay import PAPER_CCT, DelaySweep, delay_sweep
from swingloop.studies import (
    CCT_DEFINITION,
    cct_task,
    estimator_errors,
    max_transfer_task,
)
from swingloop.tasks import run_tasks

PAPER = {"cct_none": 0.294, "cct_smes": 0.373, "cct_sssc": 0.330, "cap_smes": 30.4,
         "cap_sssc": 16.0, "delay_smes_ms": 28.0}
GRID = [round(0.40 + 0.05 * i, 10) for i in range(13)]  # 0.40 .. 1.00 pu
SSSC_APPENDIX = {"sssc__u_max": 0.16}

# name -> (controller, scenario changes): the CCT variants reported
VARIANTS: dict[str, tuple[str, dict[str, Any]]] = {
    "none": ("none", {}),
    "smes": ("smes", {}),
    "smes_paper": ("smes", {"control__estimator": "paper"}),
    "smes_ideal": ("smes", {"control__estimator": "ideal"}),
    "smes_table1": ("smes", {"smes__table": "table1"}),
    "smes_nopred": ("smes", {"control__predictor": False}),
    "smes_paper_nopred": ("smes", {"control__estimator": "paper", "control__predictor": False}),
    "smes_28": ("smes", {"link__delay": 0.028}),
    "smes_28_lead": ("smes", {"link__delay": 0.028, "control__lead": 0.028}),
    "smes_28_nopred": ("smes", {"link__delay": 0.028, "control__predictor": False}),
    "sssc": ("sssc", {}),
    "sssc_paper": ("sssc", {"control__estimator": "paper"}),
    "sssc_ideal": ("sssc", {"control__estimator": "ideal"}),
    "sssc_016": ("sssc", SSSC_APPENDIX),
    "sssc_nopred": ("sssc", {"control__predictor": False}),
    # the baseline laws users compare against (controller_node/laws/)
    "smes_damping": ("smes", {"control__smes": "damping"}),
    "sssc_bangbang": ("sssc", {"control__sssc": "bangbang"}),
    "smes_damping_28": ("smes", {"control__smes": "damping", "link__delay": 0.028}),
    "sssc_bangbang_016": ("sssc", {"control__sssc": "bangbang", **SSSC_APPENDIX}),
}
CAPACITY = {"none": ("none", {}), "smes": ("smes", {}), "sssc": ("sssc", {}),
            "sssc_016": ("sssc", SSSC_APPENDIX),
            "smes_paper": ("smes", {"control__estimator": "paper"}),
            "sssc_paper": ("sssc", {"control__estimator": "paper"}),
            "smes_damping": ("smes", {"control__smes": "damping"}),
            "sssc_bangbang": ("sssc", {"control__sssc": "bangbang"})}
CURVES = {"none": ("none", {}), "smes": ("smes", {}), "sssc": ("sssc", {}),
          "sssc_016": ("sssc", SSSC_APPENDIX)}
# the paper's figure each of our rows is compared with (CCT s; capacity gain %)
PAPER_CCT_OF = {"none": PAPER["cct_none"], "smes": PAPER["cct_smes"],
                "sssc": PAPER["cct_sssc"], "sssc_016": PAPER["cct_sssc"]}
PAPER_CAP_OF = {"smes": PAPER["cap_smes"], "sssc": PAPER["cap_sssc"],
                "sssc_016": PAPER["cap_sssc"]}
# the delay-sweep table's rows: (label, which sweep of Results, controller)
SWEEP_ROWS = (("SMES CCT (s)", "delay", "smes"),
              ("SMES, lead = delay, CCT (s)", "delay_lead", "smes"),
              ("SSSC CCT (s)", "delay", "sssc"),
              ("SSSC u_max 0.16 CCT (s)", "delay_016", "sssc"))
ESTIMATOR_ROW = ("| {controller} | {estimator} | {delta_max_deg:.2e} | {delta_rms_deg:.2e} | "
                 "{omega_max:.3f} | {omega_rms:.3f} |")
TEMPLATE = "templates/reproduction.md"  # in this package: the report, its fields named


@dataclass
class Results:
    cct: dict[str, Any]
    max_p0: dict[str, float]
    curves: dict[str, tuple[list[float], list[float]]]
    delay: DelaySweep
    delay_016: DelaySweep
    delay_lead: DelaySweep
    survive_28: dict[str, bool]
    channels: ChannelResults
    wall_s: float = 0.0


def _study_tasks(scn: Scenario) -> list[Any]:
    st = scn.study
    tasks: list[Any] = [(("cct", k), cct_task, (scn, c, ch, None, PAPER_CCT[c]))
                        for k, (c, ch) in VARIANTS.items()]
    tasks += [(("cap", k), max_transfer_task, (scn, c, ch, st.cct_target, st.p0_min))
              for k, (c, ch) in CAPACITY.items()]
    tasks += [(("curve", k, p), cct_task, (scn, c, {**ch, "network__P0": p}, 5e-4))
              for k, (c, ch) in CURVES.items() for p in GRID]
    return tasks


def compute(scn: Scenario, *, jobs: int | None = None, progress: Any = None) -> Results:
    from swingloop.studies import survives_task

    t0 = time.perf_counter()
    tasks = _study_tasks(scn)
    tasks += [(("ok28", k), survives_task, (scn, *VARIANTS[k], 0.373))
              for k in ("smes_28", "smes_28_lead", "smes_28_nopred")]
    tasks += [(("ok28", "smes_paper"), survives_task,
               (scn, "smes", {"control__estimator": "paper", "link__delay": 0.028,
                              "control__lead": 0.028}, 0.373))]
    res = run_tasks(tasks, jobs=jobs, progress=progress)
    cct = {k[1]: v for k, v in res.items() if k[0] == "cct"}
    cap = {k[1]: v for k, v in res.items() if k[0] == "cap"}
    curves = {}
    for name in CURVES:
        curves[name] = (GRID, [res[("curve", name, p)].cct_s for p in GRID])
    delays = np.arange(0.0, 0.2001, 0.025)
    dl = delay_sweep(scn, delays=delays, jobs=jobs, progress=progress)
    dl16 = delay_sweep(scn.replace(**SSSC_APPENDIX), controllers=("sssc",), delays=delays,
                       jobs=jobs, progress=progress)
    dlc = delay_sweep(scn, controllers=("smes",), delays=delays, jobs=jobs, progress=progress,
                      compensate=True)
    surv = {k[1]: v for k, v in res.items() if k[0] == "ok28"}
    ch = channel_compute(scn, jobs=jobs, progress=progress)
    return Results(cct, cap, curves, dl, dl16, dlc, surv, ch, time.perf_counter() - t0)


def _pct(a: float, b: float) -> float:
    return 100.0 * (a - b) / b


def _trajectory(scn: Scenario, controller: str, clear: float, **changes: Any) -> dict[str, Any]:
    from swingloop.engine.inprocess import make_runners
    from swingloop.runs import simulate_to_csv

    s = scn.replace(control__devices=controller, **changes)
    runners = make_runners(s, record=True)
    r = simulate_to_csv(s, clear=clear, duration=5.0, runners=runners)
    hist = np.array(runners[0].history) if runners else None
    return {"rows": r.rows, "stable": r.result.stable, "hist": hist, "clear": clear}


def smes_energy(rows: np.ndarray, dt: float) -> tuple[float, float]:
    """(peak-to-peak stored-energy swing, total absorbed) in pu s, from P_A + P_B."""
    p_smes = rows[:, 8] + rows[:, 9]
    e = np.concatenate([[0.0], np.cumsum(0.5 * (p_smes[1:] + p_smes[:-1]) * dt)])
    return float(e.max() - e.min()), float(e[-1])


def figures(scn: Scenario, res: Results, out: Path) -> dict[str, Any]:
    """Write the PNG figures; returns the trajectories used (for the energy numbers)."""
    from swingloop.plots import phase_plane, stacked_time, xy_curves

    tr = {"none": _trajectory(scn, "none", 0.294),
          "smes": _trajectory(scn, "smes", 0.373),
          "none_373": _trajectory(scn, "none", 0.373),
          "sssc": _trajectory(scn, "sssc", 0.330),
          "smes_28": _trajectory(scn, "smes", 0.373, link__delay=0.028, control__lead=0.028)}
    a, b, c = tr["none"]["rows"], tr["smes"]["rows"], tr["none_373"]["rows"]
    lab_u = "uncontrolled, t_cl = 0.294 s"
    lab_s = "SMES fuzzy, t_cl = 0.373 s"
    lab_c = "uncontrolled, t_cl = 0.373 s (unstable)"
    stacked_time(out / "fig9a_line_power.png", "Fig 9a analogue: line active power P_A",
                 [("P_A (pu)", [(lab_u, a[:, 0], a[:, 8]), (lab_s, b[:, 0], b[:, 8])])])
    stacked_time(out / "fig9b_swing_curves.png", "Fig 9b analogue: power-angle swing curves",
                 [("rotor angle (deg)", [(lab_u, a[:, 0], np.degrees(a[:, 1])),
                                         (lab_s, b[:, 0], np.degrees(b[:, 1])),
                                         (lab_c, c[:, 0], np.degrees(c[:, 1]))])],
                 ylim=(-60, 360))
    stacked_time(out / "fig9c_smes_controls.png", "Fig 9c analogue: SMES control functions",
                 [("u_P (pu)", [(lab_s, b[:, 0], b[:, 15])]),
                  ("u_Q (pu)", [(lab_s, b[:, 0], b[:, 16])])])
    s16 = tr["sssc"]["rows"]
    stacked_time(out / "sssc_control.png", "SSSC: swing curve and compensation, t_cl = 0.330 s",
                 [("rotor angle (deg)", [("SSSC fuzzy", s16[:, 0], np.degrees(s16[:, 1]))]),
                  ("u (pu)", [("SSSC fuzzy", s16[:, 0], s16[:, 17])])])
    cv = res.curves
    xy_curves(out / "fig10_cct_vs_p0_smes.png",
              [("uncontrolled", *cv["none"]), ("SMES fuzzy", *cv["smes"])],
              title="Fig 10 analogue: CCT versus steady-state transfer (SMES)",
              xlabel="P0 (pu)", ylabel="CCT (s)", hline=scn.study.cct_target)
    xy_curves(out / "fig13_cct_vs_p0_sssc.png",
              [("uncontrolled", *cv["none"]),
               (f"SSSC fuzzy, u_max = {scn.sssc.u_max}", *cv["sssc"]),
               ("SSSC fuzzy, u_max = 0.16", *cv["sssc_016"])],
              title="Fig 13 analogue: CCT versus steady-state transfer (SSSC)",
              xlabel="P0 (pu)", ylabel="CCT (s)", hline=scn.study.cct_target)
    d = tr["smes_28"]
    h = d["hist"]
    phase_plane(out / "fig14_phase_plane_28ms.png",
                "Fig 14 analogue: SMES loop, 28 ms delay (lead 28 ms), t_cl = 0.373 s",
                [("plant truth (rotor angle, rotor speed)", np.degrees(d["rows"][:, 1]),
                  (d["rows"][:, 2] - 1.0) * scn.machine.omega_s),
                 ("controller's estimate (phasor)", np.degrees(h[:, 1]), h[:, 2])])
    dl = res.delay.curves
    xy_curves(out / "cct_vs_delay.png",
              [(c, np.array(v.delays_s) * 1e3, v.cct_s) for c, v in dl.items()]
              + [("sssc, u_max = 0.16", np.array(res.delay_016.curves["sssc"].delays_s) * 1e3,
                  res.delay_016.curves["sssc"].cct_s)],
              title="CCT versus loop delay", xlabel="loop delay (ms)", ylabel="CCT (s)")
    return tr


def report(scn: Scenario, res: Results, tr: dict[str, Any], wall: float) -> str:
    """REPRODUCTION.md: the template rendered from :func:`report_values`."""
    return render_report(report_values(scn, res, tr, wall))


def render_report(values: dict[str, Any]) -> str:
    """The template (:data:`TEMPLATE`) filled from ``values``, its two row tables built."""
    text = (files("swingloop") / TEMPLATE).read_text(encoding="utf-8")
    rows = "\n".join(ESTIMATOR_ROW.format_map(e) for e in values["estimator_errors"])
    return text.format_map({**values, "estimator_rows": rows,
                            "delay_table": delay_table(values["delays_ms"], values["sweeps"])})


def delay_table(delays_ms: list[float], sweeps: list[tuple[str, list[float]]]) -> str:
    """The delay sweeps as a markdown table: a column per delay (ms), a row of CCTs (s)
    per sweep."""
    lines = ["| delay (ms) | " + " | ".join(f"{d:g}" for d in delays_ms) + " |",
             "|---|" + "---|" * len(delays_ms)]
    lines += [f"| {name} | " + " | ".join(f"{v:.4f}" for v in cct) + " |"
              for name, cct in sweeps]
    return "\n".join(lines)


def report_values(scn: Scenario, res: Results, tr: dict[str, Any], wall: float
                  ) -> dict[str, Any]:
    """Every number, status and generated text the report states, keyed by the template's
    fields; units in the names (``_s``, ``_ms``; ``p0`` pu, ``cap`` and ``cct_gain`` %)."""
    return {**setting_values(scn, wall), **cct_values(res), **capacity_values(res),
            **delay_values(res), **trajectory_values(scn, tr),
            "channel_section": "\n".join(channel_section(res.channels))}


def setting_values(scn: Scenario, wall: float) -> dict[str, Any]:
    """The run's settings: the study's numerics, the estimator and the devices' ratings,
    and the parameter table they come from."""
    from swingloop.sysinfo import machine

    return {"wall_s": wall, "machine": machine(), "cct_definition": CCT_DEFINITION,
            "window_s": scn.study.window, "step_ms": scn.sim.step * 1e3,
            "control_period_ms": scn.sim.control_period * 1e3, "tol_ms": scn.study.tol * 1e3,
            "estimator": scn.control.estimator, "smes_u_max": scn.smes.u_max,
            "smes_table": scn.smes.table, "sssc_u_max": scn.sssc.u_max,
            "sssc_share": scn.sssc.u_max / (scn.network.x_A + scn.network.x_B),
            "params_table": parameter_table(scn)}


def parameter_table(scn: Scenario) -> str:
    """The report's table of the parameters behind its numbers, from the declarations."""
    return markdown_table([type(getattr(scn, g)) for g in ("machine", "avr", "governor",
                                                          "network", "smes", "sssc",
                                                          "control")])


def _stability(ok: bool, *, bold: bool = True) -> str:
    return "stable" if ok else ("**unstable**" if bold else "unstable")


def cct_values(res: Results) -> dict[str, Any]:
    """CCT (s) of every variant; its gain over the uncontrolled CCT (%) and its distance
    from the paper's (ms); the 28 ms loops' verdicts for a fault cleared at 0.373 s; and
    what the predictor, the lead and the appendix rating are worth (ms)."""
    c = {k: v.cct_s for k, v in res.cct.items()}
    ok = res.survive_28
    return {"cct": c, "cct_gain": {k: _pct(v, c["none"]) for k, v in c.items()},
            "cct_vs_paper_ms": {k: (c[k] - v) * 1e3 for k, v in PAPER_CCT_OF.items()},
            "at_0373": {k: _stability(v) for k, v in ok.items()},
            "paper_at_0373": _stability(ok["smes_paper"], bold=False),
            "predictor_worth_ms": (c["smes_28"] - c["smes_28_nopred"]) * 1e3,
            "lead_shortfall_ms": (PAPER["cct_smes"] - c["smes_28"]) * 1e3,
            "sssc_016_shortfall_ms": (PAPER["cct_sssc"] - c["sssc_016"]) * 1e3}


def capacity_values(res: Results) -> dict[str, Any]:
    """Largest P0 (pu) at CCT = 0.2 s; its gain over the uncontrolled (%) and that gain's
    distance from the paper's (points)."""
    m = res.max_p0
    cap = {k: _pct(v, m["none"]) for k, v in m.items() if k != "none"}
    return {"p0": m, "cap": cap,
            "cap_vs_paper": {k: cap[k] - v for k, v in PAPER_CAP_OF.items()},
            "sssc_016_cap_shortfall": PAPER["cap_sssc"] - cap["sssc_016"]}


def delay_values(res: Results) -> dict[str, Any]:
    """The delay sweeps: the largest delay surviving the paper's CCT (ms), the CCT lost
    over the sweep (ms), the delays swept (ms) and each sweep's CCTs (s)."""
    dl, dlc = res.delay.curves, res.delay_lead.curves
    d16 = res.delay_016.curves["sssc"].max_delay_s
    sweeps = {"delay": res.delay, "delay_lead": res.delay_lead, "delay_016": res.delay_016}
    return {"max_delay_ms": {"smes": dl["smes"].max_delay_s * 1e3,
                             "smes_lead": dlc["smes"].max_delay_s * 1e3,
                             "sssc": dl["sssc"].max_delay_s * 1e3},
            "delay_loss_ms": {k: (dl[k].cct_s[0] - dl[k].cct_s[-1]) * 1e3
                              for k in ("smes", "sssc")},
            "delay_swept_ms": dl["smes"].delays_s[-1] * 1e3,
            "sssc_all_swept": " (all swept)" if dl["sssc"].all_survive else "",
            "sssc_every_swept": " (every delay swept)" if dl["sssc"].all_survive else "",
            "sssc_016_delay": ("does not survive 0.330 s even without delay"
                               if math.isnan(d16) else f"{d16 * 1e3:.1f} ms"),
            "delays_ms": [d * 1e3 for d in dl["smes"].delays_s],
            "sweeps": [(name, sweeps[which].curves[dev].cct_s)
                       for name, which, dev in SWEEP_ROWS]}


def trajectory_values(scn: Scenario, tr: dict[str, Any]) -> dict[str, Any]:
    """What single runs show: the electromechanical mode (Hz, damping ratio), the SMES's
    energy swing (pu s) and the estimators' errors along fault trajectories."""
    mode = _mode(scn)
    e_pp, e_net = smes_energy(tr["smes"]["rows"], scn.sim.step)
    errs = [estimator_errors(scn.replace(control__devices=dv), k, clear=0.3)
            for dv in ("none", "smes", "sssc") for k in ("phasor", "paper")]
    return {"mode_hz": mode.freq_hz, "mode_damping": mode.damping_ratio,
            "energy_swing": e_pp, "energy_net": e_net,
            "estimator_errors": [vars(e) for e in errs]}


# a flag of `swingloop cct` for a scenario change, where one exists (else --set)
FLAGS = {"link__delay": "--delay", "control__estimator": "--estimator"}
LAW_KEYS = {"control__smes": "smes", "control__sssc": "sssc"}


def variant_command(name: str) -> str:
    """The `swingloop cct` command that finds CCT variant ``name`` on its own (the default
    scenario, `uncontrolled`, with the variant's controller and changes), as the results
    table prints it beside the number."""
    controller, changes = VARIANTS[name]
    words = ["swingloop cct"] + ([f"--controller {controller}"] if controller != "none" else [])
    for key, value in changes.items():
        if key in FLAGS:
            words.append(f"{FLAGS[key]} {value}")
        elif key in LAW_KEYS:
            words.append(f"--law {LAW_KEYS[key]}={value}")
        else:
            words.append(f"--set {key.replace('__', '.')}={value}")
    return " ".join(words)


def results_table(scn: Scenario, res: Results) -> str:
    """The headline table: REPRODUCTION.md's summary and the README's results, one source.
    Each row names the command that prints its number alone (a test runs the CCT ones and
    compares)."""
    c, m = res.cct, res.max_p0
    base = c["none"].cct_s
    cap = {k: _pct(v, m["none"]) for k, v in m.items() if k != "none"}
    dl = res.delay.curves
    mode = _mode(scn)
    cmd = variant_command
    rows = [
        ("uncontrolled CCT, P0 = 0.58 pu", "0.294 s", f"{base:.4f} s", cmd("none")),
        ("SMES fuzzy CCT", "0.373 s (+26.9 %)",
         f"{c['smes'].cct_s:.4f} s ({_pct(c['smes'].cct_s, base):+.1f} %)", cmd("smes")),
        (f"SSSC fuzzy CCT (u_max {scn.sssc.u_max} pu; at the appendix's 0.16 pu: "
         f"{c['sssc_016'].cct_s:.4f} s)", "0.330 s (+12.2 %)",
         f"{c['sssc'].cct_s:.4f} s ({_pct(c['sssc'].cct_s, base):+.1f} %)", cmd("sssc")),
        ("transfer capacity at CCT = 0.2 s, SMES", "+30.4 %", f"{cap['smes']:+.1f} %",
         "swingloop loadability"),
        (f"transfer capacity at CCT = 0.2 s, SSSC (at 0.16 pu: {cap['sssc_016']:+.1f} %)",
         "+16.0 %", f"{cap['sssc']:+.1f} %", "swingloop loadability"),
        ("SMES with a 28 ms loop delay, fault cleared at 0.373 s", "stable",
         ("stable" if res.survive_28["smes_28_lead"] else "unstable")
         + f" (CCT {c['smes_28_lead'].cct_s:.4f} s with a 28 ms lead; "
         f"{c['smes_28'].cct_s:.4f} s without)", cmd("smes_28_lead")),
        ("the same, the law not told the delay (learned from the bus, small-signal "
         "schedule: `wams_smes`)", "-", _learned_text(res), "swingloop cct wams_smes"),
        ("SSSC tolerates delay better than SMES", "yes",
         f"SMES loses {(dl['smes'].cct_s[0] - dl['smes'].cct_s[-1]) * 1e3:.0f} ms of CCT over "
         f"0-{dl['smes'].delays_s[-1] * 1e3:.0f} ms of delay, SSSC "
         f"{(dl['sssc'].cct_s[0] - dl['sssc'].cct_s[-1]) * 1e3:.0f} ms",
         f"swingloop delay-sweep --delays 0:{dl['smes'].delays_s[-1]:g}:"
         f"{dl['smes'].delays_s[1] - dl['smes'].delays_s[0]:g}"),
        ("the paper's q1/q2 estimator, SMES CCT", "-",
         f"{c['smes_paper'].cct_s:.4f} s: the averaged current ignores the SMES's own "
         "(about 2 pu)", cmd("smes_paper")),
        ("baselines: SMES linear damping / SSSC bang-bang CCT", "-",
         f"{c['smes_damping'].cct_s:.4f} s / {c['sssc_bangbang'].cct_s:.4f} s",
         f"{cmd('smes_damping')}; {cmd('sssc_bangbang')}"),
        ("electromechanical mode", "about 0.6 Hz",
         f"{mode.freq_hz:.3f} Hz, damping ratio {mode.damping_ratio:.4f}", "swingloop modes"),
    ]
    return "\n".join(["| claim | paper | swingloop | one command |", "|---|---|---|---|",
                      *(f"| {a} | {b} | {c_} | `{d}` |" for a, b, c_, d in rows)])


def _learned_text(res: Results) -> str:
    ab = res.channels.ablation
    ok, cct, st = ab["learned + small-signal schedule (wams_smes)"]
    _, _, told = ab["told: lead = 28 ms (paper_smes)"]
    if not st.stable:
        return f"{'stable' if ok else 'unstable'} at 0.373 s (CCT {cct:.4f} s)"
    return (f"{'stable' if ok else 'unstable'} (CCT {cct:.4f} s); settles: u_Q "
            f"{st.u_pp['u_Q']:.3f} pu peak to peak over the last second of 5 s (told: "
            f"{told.u_pp['u_Q']:.3f} pu, a limit cycle)")


def _mode(scn: Scenario) -> Any:
    from plant_node.linear import electromechanical_mode

    return electromechanical_mode(scn)


def reproduce(scn: Scenario, out_dir: Path, *, jobs: int | None = None,
              progress: Any = None, readme: Path | None = None) -> tuple[Path, Results]:
    """Every study into ``out_dir``/REPRODUCTION.md with its figures; the headline table
    into ``readme`` too (between its ``results`` markers)."""
    from swingloop.blocks import replace_block

    t0 = time.perf_counter()
    res = compute(scn, jobs=jobs, progress=progress)
    tr = figures(scn, res, out_dir / "figures")
    wall = time.perf_counter() - t0
    path = out_dir / "REPRODUCTION.md"
    path.write_text(report(scn, res, tr, wall), encoding="utf-8")
    table = results_table(scn, res)
    replace_block(path, "results", table)
    if readme is not None:
        replace_block(readme, "results", table)
    return path, res
