"""The constants of the dynamic models swingloop simulates, declared once: each with its
unit, the range a record must lie in and its meaning, like every other parameter
(:mod:`swingloop.bus.params`). The declarations check every DYR record a trajectory uses (an error
names the file, the line, the model, the constant and its range) and write the table in
docs/MODEL.md (``python -m swingloop.docs``).

Units are PSS/E's: per unit on the machine's own base MBASE (and its rated voltage) for
impedances, powers and droops; seconds for time constants and inertia.
"""

from __future__ import annotations

import math
from collections.abc import Callable
from typing import NamedTuple

from swingloop.bus.errors import CaseError
from swingloop.pssenet.dyr import DyrRecord


class Con(NamedTuple):
    """One constant of a model: unit, range [lo, hi] (open at lo when ``lo_open``) and
    meaning."""

    unit: str
    lo: float
    hi: float
    info: str
    lo_open: bool = False


_T = "s"
_PU = "pu"
_X = "pu on MBASE"

_GENROU: dict[str, Con] = {
    "Tdo_p": Con(_T, 0, 100, "d-axis transient open-circuit time constant T'do",
                 lo_open=True),
    "Tdo_pp": Con(_T, 0, 10, "d-axis subtransient open-circuit time constant T''do",
                  lo_open=True),
    "Tqo_p": Con(_T, 0, 100, "q-axis transient open-circuit time constant T'qo",
                 lo_open=True),
    "Tqo_pp": Con(_T, 0, 10, "q-axis subtransient open-circuit time constant T''qo",
                  lo_open=True),
    "H": Con(_T, 0, 10000, "inertia constant on MBASE (a large one: an infinite bus)",
             lo_open=True),
    "D": Con(_X, 0, 10000, "damping torque per unit speed deviation"),
    "Xd": Con(_X, 0, 10, "d-axis synchronous reactance", lo_open=True),
    "Xq": Con(_X, 0, 10, "q-axis synchronous reactance", lo_open=True),
    "Xd_p": Con(_X, 0, 10, "d-axis transient reactance x'd", lo_open=True),
    "Xq_p": Con(_X, 0, 10, "q-axis transient reactance x'q", lo_open=True),
    "Xd_pp": Con(_X, 0, 10, "subtransient reactance x''d = x''q", lo_open=True),
    "Xl": Con(_X, 0, 10, "stator leakage reactance"),
    "S1_0": Con(_PU, 0, 100, "saturation S(1.0) of the air-gap flux (0: none)"),
    "S1_2": Con(_PU, 0, 100, "saturation S(1.2) of the air-gap flux"),
}
# GENSAL: GENROU's but the q axis's transient circuit, saturated on e'_q alone
_GENSAL = {**{k: c for k, c in _GENROU.items() if k not in ("Tqo_p", "Xq_p")},
           "S1_0": Con(_PU, 0, 100, "saturation S(1.0) of e'_q (0: none)"),
           "S1_2": Con(_PU, 0, 100, "saturation S(1.2) of e'_q")}

CONS: dict[str, dict[str, Con]] = {
    "GENCLS": {
        "H": Con(_T, 0, 10000, "inertia constant on MBASE (a large one: an infinite bus)",
                 lo_open=True),
        "D": Con(_X, 0, 10000, "damping torque per unit speed deviation"),
    },
    "GENROU": _GENROU,
    "GENSAL": _GENSAL,
    # IEEEX1, EXDC2 and ESDC2A share their constants (PSS/E's layout)
    **{m: {
        "TR": Con(_T, 0, 10, "voltage transducer time constant (0: none)"),
        "KA": Con(_PU, 0, 1000, "regulator gain", lo_open=True),
        "TA": Con(_T, 0, 10, "regulator time constant (0: none)"),
        "TB": Con(_T, 0, 100, "lag time constant of the lead-lag (0: none)"),
        "TC": Con(_T, 0, 100, "lead time constant of the lead-lag"),
        "VRMAX": Con(_PU, -100, 100, "regulator output's upper limit"
                     + (", times V_T" if m != "IEEEX1" else "")
                     + (" (0: none)" if m == "ESDC2A" else "")),
        "VRMIN": Con(_PU, -100, 100, "regulator output's lower limit"
                     + (", times V_T" if m != "IEEEX1" else "")),
        "KE": Con(_PU, -10, 10, "exciter field constant (negative: self-excited)"),
        "TE": Con(_T, 0, 10, "exciter time constant", lo_open=True),
        "KF": Con(_PU, 0, 10, "rate feedback gain"),
        "TF1": Con(_T, 0, 100, "rate feedback time constant", lo_open=True),
        "SWITCH": Con("-", 0, 0, "PSS/E's switch, 0 (its other value is not modelled)"),
        "E1": Con(_PU, 0, 100, "first exciter voltage of the saturation curve"),
        "SE1": Con(_PU, 0, 100, "saturation S_E at E1 (0: none)"),
        "E2": Con(_PU, 0, 100, "second exciter voltage of the saturation curve"),
        "SE2": Con(_PU, 0, 100, "saturation S_E at E2 (0: none)"),
    } for m in ("EXDC2", "IEEEX1", "ESDC2A")},
    "SEXS": {
        "TA_TB": Con("-", 0, 10, "lead over lag, T_A / T_B"),
        "TB": Con(_T, 0, 100, "lag time constant of the lead-lag (0: none)"),
        "K": Con(_PU, 0, 10000, "gain", lo_open=True),
        "TE": Con(_T, 0, 10, "exciter time constant (0: none)"),
        "EMIN": Con(_PU, -100, 100, "field voltage's lower limit"),
        "EMAX": Con(_PU, -100, 100, "field voltage's upper limit"),
    },
    "EXST1": {
        "TR": Con(_T, 0, 10, "voltage transducer time constant (0: none)"),
        "VIMAX": Con(_PU, -100, 100, "regulator input's upper limit"),
        "VIMIN": Con(_PU, -100, 100, "regulator input's lower limit"),
        "TC": Con(_T, 0, 100, "lead time constant of the lead-lag"),
        "TB": Con(_T, 0, 100, "lag time constant of the lead-lag (0: none)"),
        "KA": Con(_PU, 0, 10000, "regulator gain", lo_open=True),
        "TA": Con(_T, 0, 10, "regulator time constant (0: none; then KF = 0)"),
        "VRMAX": Con(_PU, -10000, 10000, "field voltage's upper limit, less K_C I_fd"),
        "VRMIN": Con(_PU, -10000, 10000, "field voltage's lower limit, less K_C I_fd"),
        "KC": Con(_PU, 0, 10, "rectifier loading factor (commutating reactance)"),
        "KF": Con(_PU, 0, 10, "rate feedback gain"),
        "TF": Con(_T, 0, 100, "rate feedback time constant", lo_open=True),
    },
    "ESST3A": {
        "TR": Con(_T, 0, 10, "voltage transducer time constant (0: none)"),
        "VIMAX": Con(_PU, -100, 100, "regulator input's upper limit"),
        "VIMIN": Con(_PU, -100, 100, "regulator input's lower limit"),
        "KM": Con(_PU, 0, 10000, "forward gain of the inner loop", lo_open=True),
        "TC": Con(_T, 0, 100, "lead time constant of the lead-lag"),
        "TB": Con(_T, 0, 100, "lag time constant of the lead-lag (0: none)"),
        "KA": Con(_PU, 0, 10000, "regulator gain", lo_open=True),
        "TA": Con(_T, 0, 10, "regulator time constant (0: none)"),
        "VRMAX": Con(_PU, -1000, 1000, "regulator output's upper limit"),
        "VRMIN": Con(_PU, -1000, 1000, "regulator output's lower limit"),
        "KG": Con(_PU, 0, 100, "inner loop's feedback gain"),
        "KP": Con(_PU, 0, 100, "potential circuit gain"),
        "KI": Con(_PU, 0, 100, "current circuit gain"),
        "VBMAX": Con(_PU, 0, 1000, "available field voltage's upper limit", lo_open=True),
        "KC": Con(_PU, 0, 10, "rectifier loading factor (commutating reactance)"),
        "XL": Con(_X, 0, 10, "reactance of the potential source"),
        "VGMAX": Con(_PU, 0, 1000, "inner loop feedback's upper limit"),
        "THETAP": Con("deg", -180, 180, "potential circuit phase angle"),
        "TM": Con(_T, 0, 10, "inner loop's time constant", lo_open=True),
        "VMMAX": Con(_PU, -1000, 1000, "inner loop output's upper limit"),
        "VMMIN": Con(_PU, -1000, 1000, "inner loop output's lower limit"),
    },
    "TGOV1": {
        "R": Con(_X, 0, 1, "permanent droop", lo_open=True),
        "T1": Con(_T, 0, 100, "steam bowl time constant (0: none)"),
        "VMAX": Con(_X, -1000, 1000, "valve's upper limit"),
        "VMIN": Con(_X, -1000, 1000, "valve's lower limit"),
        "T2": Con(_T, 0, 100, "lead time constant of the reheater"),
        "T3": Con(_T, 0, 100, "lag time constant of the reheater (0: none)"),
        "DT": Con(_X, 0, 100, "turbine damping"),
    },
    "IEEEG1": {
        "JBUS": Con("-", 0, 0, "second shaft's bus (0: none; a second shaft is not simulated)"),
        "M": Con("-", 0, 0, "second shaft's machine (0: none)"),
        "K": Con(_X, 0, 10000, "gain, the inverse of the droop (power per unit speed)"),
        "T1": Con(_T, 0, 100, "lag time constant of the speed lead-lag (0: none)"),
        "T2": Con(_T, 0, 100, "lead time constant of the speed lead-lag"),
        "T3": Con(_T, 0, 100, "valve positioner time constant", lo_open=True),
        "UO": Con("pu/s on MBASE", 0, 1000, "valve opening rate limit"),
        "UC": Con("pu/s on MBASE", -1000, 0, "valve closing rate limit"),
        "PMAX": Con(_X, -1000, 1000, "valve's upper limit"),
        "PMIN": Con(_X, -1000, 1000, "valve's lower limit"),
        "T4": Con(_T, 0, 100, "steam chest time constant (0: none)"),
        "K1": Con(_PU, 0, 1, "high-pressure shaft's fraction after T4"),
        "K2": Con(_PU, 0, 0, "second shaft's fraction after T4 (0)"),
        "T5": Con(_T, 0, 100, "reheater time constant (0: none)"),
        "K3": Con(_PU, 0, 1, "fraction after T5"),
        "K4": Con(_PU, 0, 0, "second shaft's fraction after T5 (0)"),
        "T6": Con(_T, 0, 100, "crossover time constant (0: none)"),
        "K5": Con(_PU, 0, 1, "fraction after T6"),
        "K6": Con(_PU, 0, 0, "second shaft's fraction after T6 (0)"),
        "T7": Con(_T, 0, 100, "double reheat time constant (0: none)"),
        "K7": Con(_PU, 0, 1, "fraction after T7"),
        "K8": Con(_PU, 0, 0, "second shaft's fraction after T7 (0)"),
    },
    "IEEEST": {
        "IC": Con("-", 1, 6, "input signal: 1 speed deviation, 2 bus frequency deviation, "
                             "3 electrical power, 4 accelerating power, 5 bus voltage (6, "
                             "dV/dt, not simulated)"),
        "IB": Con("-", 0, 0, "remote bus of the input (0: the machine's own)"),
        **{f"A{k}": Con(_T if k % 2 else "s^2", 0, 100, f"filter coefficient A{k}")
           for k in range(1, 7)},
        **{f"T{k}": Con(_T, 0, 100, f"lead-lag and washout time constant T{k}")
           for k in range(1, 7)},
        "KS": Con(_PU, -1000, 1000, "stabiliser gain"),
        "LSMAX": Con(_PU, -10, 10, "output's upper limit"),
        "LSMIN": Con(_PU, -10, 10, "output's lower limit"),
        "VCU": Con(_PU, 0, 10, "output cut off above this terminal voltage (0: none)"),
        "VCL": Con(_PU, 0, 10, "output cut off below this terminal voltage (0: none)"),
    },
    "ST2CUT": {
        "ICS1": Con("-", 0, 6, "first input signal (codes as IEEEST's IC; 0: none)"),
        "IB1": Con("-", 0, 0, "its remote bus (0: the machine's own)"),
        "ICS2": Con("-", 0, 6, "second input signal"),
        "IB2": Con("-", 0, 0, "its remote bus"),
        "K1": Con(_PU, -1000, 1000, "first input's gain"),
        "K2": Con(_PU, -1000, 1000, "second input's gain"),
        **{f"T{k}": Con(_T, 0, 100, f"time constant T{k} (transducers, washout, lead-lags)")
           for k in range(1, 11)},
        "LSMAX": Con(_PU, -10, 10, "output's upper limit"),
        "LSMIN": Con(_PU, -10, 10, "output's lower limit"),
        "VCU": Con(_PU, 0, 10, "output cut off above this terminal voltage (0: none)"),
        "VCL": Con(_PU, 0, 10, "output cut off below this terminal voltage (0: none)"),
    },
}

# relations between a model's constants: (what must hold, as text; the test)
RELATIONS: dict[str, list[tuple[str, Callable[[dict[str, float]], bool]]]] = {
    "GENROU": [("Xd_pp < Xd_p <= Xd", lambda p: p["Xd_pp"] < p["Xd_p"] <= p["Xd"]),
               ("Xl < Xd_pp", lambda p: p["Xl"] < p["Xd_pp"]),
               ("Xl < Xd_p and Xl < Xq_p", lambda p: p["Xl"] < min(p["Xd_p"], p["Xq_p"])),
               ("Xd_pp < Xq_p <= Xq", lambda p: p["Xd_pp"] < p["Xq_p"] <= p["Xq"]),
               ("Tdo_pp < Tdo_p and Tqo_pp < Tqo_p",
                lambda p: p["Tdo_pp"] < p["Tdo_p"] and p["Tqo_pp"] < p["Tqo_p"]),
               ("S1_2 >= S1_0 (or S1_2 = 0: none)",
                lambda p: p["S1_2"] == 0 or p["S1_2"] >= p["S1_0"])],
    "GENSAL": [("Xl < Xd_pp < Xd_p <= Xd",
                lambda p: p["Xl"] < p["Xd_pp"] < p["Xd_p"] <= p["Xd"]),
               ("Xd_pp < Xq", lambda p: p["Xd_pp"] < p["Xq"]),
               ("Tdo_pp < Tdo_p", lambda p: p["Tdo_pp"] < p["Tdo_p"]),
               ("S1_2 >= S1_0 (or S1_2 = 0: none)",
                lambda p: p["S1_2"] == 0 or p["S1_2"] >= p["S1_0"])],
    **{m: [("VRMIN <= VRMAX", lambda p: p["VRMIN"] <= p["VRMAX"]),
           ("E1 < E2 where both saturation points are given",
            lambda p: p["SE1"] == 0 or p["SE2"] == 0 or p["E1"] < p["E2"])]
       for m in ("EXDC2", "IEEEX1", "ESDC2A")},
    "TGOV1": [("VMIN <= VMAX", lambda p: p["VMIN"] <= p["VMAX"])],
    "SEXS": [("EMIN <= EMAX", lambda p: p["EMIN"] <= p["EMAX"])],
    "EXST1": [("VIMIN <= VIMAX and VRMIN <= VRMAX",
               lambda p: p["VIMIN"] <= p["VIMAX"] and p["VRMIN"] <= p["VRMAX"])],
    "ESST3A": [("VIMIN <= VIMAX, VRMIN <= VRMAX and VMMIN <= VMMAX",
                lambda p: p["VIMIN"] <= p["VIMAX"] and p["VRMIN"] <= p["VRMAX"]
                and p["VMMIN"] <= p["VMMAX"])],
    "IEEEG1": [("PMIN <= PMAX", lambda p: p["PMIN"] <= p["PMAX"])],
    "IEEEST": [("LSMIN <= LSMAX", lambda p: p["LSMIN"] <= p["LSMAX"])],
    "ST2CUT": [("LSMIN <= LSMAX", lambda p: p["LSMIN"] <= p["LSMAX"])],
}

def _range_text(c: Con) -> str:
    return f"{'(' if c.lo_open else '['}{c.lo:g}, {c.hi:g}]"


# relations ANDES 2.0 does not require, and simulates without (its bundled ieee39_full has
# GENROU's X''_d at or below X_l on nine machines of ten): waived by convention = "andes"
ANDES_WAIVES: dict[str, tuple[str, ...]] = {"GENROU": ("Xl < Xd_pp",)}


def check(path: str, r: DyrRecord, *, waive: dict[str, tuple[str, ...]] | None = None) -> None:
    """Raise CaseError naming the file, line, model, constant and range of the first value
    of ``r`` out of its declared range, or of a relation that does not hold (but those of
    ``waive``, by model)."""
    p = r.params or {}
    where = f"{path}:{r.line}: {r.model} of machine {r.bus}:{r.id}"
    for name, c in CONS[r.model].items():
        v = p[name]
        if not (math.isfinite(v) and (v > c.lo if c.lo_open else v >= c.lo) and v <= c.hi):
            raise CaseError(f"{where}: {name} = {v:g} is out of range {_range_text(c)}"
                            f"{'' if c.unit == '-' else ' ' + c.unit} ({c.info})")
    waived = (waive or {}).get(r.model, ())
    for text, holds in RELATIONS.get(r.model, []):
        if text not in waived and not holds(p):
            raise CaseError(f"{where}: {text} does not hold ("
                            + ", ".join(f"{k} = {p[k]:g}" for k in CONS[r.model]
                                        if k in text) + ")")


def markdown() -> str:
    """The docs' table of every declared constant, model by model."""
    lines = ["| model | constant | unit | range | meaning |", "|---|---|---|---|---|"]
    for model, cons in CONS.items():
        for name, c in cons.items():
            lines.append(f"| {model} | `{name}` | {c.unit} | {_range_text(c)} | {c.info} |")
        for text, _ in RELATIONS.get(model, []):
            note = " (waived by convention = \"andes\")" if text in ANDES_WAIVES.get(
                model, ()) else ""
            lines.append(f"| {model} | | | | must hold: {text}{note} |")
    return "\n".join(lines)
