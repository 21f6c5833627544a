"""Zenoh configuration that stays on loopback, and opening sessions.

Topology: the plant is the router, listening on ``tcp/127.0.0.1:<port>``; every other node
is a client connecting to it. Multicast and gossip scouting are off everywhere and clients
listen on nothing, so by default no process sends a packet beyond 127.0.0.1.
``--zenoh-config FILE`` passes a full Zenoh config through instead (TLS, access control,
other hosts): the file is used as written, with only ``mode`` checked.
"""

from __future__ import annotations

import argparse
import json
import time
from pathlib import Path
from typing import Any

from swingloop.bus.errors import ParameterError, SwingloopError
from swingloop.bus.messages import MAX_PAYLOAD

DEFAULT_PORT = 7447
_NO_SCOUTING = {"multicast": {"enabled": False}, "gossip": {"enabled": False}}


# bytes: a larger put from a client is dropped by the router (the nodes refuse it anyway)
ROUTER_MAX_PAYLOAD = MAX_PAYLOAD


def router_limits(max_payload: int = ROUTER_MAX_PAYLOAD) -> dict[str, Any]:
    """The router's ingress limits: any put from a client larger than ``max_payload`` bytes
    under ``swingloop/**`` is dropped by Zenoh before it reaches a process (ours are under
    2 KiB). Measured: a flood of 100 KB payloads otherwise reaches the recorder and the plant's
    measurement put (BLOCK congestion control) waits on the recorder's link, 90 ms at
    worst."""
    return {"low_pass_filter": [{"id": "swingloop-max-payload", "flows": ["ingress"],
                                 "messages": ["put"], "key_exprs": ["swingloop/**"],
                                 "size_limit": max_payload}]}


def router_config_dict(port: int, host: str = "127.0.0.1", *,
                       max_payload: int = ROUTER_MAX_PAYLOAD) -> dict[str, Any]:
    return {"mode": "router", "listen": {"endpoints": [f"tcp/{host}:{port}"]},
            "connect": {"endpoints": []}, "scouting": _NO_SCOUTING,
            **router_limits(max_payload)}


def client_config_dict(port: int, host: str = "127.0.0.1") -> dict[str, Any]:
    return {"mode": "client", "connect": {"endpoints": [f"tcp/{host}:{port}"]},
            "listen": {"endpoints": []}, "scouting": _NO_SCOUTING}


def add_zenoh_args(p: argparse.ArgumentParser) -> None:
    """The shared Zenoh flags of every node."""
    g = p.add_argument_group("bus")
    g.add_argument("--port", type=int, default=DEFAULT_PORT,
                   help=f"router port on 127.0.0.1 (default {DEFAULT_PORT})")
    g.add_argument("--zenoh-config", metavar="FILE",
                   help="a full Zenoh JSON5 config to use instead of the loopback default "
                        "(TLS, access control, other hosts)")
    g.add_argument("--connect-timeout", type=float, default=10.0, metavar="S",
                   help="how long a client keeps trying to reach the router (default 10 s)")


def config(role: str, *, port: int = DEFAULT_PORT, file: str | None = None) -> Any:
    """A zenoh.Config for ``role`` ('router' or 'client')."""
    import zenoh

    if file is None:
        if not 0 < port < 65536:
            raise ParameterError(f"--port {port!r} must be in 1..65535")
        d = router_config_dict(port) if role == "router" else client_config_dict(port)
        return zenoh.Config.from_json5(json.dumps(d))
    path = Path(file)
    try:
        text = path.read_text(encoding="utf-8")
    except OSError as e:
        raise ParameterError(f"--zenoh-config {file}: {e.strerror}") from None
    try:
        return zenoh.Config.from_json5(text)
    except Exception as e:  # zenoh raises its own ZError
        raise ParameterError(f"--zenoh-config {file}: not a valid Zenoh config: {e}") from None


def open_session(cfg: Any, *, retry_for: float = 0.0) -> Any:
    """zenoh.open, retrying (bounded) while a client's router is not up yet."""
    import zenoh

    zenoh.init_log_from_env_or("error")
    deadline = time.monotonic() + retry_for
    delay = 0.05
    while True:
        try:
            return zenoh.open(cfg)
        except Exception as e:
            if time.monotonic() + delay > deadline:
                raise SwingloopError(f"cannot open a Zenoh session: {e}") from None
            time.sleep(delay)  # back-off between connection attempts, not synchronisation
            delay = min(delay * 2, 0.5)


def session_from_args(args: argparse.Namespace, role: str) -> Any:
    cfg = config(role, port=args.port, file=args.zenoh_config)
    return open_session(cfg, retry_for=args.connect_timeout if role == "client" else 0.0)


def publisher(session: Any, key: str, *, realtime: bool = True, drop: bool = False) -> Any:
    """Measurement/command publishers: REAL_TIME priority, BLOCK congestion, express.
    ``realtime=False``: default priority; ``drop``: an observational stream, express, whose
    samples are dropped when the link is congested instead of blocking the publisher."""
    import zenoh

    if realtime:
        return session.declare_publisher(key, priority=zenoh.Priority.REAL_TIME,
                                         congestion_control=zenoh.CongestionControl.BLOCK,
                                         express=True)
    if drop:
        return session.declare_publisher(key, congestion_control=zenoh.CongestionControl.DROP,
                                         express=True)
    return session.declare_publisher(key, congestion_control=zenoh.CongestionControl.BLOCK)


def free_port() -> int:
    """A free TCP port on 127.0.0.1 (for launching and tests)."""
    import socket

    with socket.socket(socket.AF_INET, socket.SOCK_STREAM) as s:
        s.bind(("127.0.0.1", 0))
        return int(s.getsockname()[1])
