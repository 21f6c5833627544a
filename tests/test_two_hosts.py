"""Two hosts: plant and controller in two network namespaces joined by a veth pair.

The namespaces, the veth pair and the addresses exist only inside this test (root needed;
without it the test says so and is skipped). Zenoh crosses the veth through --zenoh-config.
The link is cut for 2 s mid-run and restored: nothing crashes, the watchdog engages, control
resumes, and the recording shows the gap.
"""

from __future__ import annotations

import json
import os
import secrets
import shutil
import subprocess
import sys
import time

import pytest

from bus.messages import command_type, decode
from recordings.mcapio import iter_records
from swingloop.scenario import resolve
from tests.busutil import ROOT

SmesCommand = command_type("smes")

A_IP, B_IP = "10.201.57.1", "10.201.57.2"  # addresses inside the test's own namespaces


def _ip(*args: str) -> None:
    subprocess.run(["ip", *args], check=True, capture_output=True, timeout=30)


def _can_netns() -> str | None:
    if os.geteuid() != 0:
        return "needs root to create network namespaces"
    if shutil.which("ip") is None:
        return "needs iproute2 (the ip command)"
    name = "swl-probe-" + secrets.token_hex(2)
    try:
        _ip("netns", "add", name)
        _ip("netns", "del", name)
    except (subprocess.CalledProcessError, OSError) as e:
        return f"cannot create a network namespace here: {e}"
    return None


REASON = _can_netns()
pytestmark = pytest.mark.skipif(REASON is not None, reason=REASON or "")


@pytest.fixture
def two_hosts():
    tag = secrets.token_hex(2)
    a, b = f"swl-a-{tag}", f"swl-b-{tag}"
    va, vb = f"swa{tag}", f"swb{tag}"
    _ip("netns", "add", a)
    _ip("netns", "add", b)
    try:
        _ip("link", "add", va, "type", "veth", "peer", "name", vb)
        _ip("link", "set", va, "netns", a)
        _ip("link", "set", vb, "netns", b)
        for ns, dev, addr in ((a, va, A_IP), (b, vb, B_IP)):
            _ip("-n", ns, "addr", "add", f"{addr}/30", "dev", dev)
            _ip("-n", ns, "link", "set", dev, "up")
            _ip("-n", ns, "link", "set", "lo", "up")
        yield a, b, vb
    finally:
        for ns in (a, b):
            subprocess.run(["ip", "netns", "del", ns], capture_output=True, timeout=30)


def _cfg(mode: str, port: int) -> dict:
    scout = {"multicast": {"enabled": False}, "gossip": {"enabled": False}}
    if mode == "router":
        return {"mode": "router", "listen": {"endpoints": [f"tcp/{A_IP}:{port}"]},
                "connect": {"endpoints": []}, "scouting": scout}
    return {"mode": "client", "connect": {"endpoints": [f"tcp/{A_IP}:{port}"]},
            "listen": {"endpoints": []}, "scouting": scout}


def test_link_cut_and_restore(tmp_path, two_hosts):
    ns_a, ns_b, veth_b = two_hosts
    port = 7447
    (tmp_path / "router.json5").write_text(json.dumps(_cfg("router", port)))
    (tmp_path / "client.json5").write_text(json.dumps(_cfg("client", port)))
    from bus.scenario import to_toml

    scn = resolve("paper_smes").replace(sim__duration=8.0)
    (tmp_path / "s.toml").write_text(to_toml(scn))
    common = ["--scenario", str(tmp_path / "s.toml"), "--run-id", "t", "--clock", "realtime"]
    env = {**os.environ, "PYTHONUNBUFFERED": "1"}

    def start(ns: str, name: str, argv: list[str]) -> subprocess.Popen:
        return subprocess.Popen(["ip", "netns", "exec", ns, sys.executable, *argv], cwd=ROOT,
                                env=env, stdout=open(tmp_path / f"{name}.log", "wb"),
                                stderr=subprocess.STDOUT)

    procs = {
        "plant": start(ns_a, "plant", ["-m", "plant_node", *common, "--zenoh-config",
                                       str(tmp_path / "router.json5"), "--csv",
                                       str(tmp_path / "plant.csv"), "--summary",
                                       str(tmp_path / "plant.json"), "--wait-for",
                                       "recorder"]),
        "smes": start(ns_b, "smes", ["-m", "controller_node", "smes", *common[:4],
                                     "--clock", "realtime", "--zenoh-config",
                                     str(tmp_path / "client.json5"), "--summary",
                                     str(tmp_path / "smes.json")]),
        "recorder": start(ns_a, "recorder", ["-m", "recordings", "record", "--run", "t", "-o",
                                             str(tmp_path / "r.mcap"), "--zenoh-config",
                                             str(tmp_path / "client.json5"), "--summary",
                                             str(tmp_path / "recorder.json")]),
    }
    try:
        csv = tmp_path / "plant.csv"
        deadline = time.monotonic() + 60
        while time.monotonic() < deadline:  # bounded poll of the plant's CSV for t >= 2 s
            if csv.exists() and "\n2.0," in csv.read_text():
                break
            time.sleep(0.05)
        else:
            raise AssertionError("the run did not reach t = 2 s:\n"
                                 + (tmp_path / "plant.log").read_text())
        _ip("-n", ns_b, "link", "set", veth_b, "down")
        t_cut = time.monotonic()
        time.sleep(2.0)  # the outage itself: the link stays down for 2 s
        _ip("-n", ns_b, "link", "set", veth_b, "up")
        outage = time.monotonic() - t_cut
        assert procs["plant"].wait(timeout=120) == 0, (tmp_path / "plant.log").read_text()
        assert procs["smes"].wait(timeout=60) == 0, (tmp_path / "smes.log").read_text()
        assert procs["recorder"].wait(timeout=60) == 0
    finally:
        for p in procs.values():
            if p.poll() is None:
                p.kill()
                p.wait(timeout=10)
    plant = json.loads((tmp_path / "plant.json").read_text())
    assert plant["completed"] and plant["watchdog"].get("smes", 0) >= 1
    lines = csv.read_text().splitlines()
    cols = lines[0].split(",")
    rows = [line.split(",") for line in lines[1:]]
    late = [r for r in rows if float(r[cols.index("t")]) > 7.0]
    u_q = cols.index("u_Q")
    assert any(float(r[u_q]) != 0.0 for r in late) or plant["stable"]  # control came back
    recs = [r for r in iter_records(tmp_path / "r.mcap") if r.topic.endswith("smes/command")]
    arrivals = [r.log_time / 1e9 for r in recs]
    gap = max(b - a for a, b in zip(arrivals, arrivals[1:], strict=False))
    last_t = decode(SmesCommand, recs[-1].data).t_meas
    print(f"outage {outage:.2f} s wall; largest gap between recorded commands {gap:.2f} s; "
          f"watchdog {plant['watchdog']}; commands received {plant['commands_received']}")
    # TCP held the link: the commands of the outage arrive late, in a burst, so the gap is
    # in the receive times (log_time), the watchdog engaged, and commands carry on after it
    assert gap > 1.0
    assert last_t > 7.5
