"""Closed loop in-process: the paper's targets (issue 3, section 7), each a test."""

from __future__ import annotations

import json

import pytest

from controller_node.runner import Runner
from plant_node.plant import CSV_COLUMNS
from swingloop.bus.scenario import Scenario
from swingloop.engine.inprocess import make_runners, run
from swingloop.studies import find_cct, is_stable, max_transfer, with_controller


@pytest.fixture(scope="module")
def base():
    return Scenario()


def cct(scn: Scenario, controller: str, **changes) -> float:
    r = find_cct(with_controller(scn, controller, **changes), guess=0.35)
    print(f"{controller} {changes}: CCT = {r.cct_s:.4f} s")
    return r.cct_s


def test_smes_cct_meets_paper(base):
    assert cct(base, "smes") >= 0.373


def test_sssc_cct_meets_paper(base):
    assert base.sssc.u_max == 0.22
    assert cct(base, "sssc") >= 0.330


def test_sssc_at_appendix_rating_is_reported_not_hidden(base):
    """At u_max = 0.16 the SSSC falls short of 0.330 s; REPRODUCTION.md says so."""
    c = cct(base, "sssc", sssc__u_max=0.16)
    assert 0.30 < c < 0.330


def test_paper_estimator_loses_smes_gain(base):
    assert cct(base, "smes", control__estimator="paper") < 0.36


@pytest.mark.parametrize("controller, paper_pct", [("smes", 30.4), ("sssc", 16.0)])
def test_transfer_capacity_improvement(base, controller, paper_pct):
    none = max_transfer(base, 0.2)
    ctl = max_transfer(with_controller(base, controller), 0.2)
    pct = 100 * (ctl - none) / none
    print(f"max P0 at CCT 0.2 s: none {none:.4f}, {controller} {ctl:.4f} ({pct:+.1f} %)")
    assert pct >= paper_pct


def test_smes_with_28ms_delay_survives_0373(base):
    s = with_controller(base, "smes", link__delay=0.028, control__lead=0.028)
    assert is_stable(s, 0.373)


def test_delay_counts_and_applies_late(base):
    """A 28 ms delay means the first command reaches the plant 28 steps after it was sent."""
    s = base.replace(control__devices="smes", link__delay=0.028)
    rows = []
    res = run(s, clear=0.2, duration=0.1, runners=[Runner(s, "smes")], on_row=rows.append)
    i_p, i_q = CSV_COLUMNS.index("u_P"), CSV_COLUMNS.index("u_Q")
    first = next(i for i, r in enumerate(rows) if r[i_p] != 0.0 or r[i_q] != 0.0)
    assert first >= 28
    assert res.counters["applied"]["smes"] == len(rows) - 28


def test_seeded_jitter_and_loss_are_deterministic(base):
    s = base.replace(control__devices="sssc", link__delay=0.01, link__jitter=0.005,
                     link__jitter_dist="normal", link__drop=0.2, link__seed=11)

    def go(scn):
        rows = []
        res = run(scn, clear=0.3, duration=1.0, runners=make_runners(scn), on_row=rows.append)
        return rows, res.counters

    a, ca = go(s)
    b, cb = go(s)
    c, _ = go(s.replace(link__seed=12))
    assert a == b and ca == cb
    assert a != c
    assert 140 < ca["downlink"]["sssc"]["dropped"] < 260  # 20 % of 1001
    assert ca["downlink"]["sssc"]["sent"] == 1001


def test_simulate_fills_device_columns(run_cli, tmp_path):
    out = tmp_path / "s.csv"
    run_cli("simulate", "--controller", "smes", "--clear", "0.35", "--duration", "2",
            "--csv", str(out), check=True)
    lines = out.read_text().splitlines()
    cols = lines[0].split(",")
    rows = [line.split(",") for line in lines[1:]]
    u_p = [float(r[cols.index("u_P")]) for r in rows]
    u_q = [float(r[cols.index("u_Q")]) for r in rows]
    assert max(map(abs, u_p)) > 0.05 and max(map(abs, u_q)) > 0.3
    assert all(float(r[cols.index("u_sssc")]) == 0.0 for r in rows)
    assert all(p * p + q * q <= 0.345**2 * (1 + 1e-9) for p, q in zip(u_p, u_q, strict=True))


def test_cct_json_names_the_loop(run_cli):
    r = run_cli("cct", "--controller", "sssc", "--estimator", "paper", "--delay", "0.02",
                "--json", check=True)
    d = json.loads(r.stdout)
    assert (d["controller"], d["estimator"], d["delay_s"]) == ("sssc", "paper", 0.02)
    assert d["cct_s"] > 0.32


def test_bad_loop_flags(run_cli):
    r = run_cli("cct", "--controller", "smes", "--drop", "1.5")
    assert r.returncode == 2 and "link.drop = 1.5 is out of range" in r.stderr
    r = run_cli("cct", "--controller", "statcom")
    assert r.returncode == 2 and "invalid choice: 'statcom'" in r.stderr
