"""A hostile client floods every subscribed key during a realtime run: nothing is lost,
every bad payload is refused and counted where it was refused (bench/flood.py measures what
the flood costs the loop's timing)."""

from __future__ import annotations

from bench.flood import BLOB, nested, run_flooded
from swingloop.bus.keys import Keys
from swingloop.bus.session import ROUTER_MAX_PAYLOAD


def test_flood_on_every_key_loses_nothing(tmp_path):
    # Known and open (see docs/guide/limits.md): late in a long suite, the end of a flooded
    # run sometimes reaches a controller only after its grace (it ends "plant gone" with the
    # last frames still held back in transport). One such run is run again, once; two in a
    # row fail, and every assertion below holds for the run that counts.
    for attempt in range(2):
        r = run_flooded(1200, 1.5, rt=False, runs_dir=tmp_path / str(attempt), duration=8.0,
                        blob_share=0.03)
        ends = [r["launch"].summaries.get(d, {}).get("end", "") for d in ("smes", "sssc")]
        if not any("plant gone" in e for e in ends):
            break
    res = r["launch"]
    assert res.ok, res.summaries
    p, rec = res.summaries["plant"], res.summaries["recorder"]
    run = Keys(res.run_id)
    sent = r["sent"]
    assert sum(map(sum, (v.values() for v in sent.values()))) == 1200
    # a precondition, not a timing claim: the accounting below needs the whole flood inside
    # the run (8 s of realtime after start-up; the flood takes 1.5 s)
    assert r["ended_s"] < 8.0, "the flood outlasted the run: lengthen it"
    # the 3 MB blobs and the 100 KB nested arrays are over the router's limit
    big = {"blob", "nested"}
    assert BLOB > ROUTER_MAX_PAYLOAD and len(nested()) > ROUTER_MAX_PAYLOAD
    assert all(v.get("blob") and v.get("nested") for v in sent.values())
    small = {k: sum(n for kind, n in v.items() if kind not in big) for k, v in sent.items()}
    # every measurement reached both controllers; no command lost on the way
    for d in ("smes", "sssc"):
        c = res.summaries[d]
        assert c["measurements_received"] == p["measurements_published"] == 8001, (
            d, c["end"], c["measurements_received"], p["measurements_published"])
        assert c["gaps"] == 0
        assert p["answer_gaps"].get(d, 0) == 0
        # each flood payload on a command key: rejected after decoding or rate-limited;
        # the big ones never reached the plant (the router dropped them)
        ing = p["ingress"][d]
        assert ing["too_large"] == 0
        rejected = sum(v for k, v in p["rejected"].items() if k.startswith(f"{d}:"))
        assert rejected + ing["rate_limited"] + ing["inbox_full"] == small[run.command(d)]
        # the flood's measurements and events: each controller refused every one it got
        got_meas = sum(v for k, v in c["rejected"].items() if k.startswith("measurement:"))
        got_ev = sum(v for k, v in c["rejected"].items() if k.startswith("events:"))
        assert got_meas == small[run.measurement] and got_ev == small[run.events]
    assert rec["gaps"] == 0  # the recording has every clean message of the run
