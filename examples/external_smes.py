"""An SMES controller that speaks swingloop's wire contract with zenoh and json alone.

It imports nothing of swingloop: everything it needs is in docs/WIRE.md. It only answers:
the channel both ways (the scenario's delay, jitter, loss) is the plant's. Run it through
`swingloop launch paper_smes --external smes="python examples/external_smes.py"`, or start
it yourself with the SWINGLOOP_* variables that `launch --external smes` prints.

Its law is a plain damping law on the line angle rate, rebuilt from the bus-M frame:
    delta = angle(E_A / E_B),  E_A = V_M + j X_A I_A,  E_B = V_M - j X_B I_B
    omega = filtered d(delta)/dt,  u_P = K_P omega,  u_Q = K_Q omega  (within u_max)
While the fault is on the frame describes the fault, not the machine: the rebuilt |E_A|
leaves its band (beyond E_BAND times its pre-fault value) and the estimate is blanked
(docs/MODEL.md: why not a threshold on |V_M|).
"""

import cmath
import json
import math
import os
import threading
import time
import tomllib

import zenoh

K_P, K_Q, T_F, E_BAND = 0.0, 1.0, 0.005, 1.6  # pu/(rad/s), pu/(rad/s), s, -

env = os.environ
run, device = env["SWINGLOOP_RUN_ID"], env.get("SWINGLOOP_DEVICE", "smes")
with open(env["SWINGLOOP_SCENARIO"], "rb") as f:
    scn = tomllib.load(f)
net, mach = scn["network"], scn["machine"]
X_A = mach["xd_prime"] + net["X_t"] + net["x_A"]  # E' to bus M
X_B = net["x_B"]  # bus M to the infinite bus
U_MAX, DT = scn["smes"]["u_max"], scn["sim"]["control_period"]

state = {"last_seq": -1, "answer": None, "delta": None, "omega": 0.0, "cmd_seq": 0,
         "end_seq": None, "uplink_end": None, "e0": None}
done = threading.Event()
lock = threading.Lock()


def law(m):
    """(u_P, u_Q, delta, omega, valid) for one measurement."""
    v = max(m["V_M"], 1e-6)
    i_a = complex(m["P_A"], -m["Q_A"]) / v
    i_b = -complex(m["P_B"], -m["Q_B"]) / v
    e_a = v + 1j * X_A * i_a
    if state["e0"] is None:
        state["e0"] = abs(e_a)  # the first frame is pre-fault: the machine's |E'|
    if abs(e_a) > E_BAND * state["e0"]:  # fault on: the frame does not describe the machine
        state["delta"] = None
        return 0.0, 0.0, 0.0, 0.0, False
    delta = cmath.phase(e_a / (v - 1j * X_B * i_b))
    if state["delta"] is not None:
        step = (delta - state["delta"] + math.pi) % (2 * math.pi) - math.pi
        state["omega"] += DT / (T_F + DT) * (step / DT - state["omega"])
    state["delta"] = delta
    w = state["omega"]
    u_p, u_q = K_P * w, K_Q * w
    r = math.hypot(u_p, u_q)
    if r > U_MAX:
        u_p, u_q = u_p * U_MAX / r, u_q * U_MAX / r
    return u_p, u_q, delta, w, True


def on_measurement(sample):
    m = json.loads(sample.payload.to_bytes())
    with lock:
        if m["seq"] == state["last_seq"] and state["answer"] is not None:
            pub.put(state["answer"])  # a lockstep re-publish: the same answer again
            return
        if m["seq"] < state["last_seq"]:
            return  # stale
        u_p, u_q, delta, omega, valid = law(m)
        cmd = {"v": 2, "seq": state["cmd_seq"], "t": m["t"], "wall_ns": time.time_ns(),
               "answers": m["seq"], "u_P": u_p, "u_Q": u_q,
               "estimate": {"delta": delta, "omega": omega, "valid": valid}}
        state.update(last_seq=m["seq"], answer=json.dumps(cmd).encode(),
                     cmd_seq=state["cmd_seq"] + 1)
        pub.put(state["answer"])
        if state["end_seq"] is not None and m["seq"] >= state["end_seq"]:
            done.set()


def on_event(sample):
    ev = json.loads(sample.payload.to_bytes())
    if ev.get("source") == "plant" and ev.get("kind") == "uplink_end" \
            and ev.get("detail") == device:  # the last frame our impaired uplink delivered
        state["uplink_end"] = int(ev.get("value", 0))
    elif ev.get("source") == "plant" and ev.get("kind") == "end":
        with lock:
            end = state["uplink_end"]
            state["end_seq"] = int(ev.get("value", 0)) if end is None else end
            if state["last_seq"] >= state["end_seq"]:
                done.set()


conf = zenoh.Config.from_json5(json.dumps({
    "mode": "client",  # keep trying for 20 s: the plant (the router) may still be starting
    "connect": {"endpoints": [env["SWINGLOOP_ENDPOINT"]], "timeout_ms": 20000},
    "listen": {"endpoints": []},
    "scouting": {"multicast": {"enabled": False}, "gossip": {"enabled": False}}}))
with zenoh.open(conf) as session:
    root = f"swingloop/{run}"
    pub = session.declare_publisher(f"{root}/{device}/command",
                                    priority=zenoh.Priority.REAL_TIME,
                                    congestion_control=zenoh.CongestionControl.BLOCK,
                                    express=True)
    frames = env.get("SWINGLOOP_FRAMES", "plant/measurement")  # <device>/measurement: impaired
    subs = [session.declare_subscriber(f"{root}/{frames}", on_measurement),
            session.declare_subscriber(f"{root}/events", on_event)]
    token = session.liveliness().declare_token(f"{root}/alive/{device}")  # last: ready
    done.wait(timeout=float(env.get("SWINGLOOP_MAX_S", "3600")))
    print(f"external {device}: answered up to measurement {state['last_seq']}", flush=True)
