"""The svgpipe.lpv/1 file with several scheduling signals: a compatible extension (A2.., scheduling.signals)."""

from __future__ import annotations

import json

import numpy as np
import pytest

from svgpipe.errors import InputError
from svgpipe.models.lpv_file import LpvModelFile, Scheduling, lpv_model_from_dict, lpv_model_to_dict
from svgpipe.physics.lpv import LpvModel, MultiLpvModel
from svgpipe.synth.svg_truth import heave_coupled_svg_truth, paper_like_svg_truth

SIGNALS = (("z_K(theta_svg)", "rad"), ("h", "m"))


def _multi_doc() -> dict:
    truth = heave_coupled_svg_truth()
    sch = Scheduling(signals=SIGNALS, input=("z_K(theta_svg)", "rad"))
    return json.loads(json.dumps(lpv_model_to_dict(LpvModelFile(truth.model, scheduling=sch))))


def test_one_signal_file_keeps_todays_layout():
    doc = lpv_model_to_dict(LpvModelFile(paper_like_svg_truth()))
    assert {k for k in doc if k[0] in "ABCD"} == {"A0", "A1", "B0", "B1", "C0", "C1", "D0", "D1"}
    assert set(doc["scheduling"]) == {"definition", "units", "filter"}
    back = lpv_model_from_dict(json.loads(json.dumps(doc)))
    assert isinstance(back.model, LpvModel) and back.scheduling.signals == () and back.scheduling.input is None


def test_several_signals_round_trip_with_their_names():
    doc = _multi_doc()
    assert doc["scheduling"]["signals"] == [{"name": "z_K(theta_svg)", "units": "rad"}, {"name": "h", "units": "m"}]
    assert "A2" in doc and "D2" in doc and "A3" not in doc
    back = lpv_model_from_dict(doc)
    truth = heave_coupled_svg_truth().model
    assert isinstance(back.model, MultiLpvModel) and back.model.n_p == 2
    for key in ("A0", "Ap", "B0", "Bp", "C0", "Cp", "D0", "Dp"):
        np.testing.assert_array_equal(getattr(back.model, key), getattr(truth, key))
    assert back.scheduling.signals == SIGNALS and back.scheduling.input == ("z_K(theta_svg)", "rad")
    assert lpv_model_to_dict(back) == doc  # exact second round trip


@pytest.mark.parametrize(
    ("edit", "key"),
    [
        (lambda d: d["scheduling"].pop("signals"), "scheduling.signals"),  # two signals, none named
        (lambda d: d["scheduling"]["signals"].pop(), "scheduling.signals"),
        (lambda d: d["scheduling"]["signals"].__setitem__(0, {"name": "h"}), "scheduling.signals[0]"),
        (lambda d: d["scheduling"].__setitem__("signals", {"name": "h"}), "scheduling.signals"),
        (lambda d: d["scheduling"].__setitem__("input", "h"), "scheduling.input"),
        (lambda d: d.pop("C2"), "C2"),
        (lambda d: d.__setitem__("E1", [[0.0]]), "E1"),
    ],
)
def test_bad_multi_signal_files_name_the_key(edit, key):
    doc = _multi_doc()
    edit(doc)
    with pytest.raises(InputError) as err:
        lpv_model_from_dict(doc, file="m.json")
    assert err.value.key == key


def test_an_unknown_signal_name_is_refused():
    """A file may only name the scheduling signals the library defines (a reader could not compute another)."""
    doc = _multi_doc()
    doc["scheduling"]["signals"][1]["name"] = "alpha"
    with pytest.raises(InputError, match="unknown scheduling signal 'alpha'") as err:
        lpv_model_from_dict(doc)
    assert err.value.key == "scheduling.signals[1].name"
