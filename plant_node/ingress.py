"""What a command key lets in: a size limit and a rate limit, applied before decoding.

The plant's Zenoh callback asks :meth:`Ingress.admit` with the payload's length before it
copies the payload into Python: a token bucket (``bus.max_command_rate`` per second, bursts
of ``bus.max_command_burst``) refuses what a key sends beyond its rate (``rate_limited``,
counted, not decoded, not reported one by one), then a payload over
:data:`swingloop.bus.messages.MAX_PAYLOAD` is refused unread (``too_large``). A legitimate
controller
sends one command per measurement (1 kHz in realtime, a few kHz in lockstep), far inside the
defaults. The bucket is per key, not per sender: a client flooding a command key beyond the
rate also has the real controller's commands dropped (counted); keeping other clients off
the command keys is the access-control config's job. What is admitted waits in the plant's
inbox, bounded (:data:`INBOX_MAX`): a loop stalled long enough to fill it drops the newest,
counted (``inbox_full``), instead of growing without end.

In front of this, the plant's router drops oversized payloads before they reach any process
(Zenoh's ``low_pass_filter``, :func:`swingloop.bus.session.router_config_dict`); those the plant
never
sees, so they are not in its counts.
"""

from __future__ import annotations

from dataclasses import dataclass, field
from typing import Any

from swingloop.bus.messages import MAX_PAYLOAD, MessageError


@dataclass
class Ingress:
    rate: float  # tokens per second
    burst: float  # bucket size
    payloads: int = 0
    bytes: int = 0
    too_large: int = 0
    rate_limited: int = 0
    inbox_full: int = 0  # admitted, then dropped: the plant's inbox was full (a stalled loop)
    _tokens: float = field(default=-1.0, repr=False)
    _last: float = field(default=0.0, repr=False)

    def admit(self, n_bytes: int, now: float) -> MessageError | None:
        """None: decode it. A MessageError: refused unread, to be counted as a rejection
        (``too_large``). :data:`DROPPED`: over the rate limit, counted here only (a flood
        is not reported payload by payload); the caller drops it."""
        self.payloads += 1
        self.bytes += n_bytes
        if self._tokens < 0:
            self._tokens, self._last = self.burst, now
        self._tokens = min(self.burst, self._tokens + (now - self._last) * self.rate)
        self._last = now
        if self._tokens < 1.0:
            self.rate_limited += 1
            return DROPPED
        self._tokens -= 1.0
        if n_bytes > MAX_PAYLOAD:
            self.too_large += 1
            return MessageError("too_large", f"{n_bytes} bytes > {MAX_PAYLOAD}")
        return None

    def as_dict(self) -> dict[str, Any]:
        return {"payloads": self.payloads, "bytes": self.bytes, "too_large": self.too_large,
                "rate_limited": self.rate_limited, "inbox_full": self.inbox_full}


INBOX_MAX = 16384  # commands waiting for the plant's loop, all keys (8 s of two at 1 kHz)
DROPPED = MessageError("rate_limited", "over the key's rate limit")
