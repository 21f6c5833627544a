"""Regenerate tests/data/golden.mcap and golden.json (run from the repository root):

    .venv/bin/python tests/data/make_golden.py

Only when the wire format changes on purpose: the golden test exists to catch accidents.
golden_v1.mcap / golden_v1.json are the same run recorded under wire contract v1 (before
the plant owned the channel); they are kept, never regenerated, so that the readers and
replay keep reading old recordings.
"""

from __future__ import annotations

import json
import shutil
import tempfile
from collections import Counter
from pathlib import Path

from recordings.mcapio import iter_records
from swingloop.launch import launch
from swingloop.scenario import resolve

HERE = Path(__file__).resolve().parent

with tempfile.TemporaryDirectory() as d:
    r = launch(resolve("paper_smes"), clock="lockstep", duration=0.02, runs_dir=Path(d),
               run_id="golden")
    assert r.ok, r
    shutil.copy(r.run_dir / "run.mcap", HERE / "golden.mcap")
recs = list(iter_records(HERE / "golden.mcap"))
m0 = next(json.loads(x.data) for x in recs if x.topic.endswith("plant/measurement"))
want = {"counts": dict(Counter(x.topic for x in recs)),
        "schemas": sorted({x.schema_name for x in recs}),
        "first_measurement": {k: m0[k] for k in ("v", "seq", "t", "P_A", "P_B", "Q_A", "Q_B",
                                                 "I_A", "I_B", "V_M", "u_P", "u_Q", "u_sssc")},
        "scenario": "paper_smes"}
(HERE / "golden.json").write_text(json.dumps(want, indent=1) + "\n")
print(want)
