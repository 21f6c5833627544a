"""Recording to MCAP: schemas, counts, crash safety, recovery, a golden file."""

from __future__ import annotations

import json
import signal
import time
from collections import Counter
from pathlib import Path

import jsonschema
import pytest
from mcap.exceptions import McapError
from mcap.reader import make_reader

from recordings.legacy import read
from recordings.mcapio import iter_records, message_type, read_metadata, recover
from recordings.replay import rerun_controller
from swingloop.bus.keys import Keys
from swingloop.bus.messages import SCHEMA_VERSION, Measurement, MessageError, command_type, decode
from swingloop.bus.session import publisher
from swingloop.controllers import law_responder
from swingloop.scenario import resolve
from tests.busutil import Run, bus_client, first, running, subscribe

ROOT = Path(__file__).resolve().parent.parent

DATA = Path(__file__).resolve().parent / "data"


def _run_dir(tmp_path: Path) -> Path:
    (d,) = [p for p in (tmp_path / "runs").iterdir() if p.is_dir()]
    return d


@pytest.fixture(scope="module")
def lockstep_run(tmp_path_factory):
    """A recorded lockstep run with SSSC, jitter and loss (1.5 s simulated)."""
    import subprocess
    import sys

    tmp = tmp_path_factory.mktemp("rec")
    r = subprocess.run([sys.executable, "-m", "swingloop.cli", "launch", "paper_sssc",
                        "--clock", "lockstep", "--duration", "1.5", "--runs-dir",
                        str(tmp / "runs"), "--set", "link.drop=0.1", "--set",
                        "link.jitter=0.003"], capture_output=True, text=True, timeout=300)
    assert r.returncode == 0, r.stdout + r.stderr
    return _run_dir(tmp)


def test_every_message_validates_against_its_channel_schema(lockstep_run):
    schemas: dict[str, dict] = {}
    n = 0
    for rec in iter_records(lockstep_run / "run.mcap"):
        assert rec.schema is not None, f"{rec.topic} has no schema"
        schema = schemas.setdefault(rec.schema_name, json.loads(rec.schema))
        jsonschema.validate(json.loads(rec.data), schema)
        n += 1
    assert n > 4000 and len(schemas) == 5  # measurement, state, sssc command, event, timing


def test_counts_per_channel_equal_what_was_published(lockstep_run):
    plant = json.loads((lockstep_run / "plant.json").read_text())
    sssc = json.loads((lockstep_run / "sssc.json").read_text())
    rec = json.loads((lockstep_run / "recorder.json").read_text())
    counts = Counter(r.topic.split("/", 2)[2] for r in iter_records(lockstep_run / "run.mcap"))
    # a lockstep re-publication (a slow answer, on a loaded machine) is recorded too, and
    # answered again
    assert plant["measurements_published"] == 1501
    assert counts["plant/measurement"] == 1501 + plant["resent"]
    assert counts["plant/state"] == plant["states_published"] == 1501
    assert counts["sssc/command"] == sssc["commands_sent"]  # lost ones travel too
    assert sssc["commands_sent"] == 1501 + sssc["duplicates"]
    assert counts["events"] == plant["events_published"]
    assert rec["gaps"] == 0 and rec["rejected"] == 0
    meta = read_metadata(lockstep_run / "run.mcap")
    stats = meta["swingloop.recorder"]["channels"]
    assert sum(c["messages"] for c in stats.values()) == sum(counts.values())
    run = meta["swingloop.run"]
    assert run["scenario"]["name"] == "paper_sssc" and run["scenario"]["link"]["drop"] == 0.1
    assert "eclipse-zenoh" in run["versions"] and "record" in run["command_line"]


def test_log_and_publish_times(lockstep_run):
    recs = list(iter_records(lockstep_run / "run.mcap"))
    assert all(r.log_time >= r.publish_time - 5_000_000 for r in recs)  # same host clock
    assert [r.log_time for r in recs] == sorted(r.log_time for r in recs)


def test_bad_payloads_are_kept_apart_and_counted(tmp_path):
    scn = resolve("paper_smes").replace(sim__duration=1.0)
    run = Run(tmp_path, scn, clock="lockstep", record=True)
    keys = Keys("t")
    with running(run):
        with bus_client(run.port) as s:
            q = subscribe(s, keys.measurement)
            first(q)
            pub = publisher(s, keys.state)
            for b in (b"{", b'{"v": 2}', b"\x00" * 10):
                pub.put(b)
            assert run.wait("plant") == 0
            assert run.wait("recorder") == 0
    rec = json.loads((tmp_path / "recorder.json").read_text())
    st = rec["channels"]["swingloop/t/plant/state"]
    assert st["rejected"] == {"json": 2, "schema": 1}
    rejected = [r for r in iter_records(tmp_path / "r.mcap") if r.topic.endswith("#rejected")]
    assert sorted(r.data for r in rejected) == sorted([b"{", b'{"v": 2}', b"\x00" * 10])


def _realtime_recorded(tmp_path: Path, duration: float) -> Run:
    scn = resolve("paper_smes").replace(sim__duration=duration)
    run = Run(tmp_path, scn, clock="realtime", record=True)
    run.start()
    return run


@pytest.mark.parametrize("sig", [signal.SIGINT, signal.SIGTERM])
def test_sigint_sigterm_leave_a_finished_file(tmp_path, sig):
    run = _realtime_recorded(tmp_path, 4.0)
    try:
        with bus_client(run.port) as s:
            q = subscribe(s, Keys("t").measurement)
            first(q, lambda b: decode(Measurement, b).t >= 1.0)
            run.kill("recorder", sig)
            # SIGINT and SIGTERM both end the recorder as interrupted: exit 130, file finished
            assert run.wait("recorder", timeout=30) == 130
    finally:
        run.close()
    meta = read_metadata(tmp_path / "r.mcap")  # make_reader needs the summary section
    assert "swingloop.recorder" in meta
    n = sum(1 for _ in iter_records(tmp_path / "r.mcap"))
    assert n > 2000


def test_sigkill_loses_at_most_half_a_second(tmp_path):
    run = _realtime_recorded(tmp_path, 4.0)
    try:
        with bus_client(run.port) as s:
            q = subscribe(s, Keys("t").measurement)
            first(q, lambda b: decode(Measurement, b).t >= 2.0)
            kill_ns = time.time_ns()
            run.kill("recorder", signal.SIGKILL)
            run.wait("recorder", timeout=30)
    finally:
        run.close()
    with pytest.raises(McapError):  # a cut file has no footer: not readable as is
        list(iter_records(tmp_path / "r.mcap"))
    r = recover(tmp_path / "r.mcap", tmp_path / "fixed.mcap")
    assert r.truncated  # the input ended without its footer
    lost_s = (kill_ns - r.last_log_ns) / 1e9
    print(f"recovered {r.messages} messages; lost the last {lost_s * 1e3:.0f} ms before the kill")
    assert lost_s <= 0.5
    assert r.messages > 4000  # about 2 s of measurement + state + command at 1 kHz
    assert sum(1 for _ in iter_records(tmp_path / "fixed.mcap")) == r.messages


@pytest.mark.parametrize("name", ["golden", "golden_v1"])
def test_golden_mcap(name):
    """Small committed recordings, read back against a JSON of what each must contain: the
    current wire contract's, and one recorded under v1 that the readers still read."""
    want = json.loads((DATA / f"{name}.json").read_text())
    recs = list(iter_records(DATA / f"{name}.mcap"))
    counts = Counter(r.topic for r in recs)
    assert dict(counts) == want["counts"]
    assert sorted({r.schema_name for r in recs}) == want["schemas"]
    m0 = next(json.loads(r.data) for r in recs if r.topic.endswith("plant/measurement"))
    assert {k: m0[k] for k in want["first_measurement"]} == want["first_measurement"]
    meta = read_metadata(DATA / f"{name}.mcap")
    assert meta["swingloop.run"]["scenario"]["name"] == want["scenario"]
    # every message reads as the current one (a v1 payload upgraded), none rejected
    for r in recs:
        cls = message_type(r.topic)
        assert cls is not None and read(cls, r.data).v == SCHEMA_VERSION
    # and replay answers its frames with a fresh controller: the same commands (the v1 file
    # predates the compiled law, whose sums run in another order: 1e-18 apart)
    got = rerun_controller(DATA / f"{name}.mcap", "smes", law_responder("smes"))
    assert got["compared"] == got["measurements"] == 21
    assert got["identical"] == 21 if name == "golden" else got["max_abs_difference"] < 1e-12


def test_a_v1_command_is_refused_live_with_what_changed():
    v1 = next(r.data for r in iter_records(DATA / "golden_v1.mcap")
              if r.topic.endswith("smes/command"))
    with pytest.raises(MessageError) as e:
        decode(command_type("smes"), v1)
    assert e.value.reason == "version" and "t_apply" in str(e.value)
    assert "wire contract v1" in str(e.value)


def test_packed_chunk_indexes_write_the_same_file(tmp_path):
    """The recorder keeps its chunk indexes packed (fixed bytes per chunk, not a Python
    object each): the file, summary section and all, is byte for byte the one the plain
    writer makes, and it reads back whole."""
    from recordings.mcapio import iter_raw, open_writer

    msgs = list(iter_raw(ROOT / "tests/data/golden.mcap"))
    files = {}
    for packed in (True, False):
        path = tmp_path / f"{packed}.mcap"
        with open(path, "wb") as f:
            w = open_writer(f, 4096, packed=packed)
            chans: dict[str, int] = {}
            for i in range(30):
                for topic, log_time, data in msgs:
                    if topic not in chans:
                        chans[topic] = w.register_channel(topic, "json", 0)
                    w.add_message(chans[topic], log_time + i, data, log_time, 0)
                w.flush()  # a chunk per flush, as the recorder does
            w.finish()
        files[packed] = path.read_bytes()
    assert files[True] == files[False]
    assert len(list(iter_raw(tmp_path / "True.mcap"))) == 30 * len(msgs)
    with open(tmp_path / "True.mcap", "rb") as f:  # the index is there, one per chunk
        summary = make_reader(f).get_summary()
    assert summary is not None and len(summary.chunk_indexes) >= 30


def test_a_lapsed_plant_token_does_not_end_the_recording(tmp_path):
    """The plant's liveliness token vanishes while its messages still flow (a session
    that lapsed under load and came back): the recorder records on, through the gap, to
    the plant's end event (seen: an hour's soak lost its recording at 22 min this way)."""
    import threading

    import zenoh

    from recordings.recorder import record
    from swingloop.bus.messages import Event, encode, make
    from swingloop.bus.session import client_config_dict, free_port, router_config_dict

    port = free_port()
    keys = Keys("lapse")
    with zenoh.open(zenoh.Config.from_json5(json.dumps(router_config_dict(port)))) as plant, \
            zenoh.open(zenoh.Config.from_json5(json.dumps(client_config_dict(port)))) as rs:
        ready, out = threading.Event(), {}
        th = threading.Thread(target=lambda: out.update(record(
            rs, tmp_path / "r.mcap", "lapse", metadata=None, max_drain=0.5,  # the gap: 1 s
            on_ready=lambda r: ready.set())))
        th.start()
        assert ready.wait(30)
        ev = publisher(plant, keys.events, realtime=False)
        deadline = time.monotonic() + 30  # the recorder's subscription has reached the plant
        while not ev.matching_status.matching and time.monotonic() < deadline:
            time.sleep(0.01)  # (a first message put before that is not delivered: seen once)
        assert ev.matching_status.matching
        token = plant.liveliness().declare_token(keys.alive("plant"))
        n = 0

        def send(k: int) -> None:
            nonlocal n
            for _ in range(k):
                ev.put(encode(make(Event, seq=n, t=n * 1e-3, source="plant", kind="started")))
                n += 1
                time.sleep(0.005)

        send(100)
        token.undeclare()  # gone, while the messages go on for longer than the drain cap
        send(200)
        token = plant.liveliness().declare_token(keys.alive("plant"))  # back
        send(100)
        ev.put(encode(make(Event, seq=n, t=n * 1e-3, source="plant", kind="end",
                           detail="completed")))
        n += 1
        th.join(timeout=60)
        assert not th.is_alive()
        token.undeclare()
    assert out["end"] == "completed" and out["channels"]["swingloop/lapse/events"][
        "messages"] == n == 401


def test_a_bad_recording_is_a_usage_error_naming_it(tmp_path, capsys):
    """view, replay and recover on a file that is missing, not MCAP, or cut: exit 2 and one
    line naming the file (a cut one names `swingloop recover`, which then reads it), never
    a reader's traceback."""
    from swingloop.cli import main

    golden = (Path(__file__).parent / "data" / "golden.mcap").read_bytes()
    junk, cut = tmp_path / "junk.mcap", tmp_path / "cut.mcap"
    junk.write_bytes(b"not a recording\n" * 4)
    cut.write_bytes(golden[: len(golden) * 2 // 3])
    missing = tmp_path / "missing.mcap"
    cases = [(["view", str(missing), "--save", str(tmp_path / "x.rrd")], "no such recording"),
             (["replay", str(missing)], "no such recording"),
             (["recover", str(missing)], "no such recording"),
             (["view", str(junk), "--save", str(tmp_path / "x.rrd")], "not an MCAP recording"),
             (["replay", str(junk)], "not an MCAP recording"),
             (["recover", str(junk)], "not an MCAP recording"),
             (["view", str(cut), "--save", str(tmp_path / "x.rrd")], "swingloop recover"),
             (["replay", str(cut), "--to-rerun", str(tmp_path / "x.rrd")], "swingloop recover")]
    for argv, says in cases:
        assert main(argv) == 2, argv
        err = capsys.readouterr().err
        assert says in err and "Traceback" not in err, (argv, err)
    assert main(["recover", str(cut), "-o", str(tmp_path / "fixed.mcap")]) == 0
    assert "cut inside a record" in capsys.readouterr().out
    assert sum(1 for _ in iter_records(tmp_path / "fixed.mcap")) > 0
