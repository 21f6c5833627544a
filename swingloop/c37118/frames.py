"""IEEE C37.118.2-2011 frames, written from the standard: what swingloop's PMU server sends
(header, CFG-1/CFG-2, data) and what it reads (commands), and a decoder of every frame it
sends, field by field with the CRC checked (the tests' own client).

Every frame: SYNC (0xAA, then frame type << 4 | version), FRAMESIZE (bytes, the whole frame),
IDCODE (the stream), SOC (s since 1970-01-01 UTC), FRACSEC (time quality in bits 31-24, the
fraction of the second in TIME_BASE counts in bits 23-0), the body, CHK (CRC-CCITT:
polynomial 0x1021, initial 0xFFFF, no reflection, no final XOR). All big-endian.

swingloop sends one PMU per stream: three phasors (V_M, I_A, I_B: polar, 32-bit floats,
magnitude and angle in rad), frequency and ROCOF as 16-bit integers (FREQ: the deviation
from nominal in mHz; DFREQ: ROCOF in 0.01 Hz/s; both clipped to +-32767, the encoding
every reader agrees on), no analog or digital words: FORMAT = 0x0007.
"""

from __future__ import annotations

import binascii
import math
import struct
from dataclasses import dataclass

from swingloop.bus.errors import SwingloopError

SYNC = 0xAA
VERSION = 2  # C37.118.2-2011
DATA, HEADER, CFG1, CFG2, COMMAND, CFG3 = 0, 1, 2, 3, 4, 5
TYPE_NAMES = {DATA: "data", HEADER: "header", CFG1: "CFG-1", CFG2: "CFG-2",
              COMMAND: "command", CFG3: "CFG-3"}
TIME_BASE = 1_000_000  # FRACSEC counts per second (microseconds)
FORMAT = 0x0007  # polar, float phasors, float analogs (none), 16-bit FREQ/DFREQ
FREQ_LSB, DFREQ_LSB = 1e-3, 1e-2  # Hz, Hz/s per count of the 16-bit FREQ and DFREQ
PHASOR_NAMES = ("V_M", "I_A", "I_B")
PHASOR_KINDS = (0, 1, 1)  # PHUNIT type: 0 voltage, 1 current
HEAD = struct.Struct(">BBHHII")  # SYNC (2 bytes), FRAMESIZE, IDCODE, SOC, FRACSEC
MIN_FRAME = HEAD.size + 2  # a frame with no body
# commands (CMD word)
CMD_OFF, CMD_ON, CMD_HEADER, CMD_CFG1, CMD_CFG2, CMD_CFG3, CMD_EXTENDED = 1, 2, 3, 4, 5, 6, 8
COMMAND_NAMES = {CMD_OFF: "data off", CMD_ON: "data on", CMD_HEADER: "send header",
                 CMD_CFG1: "send CFG-1", CMD_CFG2: "send CFG-2", CMD_CFG3: "send CFG-3",
                 CMD_EXTENDED: "extended frame"}
# STAT word bits (C37.118.2-2011, Table 7)
STAT_SYNC_ERROR = 1 << 13  # the timestamps are not from a UTC-traceable clock
STAT_TRIGGER = 1 << 11
TRIGGER_MAGNITUDE_LOW = 1  # trigger reason (bits 3-0)
# FRACSEC time quality: the host's clock (not a GPS-disciplined one) in realtime, and
# simulated time in lockstep
QUALITY_HOST_CLOCK = 0xB  # within 10 s of UTC: all a PMU can say of an undisciplined clock
QUALITY_NOT_RELIABLE = 0xF


class FrameError(SwingloopError, ValueError):
    """A frame that is not valid C37.118.2; ``reason`` is the counter's key."""

    def __init__(self, reason: str, detail: str) -> None:
        super().__init__(f"{reason}: {detail}")
        self.reason = reason


def crc_ccitt(data: bytes | bytearray | memoryview) -> int:
    """CRC-CCITT as C37.118.2 computes CHK: polynomial x^16 + x^12 + x^5 + 1 (0x1021),
    initial value 0xFFFF, bits most significant first, no final XOR (the variant also
    called CRC-16/CCITT-FALSE; check value 0x29B1 for b"123456789"). binascii's
    ``crc_hqx`` is this CRC in C: 1 us per frame against 90 us for the bit loop in Python
    (tests/test_c37118.py checks it against the standard's bit-by-bit definition)."""
    return binascii.crc_hqx(data, 0xFFFF)


def split_time(stamp_ns: int, quality: int = 0) -> tuple[int, int]:
    """(SOC, FRACSEC) of an instant in ns since the epoch, rounded to the TIME_BASE count
    (carrying into the next second); ``quality`` the 4-bit time quality code (0: locked to
    UTC, n = 1-0xB: within 10^(n-10) s of it, 0xF: not reliable)."""
    soc, frac = divmod(round(stamp_ns * TIME_BASE / 1_000_000_000), TIME_BASE)
    return soc, (quality & 0xF) << 24 | frac


def frame(kind: int, idcode: int, soc: int, fracsec: int, body: bytes) -> bytes:
    """One whole frame: header fields, ``body``, CHK."""
    size = HEAD.size + len(body) + 2
    if size > 0xFFFF:
        raise FrameError("oversize", f"{size} bytes > 65535")
    head = HEAD.pack(SYNC, kind << 4 | VERSION, size, idcode, soc, fracsec)
    return head + body + struct.pack(">H", crc_ccitt(head + body))


def _name(text: str, n: int = 16) -> bytes:
    """A fixed-width ASCII name, space padded (STN, CHNAM)."""
    return text.encode("ascii", "replace")[:n].ljust(n, b" ")


@dataclass(frozen=True)
class Stream:
    """What the configuration frame says of one stream (one PMU)."""

    idcode: int
    station: str
    f_nominal: float  # Hz: 50 or 60
    rate: int  # frames per second
    cfgcnt: int = 0

    def config(self, soc: int, fracsec: int, kind: int = CFG2) -> bytes:
        """CFG-2 (or CFG-1: the same fields, ``kind`` = CFG1)."""
        body = struct.pack(">IH", TIME_BASE, 1)  # TIME_BASE, NUM_PMU
        body += _name(self.station) + struct.pack(">HHHHH", self.idcode, FORMAT,
                                                  len(PHASOR_NAMES), 0, 0)
        body += b"".join(_name(n) for n in PHASOR_NAMES)
        # PHUNIT: type and a 24-bit scale (10^-5 per bit; unused with float phasors)
        body += b"".join(struct.pack(">I", k << 24 | 100000) for k in PHASOR_KINDS)
        fnom = 1 if round(self.f_nominal) == 50 else 0
        body += struct.pack(">HHh", fnom, self.cfgcnt, self.rate)
        return frame(kind, self.idcode, soc, fracsec, body)

    def header(self, soc: int, fracsec: int, text: str) -> bytes:
        return frame(HEADER, self.idcode, soc, fracsec, text.encode("ascii", "replace"))

    def data(self, soc: int, fracsec: int, stat: int, phasors: tuple[complex, ...],
             freq: float, rocof: float) -> bytes:
        """A data frame: STAT, the phasors in polar float, FREQ from ``freq`` (Hz) and
        DFREQ from ``rocof`` (Hz/s), clipped to their 16-bit range."""
        body = struct.pack(">H", stat)
        for p in phasors:
            body += struct.pack(">ff", abs(p), math.atan2(p.imag, p.real))
        body += struct.pack(">hh", _count((freq - self.f_nominal) / FREQ_LSB),
                            _count(rocof / DFREQ_LSB))
        return frame(DATA, self.idcode, soc, fracsec, body)


def _count(x: float) -> int:
    """A 16-bit signed count, clipped to +-32767 (-32768 is not used)."""
    return max(-32767, min(32767, round(x)))


def command(idcode: int, cmd: int, soc: int = 0, fracsec: int = 0, extra: bytes = b"") -> bytes:
    """A command frame (what a PDC sends)."""
    return frame(COMMAND, idcode, soc, fracsec, struct.pack(">H", cmd) + extra)


@dataclass(frozen=True)
class Parsed:
    """A frame's common fields and its body (CRC checked)."""

    kind: int
    version: int
    idcode: int
    soc: int
    fracsec: int
    body: bytes

    @property
    def seconds(self) -> float:
        """SOC + FRACSEC as seconds (float; time quality bits dropped)."""
        return self.soc + (self.fracsec & 0xFFFFFF) / TIME_BASE


def parse(buf: bytes | bytearray | memoryview) -> Parsed:
    """One whole frame (``buf`` exactly FRAMESIZE bytes): its fields, CRC checked."""
    b = bytes(buf)
    if len(b) < MIN_FRAME:
        raise FrameError("malformed", f"{len(b)} bytes < {MIN_FRAME}")
    sync, kv, size, idcode, soc, fracsec = HEAD.unpack_from(b)
    if sync != SYNC:
        raise FrameError("sync", f"first byte 0x{sync:02X}, not 0xAA")
    if size != len(b):
        raise FrameError("malformed", f"FRAMESIZE {size} but {len(b)} bytes")
    if crc_ccitt(b[:-2]) != struct.unpack_from(">H", b, len(b) - 2)[0]:
        raise FrameError("crc", "CHK does not match the frame")
    kind = kv >> 4 & 0x7
    if kind not in TYPE_NAMES:
        raise FrameError("type", f"frame type {kind}")
    return Parsed(kind, kv & 0xF, idcode, soc, fracsec, b[HEAD.size:-2])


def frame_size(prefix: bytes | bytearray | memoryview) -> int | None:
    """FRAMESIZE of the frame starting ``prefix`` (None until 4 bytes are there)."""
    return struct.unpack_from(">H", prefix, 2)[0] if len(prefix) >= 4 else None


# -- our own client's decoder: every frame the server sends, field by field -------------


@dataclass(frozen=True)
class Config:
    time_base: int
    station: str
    idcode: int
    format: int
    n_phasors: int
    names: tuple[str, ...]
    units: tuple[int, ...]
    f_nominal: float
    cfgcnt: int
    rate: int


def decode_config(p: Parsed) -> Config:
    """A CFG-1/CFG-2 body with one PMU (what the server sends)."""
    b = p.body
    time_base, num_pmu = struct.unpack_from(">IH", b, 0)
    if num_pmu != 1:
        raise FrameError("malformed", f"NUM_PMU {num_pmu}")
    station = b[6:22].decode("ascii").rstrip()
    idcode, fmt, phn, ann, dgn = struct.unpack_from(">HHHHH", b, 22)
    o = 32
    names = tuple(b[o + 16 * i:o + 16 * (i + 1)].decode("ascii").rstrip()
                  for i in range(phn + ann + 16 * dgn))
    o += 16 * len(names)
    units = struct.unpack_from(f">{phn + ann + dgn}I", b, o)
    o += 4 * len(units)
    fnom, cfgcnt, rate = struct.unpack_from(">HHh", b, o)
    if o + 6 != len(b):
        raise FrameError("malformed", f"CFG body {len(b)} bytes, fields end at {o + 6}")
    return Config(time_base & 0xFFFFFF, station, idcode, fmt, phn, names, tuple(units),
                  50.0 if fnom & 1 else 60.0, cfgcnt, rate)


@dataclass(frozen=True)
class Data:
    seconds: float
    stat: int
    phasors: tuple[tuple[float, float], ...]  # (magnitude, angle rad) as sent (float32)
    freq: float  # Hz (nominal + FREQ mHz)
    rocof: float  # Hz/s


def decode_data(p: Parsed, cfg: Config) -> Data:
    """A data frame of the FORMAT the server sends (polar float phasors, 16-bit FREQ/DFREQ
    counts)."""
    if cfg.format != FORMAT:
        raise FrameError("format", f"FORMAT 0x{cfg.format:04X}")
    n, b = cfg.n_phasors, p.body
    want = 2 + 8 * n + 4
    if len(b) != want:
        raise FrameError("malformed", f"data body {len(b)} bytes, expected {want}")
    (stat,) = struct.unpack_from(">H", b, 0)
    vals = struct.unpack_from(f">{2 * n}f", b, 2)
    dfreq = struct.unpack_from(">hh", b, 2 + 8 * n)
    phasors = tuple((vals[2 * i], vals[2 * i + 1]) for i in range(n))
    return Data(p.soc + (p.fracsec & 0xFFFFFF) / cfg.time_base, stat, phasors,
                cfg.f_nominal + dfreq[0] * FREQ_LSB, dfreq[1] * DFREQ_LSB)


def decode_command(p: Parsed) -> int:
    """The CMD word of a command frame."""
    if p.kind != COMMAND:
        raise FrameError("not_command", f"a {TYPE_NAMES[p.kind]} frame")
    if len(p.body) < 2:
        raise FrameError("malformed", "a command frame without CMD")
    return struct.unpack_from(">H", p.body, 0)[0]
