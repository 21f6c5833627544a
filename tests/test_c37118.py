"""The C37.118.2 PMU server: frames checked field by field against the standard's layout and
against a client nobody here wrote (pyPMU, the ``synchrophasor`` package), commands honoured
and bad ones refused and counted, a PDC that stops reading dropped, and a whole run whose
stream, read by two PDCs at once, equals the recorded phasors frame for frame."""

from __future__ import annotations

import collections
import collections.abc
import math
import random
import socket
import struct
import threading
import time
from pathlib import Path

import numpy as np
import pytest

from recordings.legacy import read as read_message
from recordings.mcapio import iter_records
from swingloop.bus.messages import Phasors, make
from swingloop.bus.session import free_port
from swingloop.c37118 import parse_listen
from swingloop.c37118.frames import (
    CFG2,
    CMD_CFG2,
    CMD_CFG3,
    CMD_HEADER,
    CMD_OFF,
    CMD_ON,
    COMMAND,
    DATA,
    FORMAT,
    HEADER,
    STAT_SYNC_ERROR,
    STAT_TRIGGER,
    FrameError,
    Stream,
    command,
    crc_ccitt,
    decode_command,
    decode_config,
    decode_data,
    parse,
    split_time,
)
from swingloop.c37118.server import MAX_COMMAND, PmuServer
from swingloop.launch import launch, pmu_rate
from swingloop.scenario import resolve

# pyPMU 1.0.0a0 (the release its index serves) still names collections.Sequence, which
# Python 3.10 moved to collections.abc: restore the alias before importing it
collections.Sequence = collections.abc.Sequence  # type: ignore[attr-defined]
from synchrophasor.frame import CommandFrame, CommonFrame  # noqa: E402

STREAM = Stream(7, "swingloop test", 50.0, 50)
DEADLINE = 120.0  # s: any wait in this file (a loaded machine is slow, never this slow)


def f32(x: float) -> float:
    return float(np.float32(x))


# -- frames, from the standard -----------------------------------------------------------


def test_crc_is_the_ccitt_check_value():
    # the CRC-16/CCITT-FALSE check value (0x1021, initial 0xFFFF) of "123456789"
    assert crc_ccitt(b"123456789") == 0x29B1
    assert crc_ccitt(b"") == 0xFFFF


def _crc_by_the_bit(data: bytes) -> int:
    """The standard's definition, bit by bit (C37.118.2's CHK: CRC-CCITT, initial 0xFFFF)."""
    crc = 0xFFFF
    for byte in data:
        crc ^= byte << 8
        for _ in range(8):
            crc = ((crc << 1) ^ 0x1021) if crc & 0x8000 else crc << 1
            crc &= 0xFFFF
    return crc


def test_crc_equals_the_bit_by_bit_definition():
    rng = random.Random(7)
    for n in [*range(0, 70), 255, 1024, 65533]:
        data = bytes(rng.randrange(256) for _ in range(n))
        assert crc_ccitt(data) == _crc_by_the_bit(data), n


def test_every_frame_has_the_common_fields_and_a_valid_chk():
    soc, frac = split_time(1_797_000_000_123_456_789)
    assert (soc, frac) == (1_797_000_000, 123_457)
    assert split_time(1_999_999_999) == (2, 0)  # rounding carries into the next second
    assert split_time(5 * 10**9, 0xB) == (5, 0xB << 24)  # time quality in bits 27-24
    for kind, raw in ((CFG2, STREAM.config(soc, frac)), (HEADER, STREAM.header(soc, frac, "x")),
                      (DATA, STREAM.data(soc, frac, 0, (1 + 0j, 0.5j, -0.5 + 0j), 50.0, 0.0)),
                      (COMMAND, command(7, CMD_ON, soc, frac))):
        sync, kv, size, idcode, s, f = struct.unpack_from(">BBHHII", raw)
        assert (sync, kv >> 4, kv & 0xF, size, s, f) == (0xAA, kind, 2, len(raw), soc, frac)
        assert idcode == 7
        assert struct.unpack(">H", raw[-2:])[0] == crc_ccitt(raw[:-2])
        assert parse(raw).kind == kind


def test_cfg2_says_what_the_data_frames_carry():
    cfg = decode_config(parse(STREAM.config(1, 2)))
    assert cfg.time_base == 1_000_000 and cfg.station == "swingloop test"
    assert cfg.idcode == 7 and cfg.format == FORMAT == 0x0007
    assert cfg.names == ("V_M", "I_A", "I_B") and [u >> 24 for u in cfg.units] == [0, 1, 1]
    assert (cfg.f_nominal, cfg.rate, cfg.cfgcnt) == (50.0, 50, 0)
    assert decode_config(parse(Stream(1, "x", 60.0, 30).config(0, 0))).f_nominal == 60.0


def test_data_frames_carry_the_phasors_in_float32_and_frequency_in_counts():
    cfg = decode_config(parse(STREAM.config(0, 0)))
    ph = (0.98 * complex(math.cos(0.3), math.sin(0.3)), 1.2 - 0.4j, -0.1 + 2.0j)
    stat = STAT_TRIGGER | 1
    d = decode_data(parse(STREAM.data(5, 250_000, stat, ph, 50.1234, -3.456)), cfg)
    assert d.seconds == 5.25 and d.stat == stat
    for (mag, ang), p in zip(d.phasors, ph, strict=True):
        assert mag == f32(abs(p)) and ang == f32(math.atan2(p.imag, p.real))
    assert d.freq == pytest.approx(50.123) and d.rocof == pytest.approx(-3.46)
    # out of range: clipped to the 16-bit counts, never wrapped
    d = decode_data(parse(STREAM.data(0, 0, 0, ph, 90.0, 1e6)), cfg)
    assert d.freq == pytest.approx(50 + 32.767) and d.rocof == pytest.approx(327.67)


def test_a_damaged_frame_is_refused_with_its_reason():
    good = command(7, CMD_ON)
    cases = {"crc": good[:-1] + bytes([good[-1] ^ 1]),
             "sync": b"\x55" + good[1:],
             "malformed": good[:10],
             "type": bytearray(good)}
    cases["type"][1] = 0x72  # frame type 7 does not exist
    body = bytes(cases["type"][:-2])
    cases["type"] = body + struct.pack(">H", crc_ccitt(body))
    for reason, raw in cases.items():
        with pytest.raises(FrameError) as e:
            parse(raw)
        assert e.value.reason == reason
    with pytest.raises(FrameError, match="not_command"):
        decode_command(parse(STREAM.header(0, 0, "x")))
    assert decode_command(parse(good)) == CMD_ON


def test_pypmu_reads_our_frames_and_we_read_its_commands():
    soc, frac = split_time(1_797_000_000_500_000_000)
    cfg = CommonFrame.convert2frame(STREAM.config(soc, frac))
    assert type(cfg).__name__ == "ConfigFrame2"
    assert cfg.get_station_name().strip() == "swingloop test"
    assert [n.strip() for n in cfg.get_channel_names()] == ["V_M", "I_A", "I_B"]
    assert cfg.get_data_rate() == 50 and cfg.get_fnom() == 50 and cfg.get_time_base() == 10**6
    hdr = CommonFrame.convert2frame(STREAM.header(soc, frac, "hello PDC"))
    assert "hello PDC" in hdr.get_header()  # pyPMU gives str(bytes): "b'hello PDC'"
    ph = (1.01 * complex(math.cos(-0.2), math.sin(-0.2)), 0.3 + 0.1j, 0.3 - 0.05j)
    data = CommonFrame.convert2frame(STREAM.data(soc, frac, 0, ph, 49.987, 0.25), cfg)
    m = data.get_measurements()
    assert m["pmu_id"] == 7 and m["time"] == pytest.approx(soc + 0.5)
    got = m["measurements"][0]
    for (mag, ang), p in zip(got["phasors"], ph, strict=True):
        assert mag == f32(abs(p)) and ang == f32(math.atan2(p.imag, p.real))
    assert got["frequency"] == pytest.approx(49.987) and got["stat"] == "ok"
    for name, code in (("start", CMD_ON), ("stop", CMD_OFF), ("header", CMD_HEADER),
                       ("cfg2", CMD_CFG2), ("cfg3", CMD_CFG3)):
        p = parse(CommandFrame(7, name).convert2bytes())
        assert p.version == 1 and p.idcode == 7 and decode_command(p) == code


def test_listen_addresses():
    assert parse_listen("4713") == ("127.0.0.1", 4713)
    assert parse_listen("127.0.0.2:4713") == ("127.0.0.2", 4713)
    assert parse_listen("[::1]:4713") == ("::1", 4713)
    for bad in ("x", "127.0.0.1:99999"):
        with pytest.raises(ValueError, match="--c37118"):
            parse_listen(bad)


def test_the_stream_rate_is_one_the_standard_lists_and_divides_the_control_rate():
    scn = resolve("both")  # 50 Hz, 1 kHz control
    assert pmu_rate(scn, None) == (50, 20) and pmu_rate(scn, 100) == (100, 10)
    with pytest.raises(ValueError, match="10, 25, 50, 100"):
        pmu_rate(scn, 60)
    assert pmu_rate(scn.replace(sim__control_period=0.02), None) == (50, 1)
    with pytest.raises(ValueError, match="divide the control rate"):
        pmu_rate(scn.replace(sim__control_period=0.03), 25)
    # 60 Hz, 100 frames/s of control: 60 does not divide it, 20 is the largest that does
    assert pmu_rate(resolve("twoarea"), None) == (20, 5)


# -- the server, fed by hand ----------------------------------------------------------------


class Pdc:
    """A PDC over a plain socket: pyPMU builds its commands and decodes what comes back;
    frames are cut from the TCP stream by FRAMESIZE (pyPMU's own reader assumes one recv
    returns one frame, which loopback under load does not promise)."""

    def __init__(self, port: int, idcode: int = 7, rcvbuf: int = 0) -> None:
        deadline = time.monotonic() + DEADLINE
        while True:
            try:
                self.sock = socket.socket(socket.AF_INET, socket.SOCK_STREAM)
                if rcvbuf:  # before connecting: the window it advertises
                    self.sock.setsockopt(socket.SOL_SOCKET, socket.SO_RCVBUF, rcvbuf)
                self.sock.settimeout(DEADLINE)
                self.sock.connect(("127.0.0.1", port))
                break
            except OSError:
                self.sock.close()
                if time.monotonic() > deadline:
                    raise
                time.sleep(0.05)
        self.idcode, self.buf, self.cfg = idcode, b"", None

    def send(self, name: str) -> None:
        self.sock.sendall(CommandFrame(self.idcode, name).convert2bytes())

    def raw(self) -> bytes | None:
        """The next whole frame (None: the server closed the connection)."""
        while True:
            if len(self.buf) >= 4:
                n = struct.unpack_from(">H", self.buf, 2)[0]
                if len(self.buf) >= n:
                    out, self.buf = self.buf[:n], self.buf[n:]
                    return out
            got = self.sock.recv(65536)
            if not got:
                return None
            self.buf += got

    def get(self) -> object:
        raw = self.raw()
        return None if raw is None else CommonFrame.convert2frame(raw, self.cfg)

    def handshake(self) -> None:
        self.send("header")
        assert type(self.get()).__name__ == "HeaderFrame"
        self.send("cfg2")
        self.cfg = self.get()
        assert type(self.cfg).__name__ == "ConfigFrame2"
        self.send("start")

    def close(self) -> None:
        self.sock.close()


def _local(pdc: Pdc) -> str:
    """The PDC's own address, as the server's summary names it."""
    host, port = pdc.sock.getsockname()[:2]
    return f"{host}:{port}"


def _phasors(k: int, rate: int = 50, fault: bool = False) -> Phasors:
    th = 0.1 + 0.01 * k
    return make(Phasors, seq=k, t=k / rate, frame=k * 20, v_re=math.cos(th), v_im=math.sin(th),
                ia_re=0.5, ia_im=0.1, ib_re=0.5, ib_im=0.1, fault=fault, stamp_ns=0)


def _wait(cond, what: str) -> None:
    deadline = time.monotonic() + DEADLINE
    while not cond():
        assert time.monotonic() < deadline, what
        time.sleep(0.01)


def test_commands_are_honoured_and_data_flows_only_while_on():
    with PmuServer(STREAM, "127.0.0.1", 0, clock="lockstep", epoch_ns=10**18,
                   header="h") as srv:
        a, b = Pdc(srv.address[1]), Pdc(srv.address[1])
        a.handshake()
        b.handshake()
        _wait(lambda: sum(c.sending for c in srv.clients) == 2, "both PDCs on")
        for k in range(5):
            srv.on_phasors(_phasors(k, fault=k == 4))
        got = [a.get() for _ in range(5)]
        assert [round(g.get_measurements()["time"] - 1e9, 6) for g in got] == [
            0.0, 0.02, 0.04, 0.06, 0.08]
        d = [decode_data(parse(b.raw()), decode_config(parse(STREAM.config(0, 0))))
             for _ in range(5)]
        assert all(x.stat & STAT_SYNC_ERROR for x in d)  # lockstep: not UTC-traceable
        assert [bool(x.stat & STAT_TRIGGER) for x in d] == [False] * 4 + [True]
        # frequency from the angle's change: 0.01 rad per 20 ms is 0.0796 Hz above nominal
        assert d[0].freq == 50.0 and d[2].freq == pytest.approx(50 + 0.01 / (2 * math.pi
                                                                               * 0.02), abs=1e-3)
        b.send("stop")
        _wait(lambda: sum(c.sending for c in srv.clients) == 1, "b off")
        srv.on_phasors(_phasors(5))
        assert a.get() is not None
        a.close()
        b.close()
        _wait(lambda: not srv.clients, "both gone")
    s = srv.summary()
    assert s["phasors_received"] == 6 and len(s["pdcs"]) == 2 and s["refused"] == {}
    by_frames = sorted(s["pdcs"], key=lambda p: p["data_frames"])
    assert [p["data_frames"] for p in by_frames] == [5, 6]
    assert by_frames[0]["commands"] == {"header": 1, "cfg2": 1, "data_on": 1, "data_off": 1}


def test_bad_commands_are_refused_counted_and_harmless():
    with PmuServer(STREAM, "127.0.0.1", 0, clock="lockstep", epoch_ns=0, header="h") as srv:
        bad = Pdc(srv.address[1])
        good = command(7, CMD_ON)
        sends = [
            good[:-1] + bytes([good[-1] ^ 0xFF]),  # crc
            command(9, CMD_ON),  # another stream's IDCODE
            command(7, 0x00FF),  # unknown command
            command(7, CMD_CFG3),  # CFG-3: unsupported
            STREAM.header(0, 0, "not a command"),  # not_command
            b"\xAA\x41\xFF\xFF",  # oversize FRAMESIZE
            b"garbage",  # sync
        ]
        for s in sends:
            bad.sock.sendall(s)
        _wait(lambda: sum(srv.clients[0].refused.values()) >= len(sends) if srv.clients
              else False, "every bad frame counted")
        refused = dict(srv.clients[0].refused)
        for reason in ("crc", "idcode", "unknown_command", "unsupported_command",
                       "not_command", "oversize", "sync"):
            assert refused.get(reason, 0) >= 1, (reason, refused)
        # the same connection still works
        bad.handshake()
        _wait(lambda: srv.clients[0].sending, "on")
        srv.on_phasors(_phasors(0))
        assert bad.get() is not None
        bad.close()


def test_random_and_truncated_command_frames_never_stop_the_stream():
    rng = random.Random(20261222)
    with PmuServer(STREAM, "127.0.0.1", 0, clock="lockstep", epoch_ns=0, header="h") as srv:
        good = Pdc(srv.address[1])
        good.handshake()
        fuzz = Pdc(srv.address[1])
        _wait(lambda: len(srv.clients) == 2 and srv.clients[0].sending, "set up")
        sent = 0
        for k in range(400):  # bounded: 400 frames of at most MAX_COMMAND + 64 bytes
            kind = rng.randrange(3)
            if kind == 0:
                raw = bytes(rng.randrange(256) for _ in range(rng.randrange(1, 64)))
            else:
                raw = command(rng.choice((7, 7, 8)), rng.randrange(0, 12),
                              extra=bytes(rng.randrange(256) for _ in
                                          range(rng.randrange(0, MAX_COMMAND))))
                if kind == 2:
                    raw = raw[:rng.randrange(1, len(raw))]  # truncated
            fuzz.sock.sendall(raw)
            sent += 1
            if k % 50 == 0:
                srv.on_phasors(_phasors(k // 50))
        for k in range(8, 12):
            srv.on_phasors(_phasors(k))
        got = [good.get() for _ in range(12)]
        assert all(g is not None for g in got)  # the other PDC got every frame
        me = _local(good)
        # the fuzzer's end of the stream, not a close: the server reads every byte sent
        # (a close with its answers unread resets the connection, and what the server had
        # not read yet is lost)
        fuzz.sock.shutdown(socket.SHUT_WR)
        _wait(lambda: len(srv.clients) == 1, "the fuzzer's frames read")
        fuzz.close()
        good.close()
        _wait(lambda: not srv.clients, "closed")
    s = srv.summary()
    assert sent == 400 and sum(s["refused"].values()) > 50, (s["refused"], s["pdcs"])
    mine = next(p for p in s["pdcs"] if p["address"] == me)
    assert mine["data_frames"] == 12 and mine["refused"] == {}


def test_a_pdc_that_stops_reading_is_dropped_and_the_others_keep_their_stream():
    with PmuServer(STREAM, "127.0.0.1", 0, clock="lockstep", epoch_ns=0, header="h",
                   max_backlog=4096) as srv:
        slow, fast = Pdc(srv.address[1], rcvbuf=4096), Pdc(srv.address[1])
        for p in (slow, fast):
            p.handshake()
        _wait(lambda: sum(c.sending for c in srv.clients) == 2, "both on")
        me = _local(fast)
        n, k = 0, 0
        while len(srv.clients) == 2 and k < 100_000:  # slow never reads
            srv.on_phasors(_phasors(k))
            assert fast.get() is not None
            n += 1
            k += 1
        assert len(srv.clients) == 1 and k < 100_000
        slow.close()
        fast.close()
    s = srv.summary()
    assert s["dropped"] == 1 and s["pdcs"][0]["ended"].startswith("not reading")
    assert next(p for p in s["pdcs"] if p["address"] == me)["data_frames"] == n
    print(f"the PDC that stopped reading was dropped after {n} frames")


# -- a whole run -----------------------------------------------------------------------------


def _recorded(path: Path) -> list[Phasors]:
    return [read_message(Phasors, r.data) for r in iter_records(path)
            if r.topic.endswith("plant/phasors")]


def _fuzz(s: socket.socket, out: dict) -> None:
    """Random bytes and truncated or corrupt command frames, paced over a second or two
    (the run must not notice; its summary counts them)."""
    rng = random.Random(7)
    with s:
        for _ in range(200):
            raw = command(rng.choice((1, 2)), rng.randrange(0, 12))
            kind = rng.randrange(3)
            if kind == 0:
                raw = bytes(rng.randrange(256) for _ in range(rng.randrange(1, 40)))
            elif kind == 1:
                raw = raw[:rng.randrange(1, len(raw))]
            else:
                raw = raw[:-1] + bytes([raw[-1] ^ 0x5A])  # a wrong CHK
            try:
                s.sendall(raw)
            except OSError:
                return  # the server closed at the end of the run
            out["n"] += 1
            time.sleep(0.005)


@pytest.mark.parametrize("clock", ["realtime", "lockstep"])
def test_a_run_streams_what_it_records_to_two_pdcs(tmp_path, clock):
    port = free_port()
    scn = resolve("both").replace(sim__duration=1.5 if clock == "realtime" else 1.0)
    out: dict = {}
    th = threading.Thread(target=lambda: out.update(res=launch(
        scn, clock=clock, runs_dir=tmp_path, run_id="c37", c37118=("127.0.0.1", port),
        c37118_pdcs=2, log=lambda m: None)))
    th.start()
    fuzzed = {"n": 0}
    try:
        ours, theirs = Pdc(port, idcode=1), Pdc(port, idcode=1)
        theirs.handshake()
        ours.send("cfg2")
        cfg = decode_config(parse(ours.raw()))
        # a third client sends random, truncated and corrupt command frames from before the
        # run starts (it is held for the two PDCs) and throughout it (bounded: 200 frames)
        fuzz = socket.create_connection(("127.0.0.1", port), timeout=DEADLINE)
        fz = threading.Thread(target=_fuzz, args=(fuzz, fuzzed), daemon=True)
        fz.start()
        _wait(lambda: fuzzed["n"] > 0, "the fuzzer under way")
        ours.send("start")
        frames_ours, frames_theirs = [], []
        raw = ours.raw()
        while raw is not None:
            frames_ours.append(decode_data(parse(raw), cfg))
            raw = ours.raw()
        while (f := theirs.get()) is not None:
            frames_theirs.append(f.get_measurements())
        fz.join(timeout=DEADLINE)
    finally:
        th.join(timeout=600)
    res = out["res"]
    assert res.ok, res.codes
    rec = _recorded(tmp_path / "c37" / "run.mcap")
    s = res.summaries["c37118"]
    assert len(rec) == s["phasors_received"] >= round(scn.sim.duration * 50)
    epoch = s["epoch_ns"]
    # realtime: the plant's schedule stamps each frame; lockstep: the epoch + simulated t
    by_stamp = {split_time(p.stamp_ns if clock == "realtime" else epoch + round(p.t * 1e9))
                : p for p in rec}
    assert all(p.stamp_ns > 0 for p in rec) == (clock == "realtime")
    for frames, get in ((frames_ours, lambda d: (d.seconds, d.phasors)),
                        (frames_theirs, lambda m: (m["time"],
                                                   m["measurements"][0]["phasors"]))):
        stamps = []
        for fr in frames:
            sec, ph = get(fr)
            key = (int(sec), round((sec - int(sec)) * 1e6))
            assert key in by_stamp, key
            p = by_stamp[key]
            stamps.append(p.seq)
            want = (complex(p.v_re, p.v_im), complex(p.ia_re, p.ia_im),
                    complex(p.ib_re, p.ib_im))
            for (mag, ang), w in zip(ph, want, strict=True):
                assert mag == f32(abs(w)) and ang == f32(math.atan2(w.imag, w.real))
        # frame for frame: every recorded frame (the run waited for both PDCs)
        assert stamps == list(range(len(rec)))
    # lockstep stamps: simulated time after the epoch, flagged as not UTC-traceable
    assert all(bool(d.stat & STAT_SYNC_ERROR) == (clock == "lockstep") for d in frames_ours)
    assert any(d.stat & STAT_TRIGGER for d in frames_ours)  # the fault (0.5-0.6 s)
    assert fuzzed["n"] > 0 and sum(s["refused"].values()) > 0  # the fuzzer's frames
    assert s["dropped"] == 0 and len(s["pdcs"]) == 3
    pdcs = sorted(s["pdcs"], key=lambda p: -p["data_frames"])
    assert [p["data_frames"] for p in pdcs[:2]] == [len(rec)] * 2
    assert all(p["refused"] == {} for p in pdcs[:2])  # the PDCs sent nothing wrong
