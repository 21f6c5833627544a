"""IEEE C37.118.2 for swingloop: the frames (:mod:`.frames`), the PMU server that serves a
run's bus-M phasors to PDCs (:mod:`.server`) and its node (``python -m swingloop.c37118``,
started by ``swingloop launch --c37118``)."""

from __future__ import annotations

from typing import Any

from swingloop.bus.errors import ParameterError

DEFAULT_PORT = 4712  # the port C37.118 streams customarily use


def parse_listen(text: str) -> tuple[str, int]:
    """``[HOST:]PORT`` (host default 127.0.0.1) of the server's listening socket."""
    host, _, port = text.rpartition(":")
    try:
        n = int(port)
    except ValueError:
        raise ParameterError(f"--c37118 {text!r}: expected [HOST:]PORT") from None
    if not 0 <= n <= 65535:
        raise ParameterError(f"--c37118 {text!r}: port {n} is not in 0-65535")
    return host.strip("[]") or "127.0.0.1", n


def latency_text(summary: dict[str, Any]) -> str:
    """'; the plant's measurement to the PDCs' sockets p50 ... ms' from the server's summary
    (``latency_ms.sent``; nothing before any frame was handed to a PDC)."""
    pc = (summary.get("latency_ms") or {}).get("sent") or {}
    if not pc.get("n"):
        return ""
    return (f"; the plant's measurement to the PDCs' sockets p50 {pc['p50']:.3f} ms, "
            f"p99 {pc['p99']:.3f} ms, max {pc['max']:.3f} ms")
