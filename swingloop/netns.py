"""Two hosts on one machine: network namespaces joined by a veth pair, and `tc netem` on it.

``launch --netns`` runs the plant (the Zenoh router) and the recorder in namespace A and the
controllers in namespace B; the only path between them is the veth pair, so ``--netem
"delay 10ms 2ms loss 1%"`` impairs every message both ways at the kernel (netem shapes a
device's egress: it is applied to both ends, so a round trip crosses it twice). Root (or
CAP_NET_ADMIN) is needed; the namespaces, the pair and their addresses exist only while the
run does and are removed by id afterwards.

Between two real machines the same impairment is one line on each machine's interface
towards the other (docs/CHANNEL.md, "Kernel-level impairment")::

    tc qdisc add dev eth0 root netem delay 10ms 2ms distribution normal
    tc qdisc del dev eth0 root          # afterwards
"""

from __future__ import annotations

import contextlib
import json
import os
import secrets
import shlex
import shutil
import subprocess
from collections.abc import Iterator
from dataclasses import dataclass
from pathlib import Path

from swingloop.bus.errors import SwingloopError

A_IP, B_IP = "10.201.57.1", "10.201.57.2"  # inside the namespaces only (a /30 of their own)


class NetnsError(SwingloopError):
    """The namespaces or the netem qdisc could not be set up (the message says why)."""


def _ip(*args: str) -> None:
    try:
        subprocess.run(["ip", *args], check=True, capture_output=True, timeout=30, text=True)
    except subprocess.CalledProcessError as e:
        raise NetnsError(f"ip {' '.join(args)}: {e.stderr.strip() or e}") from None


def netns_unavailable() -> str | None:
    """Why two namespaces cannot be made here (None: they can)."""
    if os.geteuid() != 0:
        return "needs root (or CAP_NET_ADMIN) to create network namespaces"
    if shutil.which("ip") is None:
        return "needs iproute2 (the ip command)"
    name = "swl-probe-" + secrets.token_hex(2)
    try:
        _ip("netns", "add", name)
        _ip("netns", "del", name)
    except (NetnsError, OSError) as e:
        return f"cannot create a network namespace here: {e}"
    return None


def netem_unavailable() -> str | None:
    """Why `tc netem` cannot be used here (None: it can)."""
    why = netns_unavailable()
    if why or shutil.which("tc") is None:
        return why or "needs iproute2's tc"
    tag = secrets.token_hex(2)
    ns = f"swl-probe-{tag}"
    try:
        _ip("netns", "add", ns)
        _ip("-n", ns, "link", "add", f"swp{tag}", "type", "veth", "peer", "name", f"swq{tag}")
        r = subprocess.run(["ip", "netns", "exec", ns, "tc", "qdisc", "add", "dev",
                            f"swp{tag}", "root", "netem", "delay", "1ms"],
                           capture_output=True, text=True, timeout=30)
        if r.returncode != 0:
            return f"the kernel refused a netem qdisc ({r.stderr.strip()})"
        return None
    except NetnsError as e:
        return str(e)
    finally:
        subprocess.run(["ip", "netns", "del", ns], capture_output=True, timeout=30)


@dataclass(frozen=True)
class TwoHosts:
    ns_a: str
    ns_b: str
    dev_a: str
    dev_b: str

    def wrap(self, side: str, argv: list[str]) -> list[str]:
        """``argv`` run inside namespace ``a`` or ``b``."""
        return ["ip", "netns", "exec", self.ns_a if side == "a" else self.ns_b, *argv]

    def netem(self, args: str) -> None:
        """Apply ``tc qdisc add dev VETH root netem ARGS`` on both ends."""
        words = shlex.split(args)
        for ns, dev in ((self.ns_a, self.dev_a), (self.ns_b, self.dev_b)):
            r = subprocess.run(["ip", "netns", "exec", ns, "tc", "qdisc", "add", "dev", dev,
                                "root", "netem", *words], capture_output=True, text=True,
                               timeout=30)
            if r.returncode != 0:
                raise NetnsError(f"tc qdisc add dev {dev} root netem {args}: "
                                 f"{r.stderr.strip()}")

    def zenoh_configs(self, folder: Path, port: int) -> tuple[str, str]:
        """(router config, client config) files: the router listens on A's address only;
        scouting off."""
        scout = {"multicast": {"enabled": False}, "gossip": {"enabled": False}}
        ep = f"tcp/{A_IP}:{port}"
        router = {"mode": "router", "listen": {"endpoints": [ep]},
                  "connect": {"endpoints": []}, "scouting": scout}
        client = {"mode": "client", "connect": {"endpoints": [ep]},
                  "listen": {"endpoints": []}, "scouting": scout}
        paths = folder / "router.json5", folder / "client.json5"
        for p, cfg in zip(paths, (router, client), strict=True):
            p.write_text(json.dumps(cfg, indent=1), encoding="utf-8")
        return str(paths[0]), str(paths[1])


@contextlib.contextmanager
def two_hosts(netem: str | None = None) -> Iterator[TwoHosts]:
    """Namespaces A and B joined by a veth pair (A_IP <-> B_IP), removed on exit."""
    why = netns_unavailable()
    if why:
        raise NetnsError(f"--netns: {why}")
    if netem:
        why = netem_unavailable()
        if why:
            raise NetnsError(f"--netem: {why}")
    tag = secrets.token_hex(2)
    hosts = TwoHosts(f"swl-a-{tag}", f"swl-b-{tag}", f"swa{tag}", f"swb{tag}")
    made: list[str] = []
    try:
        for ns in (hosts.ns_a, hosts.ns_b):
            _ip("netns", "add", ns)
            made.append(ns)
        _ip("link", "add", hosts.dev_a, "type", "veth", "peer", "name", hosts.dev_b)
        _ip("link", "set", hosts.dev_a, "netns", hosts.ns_a)
        _ip("link", "set", hosts.dev_b, "netns", hosts.ns_b)
        for ns, dev, addr in ((hosts.ns_a, hosts.dev_a, A_IP), (hosts.ns_b, hosts.dev_b, B_IP)):
            _ip("-n", ns, "addr", "add", f"{addr}/30", "dev", dev)
            _ip("-n", ns, "link", "set", dev, "up")
            _ip("-n", ns, "link", "set", "lo", "up")
        if netem:
            hosts.netem(netem)
        yield hosts
    finally:
        for ns in made:  # deleting a namespace removes its end of the pair, and so the pair
            subprocess.run(["ip", "netns", "del", ns], capture_output=True, timeout=30)
