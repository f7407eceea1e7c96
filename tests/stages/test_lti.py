"""Stage ``lti``: OKID/ERA on residuals made by known LTI systems recovers them.

The residuals table is built here: for each of three SVG schedules (``synth.svg_truth.SVG_SCHEDULES``),
p = z_K(theta_SVG) in rad, and y = G p from a known 2-state system simulated by ``scipy.signal.lsim``
(first-order hold, exact for p linear between samples; independent of svgpipe's simulators). The two gust
models get different systems (a lightly damped pair for min_aic, two real poles for overfit), so a mix-up
shows. Noise-free data of an order-2 system in the order range: the poles, the DC gain (1/rad) and the
outputs must be recovered to near round-off (the Markov parameters of an exact ARX fit are exact); the
tolerances below leave six orders of magnitude for the ERA/logm round-off.
"""

from __future__ import annotations

from typing import Any

import numpy as np
import pandas as pd
import pytest
from scipy.signal import lsim
from stage_inputs import nrmse

from svgpipe.physics.indicial import kuessner_filter
from svgpipe.physics.reference import Reference
from svgpipe.pipeline.store import encode
from svgpipe.pipeline.testing import FakeContext
from svgpipe.stages.lti import LtiParams, lti
from svgpipe.synth.svg_truth import SVG_SCHEDULES, svg_angle

# the whole module on one worker (make test uses --dist loadgroup), so that its session fixtures are built once
pytestmark = pytest.mark.xdist_group("stages-lti")

REF = Reference()
DT = 5e-3
TAU = np.arange(0.0, 1.0 + DT / 2, DT)
T0 = 2.0  # the residual table keeps the measured time axis; each case starts at rest at its first sample
CASES = ("fast_step", "mid_45", "slow_ramp")
WN, ZETA = 25.0, 0.3
SYSTEMS: dict[str, tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray]] = {
    # poles -7.5 +- 23.85j (1/s), DC gain [-0.28, 0.04] per rad
    "min_aic": (np.array([[0.0, 1.0], [-WN**2, -2 * ZETA * WN]]), np.array([[0.0], [WN**2]]),
                np.array([[-0.3, 0.0], [0.05, 0.002]]), np.array([[0.02], [-0.01]])),
    # poles -12, -50 (1/s), DC gain [-0.15, 0.02] per rad
    "overfit": (np.diag([-12.0, -50.0]), np.array([[12.0], [50.0]]), np.array([[-0.25, 0.1], [0.04, -0.02]]),
                np.zeros((2, 1))),
}
PARAMS = LtiParams(order="aic", max_order=3, n_markov=60, decimate=1, static_nl_states=1)


def _dc_gain(A: np.ndarray, B: np.ndarray, C: np.ndarray, D: np.ndarray) -> np.ndarray:
    return (D - C @ np.linalg.solve(A, B)).ravel()


def _truth(name: str, cid: str) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """(theta_SVG rad, p rad, y (n_t, 2)) of a schedule through the system of gust model ``name``."""
    theta = svg_angle(TAU, SVG_SCHEDULES[cid])
    p, _ = kuessner_filter(TAU, theta, REF)
    _, y, _ = lsim(SYSTEMS[name], p, TAU, interp=True)
    return theta, p, y


def _residuals() -> pd.DataFrame:
    frames = []
    for name in SYSTEMS:
        for cid in CASES:
            theta, p, y = _truth(name, cid)
            frames.append(pd.DataFrame({"case_id": cid, "gust_model": name, "t": T0 + TAU, "dCL_res": y[:, 0],
                                        "dCM_res": y[:, 1], "theta_svg": theta, "p": p}))
    return pd.concat(frames, ignore_index=True)


@pytest.fixture(scope="session")
def run() -> tuple[dict[str, Any], FakeContext]:
    ctx = FakeContext()
    out = lti({"residuals": _residuals()}, PARAMS, ctx)
    for name, value in out.items():
        assert len(encode(name, value)) > 0
    return out, ctx


@pytest.mark.parametrize("name", list(SYSTEMS))
def test_poles_and_dc_gain_of_the_known_system(run: tuple[dict[str, Any], FakeContext], name: str) -> None:
    """lti.json: order 2 chosen by AIC among 1..3, poles equal to the truth's (1e-6 relative), and the DC gain
    -C A^-1 B + D equal to the truth's in 1/rad (1e-6): the input is p in rad, the output +y."""
    fit = run[0]["lti.json"][name]
    assert fit["order"] == 2
    poles = np.sort_complex(np.array([complex(re, im) for re, im in fit["poles"]]))
    truth = np.sort_complex(np.linalg.eigvals(SYSTEMS[name][0]))
    np.testing.assert_allclose(poles, truth, rtol=1e-6)
    A, B, C, D = (np.array(fit[k], dtype=float) for k in ("A", "B", "C", "D"))
    np.testing.assert_allclose(np.sort_complex(np.linalg.eigvals(A)), truth, rtol=1e-6)
    np.testing.assert_allclose(_dc_gain(A, B, C, D), _dc_gain(*SYSTEMS[name]), rtol=1e-6)


@pytest.mark.parametrize("name", list(SYSTEMS))
def test_per_case_errors_and_predictions_reproduce_plus_y(run: tuple[dict[str, Any], FakeContext],
                                                           name: str) -> None:
    """Per case: NRMSE < 1e-6, amplitude ratio 1 and no lag in lti.json; predictions.parquet holds the measured
    residual and the LTI model's response, which equals +y (not -y, not the other output) to 1e-6."""
    out, ctx = run
    fit = out["lti.json"][name]
    assert sorted(fit["cases"]) == sorted(CASES)
    pred = out["predictions.parquet"]
    worst = 0.0
    for cid in CASES:
        e = fit["cases"][cid]
        assert e["nrmse_dCL"] < 1e-6 and e["nrmse_dCM"] < 1e-6
        assert e["amplitude_ratio_dCL"] == pytest.approx(1.0, abs=1e-6)
        assert e["amplitude_ratio_dCM"] == pytest.approx(1.0, abs=1e-6)
        assert abs(e["phase_lag_s_dCL"]) < 1e-3 * DT and abs(e["phase_lag_s_dCM"]) < 1e-3 * DT
        worst = max(worst, e["nrmse_dCL"], e["nrmse_dCM"])
        _, _, y = _truth(name, cid)
        rows = pred[(pred["case_id"] == cid) & (pred["gust_model"] == name)]
        measured, model = rows[rows["source"] == "measured"], rows[rows["source"] == "lti"]
        np.testing.assert_allclose(measured[["dCL", "dCM"]].to_numpy(), y, rtol=0, atol=1e-15)
        # each case on its own time axis from 0 (stages.common.residual_cases: "t from 0")
        np.testing.assert_allclose(model["t"], TAU, rtol=0, atol=1e-12)
        np.testing.assert_allclose(measured["t"], TAU, rtol=0, atol=1e-12)
        for i, col in enumerate(("dCL", "dCM")):
            assert nrmse(y[:, i], model[col].to_numpy()) < 1e-6
    assert ctx.notes[f"{name}_lti_worst_nrmse"] == pytest.approx(worst, rel=1e-12)


def test_static_nonlinearity_checks_use_the_configured_linear_part(run: tuple[dict[str, Any], FakeContext]) -> None:
    """The Hammerstein/Wiener table has the four documented fits, LTI first (its improvement 0), and the
    linear part has ``static_nl_states`` = 1 state: n_params = n + n_y (n + 1) = 5 for the LTI fit."""
    for name in SYSTEMS:
        table = run[0]["lti.json"][name]["static_nl"]
        assert [r["model"] for r in table] == ["LTI", "Hammerstein-poly3", "Hammerstein-trig3", "Wiener-poly3"]
        assert table[0]["improvement_vs_lti"] == 0.0 and table[0]["n_params"] == 5
        assert all(np.isfinite(r["mean_nrmse"]) for r in table)


class _PoolContext(FakeContext):
    """A FakeContext whose map goes through a processes:2 pool (the run's executor)."""

    def __init__(self, executor: Any) -> None:
        super().__init__()
        self.executor = executor
        self.mapped: list[int] = []

    def map(self, func, items, label=""):  # noqa: ANN001, ANN201 - the StageContext signature
        self.mapped.append(len(items))
        return list(self.executor.imap(func, list(items)))


@pytest.mark.slow
def test_gust_models_in_worker_processes_give_the_same_outputs(run: tuple[dict[str, Any], FakeContext]) -> None:
    """The two gust models are one work item each (issue 32): through a processes:2 pool the stage writes
    byte-identical lti.json and predictions.parquet and the same warnings and notes as the serial run."""
    from svgpipe.pipeline.executors import make_executor

    executor = make_executor("processes:2")
    try:
        ctx = _PoolContext(executor)
        out = lti({"residuals": _residuals()}, PARAMS, ctx)
    finally:
        executor.close()
    assert ctx.mapped == [2]
    for name in ("lti.json", "predictions.parquet"):
        assert encode(name, out[name]) == encode(name, run[0][name])
    assert ctx.warnings == run[1].warnings and ctx.notes == run[1].notes


# --- the stage's definitions, typed in (issue 33: its mutmut survivors) ------------------------------------------


def test_the_section_s_defaults_and_its_limits_at_and_past_their_bounds() -> None:
    from pydantic import ValidationError

    p = LtiParams()
    assert (p.order, p.max_order, p.n_markov, p.decimate, p.static_nl_states) == ("aic", 4, 200, 5, 2)
    assert LtiParams(order="sv").order == "sv" and LtiParams(order="aic") == p and LtiParams(order=3).order == 3
    for good in ({"max_order": 1}, {"max_order": 10}, {"n_markov": 10}, {"decimate": 1}, {"static_nl_states": 1},
                 {"static_nl_states": 6}):
        assert getattr(LtiParams(**good), *good) == next(iter(good.values()))
    for bad in ({"max_order": 0}, {"max_order": 11}, {"n_markov": 9}, {"decimate": 0}, {"static_nl_states": 0},
                {"static_nl_states": 7}, {"order": "bic"}):
        with pytest.raises(ValidationError):
            LtiParams(**bad)


def test_the_stage_as_registered() -> None:
    from svgpipe.pipeline.registry import REGISTRY
    from svgpipe.stages import lti as module

    st = REGISTRY["lti"]
    assert st.implementation is module.lti and st.params_model is LtiParams
    assert (st.inputs, st.outputs) == ({"residuals": "residuals/residuals.parquet"},
                                       ("lti.json", "predictions.parquet"))




def test_the_entries_per_case_metrics_attempts_and_notes_are_the_diagnosis_s(monkeypatch) -> None:
    """Each case's NRMSE, amplitude ratio and phase lag of dC_L (index 0) and dC_M (index 1) as the diagnosis
    found them, its attempts in the entry and in the notes; one work item per gust model, labelled."""
    from svgpipe.stages import lti as module

    real, found = module.diagnose_lti, []

    def recorded(*a, **k):  # type: ignore[no-untyped-def]
        found.append(real(*a, **k))
        return found[-1]

    monkeypatch.setattr(module, "diagnose_lti", recorded)
    ctx = FakeContext()
    out = lti({"residuals": _residuals()}, PARAMS, ctx)["lti.json"]
    assert ctx.mapped == ["gust models"]
    for j, name in enumerate(("min_aic", "overfit")):
        diag = found[j]
        assert out[name]["attempts"] == ctx.notes[f"{name}_lti_attempts"] == module.jsonable(list(diag.attempts))
        for cid, mism in zip(CASES, diag.fit.mismatch, strict=True):
            row = out[name]["cases"][cid]
            for i, load in enumerate(("dCL", "dCM")):
                assert (row[f"nrmse_{load}"], row[f"amplitude_ratio_{load}"], row[f"phase_lag_s_{load}"]) == (
                    mism.nrmse[i], mism.amplitude_ratio[i], mism.lag_s[i]), (name, cid, load)
        assert ctx.notes[f"{name}_lti_worst_nrmse"] == max(max(c["nrmse_dCL"], c["nrmse_dCM"])
                                                           for c in out[name]["cases"].values())


def test_no_model_and_failed_checks_are_warned_word_for_word_and_the_run_goes_on(monkeypatch) -> None:
    import dataclasses

    from svgpipe.stages import lti as module

    real = module.diagnose_lti

    def no_model(*a, **k):  # type: ignore[no-untyped-def]
        return dataclasses.replace(real(*a, **k), fit=None)

    def boom(*a, **k):  # type: ignore[no-untyped-def]
        raise ValueError("boom")

    monkeypatch.setattr(module, "diagnose_lti", no_model)
    monkeypatch.setattr(module, "static_nonlinearity_checks", boom)
    ctx = FakeContext()
    out = lti({"residuals": _residuals()}, PARAMS, ctx)
    n = {name: len(out["lti.json"][name]["attempts"]) for name in ("min_aic", "overfit")}
    assert ctx.warnings == [w for name in ("min_aic", "overfit") for w in (
        f"LTI diagnosis of the '{name}' residuals: no order gave a stable real continuous model ({n[name]} "
        "realisations tried, see the manifest notes); the diagnosis is empty and the run goes on",
        f"Hammerstein/Wiener checks of the '{name}' residuals failed (boom); left out")]
    assert all("static_nl" not in out["lti.json"][name] and "order" not in out["lti.json"][name]
               for name in ("min_aic", "overfit"))
    assert len(out["predictions.parquet"]) == 0
