"""Reliability: malformed payloads on every subscribed key, and process faults."""

from __future__ import annotations

import json
import signal
import warnings
from collections import Counter
from pathlib import Path

import pytest
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st

from recordings.mcapio import iter_records
from swingloop.bus.keys import Keys
from swingloop.bus.messages import (
    Event,
    Measurement,
    MessageError,
    command_type,
    decode,
    encode,
    make,
)
from swingloop.bus.session import ROUTER_MAX_PAYLOAD, publisher
from swingloop.scenario import resolve
from tests.busutil import Run, bus_client, first, running, subscribe

SmesCommand = command_type("smes")
SsscCommand = command_type("sssc")

N_PER_KEY = 10_000


def _valid_measurement(seq: int) -> bytes:
    return encode(make(Measurement, seq=seq, t=0.0, P_A=0.5, P_B=-0.5, Q_A=0.1, Q_B=-0.1,
                       I_A=0.6, I_B=0.6, V_M=1.0, u_P=0.0, u_Q=0.0, u_sssc=0.0))


def _valid_command(answers: int) -> bytes:
    return encode(make(SmesCommand, seq=0, t=0.0, answers=answers, u_P=0.0, u_Q=0.0))


def _valid_event() -> bytes:
    return encode(make(Event, seq=0, t=0.0, source="fuzz", kind="x"))


def _mutations(valid: bytes) -> st.SearchStrategy[bytes]:
    """Ways to break a valid payload: every one must be rejected."""
    obj = json.loads(valid)
    fields = sorted(obj)
    junk = st.one_of(st.text(max_size=8), st.lists(st.integers(), max_size=3), st.booleans(),
                     st.none(), st.dictionaries(st.text(max_size=3), st.integers(), max_size=2))

    def with_field(name: str, value: object) -> bytes:
        return json.dumps({**obj, name: value}).encode()

    return st.one_of(
        st.binary(max_size=300),  # random bytes
        st.integers(1, len(valid) - 1).map(lambda n: valid[:n]),  # truncated JSON
        st.tuples(st.sampled_from(fields), junk).map(lambda kv: with_field(*kv)),  # types
        st.sampled_from([f for f in fields if isinstance(obj[f], float)]).flatmap(
            lambda f: st.sampled_from([b"NaN", b"Infinity", b"-Infinity", b"1e999", b"null"])
            .map(lambda tok: valid.replace(f'"{f}":{json.dumps(obj[f])}'.encode(),
                                           f'"{f}":'.encode() + tok, 1))),  # non-finite
        st.integers(2**64, 2**80).map(lambda big: with_field("seq", big)),  # huge numbers
        st.integers(2, 99).map(lambda v: with_field("v", v)),  # wrong schema version
        st.text(min_size=1, max_size=8).filter(lambda k: k not in obj).map(
            lambda k: json.dumps({**obj, k: 1}).encode()),  # unknown fields
    )


ONE_MB = [b"{" + bytes([32 + i]) * (1 << 20) + b"}" for i in range(5)]  # 1 MB payloads


def _rejected(cls: type, payload: bytes) -> bool:
    try:
        decode(cls, payload)
    except MessageError:
        return True
    return False


def _generate(strategy: st.SearchStrategy[bytes], cls: type) -> list[bytes]:
    """N_PER_KEY payloads that ``cls`` rejects: five 1 MB ones, the rest from hypothesis."""
    got: list[bytes] = list(ONE_MB)
    assert all(_rejected(cls, b) for b in got)

    @settings(max_examples=400, database=None, derandomize=True, deadline=None,
              suppress_health_check=list(HealthCheck))
    @given(st.lists(strategy, min_size=50, max_size=50))
    def collect(batch: list[bytes]) -> None:
        for b in batch:
            if len(got) < N_PER_KEY and _rejected(cls, b):
                got.append(b)

    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        collect()
    while len(got) < N_PER_KEY:  # top up deterministically if hypothesis stopped early
        got.append(b"\x00" + len(got).to_bytes(4, "little"))
    return got


@pytest.fixture(scope="module")
def fuzz_payloads() -> dict[str, list[bytes]]:
    """10,000 generated bad payloads per subscribed key (generated once, deterministic)."""
    out: dict[str, list[bytes]] = {}
    specs = {"measurement": (_mutations(_valid_measurement(5)), Measurement),
             "command": (_mutations(_valid_command(0)), SmesCommand),
             "events": (_mutations(_valid_event()), Event)}
    for name, (strategy, cls) in specs.items():
        out[name] = _generate(strategy, cls)
    # two stale-but-well-formed kinds, rejected by the nodes (not by the schema)
    out["stale_measurement"] = [_valid_measurement(0)] * 50
    out["stale_command"] = [_valid_command(0)] * 50
    out["future_command"] = [_valid_command(10**9)] * 50
    return out


def _latest_t(q) -> float:
    """The largest t among the valid measurements received so far (drains the queue)."""
    import queue

    latest = 0.0
    while True:
        try:
            b = q.get_nowait()
        except queue.Empty:
            return latest
        if not _rejected(Measurement, b):
            latest = max(latest, decode(Measurement, b).t)


def test_every_fuzz_payload_is_invalid(fuzz_payloads):
    kinds = Counter()
    for b in fuzz_payloads["measurement"]:
        try:
            decode(Measurement, b)
        except MessageError as e:
            kinds[e.reason] += 1
    assert sum(kinds.values()) == N_PER_KEY
    assert {"json", "schema", "version", "too_large"} <= kinds.keys()
    print("rejection reasons for measurements:", dict(kinds))


def test_fuzzing_every_key_during_lockstep(tmp_path, fuzz_payloads, run_cli):
    """No node crashes, every payload is rejected and counted, the trajectory is the clean
    one, the recording holds the clean messages and the reject counters."""
    # long enough (about 8 s of wall time) that the whole burst lands while the run is on
    # no ingress rate limit here: this test counts every rejection (tests/test_flood.py
    # covers the limit)
    scn = resolve("paper_smes").replace(sim__duration=15.0, bus__max_command_rate=1e7,
                                        bus__max_command_burst=10**7)
    run = Run(tmp_path, scn, clock="lockstep", record=True)
    keys = Keys("t")
    with running(run):
        with bus_client(run.port) as s:
            q = subscribe(s, keys.measurement)
            first(q, lambda b: not _rejected(Measurement, b)
                  and decode(Measurement, b).seq >= 10)
            # BLOCK congestion control (the nodes' own setting): the default, DROP, may drop
            # towards the slowest subscriber under this burst, and every payload must arrive
            p_meas = publisher(s, keys.measurement)
            p_cmd = publisher(s, keys.command("smes"))
            p_sssc = publisher(s, keys.command("sssc"))  # subscribed by the plant too
            p_ev = publisher(s, keys.events)
            commands = (fuzz_payloads["command"] + fuzz_payloads["stale_command"]
                        + fuzz_payloads["future_command"])
            for b in commands:
                p_cmd.put(b)
            for b in commands:
                p_sssc.put(b)
            for b in fuzz_payloads["measurement"] + fuzz_payloads["stale_measurement"]:
                p_meas.put(b)
            for b in fuzz_payloads["events"]:
                p_ev.put(b)
            sent_at = _latest_t(q)  # simulated time the run had reached when the burst ended
            assert run.wait("plant", timeout=300) == 0
            assert run.wait("smes", timeout=60) == 0
            assert run.wait("recorder", timeout=60) == 0
    plant, smes = run.summary("plant"), run.summary("smes")
    rec = json.loads((tmp_path / "recorder.json").read_text())
    assert sent_at < 14.0, "the burst outlasted the run: lengthen it"
    # the router drops the 1 MB payloads (bus.session.router_limits): no node sees them
    dropped = sum(len(b) > ROUTER_MAX_PAYLOAD for b in fuzz_payloads["command"])
    assert dropped == len(ONE_MB)
    n_cmd = N_PER_KEY + 100 - dropped
    assert plant["completed"] and plant["rejected_total"] == 2 * n_cmd
    assert plant["rejected"]["smes:stale"] == 50 and plant["rejected"]["smes:future"] == 50
    assert sum(v for k, v in plant["rejected"].items() if k.startswith("sssc:")) == n_cmd
    n_meas = N_PER_KEY + 50 - dropped
    meas_rej = sum(v for k, v in smes["rejected"].items() if k.startswith("measurement:"))
    ev_rej = sum(v for k, v in smes["rejected"].items() if k.startswith("events:"))
    assert meas_rej == n_meas and smes["rejected"]["measurement:stale"] == 50
    assert ev_rej == N_PER_KEY - dropped
    # the recorder saw every payload the router let through: the bad ones on #rejected
    chans = rec["channels"]
    want = (3 * (N_PER_KEY - dropped)
            + sum(_rejected(SsscCommand, b) for b in commands if len(b) <= ROUTER_MAX_PAYLOAD))
    assert sum(sum(c["rejected"].values()) for c in chans.values()) == want
    print("plant rejected:", plant["rejected"])
    print("controller rejected:", smes["rejected"])
    # identical to a clean in-process run
    clean = tmp_path / "clean.csv"
    run_cli("simulate", str(run.scen), "--csv", str(clean), check=True)
    assert (tmp_path / "plant.csv").read_text() == clean.read_text()
    # the recording's clean channels validate and count what was published
    counts = Counter(r.topic.split("/", 2)[2] for r in iter_records(tmp_path / "r.mcap"))
    assert counts["plant/state"] == plant["states_published"]
    # + the stale ones sent by the test, + lockstep re-publications after a slow answer
    assert counts["plant/measurement"] == (plant["measurements_published"] + 50
                                           + plant["resent"])
    assert counts["plant/measurement#rejected"] == N_PER_KEY - dropped


def test_controller_restart_resumes_control(tmp_path):
    """Realtime: SIGKILL the controller at the fault, watchdog engages, a new controller
    takes over, the plant reports the resumption and the recording shows the gap."""
    # long enough for a second controller to start and load its kernels on a loaded
    # machine (a 4 s run once ended before it was up)
    scn = resolve("paper_smes").replace(sim__duration=10.0)
    run = Run(tmp_path, scn, clock="realtime", record=True)
    keys = Keys("t")
    with running(run):
        with bus_client(run.port) as s:
            ev = subscribe(s, keys.events)

            def kind(k: str):
                return lambda b: not _rejected(Event, b) and decode(Event, b).kind == k

            first(ev, kind("fault_on"))
            run.kill("smes", signal.SIGKILL)
            wd = decode(Event, first(ev, kind("watchdog")))
            run.start_controller("smes", tag="2")
            res = decode(Event, first(ev, kind("resumed")))
            assert run.wait("plant", timeout=120) == 0
            assert run.wait("smes2", timeout=60) == 0
            assert run.wait("recorder", timeout=60) == 0
    p = run.summary("plant")
    assert p["completed"] and p["watchdog"] == {"smes": 1}
    t_wd = wd.value
    print(f"watchdog at t = {t_wd:.3f} s, resumed: {res.detail}")
    # after the fault and the kill; on a loaded machine the test may see the fault late and
    # kill later, so the bound is loose
    assert 0.5 <= t_wd <= 0.5 + scn.bus.watchdog + 1.0
    cmds = [r for r in iter_records(tmp_path / "r.mcap") if r.topic == keys.command("smes")]
    t = [decode(SmesCommand, r.data).t for r in cmds]
    gaps = [b - a for a, b in zip(t, t[1:], strict=False) if b > a]
    assert max(gaps) > scn.bus.watchdog  # the outage is in the recording
    k = max(range(len(t) - 1), key=lambda i: t[i + 1] - t[i])
    back = t[k + 1:]
    # and control came back and held. How near the end its last command falls depends on
    # the load: beside two CPU-bound processes a starved controller's last answers came
    # after the plant had ended (last command at t = 9.53 s of 10 once)
    assert len(back) >= 500 and back[-1] - back[0] >= 1.0


def test_killed_plant_stops_everyone_and_launch_names_it(tmp_path):
    import os
    import subprocess
    import sys

    from swingloop.bus.session import free_port
    from tests.busutil import ROOT

    port = free_port()
    proc = subprocess.Popen([sys.executable, "-m", "swingloop.cli", "launch", "paper_smes",
                             "--duration", "30", "--port", str(port), "--runs-dir",
                             str(tmp_path / "runs")],
                            cwd=ROOT, stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True)
    try:
        with bus_client(port) as s:
            q = subscribe(s, "swingloop/*/plant/measurement")
            first(q, lambda b: decode(Measurement, b).t >= 1.0, timeout=60)
        (run_dir,) = list((tmp_path / "runs").iterdir())
        plant_pid = _pid_of(run_dir)
        assert plant_pid
        os.kill(plant_pid, signal.SIGKILL)
        out, err = proc.communicate(timeout=60)
    finally:
        if proc.poll() is None:
            proc.kill()
    assert proc.returncode == 1
    assert "died: plant" in out
    ctl = json.loads((run_dir / "smes.json").read_text())
    assert ctl["end"].startswith("plant gone")
    rec = json.loads((run_dir / "recorder.json").read_text())
    assert rec["end"].startswith("plant gone")
    assert sum(1 for _ in iter_records(run_dir / "run.mcap")) == rec["messages"] > 500


def _pid_of(run_dir: Path) -> int | None:
    """The plant's pid, from /proc (its command line names this run folder)."""
    import os

    for pid in os.listdir("/proc"):
        if not pid.isdigit():
            continue
        try:
            cmd = Path(f"/proc/{pid}/cmdline").read_bytes().split(b"\0")
        except OSError:
            continue
        if b"plant_node" in cmd and any(str(run_dir).encode() in c for c in cmd):
            return int(pid)
    return None


def test_ctrl_c_on_launch_leaves_a_valid_recording(tmp_path):
    """SIGINT to `swingloop launch` mid-run: every node stops, exit 130, the MCAP is whole;
    even when launch started with SIGINT ignored (a background job of a script)."""
    import subprocess
    import sys

    from recordings.mcapio import read_metadata
    from swingloop.bus.session import free_port
    from tests.busutil import ROOT

    port = free_port()
    proc = subprocess.Popen([sys.executable, "-m", "swingloop.cli", "launch", "paper_smes",
                             "--duration", "30", "--port", str(port), "--runs-dir",
                             str(tmp_path / "runs")], cwd=ROOT, stdout=subprocess.PIPE,
                            stderr=subprocess.PIPE, text=True,
                            preexec_fn=lambda: signal.signal(signal.SIGINT, signal.SIG_IGN))
    try:
        with bus_client(port) as s:
            q = subscribe(s, "swingloop/*/plant/measurement")
            first(q, lambda b: decode(Measurement, b).t >= 1.0, timeout=60)
        proc.send_signal(signal.SIGINT)
        out, _ = proc.communicate(timeout=60)
    finally:
        if proc.poll() is None:
            proc.kill()
    assert proc.returncode == 130, out
    assert "interrupted" in out
    (run_dir,) = list((tmp_path / "runs").iterdir())
    meta = read_metadata(run_dir / "run.mcap")  # needs the summary section: a finished file
    assert meta["swingloop.recorder"]["messages"] > 1000
