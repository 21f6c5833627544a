"""Replay (bus, controller re-run) and the Rerun conversion."""

from __future__ import annotations

import json
import subprocess
import sys
from collections import Counter
from pathlib import Path

import pytest

from recordings.mcapio import iter_records
from recordings.replay import rerun_controller
from recordings.rerun_env import rerun_bin
from recordings.viewer import colour
from swingloop.controllers import law_responder
from tests.busutil import bus_client

ROOT = Path(__file__).resolve().parent.parent


def _launch(tmp: Path, *args: str) -> Path:
    r = subprocess.run([sys.executable, "-m", "swingloop.cli", "launch", *args, "--runs-dir",
                        str(tmp / "runs")], capture_output=True, text=True, timeout=300,
                       cwd=ROOT)
    assert r.returncode == 0, r.stdout + r.stderr
    (d,) = [p for p in (tmp / "runs").iterdir() if p.is_dir()]
    return d / "run.mcap"


@pytest.fixture(scope="module")
def lockstep_mcap(tmp_path_factory):
    return _launch(tmp_path_factory.mktemp("ls"), "paper_sssc", "--clock", "lockstep",
                   "--duration", "2.0", "--set", "link.drop=0.1", "--set", "link.jitter=0.004")


@pytest.fixture(scope="module")
def realtime_mcap(tmp_path_factory):
    return _launch(tmp_path_factory.mktemp("rt"), "paper_smes", "--duration", "2.0")


def test_rerun_controller_on_lockstep_is_identical(lockstep_mcap):
    r = rerun_controller(lockstep_mcap, "sssc", law_responder("sssc"))
    print(r)
    assert r["compared"] == r["measurements"] == 2001
    assert r["identical"] == 2001 and r["different"] == 0


def test_rerun_controller_on_realtime_reports(realtime_mcap):
    r = rerun_controller(realtime_mcap, "smes", law_responder("smes"))
    print(r)
    # the same frames give the same commands; the controller publishes each at once (the
    # plant holds it for the link's 28 ms), so what can be missing are only the answers a
    # loaded machine still had on the way when the recorder stopped
    assert r["different"] == 0 and r["compared"] >= 1000
    assert r["compared"] + r["unanswered_in_recording"] == r["answered"] == 2001
    assert r["measurements"] == 2001  # the recording holds every measurement


def test_rerun_controller_detects_a_different_controller(lockstep_mcap):
    """A changed law must show up as differences (the comparison can fail)."""
    r = rerun_controller(lockstep_mcap, "sssc", law_responder("sssc", "tests.laws:BiasedSssc"))
    assert r["different"] > 100 and r["max_abs_difference"] > 0.01


def test_replay_to_bus_keeps_pace_and_content(lockstep_mcap, tmp_path):
    from swingloop.bus.session import free_port

    port = free_port()
    out = tmp_path / "replay.json"
    proc = subprocess.Popen([sys.executable, "-m", "swingloop.cli", "replay", str(lockstep_mcap),
                             "--port", str(port), "--run-id", "again", "--json"],
                            stdout=open(out, "w"), stderr=subprocess.DEVNULL, cwd=ROOT)
    try:
        got: Counter = Counter()
        with bus_client(port) as s:
            s.declare_subscriber("swingloop/again/**",
                                 lambda smp: got.update([str(smp.key_expr).split("/", 2)[2]]))
            assert proc.wait(timeout=120) == 0
    finally:
        if proc.poll() is None:
            proc.kill()
    r = json.loads(out.read_text())
    print(r)
    want = Counter(x.topic.split("/", 2)[2] for x in iter_records(lockstep_mcap))
    assert r["messages"] == sum(want.values())
    # every message was paced (how well: bench/, a timing figure is not a test)
    assert r["pacing_error_ms"]["n"] == r["messages"]
    # the subscriber connected while the replay ran: it saw a contiguous tail of each channel
    assert got and all(got[k] <= want[k] for k in got)


def test_rrd_holds_expected_entities_and_rows(lockstep_mcap, tmp_path, run_cli):
    import rerun as rr

    out = tmp_path / "run.rrd"
    run_cli("view", str(lockstep_mcap), "--save", str(out), check=True)
    rows: Counter = Counter()
    timelines = set()
    styled = {}
    for chunk in rr.chunk.RrdReader(str(out)).stream():
        if chunk.is_static:
            styled[chunk.entity_path] = chunk.to_record_batch()
            continue
        rows[chunk.entity_path] += chunk.num_rows
        timelines |= set(chunk.timeline_names)
    n = 2001
    series = ("/swing/delta_true", "/swing/delta_line", "/omega/true", "/line/P_A",
              "/line/P_B", "/line/V_M", "/control/u_sssc")
    for e in series:
        assert rows[e] == n, (e, rows)
    # the round trip as the recorder saw it: only where it saw the frame before the answer
    # (two keys, no order between them on a loaded machine)
    assert 0 < rows["/latency/sssc_transport_wall_ms"] <= n
    # every series has its own colour within its view (u_P and u_Q, P_B and V_M differ)
    assert {*series, "/latency/sssc_transport_wall_ms"} <= set(styled)
    by_view: dict[str, list] = {}
    for e in rows:
        if e.count("/") == 2 and not e.startswith("/phase"):
            by_view.setdefault(e.rsplit("/", 1)[0], []).append(colour(e))
    assert all(len(set(c)) == len(c) for c in by_view.values()), by_view
    # the plant's timing channel: one row per step
    assert rows["/timing/late_ms"] == rows["/timing/work_ms"] == n
    # the commands in force come from the frames (after the plant's downlink, 10 % lost):
    # they hold between applications, so fewer distinct values than frames
    frames = [json.loads(r.data) for r in iter_records(lockstep_mcap)
              if r.topic.endswith("plant/measurement")]
    changes = sum(a["u_sssc"] != b["u_sssc"] for a, b in zip(frames, frames[1:], strict=False))
    assert 0 < changes < n - 1
    commands = [json.loads(r.data) for r in iter_records(lockstep_mcap)
                if r.topic.endswith("sssc/command")]
    assert rows["/swing/sssc_estimate"] == sum(c["estimate"]["valid"] for c in commands)
    assert "/phase/sssc" in styled  # the phase strip is re-sent whole, as static
    assert "sim_time" in timelines
    v = subprocess.run([str(rerun_bin()), "rrd", "verify", str(out)], capture_output=True,
                       text=True, timeout=120)
    assert v.returncode == 0, v.stdout + v.stderr


def test_live_viewer_keeps_up_and_saves_every_row(tmp_path):
    """launch --view save: the live viewer subscribes on the bus, batches, writes an .rrd."""
    import rerun as rr

    mcap = _launch(tmp_path, "paper_smes", "--clock", "lockstep", "--duration", "1.0",
                   "--view", "save")
    rrd = mcap.with_name("run.rrd")
    rows: Counter = Counter()
    for chunk in rr.chunk.RrdReader(str(rrd)).stream():
        if not chunk.is_static:  # colours and names of the series are static
            rows[chunk.entity_path] += chunk.num_rows
    assert rows["/swing/delta_true"] == rows["/line/P_A"] == 1001
    assert rows["/control/u_P"] == 1001
    summary = json.loads(mcap.with_name("viewer.json").read_text())
    assert summary["messages"] == sum(1 for _ in iter_records(mcap))


def _vulkan() -> bool:
    return any(Path("/usr/share/vulkan/icd.d").glob("lvp_icd*.json"))


@pytest.mark.skipif(not _vulkan(), reason="no Vulkan driver (apt-get install "
                    "mesa-vulkan-drivers; .ci/run installs it)")
def test_headless_viewer_screenshot_is_not_blank(lockstep_mcap, tmp_path, run_cli):
    import numpy as np
    from matplotlib.image import imread

    from recordings.screenshot import screenshot

    rrd = tmp_path / "run.rrd"
    run_cli("view", str(lockstep_mcap), "--save", str(rrd), check=True)
    png = screenshot(rrd, tmp_path / "shot.png")
    img = imread(png)[..., :3]
    assert img.shape[0] >= 800 and img.shape[1] >= 1500
    # the plots draw coloured lines on a dark background: many distinct colours, and the
    # six panels are not uniform
    colours = np.unique((img.reshape(-1, 3) * 255).astype(np.uint8), axis=0)
    assert len(colours) > 200
    h, w = img.shape[:2]
    panels = [img[int(h * a):int(h * b), int(w * c):int(w * d)]
              for a, b in ((0.06, 0.26), (0.30, 0.50)) for c, d in ((0.02, 0.48), (0.52, 0.98))]
    assert all(p.std() > 0.02 for p in panels)


@pytest.mark.slow
@pytest.mark.skipif(not _vulkan(), reason="no Vulkan driver (apt-get install "
                    "mesa-vulkan-drivers; .ci/run installs it)")
def test_the_docs_viewer_picture_is_made_by_a_command(tmp_path):
    """``python -m swingloop.figures``: a real-time run of the demo's scenario, converted
    and painted by the headless viewer, as docs/figures/viewer.png is."""
    from matplotlib.image import imread

    from swingloop.figures import main

    assert main(["--out", str(tmp_path)]) == 0
    img = imread(tmp_path / "viewer.png")
    assert img.shape[0] >= 800 and img.shape[1] >= 1500


def test_viewer_shows_each_trust_window_and_warns_on_the_bad_ones():
    from recordings.viewer import PHASE_POINTS, Converter, Thinned
    from swingloop.bus.messages import Timing, TimingWindow, encode, make

    conv = Converter()
    wins = [TimingWindow(index=0, t0=0.0, t1=10.0, steps=10000, overruns=0,
                         worst_late_us=80.0, trustworthy=True),
            TimingWindow(index=1, t0=10.0, t1=20.0, steps=10000, overruns=90,
                         worst_late_us=243000.0, trustworthy=False)]
    msg = make(Timing, seq=0, t=20.0, k0=20000, step=0.001, late_us=[1.0], work_us=[2.0],
               bus_us=[3.0], overruns=90, windows=wins)
    conv.feed("swingloop/r/plant/timing", encode(msg), 0)
    ts, vs = conv.cols["/timing/window_worst_ms"]
    assert ts == [0.0, 10.0, 10.0, 20.0] and vs == [0.08, 0.08, 243.0, 243.0]
    assert [t for _, t, _ in conv.texts] == [10.0] and "243 ms late" in conv.texts[0][2]
    # a phase trajectory longer than the cap keeps its whole span, thinned
    th = Thinned()
    for i in range(5 * PHASE_POINTS):
        th.append((float(i), 0.0))
    assert len(th.points) < PHASE_POINTS and th.points[0][0] == 0.0
    assert th.points[-1][0] >= 5 * PHASE_POINTS - th.stride


def test_the_viewer_has_a_row_for_every_message_a_recording_carries():
    """Every type a run's keys carry (each device's command, each plant model's truth, the
    legacy state) resolves to a row of the viewer's table: drawn, or counted only."""
    from plant_node.model import model_class, registered
    from recordings.legacy import RecordedState
    from recordings.mcapio import SUFFIX_TYPES
    from recordings.viewer import Converter, handler_of
    from swingloop.bus.messages import Command, Event, Phasors, PlantState

    kinds = {*SUFFIX_TYPES.values(), RecordedState,
             *(model_class(n).TRUTH for n in registered())}
    missing = [k.__name__ for k in kinds if not any(c in Converter.ON for c in k.__mro__)]
    assert not missing
    assert handler_of(Event) is None and handler_of(Phasors) is None
    for cls in SUFFIX_TYPES.values():
        if issubclass(cls, Command):
            assert handler_of(cls) is Converter.ON[Command]
    for n in registered():
        assert handler_of(model_class(n).TRUTH) is Converter.ON[PlantState]
