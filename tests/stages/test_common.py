"""What several stages share (``stages/common.py``) against its docstrings, typed in: the cases in sorted or given
order with their rows sorted by time, a gust case's states and ROM forcing from t = 0 (the motion only when
prescribed), the settings dataclass from the params of the same names, plain JSON, and the residual cases of one
gust model (issue 33)."""

from __future__ import annotations

import dataclasses
import json

import numpy as np
import pandas as pd
import pytest
from pydantic import BaseModel

from svgpipe.stages.common import (
    MOTION_SIGNALS,
    case_forcing,
    eval_case,
    iter_cases,
    jsonable,
    residual_cases,
    settings_of,
)


def _frame() -> pd.DataFrame:
    """Three cases, stored out of order and with their times shuffled; case b has two equal times."""
    rows = []
    for cid, t0 in (("c", 2.0), ("a", 0.5), ("b", 1.0)):
        for j, t in enumerate((t0 + 0.2, t0, t0 + 0.1, t0 + 0.3)):
            rows.append({"case_id": cid, "t": t if not (cid == "b" and j == 3) else t0 + 0.2, "j": j})
    frame = pd.DataFrame(rows)
    n = len(frame)
    rng = np.random.default_rng(0)
    for name in ("dCL", "dCM", "u_g", "u_g_dot", *MOTION_SIGNALS):
        frame[name] = rng.normal(size=n)
    return frame


def test_cases_come_in_sorted_id_order_with_their_rows_sorted_by_time_stably():
    frame = _frame()
    got = list(iter_cases(frame))
    assert [cid for cid, _ in got] == ["a", "b", "c"]
    for cid, rows in got:
        assert set(rows["case_id"]) == {cid}
        assert len(rows) == 4
        assert np.all(np.diff(rows["t"].to_numpy()) >= 0)
    b = dict(got)["b"]
    assert b["j"].tolist() == [1, 2, 0, 3]  # t 1.0, 1.1, 1.2 (j 0), 1.2 (j 3): equal times keep their order


def test_cases_come_in_the_order_given_and_only_those():
    frame = _frame()
    got = list(iter_cases(frame, ["c", "a"]))
    assert [cid for cid, _ in got] == ["c", "a"]
    assert got[0][1]["t"].tolist() == [2.0, 2.1, 2.2, 2.3]
    with pytest.raises(KeyError):
        list(iter_cases(frame, ["z"]))


def test_numeric_case_ids_are_strings():
    frame = _frame().assign(case_id=lambda f: f["case_id"].map({"a": 3, "b": 1, "c": 2}))
    assert [cid for cid, _ in iter_cases(frame)] == ["1", "2", "3"]


@pytest.mark.parametrize("mode", ["free", "clamped"])
def test_a_case_s_forcing_starts_at_zero_and_has_no_motion_unless_prescribed(mode):
    _, rows = next(iter_cases(_frame()))
    f = case_forcing(rows, mode=mode)
    np.testing.assert_allclose(f.t, [0.0, 0.1, 0.2, 0.3], atol=1e-12)
    np.testing.assert_array_equal(f.u_g, rows["u_g"].to_numpy())
    np.testing.assert_array_equal(f.u_g_dot, rows["u_g_dot"].to_numpy())
    assert f.motion is None and f.extra_loads is None and f.gust is None


def test_a_prescribed_case_s_forcing_carries_the_six_motion_signals_and_the_extra_loads():
    _, rows = next(iter_cases(_frame()))
    extra = np.ones((4, 2))
    f = case_forcing(rows, mode="prescribed", extra_loads=extra)
    assert MOTION_SIGNALS == ("h", "theta", "h_dot", "theta_dot", "h_ddot", "theta_ddot")
    assert sorted(f.motion) == sorted(MOTION_SIGNALS)
    for k in MOTION_SIGNALS:
        np.testing.assert_array_equal(f.motion[k], rows[k].to_numpy())
    assert f.extra_loads is extra


def test_an_eval_case_holds_the_measured_states_on_the_forcing_s_time():
    cid, rows = list(iter_cases(_frame()))[2]
    case = eval_case(cid, rows, "prescribed")
    assert case.case_id == "c"
    np.testing.assert_allclose(case.t, [0.0, 0.1, 0.2, 0.3], atol=1e-12)
    np.testing.assert_array_equal(case.x, rows[["dCL", "dCM"]].to_numpy())
    assert case.forcing.motion is not None
    lift_only = eval_case(cid, rows, "free", states=("dCL",))
    assert lift_only.x.shape == (4, 1)
    np.testing.assert_array_equal(lift_only.x[:, 0], rows["dCL"].to_numpy())
    assert lift_only.forcing.motion is None


@dataclasses.dataclass(frozen=True)
class _Settings:
    a: int = 1
    b: tuple[str, ...] = ("x",)
    c: float = 2.5


class _Params(BaseModel):
    a: int = 7
    b: list[str] = ["y", "z"]
    other: str = "not a field of _Settings"


def test_the_settings_take_the_params_of_their_names_lists_as_tuples_and_keep_their_other_defaults():
    s = settings_of(_Params(), _Settings)
    assert s == _Settings(a=7, b=("y", "z"), c=2.5)
    assert isinstance(s.b, tuple)


def test_plain_json_from_numpy_and_python_values():
    given = {1: np.float64(1.5), "arr": np.array([[1, 2], [3, 4]]), "flags": (np.bool_(True), False),
             "n": np.int32(3), "bad": [float("nan"), np.inf, -np.inf], "z": np.complex128(1 - 2j),
             "nested": {"x": [np.float32(0.25)]}, "s": "text", "none": None}
    got = jsonable(given)
    assert got == {"1": 1.5, "arr": [[1, 2], [3, 4]], "flags": [True, False], "n": 3, "bad": [None, None, None],
                   "z": [1.0, -2.0], "nested": {"x": [0.25]}, "s": "text", "none": None}
    assert type(got["flags"][0]) is bool and type(got["n"]) is int and type(got["1"]) is float
    assert type(got["arr"][0][0]) is int
    json.dumps(got, allow_nan=False)
    assert jsonable(complex(np.nan, 1.0)) == [None, 1.0]


def test_residual_cases_are_one_gust_model_s_svg_cases_sorted_from_t_zero():
    rows = []
    for model, cid, t0 in (("ref", "s2", 1.0), ("ref", "s1", 3.0), ("other", "s0", 0.0)):
        for t in (t0 + 0.02, t0, t0 + 0.01):
            rows.append({"gust_model": model, "case_id": cid, "t": t, "p": 10 * t, "dCL_res": t, "dCM_res": -t})
    got = residual_cases(pd.DataFrame(rows), "ref")
    assert [c[0] for c in got] == ["s1", "s2"]
    cid, t, p, y = got[0]
    np.testing.assert_allclose(t, [0.0, 0.01, 0.02], atol=1e-12)
    np.testing.assert_allclose(p, [30.0, 30.1, 30.2])
    np.testing.assert_allclose(y, [[3.0, -3.0], [3.01, -3.01], [3.02, -3.02]])
    assert y.flags.f_contiguous
    assert residual_cases(pd.DataFrame(rows), "none") == []
