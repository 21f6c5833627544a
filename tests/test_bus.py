"""The bus: real plant and controller processes over Zenoh on loopback."""

from __future__ import annotations

import json
import math
import os
from pathlib import Path

import pytest

from swingloop.bus.keys import Keys
from swingloop.bus.messages import (
    COMMAND_TYPES,
    EVENT_KINDS,
    SCHEMA_VERSION,
    Event,
    Measurement,
    command_type,
    decode,
    encode,
    make,
)
from swingloop.bus.rt import RT_SETTINGS
from swingloop.bus.session import publisher
from swingloop.scenario import resolve
from tests.busutil import Run, bus_client, first, running, subscribe

SmesCommand = command_type("smes")


def _cmp(a: Path, b: Path) -> None:
    ta, tb = a.read_text(), b.read_text()
    assert ta.count("\n") > 1000
    assert ta == tb, "lockstep CSV differs from the in-process CSV"


@pytest.mark.parametrize("case", ["paper_smes", "sssc_jitter_loss", "psse_both"])
def test_lockstep_equals_inprocess_bit_for_bit(run_cli, tmp_path, case):
    if case == "paper_smes":
        args = ["paper_smes"]
    elif case == "psse_both":  # a network read from PSS/E files, both devices in the loop
        args = ["kundur_psse_smes", "--set", "control.devices=all", "--set",
                "sim.duration=2.5"]
    else:
        args = ["paper_sssc", "--set", "link.delay=0.01", "--set", "link.jitter=0.006",
                "--set", "link.jitter_dist=\"normal\"", "--set", "link.drop=0.15",
                "--set", "link.seed=1234"]
    a, b = tmp_path / "inproc.csv", tmp_path / "lockstep.csv"
    run_cli("simulate", *args, "--csv", str(a), check=True)
    r = run_cli("launch", *args, "--clock", "lockstep", "--csv", str(b), "--runs-dir",
                str(tmp_path / "runs"), check=True)
    assert "the run completed" in r.stdout
    _cmp(a, b)
    if case == "sssc_jitter_loss":
        # the link really lost commands, and the plant counted them
        runs = list((tmp_path / "runs").iterdir())
        plant = json.loads((runs[0] / "plant.json").read_text())
        sssc = json.loads((runs[0] / "sssc.json").read_text())
        # the plant drew the downlink for every answer: the losses are its, counted
        down = plant["downlink"]["sssc"]
        # every command sent crossed the downlink once; a repeat answer to a re-published
        # measurement (a loaded machine makes the plant re-ask) is counted as a duplicate
        assert down["sent"] + plant["duplicates"].get("sssc", 0) == sssc["commands_sent"]
        assert down["lost"] > 400 and plant["rejected_total"] == 0


@pytest.mark.parametrize("rt", [False, True], ids=["normal", "rt"])
def test_realtime_both_controllers_no_loss(tmp_path, rt):
    """Every measurement reaches both controllers and every command the plant could take
    arrives, with and without the realtime settings (timing itself: bench/realtime.py)."""
    scn = resolve("both").replace(sim__duration=10.0)
    if rt:
        scn = scn.replace(**RT_SETTINGS)
    run = Run(tmp_path, scn, clock="realtime")
    with running(run):
        assert run.wait("plant", timeout=120) == 0
        for d in ("smes", "sssc"):
            assert run.wait(d, timeout=30) == 0
    p = run.summary("plant")
    assert p["completed"] and p["steps"] == 10000
    for d in ("smes", "sssc"):
        c = run.summary(d)
        print(d, "rtt ms", p["rtt_ms"][d], "controller", c)
        assert c["measurements_received"] == p["measurements_published"] == 10001
        assert c["gaps"] == 0 and c["rejected_total"] == 0
        # no command lost on the way: the answers the plant took have no holes
        assert p["answer_gaps"].get(d, 0) == 0 and p["stale"].get(d, 0) == 0
        # commands still in the 10 ms link (or behind a loaded machine's stall, 0.2 s at
        # most) when the plant stopped are the only ones missing
        assert 0 <= c["commands_sent"] - p["commands_received"][d] <= 200
        assert p["commands_received"][d] >= 10001 - 200
    assert p["rejected_total"] == 0
    if rt:  # the settings were asked for: each node got them, or says why not
        for g in (p["realtime"], run.summary("smes")["realtime"]):
            assert g["sched"].startswith("fifo") or g["refused"], g


def _inodes(pid: int) -> set[str]:
    out = set()
    for fd in os.listdir(f"/proc/{pid}/fd"):
        try:
            link = os.readlink(f"/proc/{pid}/fd/{fd}")
        except OSError:
            continue
        if link.startswith("socket:["):
            out.add(link[8:-1])
    return out


def _sockets(proto: str) -> dict[str, tuple[str, str]]:
    """inode -> (local address hex, state hex) from /proc/net/<proto>."""
    out = {}
    for line in Path(f"/proc/net/{proto}").read_text().splitlines()[1:]:
        f = line.split()
        out[f[9]] = (f[1], f[3])
    return out


def test_nodes_use_only_loopback_tcp(tmp_path):
    scn = resolve("both").replace(sim__duration=3.0)
    run = Run(tmp_path, scn, clock="realtime")
    with running(run), bus_client(run.port) as s:
        q = subscribe(s, Keys("t").measurement)
        first(q)  # the run is on: every node is connected
        udp = {**_sockets("udp"), **_sockets("udp6")}
        tcp = _sockets("tcp")
        tcp6 = _sockets("tcp6")
        checked = 0
        for name, proc in run.procs.items():
            inodes = _inodes(proc.pid)
            assert not inodes & udp.keys(), f"{name} has a UDP socket"
            for ino in inodes & tcp6.keys():
                raise AssertionError(f"{name} has an IPv6 TCP socket {tcp6[ino]}")
            for ino in inodes & tcp.keys():
                local, state = tcp[ino]
                if state == "0A":  # LISTEN
                    assert local.startswith("0100007F:"), f"{name} listens on {local}"
                    assert name == "plant", f"{name} listens on {local}"
                checked += 1
        assert checked >= 3  # the router's listener and the clients' connections were seen
        assert run.wait("plant", timeout=60) == 0


def test_killed_controller_watchdog_zeroes_device(tmp_path):
    scn = resolve("paper_smes").replace(sim__duration=3.0)
    run = Run(tmp_path, scn, clock="realtime")
    with running(run), bus_client(run.port) as s:
        ev = subscribe(s, Keys("t").events)
        first(ev, lambda b: decode(Event, b).kind == "fault_on")
        run.kill("smes")
        wd = decode(Event, first(ev, lambda b: decode(Event, b).kind == "watchdog"))
        assert "smes silent" in wd.detail
        assert run.wait("plant", timeout=60) == 0
    p = run.summary("plant")
    assert p["completed"] and p["watchdog"] == {"smes": 1}
    rows = (tmp_path / "plant.csv").read_text().splitlines()[1:]
    last = rows[-1].split(",")
    assert float(last[15]) == 0.0 and float(last[16]) == 0.0  # the device is held at zero
    # the fault instant is 0.5 s; the watchdog (0.1 s) fired after it, within the run (the
    # test sees the fault and kills late on a loaded machine: the upper bound is loose)
    assert 0.5 < wd.value < 1.6


BAD_COMMANDS = {
    "json": [b"{", b"not json at all", b"\xff\xfe"],
    "schema": [b"{}", b'{"v": 2}', b"[1, 2, 3]"],
    "too_large": [b" " * 70000],
}


def test_malformed_commands_are_rejected_and_counted(tmp_path):
    scn = resolve("paper_smes").replace(sim__duration=3.0)
    run = Run(tmp_path, scn, clock="realtime")
    keys = Keys("t")
    with running(run), bus_client(run.port) as s:
        q = subscribe(s, keys.measurement)
        m = decode(Measurement, first(q, lambda b: decode(Measurement, b).seq >= 10))
        pub = publisher(s, keys.command("smes"))  # BLOCK: every bad payload must arrive
        good = make(SmesCommand, seq=0, t=m.t, answers=m.seq, u_P=0.0, u_Q=0.0)
        raw = encode(good)
        bad = {**BAD_COMMANDS,
               "version": [raw.replace(b'"v":2', b'"v":7')],
               "non_finite": [raw.replace(b'"u_P":0.0', b'"u_P":1e999')],
               "future": [encode(make(SmesCommand, seq=0, t=m.t, answers=10**9, u_P=0.0,
                                      u_Q=0.0))]}
        for payloads in bad.values():
            for b in payloads:
                pub.put(b)
        assert run.wait("plant", timeout=60) == 0
    p = run.summary("plant")
    expect = {f"smes:{k}": len(v) for k, v in bad.items()}
    expect["smes:schema"] += 1  # 1e999 parses as out of range: a schema error in msgspec
    del expect["smes:non_finite"]
    del expect["smes:too_large"]  # dropped by the router (bus.session.router_limits)
    assert p["rejected"] == expect
    assert p["ingress"]["smes"]["too_large"] == 0  # it never reached the plant
    assert p["completed"]  # (its verdict is the realtime loop's, timing-dependent: not here)


def test_launch_names_the_node_that_died(run_cli, tmp_path):
    r = run_cli("launch", "paper_smes", "--set", "control.estimator=\"ideal\"",
                "--runs-dir", str(tmp_path))
    assert r.returncode == 1
    assert "died: smes" in r.stdout
    assert "'ideal' reads plant truth" in r.stderr


def _kill_smes_mid_lockstep(tmp_path, **changes) -> tuple[int, Run]:
    """A lockstep paper_smes run whose SMES controller is SIGKILLed at measurement 100."""
    scn = resolve("paper_smes").replace(sim__duration=2.0, **changes)
    run = Run(tmp_path, scn, clock="lockstep")
    with running(run), bus_client(run.port) as s:
        q = subscribe(s, Keys("t").measurement)
        first(q, lambda b: decode(Measurement, b).seq >= 100)
        run.kill("smes")
        return run.wait("plant", timeout=60), run


def test_lockstep_silent_controller_is_named(tmp_path):
    code, run = _kill_smes_mid_lockstep(tmp_path, bus__answer_timeout=1.0)
    assert code == 1
    p = run.summary("plant")
    assert not p["completed"] and p["silent"] == ["smes"]
    assert "the smes controller did not answer measurement" in p["error"]
    assert "did not answer" in run.log("plant")


def test_lockstep_silent_controller_zero_policy_continues(tmp_path):
    code, run = _kill_smes_mid_lockstep(tmp_path, bus__answer_timeout=0.5, bus__silent="zero")
    assert code == 0
    p = run.summary("plant")
    assert p["completed"] and p["silent"] == ["smes"] and p["steps"] == 2000
    assert math.isfinite(p["max_excursion_deg"])


def test_messages_roundtrip_and_schema():
    m = make(Measurement, seq=3, t=0.003, P_A=0.5, P_B=-0.5, Q_A=0.1, Q_B=-0.1, I_A=0.6,
             I_B=0.6, V_M=1.0, u_P=0.0, u_Q=0.0, u_sssc=0.0)
    assert decode(Measurement, encode(m)) == m
    assert json.loads(encode(m))["v"] == 2


def test_wire_md_names_every_event_kind_and_command_field():
    """docs/WIRE.md and the code say the same: every event kind the nodes publish, every
    field of every command (device fields and header), the schema version."""
    text = (Path(__file__).resolve().parent.parent / "docs" / "WIRE.md").read_text()
    kinds_row = next(line for line in text.splitlines() if line.startswith("| `kind` |"))
    assert [k.strip("` ") for k in kinds_row.split("|")[2].split(",")] == list(EVENT_KINDS)
    for cls in COMMAND_TYPES.values():
        for name in cls.__struct_fields__:
            assert f"`{name}`" in text, name
    assert f"Schema version: **{SCHEMA_VERSION}**" in text
