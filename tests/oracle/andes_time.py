"""How long ANDES takes for one trajectory: ``bench/networks.py`` runs this to set its
figures beside swingloop's on the same case, event, duration and step (ANDES's implicit
trapezoidal method at a fixed step, as in andes_classical.py). Prints JSON: the seconds
to load and set up the case, to solve its power flow and to run the trajectory.

    python tests/oracle/andes_time.py RAW DYR BUS FROM TO CKT [--duration 10] [--step 0.001]
"""

from __future__ import annotations

import argparse
import json
import logging
import time

import andes
from andes_classical import T_CLEAR, T_FAULT, line_idx, load


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("raw")
    ap.add_argument("dyr")
    ap.add_argument("bus", type=int)
    ap.add_argument("f", type=int)
    ap.add_argument("t", type=int)
    ap.add_argument("ckt")
    ap.add_argument("--duration", type=float, default=10.0)
    ap.add_argument("--step", type=float, default=1e-3)
    a = ap.parse_args()
    andes.config_logger(stream_level=logging.ERROR)
    t0 = time.perf_counter()
    ss = load(a.raw, a.dyr, setup=False, no_output=True, default_config=True,
              config_option=["PFlow.tol=1e-12", f"TDS.tstep={a.step:g}", "TDS.fixt=1",
                             "TDS.shrinkt=0", "TDS.tol=1e-10", f"TDS.tf={a.duration:g}",
                             "TDS.criteria=0"])
    own = list(ss.Toggle.idx.v) if ss.Toggle.n else []
    ss.add("Fault", {"bus": a.bus, "tf": T_FAULT, "tc": T_CLEAR, "xf": 1e-4, "rf": 0.0})
    ss.add("Toggle", {"model": "Line", "dev": line_idx(ss, a.f, a.t, a.ckt), "t": T_CLEAR})
    ss.setup()
    for idx in own:
        ss.Toggle.set_status(idx, 0)
    t1 = time.perf_counter()
    ss.PFlow.run()
    t2 = time.perf_counter()
    ss.TDS.run()
    t3 = time.perf_counter()
    print(json.dumps({"andes": andes.__version__, "setup_s": t1 - t0, "pflow_s": t2 - t1,
                      "tds_s": t3 - t2, "t_end": float(ss.dae.t)}))


if __name__ == "__main__":
    main()
