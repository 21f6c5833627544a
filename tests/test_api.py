"""The Python API: the same results as the command line."""

from __future__ import annotations

import importlib.util
import re

import pytest

import swingloop.api as sl
from swingloop.bus.errors import ParameterError
from tests.busutil import ROOT


def test_scenario_overrides_both_ways():
    a = sl.scenario("paper_smes", control__smes="damping", law__damping__K_Q=0.8)
    b = sl.scenario("paper_smes", sets={"control.smes": "damping", "law.damping.K_Q": 0.8})
    assert a == b and a.law_table("damping") == {"K_Q": 0.8}
    with pytest.raises(ParameterError, match=r"law.damping.K_Q = 1000.0 is out of range"):
        sl.scenario("paper_smes", control__smes="damping", law__damping__K_Q=1000.0)
    assert "paper_smes" in sl.available()


def test_simulate_matches_the_cli_csv(run_cli, tmp_path):
    scn = sl.scenario("paper_smes")
    tr = sl.simulate(scn, duration=0.5)
    assert tr.status == "stable" and tr.data.shape == (501, len(tr.columns))
    assert tr["t"][-1] == pytest.approx(0.5) and tr["u_Q"].any()
    with pytest.raises(KeyError, match="no column 'nope'"):
        tr["nope"]
    tr.to_csv(tmp_path / "api.csv")
    run_cli("simulate", "paper_smes", "--duration", "0.5", "--csv", str(tmp_path / "cli.csv"),
            check=True)
    assert (tmp_path / "api.csv").read_text() == (tmp_path / "cli.csv").read_text()


@pytest.mark.skipif(importlib.util.find_spec("pandas") is None, reason="pandas not installed")
def test_to_pandas():
    df = sl.simulate(sl.scenario(), duration=0.1).to_pandas()
    assert df.index.name == "t" and len(df) == 101 and "delta" in df.columns


def test_cct_and_launch(tmp_path):
    assert sl.cct(sl.scenario(), tol=1e-3).cct_s == pytest.approx(0.2934, abs=1e-3)
    r = sl.launch(sl.scenario("paper_smes"), clock="lockstep", duration=0.2, record=False,
                  runs_dir=tmp_path)
    assert r.ok and r.exit_code == 0
    assert r.summaries["plant"]["measurements_published"] == 201


def test_guide_api_example_runs(tmp_path, monkeypatch):
    """The user guide's Python API block, as written (tests/test_docs.py runs it too; this
    checks what it wrote)."""
    page = ROOT / "docs" / "guide" / "python-api.md"
    code = re.search(r"```python\n(.*?)```", page.read_text(), re.S).group(1)
    monkeypatch.chdir(tmp_path)
    exec(compile(code, str(page), "exec"), {})
    assert (tmp_path / "run.csv").read_text().count("\n") == 2002
