"""`swingloop reproduce`: every claim of the paper into docs/REPRODUCTION.md.

All studies run in-process on the same core as the bus modes, in parallel on every core,
behind one progress bar. Figures are PNG analogues of the paper's Figs 9a, 9b, 9c, 10, 13
and 14.
"""

from __future__ import annotations

import math
import time
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np

from bus.params import markdown_table
from bus.scenario import Scenario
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
    from engine.inprocess import make_runners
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


def _row(claim: str, paper: str, ours: str, diff: str) -> str:
    return f"| {claim} | {paper} | {ours} | {diff} |"


def report(scn: Scenario, res: Results, tr: dict[str, Any], wall: float) -> str:
    from swingloop.sysinfo import machine

    c, m = res.cct, res.max_p0
    base = c["none"].cct_s
    cap = {k: _pct(v, m["none"]) for k, v in m.items() if k != "none"}
    dl, dl16, dlc = res.delay.curves, res.delay_016.curves, res.delay_lead.curves

    def cct_row(name: str, key: str, paper_v: float | None) -> str:
        v = c[key].cct_s
        if paper_v is None:
            return _row(name, "-", f"{v:.4f} s ({_pct(v, base):+.1f} %)", "-")
        return _row(name, f"{paper_v:.3f} s ({_pct(paper_v, 0.294):+.1f} %)",
                    f"{v:.4f} s ({_pct(v, base):+.1f} %)", f"{(v - paper_v) * 1e3:+.1f} ms")

    def cap_row(name: str, key: str, paper_v: float | None) -> str:
        ours = f"{m[key]:.4f} pu ({cap[key]:+.1f} %)"
        if paper_v is None:
            return _row(name, "-", ours, "-")
        return _row(name, f"+{paper_v} %", ours, f"{cap[key] - paper_v:+.1f} points")

    e_pp, e_net = smes_energy(tr["smes"]["rows"], scn.sim.step)
    from plant_node.linear import electromechanical_mode

    mode = electromechanical_mode(scn)
    errs = [estimator_errors(scn.replace(control__devices=dv), k, clear=0.3)
            for dv in ("none", "smes", "sssc") for k in ("phasor", "paper")]
    lines = [
        "# Reproduction report",
        "",
        f"Generated by `swingloop reproduce` in {wall:.0f} s on {machine()}. Do not edit: "
        "rerun the command.",
        "",
        f"CCT definition: {CCT_DEFINITION}; window {scn.study.window} s, RK4 step "
        f"{scn.sim.step * 1e3:g} ms, control period {scn.sim.control_period * 1e3:g} ms, "
        f"resolution {scn.study.tol * 1e3:g} ms. Controllers see only the bus-M frame; "
        f"estimator **{scn.control.estimator}** (per-side phasors) unless a row says otherwise, "
        "with the fault-on predictor on. SMES u_max = "
        f"{scn.smes.u_max} pu, rule table `{scn.smes.table}`; SSSC u_max = {scn.sssc.u_max} pu "
        f"({scn.sssc.u_max / (scn.network.x_A + scn.network.x_B):.2f} (x_A + x_B); the paper "
        "allows 0.4-0.7 (x_A + x_B) and its appendix gives 0.16, reported alongside).",
        "",
        "## Summary (the README's results table)",
        "",
        "<!-- results:start -->",
        "<!-- results:end -->",
        "",
        "## The paper's claims, and ours",
        "",
        "| claim | paper | swingloop | difference |",
        "|---|---|---|---|",
        _row("uncontrolled CCT, P0 = 0.58 pu", "0.294 s", f"{base:.4f} s",
             f"{(base - 0.294) * 1e3:+.1f} ms"),
        cct_row("SMES fuzzy CCT", "smes", 0.373),
        cct_row("SSSC fuzzy CCT", "sssc", 0.330),
        cct_row("SSSC fuzzy CCT at u_max = 0.16 (appendix)", "sssc_016", 0.330),
        _row("transfer capacity at CCT = 0.2 s, uncontrolled", "base", f"{m['none']:.4f} pu",
             "-"),
        cap_row("transfer capacity at CCT = 0.2 s, SMES", "smes", 30.4),
        cap_row("transfer capacity at CCT = 0.2 s, SSSC", "sssc", 16.0),
        cap_row("transfer capacity at CCT = 0.2 s, SSSC u_max = 0.16", "sssc_016", 16.0),
        _row("SMES, 28 ms loop delay, fault cleared at 0.373 s", "stable (Fig 14)",
             ("stable" if res.survive_28["smes_28_lead"] else "**unstable**")
             + f" with a 28 ms lead (CCT {c['smes_28_lead'].cct_s:.4f} s); without lead "
             + ("stable" if res.survive_28["smes_28"] else "**unstable**")
             + f" (CCT {c['smes_28'].cct_s:.4f} s)",
             f"largest surviving delay {dlc['smes'].max_delay_s * 1e3:.1f} ms with lead, "
             f"{dl['smes'].max_delay_s * 1e3:.1f} ms without"),
        _row("greater delays make the SMES loop unstable", "yes (qualitative)",
             f"CCT falls {(dl['smes'].cct_s[0] - dl['smes'].cct_s[-1]) * 1e3:.1f} ms over "
             f"0-{dl['smes'].delays_s[-1] * 1e3:.0f} ms", "agrees"),
        _row("SSSC loop tolerates delay better than SMES", "yes (qualitative)",
             f"SSSC survives 0.330 s up to {dl['sssc'].max_delay_s * 1e3:.1f} ms"
             f"{' (all swept)' if dl['sssc'].all_survive else ''}; CCT falls "
             f"{(dl['sssc'].cct_s[0] - dl['sssc'].cct_s[-1]) * 1e3:.1f} ms over 0-200 ms",
             "agrees"),
        _row("oscillatory mode", "about 0.6 Hz", f"{mode.freq_hz:.3f} Hz, damping ratio "
             f"{mode.damping_ratio:.4f}", "-"),
        "",
        "## The same with the paper's own estimator (q1, q2) and with plant truth",
        "",
        "| claim | paper | swingloop, `paper` estimator | swingloop, `ideal` (truth) |",
        "|---|---|---|---|",
        f"| SMES CCT | 0.373 s | {c['smes_paper'].cct_s:.4f} s (without the fault-on "
        f"predictor: {c['smes_paper_nopred'].cct_s:.4f} s) | {c['smes_ideal'].cct_s:.4f} s |",
        f"| SSSC CCT | 0.330 s | {c['sssc_paper'].cct_s:.4f} s | {c['sssc_ideal'].cct_s:.4f} s |",
        f"| capacity at 0.2 s, SMES | +30.4 % | {m['smes_paper']:.4f} pu "
        f"({cap['smes_paper']:+.1f} %) | - |",
        f"| capacity at 0.2 s, SSSC | +16.0 % | {m['sssc_paper']:.4f} pu "
        f"({cap['sssc_paper']:+.1f} %) | - |",
        f"| SMES, 28 ms delay (28 ms lead), t_cl = 0.373 s | stable | "
        f"{'stable' if res.survive_28['smes_paper'] else 'unstable'} | - |",
        "",
        "Why the `paper` estimator loses the SMES gain: its averaged current ignores the SMES's "
        "own current, which is about 2 pu here, so delta is off by tens of "
        "degrees while the SMES acts (see the estimator errors below). Without an SMES the "
        "averaged and per-side reconstructions coincide, hence identical SSSC numbers.",
        "",
        "## Baseline laws beside the fuzzy ones",
        "",
        "The same plant, estimator and loop with the two baselines shipped as plug-ins "
        "(`[control] smes = \"damping\"`: u_Q = K_Q omega, K_Q = 1 pu/(rad/s); "
        "`[control] sssc = \"bangbang\"`: full compensation while omega > 0.05 rad/s).",
        "",
        "| law | CCT | capacity at CCT = 0.2 s | CCT, 28 ms delay / SSSC at u_max 0.16 |",
        "|---|---|---|---|",
        f"| SMES fuzzy (`fuzzy`) | {c['smes'].cct_s:.4f} s | {m['smes']:.4f} pu "
        f"({cap['smes']:+.1f} %) | {c['smes_28'].cct_s:.4f} s |",
        f"| SMES linear damping (`damping`) | {c['smes_damping'].cct_s:.4f} s | "
        f"{m['smes_damping']:.4f} pu ({cap['smes_damping']:+.1f} %) | "
        f"{c['smes_damping_28'].cct_s:.4f} s |",
        f"| SSSC fuzzy (`fuzzy`) | {c['sssc'].cct_s:.4f} s | {m['sssc']:.4f} pu "
        f"({cap['sssc']:+.1f} %) | {c['sssc_016'].cct_s:.4f} s |",
        f"| SSSC bang-bang (`bangbang`) | {c['sssc_bangbang'].cct_s:.4f} s | "
        f"{m['sssc_bangbang']:.4f} pu ({cap['sssc_bangbang']:+.1f} %) | "
        f"{c['sssc_bangbang_016'].cct_s:.4f} s |",
        "",
        "## Ablations: what each choice is worth",
        "",
        "| variant | SMES CCT | SSSC CCT |",
        "|---|---|---|",
        f"| project default | {c['smes'].cct_s:.4f} s | {c['sssc'].cct_s:.4f} s |",
        f"| the paper's Table I verbatim (`[smes] table = \"table1\"`) | "
        f"{c['smes_table1'].cct_s:.4f} s | - |",
        f"| no fault-on predictor (`[control] predictor = false`) | "
        f"{c['smes_nopred'].cct_s:.4f} s | {c['sssc_nopred'].cct_s:.4f} s |",
        f"| 28 ms loop delay | {c['smes_28'].cct_s:.4f} s | - |",
        f"| 28 ms loop delay, 28 ms lead (`[control] lead = 0.028`) | "
        f"{c['smes_28_lead'].cct_s:.4f} s | - |",
        f"| 28 ms loop delay, no fault-on predictor | {c['smes_28_nopred'].cct_s:.4f} s | - |",
        f"| SSSC at the appendix rating u_max = 0.16 | - | {c['sssc_016'].cct_s:.4f} s |",
        "",
        "The improved table changes one cell of Table I (U/Z: ZE/PS -> NS/PL, the braking-"
        "optimal direction phi(150 deg); see `controller_node/rules/smes.toml`). The fault-on "
        "predictor carries delta and omega through the blanked fault with the swing equation "
        "and the measured P_A, so the controller acts from the first sample after clearing "
        f"(without it the 28 ms loop loses "
        f"{(c['smes_28'].cct_s - c['smes_28_nopred'].cct_s) * 1e3:.1f} ms more of CCT: the "
        "device sits idle for the delay plus the filter's re-seed). The lead evaluates the "
        "fuzzy law at the line angle extrapolated by the known loop delay, delta + omega tau. "
        "Without the lead the 28 ms loop falls short of 0.373 s by "
        f"{(0.373 - c['smes_28'].cct_s) * 1e3:.1f} ms: the predictor integrates the rotor's "
        "swing equation, but the line angle it stands for runs ahead of the rotor during the "
        "fault (e'd decays with T'qo = 0.3 s), so the commands sent in the last 28 ms of the "
        "fault are for a smaller angle than the one they meet.",
        "",
        "The SSSC controller is at its rating for most of the first swing (bang-bang in "
        "effect), so its CCT is set by u_max: "
        f"{c['sssc_016'].cct_s:.4f} s at 0.16, {c['sssc'].cct_s:.4f} s at {scn.sssc.u_max}. "
        f"At 0.16 the SSSC falls short of the paper's 0.330 s by "
        f"{(0.330 - c['sssc_016'].cct_s) * 1e3:.1f} ms and of +16.0 % capacity by "
        f"{16.0 - cap['sssc_016']:.1f} points: a bigger device, not a better controller, "
        "closes that gap.",
        "",
        "## Delay sweeps",
        "",
        "| delay (ms) | " + " | ".join(f"{d * 1e3:g}" for d in dl["smes"].delays_s) + " |",
        "|---|" + "---|" * len(dl["smes"].delays_s),
    ]
    for name, cur in (("SMES CCT (s)", dl["smes"]), ("SMES, lead = delay, CCT (s)", dlc["smes"]),
                      ("SSSC CCT (s)", dl["sssc"]),
                      ("SSSC u_max 0.16 CCT (s)", dl16["sssc"])):
        lines.append(f"| {name} | " + " | ".join(f"{v:.4f}" for v in cur.cct_s) + " |")
    d16 = dl16["sssc"].max_delay_s
    d16_text = ("does not survive 0.330 s even without delay" if math.isnan(d16)
                else f"{d16 * 1e3:.1f} ms")
    lines += [
        "",
        f"Largest delay surviving the paper's controlled CCT: SMES "
        f"{dl['smes'].max_delay_s * 1e3:.1f} ms (t_cl = 0.373 s; "
        f"{dlc['smes'].max_delay_s * 1e3:.1f} ms with lead = delay); SSSC "
        f"{dl['sssc'].max_delay_s * 1e3:.1f} ms (t_cl = 0.330 s)"
        f"{' (every delay swept)' if dl['sssc'].all_survive else ''}; SSSC at 0.16: "
        f"{d16_text}.",
        "",
        "## Estimator errors along fault trajectories (t_cl = 0.3 s, fault-off samples)",
        "",
        "| loop | estimator | max delta error (deg) | rms (deg) | max omega error (rad/s) "
        "| rms (rad/s) |",
        "|---|---|---|---|---|---|",
    ]
    for e in errs:
        lines.append(f"| {e.controller} | {e.estimator} | {e.delta_max_deg:.2e} | "
                     f"{e.delta_rms_deg:.2e} | {e.omega_max:.3f} | {e.omega_rms:.3f} |")
    lines += [
        "",
        "omega errors are measured against the derivative of the true line angle, 20 ms away "
        "from the switching instants; the per-side phasor delta is exact to rounding.",
        "",
        "## SMES energy",
        "",
        f"Along the t_cl = 0.373 s SMES trajectory the coil's stored energy swings by "
        f"{e_pp:.3f} pu s (net {e_net:+.3f} pu s over 5 s). On a machine base of S MVA that is "
        f"{e_pp:.3f} S MJ: on any plausible base (hundreds of MVA) far more than the paper's "
        "'10 MJ exchanged' 30 MJ unit. With u_max = 0.345 the modelled device is much larger "
        "than the one the paper describes; we keep the paper's u_max and say so.",
        "",
        *channel_section(res.channels),
        "",
        "## Parameter choices behind these numbers",
        "",
        "Status: legible (read in the paper), inferred (garbled), calibrated, assumed (the paper "
        "is silent), setting (numerics). Generated from the declarations (`swingloop params`).",
        "",
        parameter_table(scn),
        "",
        "## Figures",
        "",
        "![Fig 9a](figures/fig9a_line_power.png)",
        "![Fig 9b](figures/fig9b_swing_curves.png)",
        "![Fig 9c](figures/fig9c_smes_controls.png)",
        "![Fig 10](figures/fig10_cct_vs_p0_smes.png)",
        "![Fig 13](figures/fig13_cct_vs_p0_sssc.png)",
        "![Fig 14](figures/fig14_phase_plane_28ms.png)",
        "![SSSC](figures/sssc_control.png)",
        "![delay](figures/cct_vs_delay.png)",
        "",
    ]
    return "\n".join(lines)


def parameter_table(scn: Scenario) -> str:
    """The report's table of the parameters behind its numbers, from the declarations."""
    return markdown_table([type(getattr(scn, g)) for g in ("machine", "avr", "governor",
                                                          "network", "smes", "sssc",
                                                          "control")])


def results_table(scn: Scenario, res: Results) -> str:
    """The headline table: REPRODUCTION.md's summary and the README's results, one source."""
    c, m = res.cct, res.max_p0
    base = c["none"].cct_s
    cap = {k: _pct(v, m["none"]) for k, v in m.items() if k != "none"}
    dl = res.delay.curves
    mode = _mode(scn)
    rows = [
        ("uncontrolled CCT, P0 = 0.58 pu", "0.294 s", f"{base:.4f} s"),
        ("SMES fuzzy CCT", "0.373 s (+26.9 %)",
         f"{c['smes'].cct_s:.4f} s ({_pct(c['smes'].cct_s, base):+.1f} %)"),
        (f"SSSC fuzzy CCT (u_max {scn.sssc.u_max} pu; at the appendix's 0.16 pu: "
         f"{c['sssc_016'].cct_s:.4f} s)", "0.330 s (+12.2 %)",
         f"{c['sssc'].cct_s:.4f} s ({_pct(c['sssc'].cct_s, base):+.1f} %)"),
        ("transfer capacity at CCT = 0.2 s, SMES", "+30.4 %", f"{cap['smes']:+.1f} %"),
        (f"transfer capacity at CCT = 0.2 s, SSSC (at 0.16 pu: {cap['sssc_016']:+.1f} %)",
         "+16.0 %", f"{cap['sssc']:+.1f} %"),
        ("SMES with a 28 ms loop delay, fault cleared at 0.373 s", "stable",
         ("stable" if res.survive_28["smes_28_lead"] else "unstable")
         + f" (CCT {c['smes_28_lead'].cct_s:.4f} s with a 28 ms lead; "
         f"{c['smes_28'].cct_s:.4f} s without)"),
        ("the same, the law not told the delay (learned from the bus, small-signal "
         "schedule: `wams_smes`)", "-", _learned_text(res)),
        ("SSSC tolerates delay better than SMES", "yes",
         f"SMES loses {(dl['smes'].cct_s[0] - dl['smes'].cct_s[-1]) * 1e3:.0f} ms of CCT over "
         f"0-{dl['smes'].delays_s[-1] * 1e3:.0f} ms of delay, SSSC "
         f"{(dl['sssc'].cct_s[0] - dl['sssc'].cct_s[-1]) * 1e3:.0f} ms"),
        ("the paper's q1/q2 estimator, SMES CCT", "-",
         f"{c['smes_paper'].cct_s:.4f} s: the averaged current ignores the SMES's own "
         "(about 2 pu)"),
        ("baselines: SMES linear damping / SSSC bang-bang CCT", "-",
         f"{c['smes_damping'].cct_s:.4f} s / {c['sssc_bangbang'].cct_s:.4f} s"),
        ("electromechanical mode", "about 0.6 Hz",
         f"{mode.freq_hz:.3f} Hz, damping ratio {mode.damping_ratio:.4f}"),
    ]
    return "\n".join(["| claim | paper | swingloop |", "|---|---|---|",
                      *(f"| {a} | {b} | {c_} |" for a, b, c_ in rows)])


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
