"""The channel model: what a network does to a stream of messages, in either direction.

One :class:`Channel` per device and direction (``up``: plant -> controller, the measurement
frames; ``down``: controller -> plant, the commands), built from a ``[link]`` / ``[uplink]``
table (``swingloop.bus.scenario.LinkParams``). Pure and seeded: the in-process engine, the lockstep
and
the realtime nodes all call the same :meth:`Channel.transit` with the same message index (the
measurement's ``seq``, which a command shares with the frame it answers), so the same seed
gives the same draws in every mode, whatever the transport lost or how the work was split.

The one-way transit of message ``n`` sent at simulated time ``t`` (s)::

    tau_n = delay + slot_wait(t) + J_n          (or: delay + trace[n])
    slot_wait(t) = ceil(t / slot) * slot - t    (0 when slot = 0; in [0, slot))

``slot_wait`` is the pseudo-periodic part (a forwarder that releases data only on a
``slot`` grid: the sawtooth of Liu, Dassios, Tzounas and Milano's WAMS delay model), ``J_n``
the random part, drawn from ``jitter_dist`` with scale ``jitter`` and ``shape``:

========== ============================================ =====================
dist       J                                            mean
========== ============================================ =====================
uniform    jitter * U(0, 1)                             jitter / 2
normal     jitter * N(0, 1), the total clipped at 0     0 (before the clip)
exponential jitter * Exp(1)                             jitter
gamma      jitter * Gamma(shape, 1)                     jitter * shape
pareto     jitter * Lomax(shape) (Pareto II, heavy tail) jitter / (shape - 1)
========== ============================================ =====================

Loss: ``bernoulli`` (each message lost with probability ``drop``), ``gilbert_elliott`` (a
two-state Markov chain, Good -> Bad with ``ge_p``, Bad -> Good with ``ge_r`` per message, lost
with ``ge_loss_good`` / ``ge_loss_bad`` in each state) or ``burst`` (the same chain given by
its loss rate ``drop`` and mean burst length ``burst``: loss 0 in Good and 1 in Bad,
``ge_r = 1 / burst``, ``ge_p = drop ge_r / (1 - drop)``). Closed forms, with
``pi_B = p / (p + r)``::

    loss rate      L = (1 - pi_B) l_G + pi_B l_B
    burst starts   S = sum_ij pi_i (1 - l_i) P_ij l_j   (a loss after a delivery)
    mean burst     L / S                                (= 1 / r for the burst form)

A message sent inside an ``outages`` window (simulated time) is lost whatever was drawn.
Without ``reorder`` a message cannot overtake the one before it (FIFO: its arrival is held
back to the previous arrival); with it, a message older than one the receiver has already
used is dropped there as stale and counted (:class:`Uplink` for frames, the plant's
:class:`CommandQueue` for commands).

Draws come from three independent streams of the channel's seed (``SeedSequence(seed)``
spawned three ways: the loss uniform, the jitter variate, the chain's transition uniform),
and message ``n`` takes the ``n``-th value of each whatever happens to it: changing the loss
never shifts the delay sequence, skipping to index ``n`` draws the skipped ones, and the
draws of a whole run can be made at once (``Channel.draws``; the batched engine's schedule,
``swingloop.bus.schedule``, uses them so its lanes see exactly the scalar channel's transits). A
channel with nothing random (no jitter, loss or trace) draws nothing.
"""

from __future__ import annotations

import csv
import heapq
import math
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any, NamedTuple

import numpy as np

from swingloop.bus.devices import device as device_row
from swingloop.bus.errors import ParameterError

JITTER_DISTS = ("uniform", "normal", "exponential", "gamma", "pareto")
LOSS_MODELS = ("bernoulli", "burst", "gilbert_elliott")
DIRECTIONS = {"up": "uplink", "down": "link"}  # direction -> scenario section
APPLY_TOLERANCE = 1e-9  # s: a message due within this of a step boundary is taken there
UPLINK_SALT = 1  # the uplink's generator: SeedSequence([seed + offset, UPLINK_SALT])
BLOCK = 256  # messages drawn at a time by a scalar channel (any size gives the same values)


class Draws(NamedTuple):
    """The random values of messages ``0..n-1`` (arrays of shape (n,))."""

    u_loss: np.ndarray  # U(0, 1): lost when below the loss probability
    variate: np.ndarray  # the unscaled jitter variate (0 when there is no jitter)
    u_state: np.ndarray  # U(0, 1): the chain's transition (0 without a chain)


def streams(seed: Any) -> tuple[np.random.Generator, ...]:
    """The three generators of a channel seed (loss, variate, chain transition)."""
    return tuple(np.random.default_rng(s) for s in np.random.SeedSequence(seed).spawn(3))


def draw(gens: tuple[np.random.Generator, ...], p: Any, n: int) -> Draws:
    """The next ``n`` messages' draws from ``gens`` (a channel's :func:`streams`)."""
    g_loss, g_var, g_state = gens
    d = p.jitter_dist
    if p.jitter == 0:
        var = np.zeros(n)
    elif d == "uniform":
        var = g_var.random(n)
    elif d == "normal":
        var = g_var.standard_normal(n)
    elif d == "exponential":
        var = g_var.standard_exponential(n)
    elif d == "gamma":
        var = g_var.standard_gamma(p.shape, n)
    else:
        var = g_var.pareto(p.shape, n)
    lossy = p.loss != "bernoulli" or p.drop > 0
    u_loss = g_loss.random(n) if lossy else np.ones(n)
    u_state = g_state.random(n) if p.loss != "bernoulli" else np.zeros(n)
    return Draws(u_loss, var, u_state)


class GeChain(NamedTuple):
    """A Gilbert-Elliott chain: transition and loss probabilities."""

    p: float  # Good -> Bad per message
    r: float  # Bad -> Good per message
    loss_good: float
    loss_bad: float

    @property
    def pi_bad(self) -> float:
        return self.p / (self.p + self.r) if self.p + self.r > 0 else 0.0

    @property
    def loss_rate(self) -> float:
        pb = self.pi_bad
        return (1 - pb) * self.loss_good + pb * self.loss_bad

    @property
    def mean_burst(self) -> float:
        """Mean number of consecutive losses (closed form; inf when every message is lost)."""
        pg, pb = 1 - self.pi_bad, self.pi_bad
        lg, lb, p, r = self.loss_good, self.loss_bad, self.p, self.r
        starts = (pg * (1 - lg) * ((1 - p) * lg + p * lb)
                  + pb * (1 - lb) * (r * lg + (1 - r) * lb))
        return self.loss_rate / starts if starts > 0 else math.inf


def ge_chain(p: Any) -> GeChain | None:
    """The chain of a ``[link]`` table (None for Bernoulli loss)."""
    if p.loss == "burst":
        r = 1.0 / p.burst
        return GeChain(p.drop * r / (1.0 - p.drop), r, 0.0, 1.0)
    if p.loss == "gilbert_elliott":
        return GeChain(p.ge_p, p.ge_r, p.ge_loss_good, p.ge_loss_bad)
    return None


def parse_outages(text: str, where: str = "outages") -> tuple[tuple[float, float], ...]:
    """``"START:END, START:END"`` (simulated s) -> windows; errors name the item."""
    out = []
    for item in (s.strip() for s in text.split(",")):
        if not item:
            continue
        a, sep, b = item.partition(":")
        try:
            lo, hi = float(a), float(b)
        except ValueError:
            raise ParameterError(f"{where} item {item!r}: expected START:END in s") from None
        if not sep or not (math.isfinite(lo) and math.isfinite(hi)) or not 0 <= lo < hi:
            raise ParameterError(f"{where} item {item!r}: need 0 <= START < END (s)")
        out.append((lo, hi))
    return tuple(sorted(out))


class Trace(NamedTuple):
    """Measured one-way delays (s) per message; NaN where the message was lost."""

    delays: np.ndarray
    loop: bool
    path: str


def load_trace(path: str, loop: bool, where: str = "trace") -> Trace:
    """A CSV with a ``delay`` column in s (``lost``, ``nan`` or an empty field = the message
    was lost; blank lines are skipped) and optionally a ``lost`` column (1 = lost). Errors
    name the file, row and value."""
    p = Path(path)
    try:
        with p.open(newline="", encoding="utf-8") as fh:
            rows = list(csv.DictReader(fh))
    except OSError as e:
        raise ParameterError(f"{where} = {path!r}: cannot read it ({e.strerror})") from None
    if not rows or "delay" not in rows[0]:
        raise ParameterError(f"{where} = {path!r}: expected a CSV with a 'delay' column (s)")
    delays = np.empty(len(rows))
    for i, row in enumerate(rows):
        text = (row.get("delay") or "").strip().lower()
        lost = (row.get("lost") or "0").strip() in ("1", "true", "yes")
        if lost or text in ("", "lost", "nan"):
            delays[i] = np.nan
            continue
        try:
            d = float(text)
        except ValueError:
            raise ParameterError(f"{where} = {path!r} row {i + 2}: delay {text!r} is not a "
                                 "number") from None
        if not (math.isfinite(d) and d >= 0):
            raise ParameterError(f"{where} = {path!r} row {i + 2}: delay {d!r} must be a "
                                 "finite number >= 0 (s)")
        delays[i] = d
    return Trace(delays, loop, str(p))


def is_ideal(p: Any) -> bool:
    """True when the table changes nothing: no delay, jitter, loss, slot, trace, outage."""
    return (p.delay == 0 and p.jitter == 0 and p.slot == 0 and not p.trace and not p.outages
            and (p.loss == "bernoulli" and p.drop == 0))


@dataclass
class Channel:
    """One direction of one device's link: ``transit(n, t)`` -> s, or None when lost."""

    params: Any  # a LinkParams (or UplinkParams) table
    seed: Any = 0  # int or a SeedSequence entropy list
    where: str = "link"
    sent: int = 0
    lost: int = 0  # by the loss model
    outage: int = 0  # sent inside an outage window
    held: int = 0  # held back behind the previous message (no reordering)
    _rng: Any = field(default=None, repr=False)

    def __post_init__(self) -> None:
        p = self.params
        self._rng = streams(self.seed)
        self._block: Draws | None = None
        self._block_start = 0
        self._chain = ge_chain(p)
        self._bad = False  # the chain starts Good
        self._outages = parse_outages(p.outages, f"{self.where}.outages")
        self._trace = load_trace(p.trace, p.trace_loop, f"{self.where}.trace") \
            if p.trace else None
        self._next = 0  # the next message index the generator is positioned at
        self._last_arrival = -math.inf
        self.ideal = is_ideal(p)
        # nothing random: no draw is needed (any sequence gives the same transits)
        self._fixed = (p.jitter == 0 and not p.trace and p.loss == "bernoulli"
                       and p.drop == 0)

    @classmethod
    def for_device(cls, scn: Any, device: str, direction: str) -> Channel:
        """The channel of ``device`` in ``direction`` (up or down), seeded from the table's
        seed and the device's offset (the downlink keeps the generator of earlier versions:
        ``default_rng(seed + offset)``)."""
        p = scn.channel(device, direction)
        base = p.seed + device_row(device).seed_offset
        seed = base if direction == "down" else [base, UPLINK_SALT]
        return cls(p, seed, f"{DIRECTIONS[direction]}.{device}")

    @property
    def dropped(self) -> int:
        return self.lost + self.outage

    @staticmethod
    def draws(p: Any, seed: Any, n: int) -> Draws:
        """Every draw of messages ``0..n-1`` of a channel with table ``p`` and ``seed``, at
        once (what :meth:`transit` consumes, message by message)."""
        return draw(streams(seed), p, n)

    def _draw(self) -> tuple[bool, float]:
        """(lost, J) for the message the generator is positioned at."""
        i = self._next - self._block_start
        if self._block is None or i >= len(self._block.u_loss):
            self._block_start += 0 if self._block is None else len(self._block.u_loss)
            self._block = draw(self._rng, self.params, BLOCK)
            i = self._next - self._block_start
        b = self._block
        u_loss = float(b.u_loss[i])
        extra = self.params.jitter * float(b.variate[i])
        ch = self._chain
        if ch is None:
            return u_loss < self.params.drop, extra
        u_state = float(b.u_state[i])
        self._bad = (u_state >= ch.r) if self._bad else (u_state < ch.p)
        return u_loss < (ch.loss_bad if self._bad else ch.loss_good), extra

    def transit(self, n: int, t: float) -> float | None:
        """Transit time (s) of message ``n`` sent at simulated time ``t``, or None if lost.

        Indices must not go backwards; skipped ones are drawn (and forgotten)."""
        if n < self._next - 1:
            raise ParameterError(f"{self.where}: message {n} after {self._next - 1}: the "
                                 "channel is drawn in message order")
        if n == self._next - 1:
            raise ParameterError(f"{self.where}: message {n} drawn twice")
        tr = self._trace
        if self._fixed:
            self._next = n + 1
            lost, base = False, self.params.delay
        elif tr is None:
            while self._next <= n:
                lost, extra = self._draw()
                self._next += 1
            base = self.params.delay + extra
        else:
            self._next = n + 1
            size = len(tr.delays)
            if n >= size and not tr.loop:
                raise ParameterError(f"{self.where}.trace = {tr.path!r} has {size} rows and "
                                     f"message {n} needs row {n + 1}: set trace_loop = true "
                                     "or give a longer trace")
            d = tr.delays[n % size]
            lost = bool(np.isnan(d))
            base = self.params.delay + (0.0 if lost else float(d))
        self.sent += 1
        if any(a <= t < b for a, b in self._outages):
            self.outage += 1
            return None
        if lost:
            self.lost += 1
            return None
        slot = self.params.slot
        if slot > 0:
            base += math.ceil(t / slot - 1e-9) * slot - t
        tau = max(0.0, base)
        if not self.params.reorder and t + tau < self._last_arrival:
            self.held += 1
            tau = self._last_arrival - t
        self._last_arrival = t + tau
        return tau

    def counters(self) -> dict[str, int]:
        return {"sent": self.sent, "dropped": self.dropped, "lost": self.lost,
                "outage": self.outage, "held": self.held}


def analytic_jitter(p: Any) -> Any:
    """The scipy distribution of J (the random part; the uniform/normal/... of the table)."""
    from scipy import stats  # test-time and docs only

    s = p.jitter
    return {"uniform": stats.uniform(0, s), "normal": stats.norm(0, s),
            "exponential": stats.expon(0, s), "gamma": stats.gamma(p.shape, 0, s),
            "pareto": stats.lomax(p.shape, 0, s)}[p.jitter_dist]


def netem_line(p: Any) -> tuple[str, list[str]]:
    """The ``tc netem`` arguments closest to a channel table, and what they cannot say."""
    ms = 1e3
    parts, notes = [], []
    d, j, dist = p.delay, p.jitter, p.jitter_dist
    if p.trace:
        notes.append("a delay trace has no netem equivalent (netem draws; it cannot replay)")
    if j == 0 or dist == "normal":
        parts.append(f"delay {d * ms:g}ms" + (f" {j * ms:g}ms distribution normal" if j else ""))
    elif dist == "uniform":  # netem's uniform is delay +- jitter
        parts.append(f"delay {(d + j / 2) * ms:g}ms {j / 2 * ms:g}ms")
    elif dist == "pareto":
        mean = j / (p.shape - 1) if p.shape > 1 else math.inf
        parts.append(f"delay {(d + mean) * ms:g}ms {mean * ms:g}ms distribution pareto")
        notes.append("netem's pareto table has its own shape; only the mean is matched")
    else:
        mean = j * (p.shape if dist == "gamma" else 1.0)
        sd = j * (math.sqrt(p.shape) if dist == "gamma" else 1.0)
        parts.append(f"delay {(d + mean) * ms:g}ms {sd * ms:g}ms distribution normal")
        notes.append(f"netem has no {dist} distribution: a normal one with the same mean "
                     "and standard deviation")
    if p.slot:
        notes.append("slot: netem's 'slot' option releases in bursts, not the same sawtooth")
    ch = ge_chain(p)
    if ch is not None:
        parts.append(f"loss gemodel {ch.p * 100:g}% {ch.r * 100:g}% "
                     f"{ch.loss_bad * 100:g}% {ch.loss_good * 100:g}%")
    elif p.drop:
        parts.append(f"loss random {p.drop * 100:g}%")
    if p.outages:
        notes.append("outages: apply them with `ip link set DEV down` at those times")
    if not p.reorder and j:
        notes.append("no reordering: netem reorders jittered packets unless given a "
                     "'rate' (then it keeps order)")
    return " ".join(parts), notes


class Uplink:
    """The frames in flight towards one controller, delivered in arrival order.

    ``send(frame)`` draws its transit (message index = its seq, sent at the true sampling
    instant ``t_sample``); ``due(t)`` returns the frames that have arrived by grid time t,
    each with ``t_recv`` = its arrival, oldest arrival first. A frame older than one already
    delivered is dropped as stale (counted). An ideal channel hands every frame over at once.
    """

    def __init__(self, channel: Channel) -> None:
        self.channel = channel
        self.ideal = channel.ideal
        self.flight: list[tuple[float, int, Any]] = []
        self.last_seq = -1
        self.delivered = 0
        self.stale = 0

    def send(self, frame: Any, t_sample: float) -> None:
        tau = self.channel.transit(frame.seq, t_sample)
        if tau is not None:
            heapq.heappush(self.flight, (t_sample + tau, frame.seq, frame))

    def due(self, t: float) -> list[Any]:
        out = []
        fl = self.flight
        while fl and fl[0][0] <= t + APPLY_TOLERANCE:
            arrival, seq, frame = heapq.heappop(fl)
            if seq < self.last_seq:
                self.stale += 1
                continue
            self.last_seq = seq
            self.delivered += 1
            out.append(frame._replace(t_recv=arrival))
        return out

    def counters(self) -> dict[str, int]:
        return {**self.channel.counters(), "delivered": self.delivered, "stale": self.stale,
                "in_flight": len(self.flight)}


@dataclass
class CommandQueue:
    """Commands in flight towards one device; the plant applies them with zero-order hold.

    A command is applied from the first step boundary at or after its arrival time. When
    several are due, the one answering the newest measurement wins; a command older than
    the one already applied is stale and discarded (counted).
    """

    pending: list[tuple[float, int, Any]] = field(default_factory=list)
    last_seq: int = -1
    applied: int = 0
    stale: int = 0
    superseded: int = 0

    def push(self, t_apply: float, seq: int, payload: Any) -> None:
        self.pending.append((t_apply, seq, payload))

    def pop_due(self, t: float) -> Any | None:
        """The command to apply at grid time t, or None to keep holding the last one."""
        if not self.pending:
            return None
        if len(self.pending) == 1:  # the common case, the same rule without the lists
            t_apply, seq, payload = self.pending[0]
            if t_apply > t + APPLY_TOLERANCE:
                return None
            self.pending = []
            if seq <= self.last_seq:
                self.stale += 1
                return None
            self.last_seq = seq
            self.applied += 1
            return payload
        due = [c for c in self.pending if c[0] <= t + APPLY_TOLERANCE]
        if not due:
            return None
        self.pending = [c for c in self.pending if c[0] > t + APPLY_TOLERANCE]
        best = max(due, key=lambda c: c[1])
        fresh = [c for c in due if c[1] > self.last_seq]
        self.stale += len(due) - len(fresh)
        if best[1] <= self.last_seq:
            return None
        self.superseded += len(fresh) - 1
        self.last_seq = best[1]
        self.applied += 1
        return best[2]
