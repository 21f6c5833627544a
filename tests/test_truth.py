"""The plant's truth message (``plant/state``) is each plant model's own: declared once by
the model, decoded strictly as that model's from its ``model`` field, written in WIRE.md
from the declarations, and drawn machine by machine by the viewer."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest

from plant_node.model import make_model, model_class, registered, truth_fields
from recordings.legacy import RecordedState, TwoAreaState, read
from recordings.viewer import Converter
from swingloop.bus.messages import TRUTH_TYPES, MessageError, PlantState, decode, encode, make
from swingloop.docs import block, truth_table
from swingloop.scenario import resolve

ROOT = Path(__file__).resolve().parent.parent
# a scenario of each bundled plant model
SCENARIOS = {"smib": "paper_smes", "psse": "ieee39_smes"}


def _state(name: str, steps: int = 0) -> PlantState:
    model = make_model(resolve(SCENARIOS[name]))
    for _ in range(steps):
        model.step()
    return make(model.TRUTH, seq=0, t=model.t, **truth_fields(model, model.output()))


def test_every_plant_model_declares_its_own_truth():
    assert set(SCENARIOS) == set(registered())
    for name in registered():
        cls = model_class(name).TRUTH
        assert TRUTH_TYPES[name] is cls and issubclass(cls, PlantState) and cls.FIELDS
        assert [f for f, _, _ in cls.FIELDS] == list(cls.__struct_fields__[-len(cls.FIELDS):])


@pytest.mark.parametrize("name", sorted(SCENARIOS))
def test_a_truth_decodes_as_its_models_message(name):
    st = _state(name, steps=5)
    back = decode(PlantState, encode(st))
    assert type(back) is model_class(name).TRUTH and back == st


def test_the_machines_angles_are_from_the_inertia_centre():
    """On IEEE 39 (every machine named BUS:ID): the angles weighted by the inertias sum to
    zero, one per machine of the case."""
    st = _state("psse", steps=5)
    model = make_model(resolve("ieee39_smes"))
    assert st.machines == tuple(model.case.mach.name) and len(st.machines) == 10
    M = model.case.mach.M
    assert abs(np.dot(M, st.delta_coi)) / M.sum() < 1e-12
    assert len(st.omega) == 10 and all(abs(w - 1.0) < 1e-6 for w in st.omega)


def test_a_truth_of_another_model_or_none_is_refused_naming_it():
    st = _state("smib")
    body = encode(st)
    with pytest.raises(MessageError, match="'nosuch' is not a plant model"):
        decode(PlantState, body.replace(b'"model":"smib"', b'"model":"nosuch"'))
    with pytest.raises(MessageError, match="PsseState: Object contains unknown field"):
        decode(PlantState, body.replace(b'"model":"smib"', b'"model":"psse"'))
    fields = {f: getattr(st, f) for f in st.__struct_fields__} | {"model": "psse"}
    with pytest.raises(ValueError, match="'psse' is not the model of SmibState"):
        type(st)(**fields)
    with pytest.raises(MessageError, match="recordings.legacy"):
        decode(PlantState, body.replace(b'"model":"smib",', b""))
    with pytest.raises(MessageError) as e:
        decode(PlantState, b"{not json")
    assert e.value.reason == "json"


def test_a_state_of_the_older_shape_reads_as_it_was():
    old = (b'{"v":2,"seq":3,"t":0.1,"wall_ns":1,"delta":0.5,"omega":1.0,"eqp":1.0,'
           b'"edp":0.0,"efd":2.0,"pm":0.6,"pe":0.6,"delta_line":0.4,"fault":false}')
    got = read(PlantState, old)
    assert isinstance(got, RecordedState) and got.delta_line == 0.4


def test_a_retired_models_truth_still_reads():
    """A state of the hand-written two-area plant (``model = "twoarea"``, retired for
    Kundur's files) reads as its own message, which the viewer draws machine by machine."""
    body = (b'{"v":2,"seq":3,"t":0.1,"wall_ns":1,"model":"twoarea","monitored":0.6,'
            b'"line_angle":0.5,"line_rate":0.0,"fault":false,"machines":["G1","G2"],'
            b'"delta_coi":[0.1,-0.1],"omega":[1.0,1.0],"p_tie":4.0}')
    got = read(PlantState, body)
    assert type(got) is TwoAreaState and got.p_tie == 4.0 and got.machines == ("G1", "G2")
    conv = Converter()
    conv.feed("swingloop/r/plant/state", body, 0)
    assert sorted(k for k in conv.cols if k.startswith("/machines/")) == [
        "/machines/G1", "/machines/G2"]
    with pytest.raises(MessageError, match="unknown field"):
        read(PlantState, body.replace(b'"p_tie"', b'"p_ties"'))


def test_the_viewer_draws_every_machine():
    st = _state("psse", steps=5)
    conv = Converter()
    conv.feed("swingloop/r/plant/state", encode(st), 0)
    machines = sorted(k for k in conv.cols if k.startswith("/machines/"))
    assert machines == sorted(f"/machines/{n.replace(':', '_')}" for n in st.machines)
    assert conv.cols["/swing/delta_true"][1] == [pytest.approx(np.degrees(st.monitored))]
    assert conv.cols["/swing/delta_line"][1] == [pytest.approx(np.degrees(st.line_angle))]


def test_wire_doc_lists_every_models_truth():
    assert block((ROOT / "docs" / "WIRE.md").read_text(), "truth") == truth_table()
