"""Stage ``lpv`` in the paper's fixed form (``scheduling: paper``): the Eq. 18 fit on residuals of the paper-like
LPV truth, validated on a held-out case. The default (``scheduling: auto``) is tested in ``test_lpv_auto.py``.

Data (built here, small: three SVG schedules, 5 ms steps, 1.2 s): the residual loads of the min-AIC gust
model are the 2-state paper-like truth (``synth.svg_truth.paper_like_svg_truth``, p = u = z_K(theta_SVG) in
rad, right-half-plane dC_L zero above p0 = 20 deg), those of the overfit model a truth with other gains. The
measured total loads are the coupled ROM (free wing, Eq. 1 + the paper's Eq. 14 + the truth's residual
loads), which is what the stage's validation re-simulates with the fitted model in place of the truth. The
LTI models in ``lti.json`` are given (the truths frozen at p = 0 and p = 0.8 rad), so the ``rom_lti_era``
errors can be computed here independently: ``scipy.signal.lsim`` of that LTI model through the same ROM.

The truth is in the model class and the data noise-free, so the held-out error is limited only by the
optimizer's budget (``max_nfev``) and the fit's decimation; the LTI models cannot follow the p-dependent
dynamics and miss by several percent.
"""

from __future__ import annotations

from typing import Any

import numpy as np
import pandas as pd
import pytest
from scipy.signal import lsim
from stage_inputs import EQ14, EQ16, SEARS_SPARKS_TERMS, U_INF, B, cases_table, coefficient_rows, nrmse, ramp_wing_loads

from svgpipe.errors import InputError
from svgpipe.ident.lpv.fit import fit_lpv
from svgpipe.models.gust_file import GustModelFile, gust_model_to_dict
from svgpipe.models.lpv_file import lpv_model_from_dict, lpv_model_to_dict
from svgpipe.physics.indicial import kuessner_filter
from svgpipe.physics.lpv import simulate_lpv
from svgpipe.physics.reference import Reference
from svgpipe.physics.rom import coupled_rom
from svgpipe.physics.rom_types import CaseForcing, GustModel
from svgpipe.physics.structure import paper_structure
from svgpipe.pipeline.store import encode
from svgpipe.pipeline.testing import FakeContext
from svgpipe.stages.lpv import LpvParams, lpv
from svgpipe.synth.svg_truth import SVG_SCHEDULES, paper_like_svg_truth, svg_angle, synthetic_svg_case

# the whole module on one worker (make test uses --dist loadgroup), so that its session fixtures are built once
pytestmark = pytest.mark.xdist_group("stages-lpv")

REF = Reference()
TERMS = ("theta_dot", "h_ddot_b", "theta_ddot", "zW_dot_theta", "zW_dot_hdot_b", "zW_dot_theta_dot",
         "ug_dot_uinf", "zK_dot_ug_uinf")
GUST = {"min_aic": EQ14, "overfit": EQ16}
DT = 5e-3
TAU = np.arange(0.0, 1.2 + DT / 2, DT)
T0 = 4.0
TRAIN, HELD_OUT = ("fast_step", "slow_ramp"), "mid_45"
P0 = np.deg2rad(20.0)  # the truth's dC_L zero crosses into the right half-plane there
TRUTHS = {"min_aic": paper_like_svg_truth(), "overfit": paper_like_svg_truth(lift_gain=0.2, moment_gain=-0.04)}
LTI_AT = {"min_aic": 0.0, "overfit": 0.8}  # the given LTI models: the truths frozen at this p (rad)
PARAMS = {"scheduling": "paper", "states": 2, "holdout": [HELD_OUT], "decimate": 2, "max_nfev": 40,
          "n_p_grid": 9}
GLOBALS = {"reference": {"chord": 2 * B, "u_inf": U_INF}, "structure": {"mode": "free"}}


def _gust_file(name: str) -> dict[str, Any]:
    return gust_model_to_dict(GustModelFile(GustModel(TERMS, coefficient_rows(GUST[name], TERMS))))


def _lti(name: str) -> tuple[np.ndarray, ...]:
    m, p = TRUTHS[name], LTI_AT[name]
    return m.A0 + p * m.A1, m.B0 + p * m.B1, m.C0 + p * m.C1, m.D0 + p * m.D1


def _free_rom(name: str, extra: np.ndarray) -> np.ndarray:
    """Total [dC_L, dC_M] of the free wing with gust model ``name`` and the extra (SVG) loads, no gust."""
    forcing = CaseForcing(TAU, np.zeros_like(TAU), np.zeros_like(TAU), extra_loads=extra)
    sim = coupled_rom(TERMS, coefficient_rows(GUST[name], TERMS)[None], [forcing], structure=paper_structure(),
                      ref=REF, mode="free")
    return np.column_stack([sim.dCL[0, 0], sim.dCM[0, 0]])


def _case(cid: str, name: str) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """(theta_SVG, p, residual y) of schedule ``cid`` through the truth of gust model ``name``."""
    theta = svg_angle(TAU, SVG_SCHEDULES[cid])
    _, p, _, y = synthetic_svg_case(TRUTHS[name], TAU, theta)
    return theta, p, y


def _inputs() -> dict[str, Any]:
    res, der = [], []
    for cid in (*TRAIN, HELD_OUT):
        for name in GUST:
            theta, p, y = _case(cid, name)
            res.append(pd.DataFrame({"case_id": cid, "gust_model": name, "t": T0 + TAU, "dCL_res": y[:, 0],
                                     "dCM_res": y[:, 1], "theta_svg": theta, "p": p}))
        total = _free_rom("min_aic", _case(cid, "min_aic")[2])
        der.append(pd.DataFrame({"case_id": cid, "t": T0 + TAU, "dCL": total[:, 0], "dCM": total[:, 1],
                                 "u_g": 0.0, "u_g_dot": 0.0, "theta_svg": theta}))
    lti_json = {name: dict(zip("ABCD", (m.tolist() for m in _lti(name)), strict=True)) for name in GUST}
    return {"residuals": pd.concat(res, ignore_index=True), "derivatives": pd.concat(der, ignore_index=True),
            "lti": lti_json, "min_aic": _gust_file("min_aic"), "overfit": _gust_file("overfit"),
            "cases": cases_table([{"case_id": c, "kind": "svg"} for c in (*TRAIN, HELD_OUT)])}


def _run(inputs: dict[str, Any], globals_: dict[str, Any] | None = None, **params: Any
         ) -> tuple[dict[str, Any], FakeContext]:
    ctx = FakeContext(globals_ or GLOBALS)
    stage_inputs = {k: v for k, v in inputs.items() if k != "cases"}
    out = lpv(stage_inputs, LpvParams(**params), ctx)
    for name, value in out.items():
        assert len(encode(name, value)) > 0
    return out, ctx


@pytest.fixture(scope="session")
def data() -> dict[str, Any]:
    return _inputs()


@pytest.fixture(scope="session")
def run(data: dict[str, Any]) -> tuple[dict[str, Any], FakeContext]:
    return _run(data, **PARAMS)


def test_held_out_validation_error_is_small(run: tuple[dict[str, Any], FakeContext]) -> None:
    """lpv.json (min-AIC gust model, whose total loads the data were made with): the coupled ROM with the
    fitted LPV model reproduces the measured total loads of the held-out case to < 1 % NRMSE (and of the
    training cases), while the two LTI models (the ERA one given, the output-error one fitted) miss by more
    than five times that; every error is finite."""
    metrics = run[0]["lpv.json"]["min_aic"]
    assert metrics["n_states"] == 2
    val = metrics["validation"]
    assert sorted(val) == sorted((*TRAIN, HELD_OUT))
    assert val[HELD_OUT]["held_out"] is True and not any(val[c]["held_out"] for c in TRAIN)
    for cid, e in val.items():
        for out in ("dCL", "dCM"):
            assert e[f"rom_lpv_{out}"] < 1e-2, (cid, e)
            assert np.isfinite(e[f"rom_lti_era_{out}"]) and np.isfinite(e[f"rom_lti_{out}"])
            assert e[f"rom_lti_era_{out}"] > 5 * e[f"rom_lpv_{out}"], (cid, e)
            assert e[f"rom_lti_{out}"] > 5 * e[f"rom_lpv_{out}"], (cid, e)
    assert np.array(metrics["train_nrmse"]).shape == (len(TRAIN), 2)  # fitted on the training cases only
    assert metrics["frozen_stable"] is True


def test_rom_lti_era_errors_are_those_of_the_given_lti_models(run: tuple[dict[str, Any], FakeContext],
                                                               data: dict[str, Any]) -> None:
    """``rom_lti_era`` of each gust model and case is the NRMSE of the coupled ROM driven by the LTI model of
    ``lti.json`` for THAT gust model (computed here with scipy's lsim of it, p = z_K(theta_SVG) in rad, through
    the free-wing ROM with that gust model) against the measured total loads: to 1e-6 relative (lsim's exact
    first-order hold against the stage's 4th-order LPV scheme at 5 ms steps)."""
    der = data["derivatives"]
    for name in GUST:
        val = run[0]["lpv.json"][name]["validation"]
        for cid in (*TRAIN, HELD_OUT):
            _, p, _ = _case(cid, name)
            _, y_lti, _ = lsim(_lti(name), p, TAU, interp=True)
            sim = _free_rom(name, y_lti)
            total = der[der["case_id"] == cid][["dCL", "dCM"]].to_numpy()
            for i, out in enumerate(("dCL", "dCM")):
                assert val[cid][f"rom_lti_era_{out}"] == pytest.approx(nrmse(total[:, i], sim[:, i]), rel=1e-6)


def test_each_gust_model_is_validated_with_its_own_gust_model(run: tuple[dict[str, Any], FakeContext],
                                                              data: dict[str, Any]) -> None:
    """The overfit model's residuals come from another truth and its validation runs the ROM with Eq. 16, while
    the measured totals were made with Eq. 14 and the first truth. So its rom_lpv errors must be those of the
    ROM with Eq. 16 and ITS truth (computed here), within 0.01 (the LPV fit error is ~1e-3 of the residual);
    validating with Eq. 14, or with the min-AIC model's residual model, would be off by more than 0.05."""
    der = data["derivatives"]
    val = run[0]["lpv.json"]["overfit"]["validation"]
    for cid in (*TRAIN, HELD_OUT):
        y_own, y_other = _case(cid, "overfit")[2], _case(cid, "min_aic")[2]
        sims = {"expected": _free_rom("overfit", y_own), "with Eq. 14": _free_rom("min_aic", y_own),
                "with the other residual": _free_rom("overfit", y_other)}
        total = der[der["case_id"] == cid][["dCL", "dCM"]].to_numpy()
        for i, out in enumerate(("dCL", "dCM")):
            errors = {k: nrmse(total[:, i], v[:, i]) for k, v in sims.items()}
            assert val[cid][f"rom_lpv_{out}"] == pytest.approx(errors["expected"], abs=0.01)
            assert abs(errors["with Eq. 14"] - errors["expected"]) > 0.05
            assert abs(errors["with the other residual"] - errors["expected"]) > 0.05


def test_model_files_round_trip_and_reproduce_the_held_out_case(run: tuple[dict[str, Any], FakeContext]) -> None:
    """models/svg_lpv_*.json read back through models.lpv_file (the strict reader) and write out identically;
    they name their gust model, record what they were trained on, and carry the run's reference and the
    Sears-Sparks scheduling filter (typed in). Recomputing p from theta_SVG with the file's own filter and
    reference and simulating the file's model reproduces the held-out residual to < 1 % NRMSE."""
    out = run[0]
    for name in GUST:
        doc = out[f"models:svg_lpv_{name}.json"]
        loaded = lpv_model_from_dict(doc)
        assert lpv_model_to_dict(loaded) == doc
        assert loaded.n_states == 2 and loaded.gust_model == f"gust_{name}.json"
        assert loaded.provenance["trained_on"] == list(TRAIN) and loaded.provenance["held_out"] == [HELD_OUT]
        fn = loaded.scheduling.filter
        assert [(a, r) for a, r in zip(fn.amplitudes, fn.rates, strict=True)] == list(SEARS_SPARKS_TERMS)
        assert (loaded.reference.chord, loaded.reference.u_inf) == (2 * B, U_INF)
        assert loaded.scheduling.units == "rad"
        theta, _, y = _case(HELD_OUT, name)
        p, _ = kuessner_filter(TAU, theta, loaded.reference, fn=fn)
        yhat, _ = simulate_lpv(loaded.model, TAU, p, p)
        for i in range(2):
            assert nrmse(y[:, i], yhat[:, i]) < 1e-2
        assert loaded.metrics["validation"][HELD_OUT]["held_out"] is True


def test_frozen_analysis_is_that_of_the_exported_model(run: tuple[dict[str, Any], FakeContext],
                                                        data: dict[str, Any]) -> None:
    """frozen.parquet: ``n_p_grid`` values of p over the observed range, at each the eigenvalues of the
    exported model's A0 + p A1 (1e-9); the first p with a right-half-plane dC_L zero is reported, and lies
    within one grid step above the truth's p0 = 20 deg."""
    out = run[0]
    fz = out["frozen.parquet"]
    res = data["residuals"]
    for name in GUST:
        model = lpv_model_from_dict(out[f"models:svg_lpv_{name}.json"]).model
        rows = fz[fz["gust_model"] == name]
        p_obs = res.loc[res["gust_model"] == name, "p"]
        grid = np.linspace(p_obs.min(), p_obs.max(), PARAMS["n_p_grid"])
        np.testing.assert_allclose(np.sort(rows["p"].unique()), grid, rtol=1e-12, atol=1e-15)
        for p in grid:
            poles = rows[(rows["kind"] == "pole") & np.isclose(rows["p"], p, rtol=1e-12, atol=1e-15)]
            got = np.sort_complex((poles["re"] + 1j * poles["im"]).to_numpy())
            np.testing.assert_allclose(got, np.sort_complex(np.linalg.eigvals(model.A0 + p * model.A1)), rtol=1e-9)
        zeros = rows[(rows["kind"] == "zero_dCL") & (rows["re"] > 0)]
        first = out["lpv.json"][name]["rhp_zero_dCL_from_p"]
        assert first == pytest.approx(zeros["p"].min(), rel=1e-12)
        step = grid[1] - grid[0]
        assert P0 < first <= P0 + step


def test_sweep_table_lists_the_fitted_sizes(run: tuple[dict[str, Any], FakeContext]) -> None:
    """sweep.parquet: with an integer state count one row per gust model (the fitted size), with the AIC of the
    exported model."""
    sweep = run[0]["sweep.parquet"]
    assert sweep[["gust_model", "n_states"]].values.tolist() == [["min_aic", 2], ["overfit", 2]]
    for name in GUST:
        row = sweep[sweep["gust_model"] == name].iloc[0]
        assert row["aic"] == pytest.approx(run[0]["lpv.json"][name]["aic"], rel=1e-12)
        assert row["delta_aic"] == 0.0


def test_paper_form_is_fit_lpv_on_the_decimated_cases(run: tuple[dict[str, Any], FakeContext]) -> None:
    """``scheduling: paper, states: 2`` is today's fit: the exported matrices are ``fit_lpv`` with 2 states on the
    training cases (t from 0, every ``decimate``-th sample, p = u = z_K(theta_SVG) computed here from the angle)
    with the stage's budget, to round-off; the file names no scheduling signals (the paper's layout)."""
    out = run[0]
    for name in GUST:
        data = []
        for cid in TRAIN:
            theta, p, y = _case(cid, name)
            k = PARAMS["decimate"]
            data.append((TAU[::k], p[::k], p[::k], y[::k]))
        expected = fit_lpv(data, 2, max_nfev=PARAMS["max_nfev"]).model
        doc = out[f"models:svg_lpv_{name}.json"]
        got = lpv_model_from_dict(doc)
        for key in ("A0", "A1", "B0", "B1", "C0", "C1", "D0", "D1"):
            np.testing.assert_allclose(getattr(got.model, key), getattr(expected, key), rtol=1e-9, atol=1e-12)
        assert "signals" not in doc["scheduling"] and doc["scheduling"]["definition"] == "kuessner(theta_svg)"
        assert doc["metrics"]["scheduling"]["mode"] == "paper" and "output_offset" not in doc["metrics"]
    assert out["selection.parquet"].empty  # no search in the paper's fixed form


def test_paper_form_with_states_auto_chooses_by_the_criterion(data: dict[str, Any]) -> None:
    """``scheduling: paper, states: auto``: p = u = z_K(theta_SVG) with every block, the state count from the
    sweep by ``criterion``; sweep.parquet has the best row of each state count searched, and the exported size is
    the one with the lowest criterion there (whatever that is: cheap settings, the choice is checked)."""
    out, _ = _run(data, scheduling="paper", states="auto", sweep=[1, 2], criterion="aic-eff", holdout=[HELD_OUT],
                  decimate=6, max_nfev=40, n_p_grid=3)
    sweep = out["sweep.parquet"]
    for name in GUST:
        doc = out[f"models:svg_lpv_{name}.json"]
        assert doc["metrics"]["scheduling"]["signals"] == ["z_K(theta_svg)"]
        assert doc["metrics"]["scheduling"]["blocks"] == {"z_K(theta_svg)": "ABCD"}
    rows = sweep[sweep["gust_model"] == "min_aic"]
    assert sorted(rows["n_states"]) == [1, 2] and set(rows["support"]) == {"z_K(theta_svg):ABCD"}
    best = int(rows.loc[rows["aic-eff"].idxmin(), "n_states"])
    assert out["lpv.json"]["min_aic"]["n_states"] == best == out["lpv.json"]["overfit"]["n_states"]
    sel = out["selection.parquet"]
    assert set(sel["threshold"].round(12)) == {round(v, 12) for v in np.logspace(-3.5, -1, 6)}


def test_holdout_errors(data: dict[str, Any]) -> None:
    """An unknown holdout case, or every case held out, is an InputError naming lpv.holdout."""
    with pytest.raises(InputError, match="holdout case 'nope' is not an SVG case"):
        _run(data, holdout=["nope"])
    with pytest.raises(InputError, match="every SVG case is held out"):
        _run(data, holdout=[*TRAIN, HELD_OUT])


def _prescribed_inputs(data: dict[str, Any]) -> dict[str, Any]:
    """The same cases with a prescribed (measured) wing motion: h' = 1.5 tau m/s, theta = 0.2 tau rad, no gust;
    in prescribed mode the total loads are Eq. 14's closed-form loads for that motion plus the residual."""
    inputs = dict(data)
    der = []
    wing = ramp_wing_loads(EQ14, TAU, r_theta=0.2, r_h=1.5, r_g=0.0)
    for cid in (*TRAIN, HELD_OUT):
        theta, _, y = _case(cid, "min_aic")
        total = wing + y
        der.append(pd.DataFrame({"case_id": cid, "t": T0 + TAU, "dCL": total[:, 0], "dCM": total[:, 1],
                                 "h": 0.75 * TAU**2, "h_dot": 1.5 * TAU, "h_ddot": 1.5, "theta": 0.2 * TAU,
                                 "theta_dot": 0.2, "theta_ddot": 0.0, "u_g": 0.0, "u_g_dot": 0.0,
                                 "theta_svg": theta}))
    inputs["derivatives"] = pd.concat(der, ignore_index=True)
    return inputs


def test_prescribed_structure_mode_validates_with_the_measured_motion(data: dict[str, Any]) -> None:
    """structure mode "prescribed": the validation must feed the measured motion to the gust model, so the
    ``rom_lti_era`` error is that of (Eq. 14's loads for the motion + the given LTI model's output) against
    the measured totals (written out here: closed-form wing loads + scipy lsim)."""
    inputs = _prescribed_inputs(data)
    out, _ = _run(inputs, {**GLOBALS, "structure": {"mode": "prescribed"}}, scheduling="paper", states=2,
                  holdout=[HELD_OUT], decimate=8, max_nfev=10, n_p_grid=3)
    wing = ramp_wing_loads(EQ14, TAU, r_theta=0.2, r_h=1.5, r_g=0.0)
    der = inputs["derivatives"]
    for cid in (*TRAIN, HELD_OUT):
        _, p, _ = _case(cid, "min_aic")
        _, y_lti, _ = lsim(_lti("min_aic"), p, TAU, interp=True)
        total = der[der["case_id"] == cid][["dCL", "dCM"]].to_numpy()
        for i, o in enumerate(("dCL", "dCM")):
            expected = nrmse(total[:, i], wing[:, i] + y_lti[:, i])
            assert out["lpv.json"]["min_aic"]["validation"][cid][f"rom_lti_era_{o}"] == pytest.approx(expected,
                                                                                                     rel=1e-6)


def test_the_records_are_recomputed_from_the_written_time_histories(run: tuple[dict[str, Any], FakeContext]) -> None:
    """What lpv.json, the tables and the model files say, recomputed here from what the stage wrote: each case's
    validation errors from predictions.parquet (the NRMSE written out in stage_inputs), the first right-half-plane
    dC_L zero from frozen.parquet, the metrics' keys and scheduling of the paper's form, the predictions' sources,
    times and flags, the provenance and the notes (issue 33: reported metrics recomputed from the written histories)."""
    out, ctx = run
    pred = out["predictions.parquet"]
    for name in GUST:
        summary = out["lpv.json"][name]
        assert sorted(summary) == ["aic", "frozen_stable", "n_function_evals", "n_states", "p_range",
                                   "rhp_zero_dCL_from_p", "scheduling", "train_nrmse", "validation"]
        assert summary["scheduling"] == {"mode": "paper", "signals": ["z_K(theta_svg)"], "input": "z_K(theta_svg)",
                                         "blocks": {"z_K(theta_svg)": "ABCD"},
                                         "p_ranges": {"z_K(theta_svg)": summary["p_range"]}}
        assert summary["n_states"] == 2 and summary["frozen_stable"] is True and summary["p_range"][0] == 0.0
        for cid in (*TRAIN, HELD_OUT):
            rows = pred[(pred["gust_model"] == name) & (pred["case_id"] == cid)]
            assert sorted(set(rows["source"])) == ["measured", "rom_lpv", "rom_lti", "rom_lti_era"]
            measured = rows[rows["source"] == "measured"]
            np.testing.assert_allclose(measured["t"], TAU, atol=1e-12)  # each case from t = 0
            np.testing.assert_allclose(measured["theta_svg"], svg_angle(TAU, SVG_SCHEDULES[cid]), atol=1e-12)
            assert set(rows["held_out"]) == {cid == HELD_OUT}
            errors = summary["validation"][cid]
            assert errors["held_out"] is (cid == HELD_OUT)
            assert sorted(errors) == sorted(["held_out"] + [f"{s}_{k}" for s in ("rom_lpv", "rom_lti", "rom_lti_era")
                                                            for k in ("dCL", "dCM")])
            for source in ("rom_lpv", "rom_lti", "rom_lti_era"):
                got = rows[rows["source"] == source]
                for load in ("dCL", "dCM"):
                    assert errors[f"{source}_{load}"] == pytest.approx(
                        nrmse(measured[load].to_numpy(), got[load].to_numpy()), rel=1e-9), (name, cid, source)
        frozen = out["frozen.parquet"]
        rhp = frozen[(frozen["gust_model"] == name) & (frozen["kind"] == "zero_dCL") & (frozen["re"] > 0)]
        assert summary["rhp_zero_dCL_from_p"] == (rhp["p"].min() if len(rhp) else None)
        model = out[f"models:svg_lpv_{name}.json"]
        assert model["gust_model"] == f"gust_{name}.json" and model["inputs"] == ["u = z_K(theta_svg)"]
        assert model["provenance"] == {"data_hashes": {}, "config_hash": None, "svgpipe_version": None,
                                       "trained_on": list(TRAIN), "held_out": [HELD_OUT]}
        assert model["metrics"]["validation"] == summary["validation"]
    assert set(out["frozen.parquet"]["kind"]) == {"pole", "zero_dCL", "zero_dCM"}
    signals = out["frozen_signals.parquet"]
    assert set(signals["signal"]) == {"z_K(theta_svg)"} and set(signals["unit"]) == {"rad"}
    assert len(out["selection.parquet"]) == 0  # the paper's form has no selection
    assert sorted(ctx.notes["timings_s"]) == sorted(f"{n}_{step}" for n in GUST
                                                    for step in ("fit", "lti_baseline", "validation", "frozen"))
    assert all(round(v, 3) == v for v in ctx.notes["timings_s"].values())  # ms
    for name in ("sweep.parquet", "frozen.parquet", "frozen_signals.parquet", "predictions.parquet"):
        assert list(out[name].index) == list(range(len(out[name]))), name  # one table, indexed from 0
    assert ctx.shown == [("min_aic: LPV fits", None)]  # the search of sweep_models only, the other refitted
    assert "overfit: LPV refit and LTI baseline" not in ctx.mapped  # one worker: refitted in place, not mapped
    assert ctx.warnings == []


def _models(out: dict[str, Any]) -> dict[str, Any]:
    return {k: v for k, v in out.items() if k.startswith("models:")}


def test_on_an_executor_of_two_workers_the_refit_is_mapped_and_the_models_are_the_serial_run_s(
        run: tuple[dict[str, Any], FakeContext], data: dict[str, Any]) -> None:
    """Module docstring: "On an executor with N workers ... the other gust models' refits are its work items ... the
    exported files are those of the serial search, byte for byte"; here the executor maps serially (FakeContext),
    so only the stage's own branching is under test."""
    class Workers:
        workers = 2

    ctx = FakeContext(GLOBALS)
    ctx.executor = Workers()
    out = lpv({k: v for k, v in data.items() if k != "cases"}, LpvParams(**PARAMS), ctx)
    assert {k: encode(k, v) for k, v in _models(out).items()} == {k: encode(k, v) for k, v in _models(run[0]).items()}
    assert "overfit: LPV refit and LTI baseline" in ctx.mapped
    assert ctx.shown == []  # the search runs its steps itself, through the executor


@pytest.mark.parametrize(("sweep_models", "searched"), [(["min_aic", "overfit"], ["min_aic", "overfit"]),
                                                        ([], ["min_aic"]), (["overfit"], ["overfit"])])
def test_the_gust_models_searched_are_sweep_models_or_else_the_first(data: dict[str, Any], sweep_models, searched
                                                                     ) -> None:
    provenance = {"inputs": {"residuals": "r" * 8}, "config_hash": "c" * 8, "svgpipe_version": "9.9.9"}
    out, ctx = _run(data, {**GLOBALS, "provenance": provenance}, **{**PARAMS, "sweep_models": sweep_models})
    assert ctx.shown == [(f"{name}: LPV fits", None) for name in searched]
    timings = ctx.notes["timings_s"]
    assert all(0.0 <= v < 600.0 for v in timings.values())  # seconds spent, each step's own
    for name in GUST:
        prov = out[f"models:svg_lpv_{name}.json"]["provenance"]
        assert (prov["data_hashes"], prov["config_hash"], prov["svgpipe_version"]) == (
            {"residuals": "r" * 8}, "c" * 8, "9.9.9")


def test_numerical_warnings_of_the_frozen_analysis_are_one_stage_warning(data: dict[str, Any], monkeypatch) -> None:
    import svgpipe.stages.lpv as module

    real = module.frozen_rows

    def frozen(*args, **kw):  # noqa: ANN002, ANN003, ANN202
        np.exp(np.array([1e4]))
        return real(*args, **kw)

    monkeypatch.setattr(module, "frozen_rows", frozen)
    _, ctx = _run(data, **PARAMS)
    assert [w for w in ctx.warnings if "numerical warnings" in w] == [
        "the LPV models' refits, baselines, validation or frozen-p analysis: 2 numerical warnings in candidate fits "
        "or simulations (overflow encountered in exp); those candidates' errors are inf or NaN and none of them is "
        "exported"]


def test_a_searched_model_s_problems_admissibility_and_instability_are_reported(data: dict[str, Any],
                                                                                monkeypatch) -> None:
    """The branch of a search (scheduling: auto), with the paper's fit standing in for the search's result: the
    search's numerical problems warned once with the first three and a count, the admissible choice's metrics in
    lpv.json, a frozen A(p) not stable warned naming its signals (the search itself: test_lpv_auto.py)."""
    import dataclasses
    from types import SimpleNamespace

    import svgpipe.stages.lpv as module

    class Support:
        def label(self, signals):  # noqa: ANN001, ANN202
            return "ABCD(z_K)"

    sel = SimpleNamespace(problems=[f"p{i}" for i in range(5)], options=SimpleNamespace(criterion="bic-eff"),
                          n_eff=[100.0, 90.0], searched_states=(2,), candidates=[1, 2],
                          selected=SimpleNamespace(fit=SimpleNamespace(support=Support())), signals=("z_K(theta_svg)",))
    real = module.identify_lpv_steps

    def steps(train, settings, **kw):  # noqa: ANN001, ANN003, ANN202
        ident = yield from real(train, settings, **kw)
        np.exp(np.array([1e4]))  # a numerical warning inside the search
        return dataclasses.replace(ident, selection=sel, stable=False, table=[
            {"n_states": 2, "threshold": 0.01, "signals": ["z_K(theta_svg)"], "bic-eff": -1.0}])

    monkeypatch.setattr(module, "identify_lpv_steps", steps)
    monkeypatch.setattr(module, "_admissible", lambda ident, *a, **k: (ident, {"checked": True}))
    out, ctx = _run(data, **PARAMS)
    assert ctx.warnings == [
        "the LPV search on 'min_aic' residuals: 1 numerical warnings in candidate fits or simulations (overflow "
        "encountered in exp); those candidates' errors are inf or NaN and none of them is exported",
        "the LPV search on 'min_aic' residuals met numerical problems in 5 candidate(s) (their errors are inf or NaN, "
        "none of them is exported): p0 | p1 | p2 | ... 2 more",
        "LPV model on 'min_aic' residuals: frozen A(p) is not stable over the observed z_K(theta_svg)"]
    summary = out["lpv.json"]
    assert summary["min_aic"]["admissibility"] == {"checked": True} and "admissibility" not in summary["overfit"]
    assert summary["min_aic"]["selection"] == {"criterion": "bic-eff", "n_eff": [100.0, 90.0], "searched_states": [2],
                                               "n_candidates": 2, "support": "ABCD(z_K)"}
    for problems, tail in ((["q0", "q1", "q2"], "q0 | q1 | q2"),
                           (["q0", "q1", "q2", "q3"], "q0 | q1 | q2 | ... 1 more")):
        sel.problems[:] = problems
        _, ctx = _run(data, **PARAMS)
        assert ctx.warnings[1].endswith(f"none of them is exported): {tail}")
