"""The channel studies of docs/REPRODUCTION.md: CCT at PMU reporting rates, the delay
compensation's ablation, and the largest loop delay each law survives under jitter and
bursty loss. Run by `swingloop reproduce` (in-process, every core)."""

from __future__ import annotations

from dataclasses import dataclass
from typing import Any

from swingloop.bus.scenario import Scenario
from swingloop.delay import PAPER_CCT, max_delays
from swingloop.studies import cct_task, settling_task, survives_task
from swingloop.tasks import run_tasks

RATES = (1000, 50, 25, 10)  # frames/s (1000: the paper's every-step sensor)
NOISE = {"pmu__mag_noise": 0.005, "pmu__phase_noise": 0.005}  # rms TVE about 0.7 %
LEARNED = {"smes__delay_comp": "learned", "smes__small_gain": 0.8, "smes__small_filter": 0.03}
SCHEDULE = {"smes__small_gain": 0.8, "smes__small_filter": 0.03}
# the 28 ms ablation: name -> scenario changes (SMES fuzzy, t_cl = 0.373 s)
ABLATION = {
    "nothing (the law is not told the delay)": {},
    "told: lead = 28 ms (paper_smes)": {"control__lead": 0.028},
    "told + small-signal schedule": {"control__lead": 0.028, **SCHEDULE},
    "learned from the bus": {"smes__delay_comp": "learned"},
    "learned + small-signal schedule (wams_smes)": LEARNED,
}
LAWS = {"SMES fuzzy": ("smes", {}), "SMES damping": ("smes", {"control__smes": "damping"}),
        "SSSC fuzzy": ("sssc", {}), "SSSC bang-bang": ("sssc", {"control__sssc": "bangbang"})}
IMPAIRMENTS = {
    "fixed delay": {},
    "+ jitter U(0, 5 ms)": {"link__jitter": 0.005, "link__seed": 1},
    "+ 5 % bursty loss of frames (mean burst 3)": {"uplink__loss": "burst", "uplink__drop": 0.05,
                                                   "uplink__burst": 3.0, "uplink__seed": 1},
}


@dataclass
class ChannelResults:
    rate_cct: dict[tuple[str, str], float]  # (device, rate or "50+noise") -> CCT s
    ablation: dict[str, tuple[bool, float, Any]]  # name -> (survives, CCT s, Settling)
    max_delay: dict[tuple[str, str, str], float]  # (law, compensation, impairment) -> s


def _comp(comp: str) -> Any:
    """changes(delay) for a compensation: none, told (lead = delay) or learned."""
    def none(d: float) -> dict[str, Any]:
        return {"link__delay": d}

    def told(d: float) -> dict[str, Any]:
        return {"link__delay": d, "control__lead": d}

    def learned(d: float) -> dict[str, Any]:
        return {"link__delay": d, **LEARNED}

    return {"none": none, "told": told, "learned": learned}[comp]


def compute(scn: Scenario, *, jobs: int | None = None, progress: Any = None
            ) -> ChannelResults:
    tasks: list[Any] = []
    for dev in ("smes", "sssc"):
        for r in RATES:
            tasks.append((("rate", dev, str(r)), cct_task,
                          (scn, dev, {"sim__control_period": 1.0 / r}, None, PAPER_CCT[dev])))
        tasks.append((("rate", dev, "50+noise"), cct_task,
                      (scn, dev, {"sim__control_period": 0.02, **NOISE}, None,
                       PAPER_CCT[dev])))
    for name, ch in ABLATION.items():
        full = {"link__delay": 0.028, **ch}
        tasks.append((("abl_ok", name), survives_task, (scn, "smes", full, 0.373)))
        tasks.append((("abl_cct", name), cct_task, (scn, "smes", full, None, 0.373)))
        tasks.append((("abl_set", name), settling_task, (scn, "smes", full, 0.373)))
    res = run_tasks(tasks, jobs=jobs, progress=progress)
    rate = {(k[1], k[2]): v.cct_s for k, v in res.items() if k[0] == "rate"}
    abl = {n: (res[("abl_ok", n)], res[("abl_cct", n)].cct_s, res[("abl_set", n)])
           for n in ABLATION}
    cases = {}
    for law, (dev, lch) in LAWS.items():
        comps = ("none", "told", "learned") if law == "SMES fuzzy" else ("none", "told")
        for comp in comps:
            for imp, ich in IMPAIRMENTS.items():
                f = _comp(comp)
                cases[(law, comp, imp)] = (dev, _Merged(f, {**lch, **ich}), PAPER_CCT[dev])
    md = max_delays(scn, cases, jobs=jobs, progress=progress)
    return ChannelResults(rate, abl, md)


class _Merged:
    """changes(delay) plus fixed changes (a callable the parent evaluates)."""

    def __init__(self, f: Any, fixed: dict[str, Any]) -> None:
        self.f, self.fixed = f, fixed

    def __call__(self, d: float) -> dict[str, Any]:
        return {**self.fixed, **self.f(d)}


MAX_SWEPT = 0.2  # s, the largest delay max_delays sweeps


def _ms(v: float) -> str:
    if v != v:
        return "fails even at 0 ms"
    return f">= {v * 1e3:.0f} ms (all swept)" if v >= MAX_SWEPT - 1e-9 else f"{v * 1e3:.0f} ms"


def section(res: ChannelResults) -> list[str]:
    """The markdown of the section."""
    out = ["## Channels: reporting rates, delay compensation, impaired links", "",
           "The channel model, per device and direction, is docs/CHANNEL.md. CCT (s) with the "
           "measurements reported at PMU rates (C37.118 for 50 Hz; the estimator and the law "
           "run at the reporting rate, a command is held until the next frame's answer):", "",
           "| law | " + " | ".join(f"{r} frames/s" for r in RATES)
           + " | 50 frames/s + noise (0.5 % magnitude, 5 mrad phase) |",
           "|---|" + "---|" * (len(RATES) + 1)]
    for dev in ("smes", "sssc"):
        cells = [f"{res.rate_cct[(dev, str(r))]:.4f}" for r in RATES]
        out.append(f"| {dev.upper()} fuzzy | " + " | ".join(cells)
                   + f" | {res.rate_cct[(dev, '50+noise')]:.4f} |")
    out += ["", "The SMES loop with a 28 ms round trip at t_cl = 0.373 s, by what the law knows "
            "of the delay (CCT of the same loop; u_Q and rotor angle peak to peak over the "
            "last second of a 5 s run, t_cl = 0.373 s):", "",
            "| compensation | survives 0.373 s | CCT (s) | u_Q p-p (pu) | delta p-p (deg) |",
            "|---|---|---|---|---|"]
    for name, (ok, cct, st) in res.ablation.items():
        pp = (f"{st.u_pp['u_Q']:.4f} | {st.delta_pp_deg:.2f}" if st.stable
              else "lost | lost")
        out.append(f"| {name} | {'yes' if ok else 'no'} | {cct:.4f} | {pp} |")
    laws = list(dict.fromkeys(k[0] for k in res.max_delay))
    imps = list(dict.fromkeys(k[2] for k in res.max_delay))
    out += ["", "Largest controller-to-plant delay (1 ms resolution, every smaller one "
            "surviving too) that survives the paper's controlled CCT (0.373 s SMES, 0.330 s "
            "SSSC); told = the law's lead set to the delay; learned = the loop delay learned "
            "from the bus with the small-signal schedule (SMES fuzzy only). \"Fails even at 0 "
            "ms\": the law's CCT without delay is below the paper's (SMES damping: see the "
            "baseline table). The jitter lets commands overtake each other; the older is "
            "dropped as stale:", "",
            "| law | compensation | " + " | ".join(imps) + " |",
            "|---|---|" + "---|" * len(imps)]
    for law in laws:
        for comp in ("none", "told", "learned"):
            if (law, comp, imps[0]) not in res.max_delay:
                continue
            out.append(f"| {law} | {comp} | "
                       + " | ".join(_ms(res.max_delay[(law, comp, i)]) for i in imps) + " |")
    return out
