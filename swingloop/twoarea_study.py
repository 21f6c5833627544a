"""The two-area results (docs/TWOAREA_RESULTS.md): what local control at bus 8 does on
Kundur's system, with the fuzzy laws adapted to it and with the baseline laws.

- **Reconstruction**: the phasor estimator's inter-area angle and rate, rebuilt from the
  bus-8 frame alone, against the plant's truth (the angle between the areas' inertia
  centres) along three uncontrolled fault trajectories; angle error as an RMS after its
  constant offset, speed error as an RMS relative to the swing's peak-to-peak.
- **CCT** of the bus-7 fault cleared by opening circuit 7-8:1, for every case.
- **Damping**: the inter-area mode's damping ratio by the matrix pencil
  (``swingloop.prony``) on the inter-area angle after a small disturbance (a self-clearing
  bus-7 fault of 50 ms), against the linearisation's eigenvalue for the uncontrolled case.
- **Delay**: CCT and damping ratio against the loop delay, for the fuzzy SMES and SSSC.
"""

from __future__ import annotations

import math
import os
import time
from collections.abc import Hashable
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np

from controller_node.estimation import estimate_frame, estimator_setup, initial_tracker
from plant_node.model import make_model, model_class, small_signal
from swingloop.api import simulate
from swingloop.blocks import replace_block
from swingloop.bus.messages import Frame
from swingloop.bus.scenario import Scenario
from swingloop.equivalent import tables
from swingloop.plots import swing_curves, xy_curves
from swingloop.prony import dominant
from swingloop.scenario import resolve
from swingloop.studies import find_cct
from swingloop.tasks import run_tasks

# the scenario (and changes) of each role: Kundur's system from its RAW/DYR files
ROLES: dict[str, tuple[str, dict[str, Any]]] = {
    "none": ("twoarea", {}), "smes": ("twoarea_smes", {}), "sssc": ("twoarea_sssc", {}),
    "both": ("twoarea_both", {})}
SYSTEM = ("Kundur's two-area system at 400 MW of tie flow, read from its RAW/DYR files\n"
          "(`swingloop/scenarios/cases/kundur.raw`, `kundur_full.dyr`: GENROU machines, SEXS "
          "exciters, "
          "TGOV1\ngovernors)")

# (label, role, changes): every case of the CCT and damping tables
CASES: tuple[tuple[str, str, dict[str, Any]], ...] = (
    ("none", "none", {}),
    ("SMES fuzzy (twoarea table)", "smes", {}),
    ("SMES damping law", "smes", {"control__smes": "damping"}),
    ("SSSC fuzzy", "sssc", {}),
    ("SSSC bang-bang", "sssc", {"control__sssc": "bangbang"}),
    ("SSSC modulation law", "sssc", {"control__sssc": "modulation"}),
    ("both fuzzy", "both", {}),
    ("both linear (damping + modulation)", "both", {"control__smes": "damping",
                                                    "control__sssc": "modulation"}),
)
FIGURE_CASES = ("none", "SMES fuzzy (twoarea table)", "SSSC fuzzy", "both fuzzy")
# (label, changes to the uncontrolled scenario): the reconstruction's fault trajectories
EVENTS: tuple[tuple[str, dict[str, Any]], ...] = (
    ("bus 7, 0.10 s, 7-8:1 opened", {"fault__clear": 0.10}),
    ("bus 8, 0.30 s, self-clearing", {"plant__event__bus": 8, "plant__event__trip": "none",
                                      "fault__clear": 0.30}),
    ("bus 9, 0.10 s, 8-9:1 opened", {"plant__event__bus": 9, "plant__event__trip": "8-9:1",
                                    "fault__clear": 0.10}),
)
SMALL = {"plant__event__trip": "none", "fault__clear": 0.05}  # the damping disturbance
RINGDOWN_S = 10.0  # s of ringdown the pencil reads, from 0.5 s after clearing
DELAYS = (0.0, 0.02, 0.05, 0.1)  # s
CCT_TOL = 1e-3  # s


def case(role: str, changes: dict[str, Any]) -> Scenario:
    """The scenario of ``role`` (:data:`ROLES`) with ``changes``."""
    name, own = ROLES[role]
    ch = {**own, **changes}
    return resolve(name).replace(**ch) if ch else resolve(name)


def _angle(scn: Scenario, tr: Any) -> np.ndarray:
    """The trajectory's inter-area angle (the model's truth column), rad."""
    return tr.data[:, list(tr.columns).index(model_class(scn.plant.model).angle_column)]


@dataclass
class Reconstruction:
    event: str
    offset_deg: float  # mean of rebuilt - true angle (valid samples after clearing)
    angle_rms_deg: float  # RMS after the offset
    swing_deg: float  # peak-to-peak of the true inter-area angle
    speed_rms: float  # RMS of rebuilt - true rate, relative to its peak-to-peak
    valid: float  # share of the samples after clearing the estimator called valid


def reconstruction(scn: Scenario, label: str) -> tuple[Reconstruction, dict[str, np.ndarray]]:
    """The estimator on the uncontrolled plant's frames, against the plant's truth."""
    es = estimator_setup(scn)
    s = initial_tracker(es)
    p = make_model(scn)
    n = round(scn.sim.duration / p.h)
    spc = scn.sim.steps_per_control
    dt = spc * p.h
    rows = []
    for k in range(n + 1):
        if k % spc == 0:
            out = p.output()
            f = Frame(k // spc, p.t, *p.frame(out), p.u)
            s, e = estimate_frame(es, s, f, dt)
            rows.append((p.t, *p.truth(out), e.delta, e.omega, e.valid))
        if k < n:
            p.step()
    t, d, w, de, we, ok = (np.array(c) for c in zip(*rows, strict=True))
    after = (t >= scn.fault.t_fault + scn.fault.clear + 0.1) & ok.astype(bool)
    err = de[after] - d[after]
    off = float(err.mean())
    werr = we[after] - w[after]
    res = Reconstruction(label, math.degrees(off), math.degrees(float(np.sqrt(np.mean(
        (err - off) ** 2)))), math.degrees(float(np.ptp(d[t >= scn.fault.t_fault]))),
        float(np.sqrt(np.mean(werr ** 2)) / np.ptp(w[t >= scn.fault.t_fault])),
        float(after.sum() / (t >= scn.fault.t_fault + scn.fault.clear + 0.1).sum()))
    return res, dict(t=t, delta=d, omega=w, delta_hat=de, omega_hat=we, valid=ok)


def _fit_cell(xa: float, xb: float) -> tuple[float, float]:
    """(worst angle RMS deg, worst speed RMS share) over EVENTS with equivalent (xa, xb)."""
    angle = speed = 0.0
    for label, ch in EVENTS:
        scn = case("smes", {"control__devices": "none", **ch})
        eq = tables(scn, xa, xb)
        scn = scn.replace(**{f"{sec}__{k}": v for sec, kv in eq.items() for k, v in kv.items()})
        r, _ = reconstruction(scn, label)
        angle, speed = max(angle, r.angle_rms_deg), max(speed, r.speed_rms)
    return angle, speed


def fit_equivalent(xa: Any = None, xb: Any = None, *, jobs: int | None = None,
                   progress: Any = None) -> list[tuple[float, float, float, float]]:
    """The equivalent's (X_A, X_B) grid, best first: (X_A, X_B, worst angle RMS deg, worst
    speed RMS share), ranked by the worse of angle / 2 deg and speed / 5 %."""
    xa = np.round(np.arange(0.100, 0.1251, 0.005), 6) if xa is None else xa
    xb = np.round(np.arange(0.105, 0.1351, 0.005), 6) if xb is None else xb
    cells = [(float(a), float(b)) for a in xa for b in xb]
    res = run_tasks([((a, b), _fit_cell, (a, b)) for a, b in cells], jobs=jobs,
                    progress=progress)
    rows = [(a, b, *res[(a, b)]) for a, b in cells]
    return sorted(rows, key=lambda r: max(r[2] / 2.0, r[3] / 0.05))


def ringdown(scn: Scenario) -> dict[str, Any]:
    """The inter-area mode after the small disturbance: (f Hz, zeta) by the pencil."""
    small = scn.replace(**SMALL)
    t_end = small.fault.t_fault + small.fault.clear + 0.5 + RINGDOWN_S
    tr = simulate(small, duration=t_end)
    t, d = tr.data[:, 0], _angle(small, tr)
    m = t >= small.fault.t_fault + small.fault.clear + 0.5
    every = max(1, round(0.02 / small.sim.step))
    r = dominant(d[m][::every], every * small.sim.step, 0.2, 1.5)
    return dict(f_hz=float(r.f_hz), zeta=float(r.zeta), amplitude_deg=math.degrees(r.amplitude),
                status=tr.result.status, t=t, delta=d)


def cct_of(scn: Scenario) -> float:
    return find_cct(scn, tol=CCT_TOL).cct_s


def _tasks() -> list[tuple[Hashable, Any, tuple[Any, ...]]]:
    tasks: list[tuple[Hashable, Any, tuple[Any, ...]]] = []
    for label, role, ch in CASES:
        tasks.append((("cct", label), cct_of, (case(role, ch),)))
        tasks.append((("ring", label), ringdown, (case(role, ch),)))
    for dev in ("smes", "sssc"):
        for d in DELAYS:
            scn = case(dev, {"link__delay": d})
            tasks.append((("cct_delay", dev, d), cct_of, (scn,)))
            tasks.append((("ring_delay", dev, d), ringdown, (scn,)))
    for label, ch in EVENTS:
        tasks.append((("rec", label), reconstruction, (case("smes", {
            "control__devices": "none", **ch}), label)))
    for label, role, ch in CASES:
        if label in FIGURE_CASES:
            tasks.append((("traj", label), trajectory, (case(role, ch),)))
    return tasks


def trajectory(scn: Scenario) -> dict[str, Any]:
    """The inter-area angle along the scenario's own fault (the figure of the CCT table)."""
    tr = simulate(scn)
    return dict(t=tr.data[:, 0], delta=_angle(scn, tr), status=tr.result.status)


@dataclass
class Results:
    eig: dict[str, Any]  # the uncontrolled linearisation: pre- and post-trip modes
    tasks: dict[Hashable, Any]


def compute(*, jobs: int | None = None, progress: Any = None) -> Results:
    _, pre, _ = small_signal(case("none", {}))
    return Results({"f_hz": pre.freq_hz, "zeta": pre.damping_ratio},
                   run_tasks(_tasks(), jobs=jobs, progress=progress))


# -- the report -----------------------------------------------------------------------

TEMPLATE = """# Two-area results

Generated by `swingloop twoarea-results` ({wall:.0f} s of studies on {jobs} processes); the
model is in [TWOAREA.md](TWOAREA.md), its validation against ANDES in
[NETWORKS.md](NETWORKS.md). {system},
the controllers at bus 8 on its local frame only (phasor estimator, 100 frames/s, the
bus-8 two-machine equivalent of the scenarios' `[machine]` and `[network]` tables).

## Reconstruction at bus 8

The rebuilt inter-area angle and rate against the plant's truth (the angle between the
areas' inertia centres), uncontrolled, over the 5 s after clearing. The constant offset is
the difference between the equivalent's angle and the centres' angle; it never reaches a
law, whose breakpoints sit around the rebuilt angle's own pre-fault value. Goal: 2 deg RMS
after the offset, 5 % of the swing in speed.

| fault | offset (deg) | angle RMS, offset removed (deg) | swing (deg) | speed RMS / swing | valid |
|---|---|---|---|---|---|
{rec_rows}

![reconstruction](twoarea/reconstruction.png)

## Critical clearing time and inter-area damping

CCT: bus-7 fault cleared by opening circuit 7-8:1, bisection to {tol_ms:g} ms, window
{window:g} s (spread = the largest rotor-angle difference between two machines, lost
synchronism when it grows by more than pi). Damping: matrix pencil on the inter-area
angle over {ring:g} s of ringdown after a self-clearing 50 ms bus-7 fault. The linearisation
of the uncontrolled system gives f = {eig_f:.4f} Hz, zeta = {eig_z:.2%}; the pencil on the
uncontrolled ringdown, the first row, checks the method against it. With the switching laws
(fuzzy, bang-bang) the response is not a sum of damped sinusoids: their zeta is the
envelope the pencil fits, a figure of merit rather than an eigenvalue. The SSSC's energy
laws are not quiet at the operating point here: from the first milliseconds they switch
some compensation in and out, and the system sits about 2 deg lower when the fault comes
(the figures); their CCT starts from there.

| case | CCT (s) | vs none | f (Hz) | zeta |
|---|---|---|---|---|
{cct_rows}

![faults](twoarea/faults.png)
![ringdown](twoarea/ringdown.png)

## Loop delay

The fuzzy SMES and SSSC with a fixed loop delay (measurement to command), no compensation.

| delay (ms) | SMES CCT (s) | SMES zeta | SSSC CCT (s) | SSSC zeta |
|---|---|---|---|---|
{delay_rows}

![delay](twoarea/delay.png)

## Goals

{goals}
"""


def _goals(res: Results) -> str:
    t = res.tasks
    none_cct = t[("cct", "none")]
    lines = []
    for dev, labels in (("SMES", ("SMES fuzzy (twoarea table)", "SMES damping law")),
                        ("SSSC", ("SSSC fuzzy", "SSSC bang-bang", "SSSC modulation law"))):
        ok = [lb for lb in labels if t[("cct", lb)] > none_cct]
        lines.append(f"- {dev} raises the CCT above the uncontrolled {none_cct:.3f} s: "
                     f"{'met' if ok else 'missed'} ({', '.join(ok) or 'no law'}).")
    z = {lb: t[("ring", lb)]["zeta"] for lb, _, _ in CASES}
    good = [lb for lb in z if lb != "none" and z[lb] >= 0.05]
    lines.append(f"- Local control lifts the inter-area damping ratio from {res.eig['zeta']:.2%} "
                 f"(the linearisation) to at least 5 %: met by {len(good)} of {len(z) - 1} cases "
                 f"({', '.join(f'{lb} {z[lb]:.1%}' for lb in good)}).")
    rec = [t[("rec", lb)][0] for lb, _ in EVENTS]
    worst_a = max(r.angle_rms_deg for r in rec)
    worst_w = max(r.speed_rms for r in rec)
    lines.append(f"- Reconstruction within 2 deg RMS after the offset: "
                 f"{'met' if worst_a <= 2.0 else f'missed by {worst_a - 2.0:.2f} deg'} "
                 f"(worst {worst_a:.2f} deg); speed within 5 % of the swing: "
                 f"{'met' if worst_w <= 0.05 else 'missed'} (worst {worst_w:.1%}).")
    return "\n".join(lines)


def report(res: Results, wall: float, jobs: int) -> str:
    t = res.tasks
    none_cct = t[("cct", "none")]
    rec_rows = "\n".join(
        f"| {r.event} | {r.offset_deg:.2f} | {r.angle_rms_deg:.2f} | {r.swing_deg:.1f} | "
        f"{r.speed_rms:.1%} | {r.valid:.0%} |" for r in (t[("rec", lb)][0] for lb, _ in EVENTS))
    cct_rows = "\n".join(
        f"| {lb} | {t[('cct', lb)]:.3f} | {t[('cct', lb)] - none_cct:+.3f} | "
        f"{t[('ring', lb)]['f_hz']:.3f} | {t[('ring', lb)]['zeta']:.1%} |" for lb, _, _ in CASES)
    delay_rows = "\n".join(
        f"| {d * 1e3:g} | {t[('cct_delay', 'smes', d)]:.3f} | "
        f"{t[('ring_delay', 'smes', d)]['zeta']:.1%} | {t[('cct_delay', 'sssc', d)]:.3f} | "
        f"{t[('ring_delay', 'sssc', d)]['zeta']:.1%} |" for d in DELAYS)
    base = case("none", {})
    return TEMPLATE.format(wall=wall, jobs=jobs, system=SYSTEM,
                           rec_rows=rec_rows, cct_rows=cct_rows,
                           delay_rows=delay_rows, tol_ms=CCT_TOL * 1e3,
                           window=base.study.window, ring=RINGDOWN_S, eig_f=res.eig["f_hz"],
                           eig_z=res.eig["zeta"], goals=_goals(res))


def figures(res: Results, out: Path) -> None:
    t = res.tasks
    deg = np.degrees
    tr = [(lb, t[("traj", lb)]["t"], deg(t[("traj", lb)]["delta"])) for lb in FIGURE_CASES]
    swing_curves(out / "faults.png", tr, ylabel="inter-area angle delta_12 (deg)",
                 title="bus-7 fault cleared after 0.1 s by opening 7-8:1")
    rd = [(lb, t[("ring", lb)]["t"], deg(t[("ring", lb)]["delta"])) for lb in FIGURE_CASES]
    swing_curves(out / "ringdown.png", rd, ylabel="inter-area angle delta_12 (deg)",
                 title="ringdown after a self-clearing 50 ms bus-7 fault")
    _, sig = t[("rec", EVENTS[0][0])]
    off = math.radians(t[("rec", EVENTS[0][0])][0].offset_deg)
    ok = sig["valid"].astype(bool)
    swing_curves(out / "reconstruction.png", [
        ("true delta_12", sig["t"], deg(sig["delta"])),
        ("rebuilt at bus 8, minus the offset", sig["t"][ok], deg(sig["delta_hat"][ok] - off))],
        ylabel="inter-area angle (deg)", title=f"reconstruction: {EVENTS[0][0]}")
    ms = np.array(DELAYS) * 1e3
    xy_curves(out / "delay.png", [
        (f"{dev.upper()} fuzzy", ms, np.array([t[("cct_delay", dev, d)] for d in DELAYS]))
        for dev in ("smes", "sssc")], title="CCT against loop delay (dashed: no control)",
        xlabel="loop delay (ms)", ylabel="CCT (s)", hline=t[("cct", "none")])


def headline(res: Results, report: str = "../TWOAREA_RESULTS.md") -> str:
    """The user guide's table (docs/guide/power-systems.md): CCT and damping ratio per case;
    ``report`` is the link to TWOAREA_RESULTS.md from the page that holds it."""
    t = res.tasks
    rows = [f"| {lb} | {t[('cct', lb)]:.3f} s | {t[('ring', lb)]['zeta']:.1%} |"
            for lb, _, _ in CASES]
    return ("| two-area, bus-7 fault, 7-8:1 opened | CCT | inter-area damping |\n|---|---|---|\n"
            + "\n".join(rows) + "\n\nFrom `swingloop twoarea-results` "
            f"([docs/TWOAREA_RESULTS.md]({report}), with the reconstruction "
            "errors and the delay sweep).")


def run_study(out_dir: Path, *, jobs: int | None = None, progress: Any = None,
              readme: Path | None = None) -> tuple[Path, Results]:
    """Every study into ``out_dir``/TWOAREA_RESULTS.md and
    ``out_dir``/twoarea/*.png; the headline table into ``readme`` too (a page with
    ``twoarea`` markers)."""
    t0 = time.perf_counter()
    res = compute(jobs=jobs, progress=progress)
    figures(res, out_dir / "twoarea")
    path = out_dir / "TWOAREA_RESULTS.md"
    path.write_text(report(res, time.perf_counter() - t0, jobs or os.cpu_count() or 1),
                      encoding="utf-8")
    if readme is not None:
        link = os.path.relpath(path.resolve(), readme.resolve().parent)
        replace_block(readme, "twoarea", headline(res, Path(link).as_posix()))
    return path, res
