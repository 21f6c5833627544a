"""Security: mutual TLS between nodes, and the shipped access-control config."""

from __future__ import annotations

import json
import re
import subprocess
import sys
import time
from pathlib import Path

import pytest

from swingloop.bus.keys import Keys
from swingloop.bus.messages import Measurement, command_type, decode, encode, make
from swingloop.bus.session import free_port, publisher
from swingloop.scenario import resolve
from tests.busutil import ROOT, first
from tests.pki import have_openssl, make_pki

SmesCommand = command_type("smes")

pytestmark = pytest.mark.skipif(not have_openssl(), reason="needs the openssl command")
ZDIR = ROOT / "swingloop" / "scenarios" / "zenoh"


def _load_json5(path: Path) -> dict:
    """The shipped configs are JSON plus // comment lines."""
    text = "\n".join(line for line in path.read_text().splitlines()
                     if not line.lstrip().startswith("//"))
    return json.loads(text)


def _render(template: str, certs: Path, port: int, *, cert: str | None = None,
            acl: bool = True) -> dict:
    cfg = _load_json5(ZDIR / template)
    text = json.dumps(cfg).replace("certs/", f"{certs}/")
    text = re.sub(r"tls/127\.0\.0\.1:\d+", f"tls/127.0.0.1:{port}", text)
    cfg = json.loads(text)
    tls = cfg["transport"]["link"]["tls"]
    if cert is not None:
        tls["connect_private_key"] = f"{certs}/{cert}.key"
        tls["connect_certificate"] = f"{certs}/{cert}.pem"
    if not acl:
        cfg.pop("access_control", None)
    return cfg


def _write(d: Path, name: str, cfg: dict) -> str:
    p = d / name
    p.write_text(json.dumps(cfg))
    return str(p)


@pytest.fixture(scope="module")
def certs(tmp_path_factory):
    return make_pki(tmp_path_factory.mktemp("pki"),
                    ("smes", "sssc", "recorder", "monitor", "intruder"))


def _start(tmp: Path, scn_path: Path, port: int, router: str, smes_cfg: str,
           duration: str = "2.0") -> tuple[subprocess.Popen, subprocess.Popen]:
    common = ["--scenario", str(scn_path), "--run-id", "t", "--clock", "realtime",
              "--duration", duration]
    plant = subprocess.Popen([sys.executable, "-m", "plant_node", *common, "--zenoh-config",
                              router, "--summary", str(tmp / "plant.json")], cwd=ROOT,
                             stdout=open(tmp / "plant.log", "wb"), stderr=subprocess.STDOUT)
    ctl = subprocess.Popen([sys.executable, "-m", "controller_node", "smes", *common[:6],
                            "--zenoh-config", smes_cfg, "--summary", str(tmp / "smes.json")],
                           cwd=ROOT, stdout=open(tmp / "smes.log", "wb"),
                           stderr=subprocess.STDOUT)
    return plant, ctl


def _session(cfg: dict):
    import zenoh

    zenoh.init_log_from_env_or("error")
    deadline = time.monotonic() + 20
    while True:
        try:
            return zenoh.open(zenoh.Config.from_json5(json.dumps(cfg)))
        except Exception:
            if time.monotonic() > deadline:
                raise
            time.sleep(0.1)  # back-off while the router starts


def _scenario(tmp: Path) -> Path:
    from swingloop.bus.scenario import to_toml

    p = tmp / "scenario.toml"
    p.write_text(to_toml(resolve("paper_smes").replace(sim__duration=2.0)))
    return p


@pytest.mark.parametrize("acl", [True, False], ids=["acl", "no-acl"])
def test_mtls_run_and_only_controllers_command(tmp_path, certs, acl):
    """Over mTLS the run completes; an intruder with a CA-signed certificate publishes
    commands: with the shipped ACL none reaches the plant, without it they all do (so the
    test can tell the two apart)."""
    port = free_port()
    router = _write(tmp_path, "router.json5",
                    _render("router_mtls_acl.json5", certs, port, acl=acl))
    smes = _write(tmp_path, "smes.json5",
                  _render("client_mtls.json5", certs, port, cert="smes"))
    scn = _scenario(tmp_path)
    plant, ctl = _start(tmp_path, scn, port, router, smes)
    keys = Keys("t")
    try:
        monitor = _session(_render("client_mtls.json5", certs, port, cert="monitor"))
        intruder = _session(_render("client_mtls.json5", certs, port, cert="intruder"))
        try:
            import queue

            q: queue.Queue = queue.Queue()
            monitor.declare_subscriber(keys.measurement, lambda s: q.put(s.payload.to_bytes()))
            m = decode(Measurement, first(q, lambda b: decode(Measurement, b).seq >= 5))
            pub = publisher(intruder, keys.command("smes"))  # BLOCK: none may be dropped
            bad = encode(make(SmesCommand, seq=0, t=m.t, answers=10**9, u_P=0.3, u_Q=-0.3))
            for _ in range(100):
                pub.put(bad)
            assert plant.wait(timeout=120) == 0, (tmp_path / "plant.log").read_text()
            assert ctl.wait(timeout=60) == 0
        finally:
            intruder.close()
            monitor.close()
    finally:
        for p in (plant, ctl):
            if p.poll() is None:
                p.kill()
    summary = json.loads((tmp_path / "plant.json").read_text())
    smes_summary = json.loads((tmp_path / "smes.json").read_text())
    assert summary["completed"]
    assert summary["commands_received"]["smes"] > 1900  # the real controller got through
    assert smes_summary["commands_sent"] >= summary["commands_received"]["smes"]
    if acl:
        assert summary["rejected"] == {}, "an unauthorised command reached the plant"
    else:
        assert summary["rejected"] == {"smes:future": 100}


@pytest.mark.parametrize("who", ["rogue_client", "no_cert", "plain_tcp"])
def test_nodes_without_a_valid_certificate_cannot_connect(tmp_path, certs, who):
    import zenoh

    port = free_port()
    router_cfg = _render("router_mtls_acl.json5", certs, port)
    with zenoh.open(zenoh.Config.from_json5(json.dumps(router_cfg))) as router:
        got: list[bytes] = []
        router.declare_subscriber("swingloop/**", lambda s: got.append(s.payload.to_bytes()))
        cfg = _render("client_mtls.json5", certs, port, cert="smes")
        tls = cfg["transport"]["link"]["tls"]
        if who == "rogue_client":
            tls["connect_private_key"] = f"{certs}/rogue_client.key"
            tls["connect_certificate"] = f"{certs}/rogue_client.pem"
        elif who == "no_cert":
            del tls["connect_private_key"], tls["connect_certificate"]
        else:
            cfg["connect"]["endpoints"] = [f"tcp/127.0.0.1:{port}"]
            del cfg["transport"]
        cfg["connect"]["timeout_ms"] = 2000
        try:
            s = zenoh.open(zenoh.Config.from_json5(json.dumps(cfg)))
        except Exception as e:  # refused: it cannot connect
            print(f"{who}: refused: {str(e)[:120]}")
            assert "connect" in str(e).lower() or "unable" in str(e).lower(), e
            return
        try:  # a lazily-failing open must still not deliver anything
            pub = s.declare_publisher("swingloop/t/smes/command")
            for _ in range(10):
                pub.put(b"x")
        finally:
            s.close()
        assert got == []


def test_server_only_tls_run(tmp_path, certs):
    """Plain TLS (the router authenticated, clients without certificates): the run completes,
    and the clients verify the router's name (SAN 127.0.0.1)."""
    port = free_port()
    r = _render("router_mtls_acl.json5", certs, port, acl=False)
    r["transport"]["link"]["tls"]["enable_mtls"] = False
    c = _render("client_mtls.json5", certs, port)
    tls = c["transport"]["link"]["tls"]
    del tls["connect_private_key"], tls["connect_certificate"]
    tls["enable_mtls"] = False
    router, smes = _write(tmp_path, "router.json5", r), _write(tmp_path, "smes.json5", c)
    plant, ctl = _start(tmp_path, _scenario(tmp_path), port, router, smes, duration="1.0")
    try:
        assert plant.wait(timeout=120) == 0, (tmp_path / "plant.log").read_text()
        assert ctl.wait(timeout=60) == 0
    finally:
        for p in (plant, ctl):
            if p.poll() is None:
                p.kill()
    s = json.loads((tmp_path / "plant.json").read_text())
    # realtime: on a loaded machine some answers arrive after their step (873 of 1001 seen)
    assert s["completed"] and s["commands_received"]["smes"] > s["measurements_published"] // 2


def test_shipped_router_config_carries_the_default_ingress_limits():
    """The mTLS + ACL router drops oversized puts exactly as the default router does."""
    from swingloop.bus.session import router_config_dict, router_limits

    cfg = _load_json5(ZDIR / "router_mtls_acl.json5")
    assert cfg["low_pass_filter"] == router_limits()["low_pass_filter"]
    assert router_config_dict(7447)["low_pass_filter"] == cfg["low_pass_filter"]
