"""Regenerate tests/data/eig_andes.json: ANDES's small-signal eigenvalues of its bundled
cases whose every machine and control swingloop simulates in detail, at the power flow.

ANDES (GPL-3.0) is a test-time oracle only, its case files read from the installed package
(the SEXS variant written at run time, variants.py). Each case: power flow to 1e-12, the
time-domain initialisation, then two state matrices of ANDES's DAE, T dx/dt = f(x, y),
0 = g(x, y), reduced as ANDES's EIG routine reduces them (A = T^-1 (f_x - f_y g_y^-1 g_x),
zero-T states folded into the algebraic ones):

- ``symbolic``: ANDES's own EIG, on its symbolic Jacobians;
- ``numeric``: the same reduction on Jacobians by central differences (step 1e-6, scaled by
  the variable) of ANDES's own residuals f and g. Where ANDES's symbolic Jacobian is not
  the derivative of its residuals, this is the linearisation of the model ANDES
  simulates: ESST3A's sensed voltage V_E is a ``VarService``, which ANDES's Jacobian
  holds constant, so on IEEE 14 and WECC the two differ (by 0.04 1/s on IEEE 14's fast
  modes). Where a limiter rests exactly on its limit, an entry's two one-sided differences
  disagree and the larger (the free side's, second order) is taken: the limits are
  linearised as free, as ANDES's symbolic Jacobian has them.

Recorded: every eigenvalue to 1e-9, sorted by imaginary then real part, and the number of
states of each model ANDES carries that swingloop does not (``extra``: ANDES adds a
BusFreq, two states each, for every stabiliser's bus, used or not). For a spreadsheet case
(``convert:``, convert.py), ``conversion``: ANDES's own run of the RAW/DYR files written
from it against its run of the spreadsheet (power flow and EIG), which checks the
conversion, TGOV1 for TGOV1N among it. Its variant with live IEEEST filters is ANDES's
run of the converted files with the variant's DYR.

    python tests/oracle/andes_eig.py      # writes tests/data/eig_andes.json
    python tests/oracle/andes_eig.py --only ieee39_full ieee39_full_ieeest
"""

from __future__ import annotations

import argparse
import json
import logging
from pathlib import Path

import andes
import numpy as np
from andes.shared import spmatrix
from andes_classical import case_path, load
from andes_dynamic import EVENTS
from scipy.optimize import linear_sum_assignment

ROOT = Path(__file__).resolve().parents[2]


EPS = 1e-6


def _sorted(mu) -> dict:
    mu = np.asarray(mu, complex)
    mu = mu[np.lexsort((mu.real, mu.imag))]
    return {"re": np.round(mu.real, 9).tolist(), "im": np.round(mu.imag, 9).tolist()}


def _numeric_jacobians(ss) -> tuple[np.ndarray, ...]:
    """(f_x, f_y, g_x, g_y) by differences of ANDES's residuals at the initialised point."""
    dae = ss.dae
    models = ss.exist.pflow_tds
    x0, y0 = dae.x.copy(), dae.y.copy()

    def residual(v: np.ndarray) -> np.ndarray:
        dae.x[:], dae.y[:] = v[:dae.n], v[dae.n:]
        ss.vars_to_models()
        ss.TDS.fg_update(models)
        return np.concatenate([dae.f, dae.g])

    v0 = np.concatenate([x0, y0])
    r0 = residual(v0)
    J = np.zeros((len(v0), len(v0)))
    for k in range(len(v0)):
        h = EPS * max(1.0, abs(v0[k]))
        at = {}
        for m in (2, 1, -1, -2):
            v = v0.copy()
            v[k] += m * h
            at[m] = residual(v)
        fwd, bwd = (at[1] - r0) / h, (r0 - at[-1]) / h
        J[:, k] = (at[1] - at[-1]) / (2 * h)
        kink = np.abs(fwd - bwd) > 1e-4 * (1.0 + np.abs(fwd + bwd))
        if kink.any():
            fwd2 = (4 * at[1] - at[2] - 3 * r0) / (2 * h)
            bwd2 = (3 * r0 - 4 * at[-1] + at[-2]) / (2 * h)
            J[kink, k] = np.where(np.abs(fwd2) >= np.abs(bwd2), fwd2, bwd2)[kink]
    residual(v0)
    n = dae.n
    return J[:n, :n], J[:n, n:], J[n:, :n], J[n:, n:]


def _sparse(a: np.ndarray):
    i, j = np.nonzero(a)
    return spmatrix(a[i, j].tolist(), i.tolist(), j.tolist(), a.shape, "d")


def _conversion(ss, raw: str, dyr: str) -> dict:
    """How far ANDES's run of the files convert.py wrote is from its run of its own case
    ``ss`` (solved, its EIG run): the largest gap of a bus voltage (pu, complex) and of an
    eigenvalue of its EIG (1/s, one to one). The DYR reading gives every BusFreq ANDES's
    default time constants; they are set to the case's (a measurement no model here
    reads, MODE 3 taking the electrical power)."""
    conv = andes.load(case_path(raw), addfile=case_path(dyr), setup=True, no_output=True,
                      default_config=True, config_option=["PFlow.tol=1e-12"])
    conv.BusFreq.Tf.v[:] = ss.BusFreq.Tf.v
    conv.BusFreq.Tw.v[:] = ss.BusFreq.Tw.v
    conv.PFlow.run()
    conv.TDS.init()
    conv.EIG.run()
    v = ss.Bus.v.v * np.exp(1j * ss.Bus.a.v)
    w = conv.Bus.v.v * np.exp(1j * conv.Bus.a.v)
    mu, nu = np.asarray(ss.EIG.mu, complex), np.asarray(conv.EIG.mu, complex)
    gap = np.abs(mu[:, None] - nu[None, :])
    rows, cols = linear_sum_assignment(gap)
    return {"v_gap": float(np.max(np.abs(v - w))), "n": [len(mu), len(nu)],
            "eig_gap": float(np.max(gap[rows, cols])),
            "models": sorted(m.class_name for m in conv.models.values() if m.n)}


def eigenvalues(raw: str, dyr: str) -> dict:
    ss = load(raw, dyr, setup=True, no_output=True, default_config=True,
              config_option=["PFlow.tol=1e-12"])
    ss.PFlow.run()
    ss.TDS.init()
    ss.EIG.run()
    symbolic = _sorted(ss.EIG.mu)
    dae = ss.dae
    kept = {k: getattr(dae, k) for k in ("fx", "fy", "gx", "gy")}
    for k, a in zip(("fx", "fy", "gx", "gy"), _numeric_jacobians(ss), strict=True):
        setattr(dae, k, _sparse(a))
    mu, _ = ss.EIG.calc_eig(ss.EIG.calc_As())
    for k, a in kept.items():
        setattr(dae, k, a)
    extra = {m.class_name: int(m.n) for m in ss.models.values()
             if m.class_name == "BusFreq" and m.n}
    out = {"andes": andes.__version__, "raw": raw, "dyr": dyr, "symbolic": symbolic,
           "numeric": _sorted(mu), "extra": extra}
    if raw.startswith("convert:") and dyr.startswith("convert:"):
        out["conversion"] = _conversion(ss, raw, dyr)
    return out


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--out", type=Path, default=ROOT / "tests" / "data" / "eig_andes.json")
    ap.add_argument("--only", nargs="*", choices=sorted(EVENTS), metavar="CASE",
                    help="rerun these cases and update their entries in --out")
    a = ap.parse_args()
    andes.config_logger(stream_level=logging.ERROR)
    out = json.loads(a.out.read_text()) if a.only and a.out.exists() else {}
    out |= {k: eigenvalues(raw, dyr) for k, (raw, dyr, *_) in EVENTS.items()
            if not a.only or k in a.only}
    a.out.write_text(json.dumps(out, sort_keys=True) + "\n")
    print(f"wrote {a.out}")


if __name__ == "__main__":
    main()
