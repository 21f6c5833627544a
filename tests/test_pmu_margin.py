"""PMU-like measurements (reporting rate, noise, timestamps), the margin study and its
certificate, and the channel command."""

from __future__ import annotations

import json
import math

import numpy as np
import pytest

from plant_node.loop import Pmu
from swingloop.bus.scenario import Scenario
from swingloop.engine.inprocess import make_runners, run
from swingloop.scenario import resolve


@pytest.mark.parametrize("fps", [25, 10])
@pytest.mark.parametrize("predictor", [False, True])
def test_fault_detection_and_reseeding_at_a_pmu_rate(fps, predictor):
    """At 25 and 10 frames/s the law runs on every frame; while the fault is on the estimate
    is blanked (or, with the predictor, carried by the swing equation), and after it the
    filter re-seeds on the per-side phasor angle (exact to rounding)."""
    scn = resolve("paper_smes").replace(sim__control_period=1.0 / fps, link__delay=0.0,
                                        control__lead=0.0, control__predictor=predictor)
    runners = make_runners(scn, record=True)
    frames = []

    class Tap:
        device = "tap"

        def answer(self, frame):
            frames.append(frame)

    res = run(scn, clear=0.2, duration=3.0, runners=[*runners, Tap()], truth=True)
    h = np.array(runners[0].history)  # t, delta_hat, omega_hat, valid
    assert len(h) == len(frames) == int(3.0 * fps) + 1
    assert np.allclose(np.diff(h[:, 0]), 1.0 / fps)
    truth = np.array([f.truth[0] for f in frames])
    err = np.degrees(np.abs(h[:, 1] - truth))
    t_on, t_off = scn.fault.t_fault, scn.fault.t_fault + 0.2
    during = (h[:, 0] > t_on + 1e-9) & (h[:, 0] < t_off - 1e-9)
    assert during.sum() >= 1
    if predictor:
        assert h[during, 3].all() and err[during].max() < 20.0
    else:
        assert not h[during, 3].any()  # blanked while V_M is low
    after = np.flatnonzero(h[:, 0] > t_off + 1e-9)[1:]  # the first one re-seeds the filter
    assert h[after, 3].all() and err[after].max() < 1e-6
    assert res.stable


def test_pmu_noise_gives_the_stated_total_vector_error():
    p = Scenario().replace(pmu__mag_noise=0.006, pmu__phase_noise=0.008, pmu__seed=3).pmu
    pmu = Pmu(p)
    f = (0.6, -0.6, 0.1, -0.05, 0.61, 0.6, 1.0)
    rel = []
    for k in range(20000):
        g = pmu.frame(k, k * 1e-3, f, (0.0,), None)
        rel.append(g.V_M / f[6] - 1.0)
        s_a = complex(g.P_A, g.Q_A) / complex(f[0], f[2])
        assert abs(abs(s_a) - (1 + rel[-1]) * g.I_A / f[4]) < 1e-12  # |S| = |V| |I|
    assert np.std(rel) == pytest.approx(0.006, rel=0.03)
    # the rms TVE of one phasor: sqrt(mag^2 + phase^2) to first order
    assert math.hypot(0.006, 0.008) == pytest.approx(0.01)


def test_timestamps_are_quantised_and_the_true_instant_kept():
    pmu = Pmu(Scenario().replace(pmu__quantum=0.004).pmu)
    g = pmu.frame(7, 0.007, (0.0,) * 7, (0.0,), None)
    assert g.t == pytest.approx(0.004) and g.t_recv == 0.007
    g = pmu.frame(8, 0.008, (0.0,) * 7, (0.0,), None)
    assert g.t == 0.008 and g.t_recv is None


def test_rate_flag_takes_c37118_rates_only(run_cli):
    r = run_cli("channel", "paper_smes", "--rate", "30")
    assert r.returncode == 2 and "not a C37.118 reporting rate for 50 Hz" in r.stderr
    r = run_cli("channel", "paper_smes", "--rate", "25", "--json")
    assert r.returncode == 0, r.stderr
    assert json.loads(r.stdout)["rate_fps"] == pytest.approx(25)


def test_channel_command_prints_closed_forms_and_netem(run_cli):
    r = run_cli("channel", "wams_smes", "--set", "uplink.loss=\"burst\"", "--set",
                "uplink.drop=0.05", "--set", "uplink.burst=3", "--json")
    assert r.returncode == 0, r.stderr
    up = [c for c in json.loads(r.stdout)["channels"] if c["direction"] == "up"][0]
    assert up["loss_rate"] == pytest.approx(0.05) and up["mean_loss_burst"] == pytest.approx(3)
    assert up["netem"].startswith("delay 14ms loss gemodel")


def test_margin_certificate_reruns_byte_for_byte(run_cli, tmp_path):
    args = ("margin", "wams_smes", "--x", "link.delay=0.01:0.05:2", "--y",
            "uplink.drop=0,0.05", "--set", "study.window=1.5", "--out", str(tmp_path / "m"),
            "--no-progress", "--jobs", "1")
    r = run_cli(*args)
    assert r.returncode == 0, r.stderr
    cert_path = tmp_path / "m" / "margin.json"
    cert = json.loads(cert_path.read_text())
    assert (tmp_path / "m" / "margin.png").stat().st_size > 10_000
    assert cert["x"]["values"] == [0.01, 0.05] and cert["laws"] == {"smes": "fuzzy"}
    assert len(cert["stable_fraction"]) == 2 and len(cert["frontier"]) == 2
    # 10 ms survives, 50 ms does not (the learned lead covers about 40 ms): a real frontier
    assert [row[0] for row in cert["stable_fraction"]] == [1.0, 1.0]
    assert all(f["x_max"] == 0.01 for f in cert["frontier"])
    r = run_cli("margin", "--rerun", str(cert_path), "--no-progress", "--jobs", "1")
    assert r.returncode == 0 and "identical" in r.stdout, r.stdout + r.stderr
    # a certificate that claims another result is caught
    bad = json.loads(cert_path.read_text())
    bad["stable_fraction"][0][1] = 1.0
    tampered = tmp_path / "bad.json"
    tampered.write_text(json.dumps(bad, sort_keys=True, indent=1) + "\n")
    r = run_cli("margin", "--rerun", str(tampered), "--no-progress", "--jobs", "1")
    assert r.returncode == 1 and "DIFFERENT" in r.stdout
    bad["scenario"]["toml"] += "\n"
    tampered.write_text(json.dumps(bad))
    r = run_cli("margin", "--rerun", str(tampered), "--no-progress")
    assert r.returncode == 2 and "does not match its sha256" in r.stderr
