"""Two hosts: plant and controller in two network namespaces joined by a veth pair.

The namespaces, the veth pair and the addresses exist only inside this test (root needed;
without it the test says so and is skipped). Zenoh crosses the veth through --zenoh-config.
The link is cut for 2 s mid-run and restored: nothing crashes, the watchdog engages, control
resumes, and the recording shows the gap.
"""

from __future__ import annotations

import json
import os
import subprocess
import sys
import time

import pytest

from recordings.mcapio import iter_records
from swingloop.bus.messages import command_type, decode
from swingloop.netns import A_IP, netem_unavailable, netns_unavailable
from swingloop.netns import two_hosts as netns_two_hosts
from swingloop.scenario import resolve
from tests.busutil import ROOT

SmesCommand = command_type("smes")

REASON = netns_unavailable()
pytestmark = pytest.mark.skipif(REASON is not None, reason=REASON or "")


@pytest.fixture
def two_hosts():
    with netns_two_hosts() as hosts:
        yield hosts.ns_a, hosts.ns_b, hosts.dev_b


def _ip(*args: str) -> None:
    subprocess.run(["ip", *args], check=True, capture_output=True, timeout=30)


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
    from swingloop.bus.scenario import to_toml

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
    last_t = decode(SmesCommand, recs[-1].data).t
    print(f"outage {outage:.2f} s wall; largest gap between recorded commands {gap:.2f} s; "
          f"watchdog {plant['watchdog']}; commands received {plant['commands_received']}")
    # TCP held the link: the commands of the outage arrive late, in a burst, so the gap is
    # in the receive times (log_time), the watchdog engaged, and commands carry on after it
    assert gap > 1.0
    assert last_t > 7.5


def _launch_netns(tmp_path, *extra: str) -> dict:
    r = subprocess.run([sys.executable, "-m", "swingloop.cli", "launch", "paper_smes",
                        "--duration", "3", "--runs-dir", str(tmp_path / "runs"), "--no-record",
                        *extra], cwd=ROOT, capture_output=True, text=True, timeout=300)
    assert r.returncode in (0, 1), r.stdout + r.stderr  # 1: the verdict may flip, not the run
    (run_dir,) = (tmp_path / "runs").iterdir()
    plant = json.loads((run_dir / "plant.json").read_text())
    assert plant["completed"], r.stdout + r.stderr
    return plant


def test_launch_netns_runs_across_the_veth(tmp_path):
    """`launch --netns`: the controller in the other namespace answers over the pair."""
    plant = _launch_netns(tmp_path, "--netns")
    assert plant["commands_received"]["smes"] > 1000


NETEM = netem_unavailable() if REASON is None else REASON


@pytest.mark.skipif(NETEM is not None, reason=f"no netem here: {NETEM}")
def test_netem_round_trip_matches_the_configured_delay(tmp_path):
    """5 ms of netem each way: the realtime round trip's median is 10 ms plus the local
    one (measured first, on the same pair without netem), within 1 ms."""
    base = _launch_netns(tmp_path / "a", "--netns")["rtt_ms"]["smes"]["p50"]
    got = _launch_netns(tmp_path / "b", "--netem", "delay 5ms")["rtt_ms"]["smes"]["p50"]
    assert abs(got - (10.0 + base)) < 1.0, (got, base)
