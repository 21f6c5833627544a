"""An external SMES controller with one deliberate defect, for the conformance kit's tests.

Like examples/external_smes.py it speaks the wire contract with zenoh and json alone, but its
law is trivial (u_P = 0, u_Q = K (1 - |V_M|) within u_max) and its defect is chosen by the
first argument or by SWINGLOOP_BROKEN (an argument wins):

    none           a correct controller
    wrong_answers  ``answers`` names the next measurement (never published)
    nan            u_Q is NaN from measurement 5 on (json.dumps writes the token NaN)
    silent         connects (liveliness token) but never answers
    twice          publishes every answer twice
    version        a version-1 command (the contract before the plant owned the channel)
    wrong_t        t is 0 instead of the t of the measurement answered
    all_invalid    every command lacks its u_Q field (no answer the plant could apply)
    slow           sleeps SWINGLOOP_BROKEN_SLOW_S (default 0.2) s before each of the first
                   SWINGLOOP_BROKEN_SLOW_N (default 40) new measurements
    stale_crash    exits (code 3) when it receives a measurement older than its last
    no_repeat      ignores a re-published measurement instead of answering it again
    fresh_repeat   answers a re-published measurement by running its law again (the same
                   values, but a new seq and wall_ns: not the cached reply)
    answer_stale   answers a measurement older than its last one (a late re-publish)
    no_exit        never exits after the plant's end event

Run from the repository root: ``python tests/controllers/broken_smes.py twice``.
"""

import json
import math
import os
import sys
import threading
import time
import tomllib

import zenoh

DEFECTS = ("none", "wrong_answers", "nan", "silent", "twice", "version", "wrong_t",
           "all_invalid", "slow", "stale_crash", "no_repeat", "fresh_repeat", "answer_stale",
           "no_exit")
K = 2.0  # pu of u_Q per pu of voltage dip

env = os.environ
defect = sys.argv[1] if len(sys.argv) > 1 else env.get("SWINGLOOP_BROKEN", "none")
if defect not in DEFECTS:
    sys.exit(f"broken_smes: unknown defect {defect!r} (known: {', '.join(DEFECTS)})")
slow_s = float(env.get("SWINGLOOP_BROKEN_SLOW_S", "0.2"))
slow_n = int(env.get("SWINGLOOP_BROKEN_SLOW_N", "40"))
run, device = env["SWINGLOOP_RUN_ID"], env.get("SWINGLOOP_DEVICE", "smes")
with open(env["SWINGLOOP_SCENARIO"], "rb") as f:
    U_MAX = tomllib.load(f)["smes"]["u_max"]

state = {"last_seq": -1, "answer": None, "cmd_seq": 0, "new": 0, "end_seq": None}
done = threading.Event()
lock = threading.Lock()


def command(m):
    """The command answering measurement ``m`` (a dict), with the defect applied."""
    u_q = min(max(K * (1.0 - m["V_M"]), 0.0), U_MAX)
    if defect == "nan" and m["seq"] >= 5:
        u_q = math.nan
    cmd = {"v": 2, "seq": state["cmd_seq"], "t": m["t"], "wall_ns": time.time_ns(),
           "answers": m["seq"], "u_P": 0.0, "u_Q": u_q,
           "estimate": {"delta": 0.0, "omega": 0.0, "valid": True}}
    if defect == "wrong_answers":
        cmd["answers"] = m["seq"] + 1
    elif defect == "version":  # what a v1 controller sent
        cmd = {"v": 1, "seq": cmd["seq"], "t": m["t"], "wall_ns": cmd["wall_ns"],
               "answers": m["seq"], "t_meas": m["t"], "meas_wall_ns": m["wall_ns"],
               "t_apply": m["t"], "delivered": True, "injected_ns": 0, "delta_hat": 0.0,
               "omega_hat": 0.0, "valid": True, "u_P": 0.0, "u_Q": u_q}
    elif defect == "wrong_t":
        cmd["t"] = 0.0
    elif defect == "all_invalid":
        del cmd["u_Q"]
    return json.dumps(cmd).encode()


def on_measurement(sample):
    m = json.loads(sample.payload.to_bytes())
    with lock:
        if defect == "silent":
            return
        if m["seq"] == state["last_seq"] and state["answer"] is not None:
            if defect == "fresh_repeat":
                state["cmd_seq"] += 1
                pub.put(command(m))
            elif defect != "no_repeat":
                pub.put(state["answer"])
            return
        if m["seq"] < state["last_seq"]:
            if defect == "stale_crash":
                print(f"broken_smes: measurement {m['seq']} after {state['last_seq']}: "
                      "giving up", flush=True)
                os._exit(3)
            if defect == "answer_stale":
                pub.put(command(m))
            return
        if defect == "slow" and state["new"] < slow_n:
            time.sleep(slow_s)
        state["new"] += 1
        state.update(last_seq=m["seq"], answer=command(m), cmd_seq=state["cmd_seq"] + 1)
        pub.put(state["answer"])
        if defect == "twice":
            pub.put(state["answer"])
        if state["end_seq"] is not None and m["seq"] >= state["end_seq"]:
            done.set()


def on_event(sample):
    ev = json.loads(sample.payload.to_bytes())
    if ev.get("source") == "plant" and ev.get("kind") == "end":
        with lock:
            state["end_seq"] = int(ev.get("value", 0))
            if defect == "silent" or state["last_seq"] >= state["end_seq"]:
                done.set()


conf = zenoh.Config.from_json5(json.dumps({
    "mode": "client",
    "connect": {"endpoints": [env["SWINGLOOP_ENDPOINT"]], "timeout_ms": 20000},
    "listen": {"endpoints": []},
    "scouting": {"multicast": {"enabled": False}, "gossip": {"enabled": False}}}))
with zenoh.open(conf) as session:
    root = f"swingloop/{run}"
    pub = session.declare_publisher(f"{root}/{device}/command",
                                    priority=zenoh.Priority.REAL_TIME,
                                    congestion_control=zenoh.CongestionControl.BLOCK,
                                    express=True)
    subs = [session.declare_subscriber(f"{root}/plant/measurement", on_measurement),
            session.declare_subscriber(f"{root}/events", on_event)]
    token = session.liveliness().declare_token(f"{root}/alive/{device}")
    done.wait(timeout=float(env.get("SWINGLOOP_MAX_S", "3600")))
    if defect == "no_exit":
        time.sleep(float(env.get("SWINGLOOP_MAX_S", "3600")))
    print(f"broken_smes ({defect}): answered up to measurement {state['last_seq']}", flush=True)
