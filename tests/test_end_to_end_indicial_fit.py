"""``library.indicial: fit`` end to end through ``svgpipe run``'s runner, on truths outside the library.

* A clamped wing whose Kuessner function is a 3-term one of our own (not Sears-Sparks, not KUESSNER_3TERM, not the
  fit's start), steady lift slope 2 pi x 0.98, Fluent warts: the z_K' coefficient is the steady gain within 1 %, the
  support the truth's, the held-out gusts predicted to < 0.3 % NRMSE.
* Two free wings whose Wagner and Kuessner functions are 3-term ones of our own (issue 26's done-when).
"""

from __future__ import annotations

import json
import textwrap
from pathlib import Path

import numpy as np
import pytest

from svgpipe.config import load_config
from svgpipe.models.gust_file import GustModelFile, gust_model_to_dict
from svgpipe.physics.indicial import IndicialFunction
from svgpipe.physics.rom_types import GustModel
from svgpipe.pipeline.progress import Reporter
from svgpipe.pipeline.runner import Runner
from svgpipe.synth.generate import synthesize

ROOT = Path(__file__).resolve().parent.parent
K_OUTSIDE = IndicialFunction("k_outside", (0.30, 0.42, 0.28), (0.035, 0.22, 1.6))
GAIN = 0.98 * 2 * np.pi
HOLDOUT = ["gust_k0p2_neg", "gust_k0p8_pos"]


def _fit_to_sindy_grid(tmp: Path, extra: str, threshold: str, alpha: str, holdout: list[str],
                       library: str = "{indicial: fit}") -> dict:
    """Run the gust pipeline with ``indicial: fit`` (``library``: the config's library section) up to sindy-grid on
    ``tmp/data`` (columns and units from its truth.json); the min-AIC model file and the stage's ``indicial_fit``
    note."""
    truth = json.loads((tmp / "data" / "truth.json").read_text())
    (tmp / "config.yaml").write_text(textwrap.dedent(f"""\
        pipeline: {ROOT / "pipelines" / "gust.yaml"}
        data: {tmp / "data"}
        output: {tmp / "run"}
        ingest: {{columns: {json.dumps(truth["ingest"]["columns"])}, units: {json.dumps(truth["ingest"]["units"])}}}
        steady: {{source: steady-case}}
        library: {library}
        sindy-grid:
          threshold: {threshold}
          alpha: {alpha}
          holdout: {json.dumps(holdout)}
        """) + extra)
    cfg = load_config(tmp / "config.yaml")
    Runner(cfg, Reporter(quiet=True)).run(until="sindy-grid")
    model = json.loads((cfg.output_dir / "models" / "gust_min_aic.json").read_text())
    stages = json.loads((cfg.output_dir / "manifest.json").read_text())["stages"]
    return {"model": model, "note": stages["sindy-grid"]["notes"]["indicial_fit"]}


@pytest.fixture(scope="module")
def clamped_fit(tmp_path_factory: pytest.TempPathFactory) -> dict:
    tmp = tmp_path_factory.mktemp("clamped-outside")
    gm = GustModelFile(GustModel(("zK_dot_ug_uinf",), np.array([[GAIN], [GAIN / 4]])), kuessner=K_OUTSIDE,
                       mode="clamped")
    (tmp / "truth.json").write_text(json.dumps(gust_model_to_dict(gm)))
    synthesize(tmp / "truth.json", tmp / "data", warts=True, structure="clamped")
    return _fit_to_sindy_grid(tmp, "structure: clamped\n", "{logspace: [-4, 1, 11]}", "{logspace: [-8, 0, 5]}", HOLDOUT)


@pytest.mark.slow
def test_clamped_outside_kuessner_steady_gain_within_one_percent(clamped_fit) -> None:
    model, note = clamped_fit["model"], clamped_fit["note"]
    coef = {s: {t: c for t, c in zip(model["terms"], row, strict=True) if c != 0.0}
            for s, row in zip(model["states"], model["coefficients"], strict=True)}
    # the truth's term in each equation, at most one other (issue 26's bar for a truth outside the library; with the
    # integral form, the default, a u_g'/u_inf term of -1e-4 enters: the fitted psi's residual shape error at s = 0)
    for state in ("dCL", "dCM"):
        assert "zK_dot_ug_uinf" in coef[state] and len(coef[state]) <= 2, coef
        others = {t: c for t, c in coef[state].items() if t != "zK_dot_ug_uinf"}
        assert all(abs(c) < 1e-3 * abs(coef[state]["zK_dot_ug_uinf"]) for c in others.values()), coef
    assert coef["dCL"]["zK_dot_ug_uinf"] == pytest.approx(GAIN, rel=0.01)
    assert coef["dCM"]["zK_dot_ug_uinf"] == pytest.approx(GAIN / 4, rel=0.01)
    k = model["indicial"]["kuessner"]
    psi = IndicialFunction("fitted", tuple(k["amplitudes"]), tuple(k["rates"]))
    assert psi(1e9) == pytest.approx(1.0) and psi.phi0 == pytest.approx(0.0, abs=1e-12)  # psi(inf) = 1, psi(0) = 0
    s = np.linspace(0.0, 40.0, 401)
    assert np.abs(psi(s) - K_OUTSIDE(s)).max() < 0.01
    lo, hi = note["rate_bounds"]
    assert all(lo <= r <= hi for r in k["rates"])
    assert note["jacobian"] == "exact" and note["settled"] and len(note["rounds"]) <= 2  # the second: u_g' entered
    errors = model["metadata"]["per_case_nrmse"]
    assert max(max(errors[c]["dCL"], errors[c]["dCM"]) for c in HOLDOUT) < 3e-3


W_OUTSIDE = IndicialFunction("w_outside", (0.09, 0.24, 0.17), (0.03, 0.21, 0.9))
"""A 3-term Wagner function of our own (phi(0+) = 0.5): not R.T. Jones', not the fit's start."""
FREE_KS = (0.1, 0.2, 0.4, 0.6, 0.8, 1.0, 1.5, 2.0)
FREE_HOLDOUT = ["gust_k0p6_pos", "gust_k1p5_neg"]
FREE_TRUTHS = {
    # name: (Wagner, Kuessner, lift slope g, dC_M / dC_L)
    "a": (W_OUTSIDE, K_OUTSIDE, GAIN, 0.25),
    "b": (IndicialFunction("w_b", (0.12, 0.22, 0.16), (0.05, 0.35, 1.3)),
          IndicialFunction("k_b", (0.35, 0.40, 0.25), (0.05, 0.30, 2.0)), 0.93 * 2 * np.pi, 0.2),
}
"""Two free-wing truths whose Wagner and Kuessner functions are 3-term ones of our own, outside the library."""


@pytest.fixture(scope="module", params=sorted(FREE_TRUTHS))
def free_fit(request: pytest.FixtureRequest, tmp_path_factory: pytest.TempPathFactory) -> dict:
    """A free wing whose loads are thin-airfoil-like, 3 terms per equation over the truth's own 3-term Wagner and
    Kuessner functions: dC_L' = g (z_W'(theta) - (b/u_inf) z_W'(h'/b) + z_K'(u_g/u_inf)), and dC_M' = m dC_L'
    (truth a: g = 2 pi x 0.98, m = 1/4, lift at the quarter chord, C_M about mid-chord; truth b: other functions,
    g = 2 pi x 0.93, m = 0.2); 8 gusts, Fluent warts, dt 2 ms, no noise. Run with ``library.indicial: fit`` and
    otherwise default settings (3 Wagner terms, 3 Kuessner terms)."""
    from svgpipe.physics.terms import BASE_INPUTS
    from svgpipe.synth.design import PAPER_GUST_AMPLITUDE, Design, GustCase, SteadyCase

    wagner, kuessner, gain, ratio = FREE_TRUTHS[request.param]
    tmp = tmp_path_factory.mktemp(f"free-outside-{request.param}")
    cl = {"zW_dot_theta": gain, "zW_dot_hdot_b": -gain * 1.77 / 70.0, "zK_dot_ug_uinf": gain}
    coef = np.array([[cl.get(t, 0.0) for t in BASE_INPUTS], [ratio * cl.get(t, 0.0) for t in BASE_INPUTS]])
    gm = GustModelFile(GustModel(BASE_INPUTS, coef), wagner=wagner, kuessner=kuessner)
    (tmp / "truth.json").write_text(json.dumps(gust_model_to_dict(gm)))
    gusts = tuple(GustCase(f"gust_k{k:g}_{'pos' if i % 2 else 'neg'}".replace(".", "p"), k, 1 if i % 2 else -1,
                           PAPER_GUST_AMPLITUDE, 0.05, 0.3) for i, k in enumerate(FREE_KS))
    synthesize(tmp / "truth.json", tmp / "data", warts=True, dt=2e-3,
               design=Design("free-outside", gusts, (), (SteadyCase("steady", 0.1),)))
    fit = _fit_to_sindy_grid(tmp, "", "{logspace: [-4, 0, 9]}", "{values: [1.0e-8, 1.0e-5, 1.0e-2]}", FREE_HOLDOUT)
    return {**fit, "truth": {"dCL": cl, "dCM": {t: ratio * c for t, c in cl.items()}}}


@pytest.mark.slow
def test_free_wing_outside_functions_support_steady_gains_and_unseen_gusts(free_fit) -> None:
    """Issue 26's done-when for a truth outside the library, on two such truths: none of the truth's terms missed,
    no load feedback, at most one other extra term per equation (here: none), every steady gain (a filtered
    term's coefficient: phi(inf) = psi(inf) = 1, the pitch and gust lift slopes) within 1 %, unseen gusts
    < 0.3 % NRMSE. The pitch lift slope came out 5.8 % high (truth a) with the linear hold of the filters, whose
    error the fitted Wagner shape absorbed (svgpipe.ident.sindy.indicial_varpro)."""
    model = free_fit["model"]
    coef = {s: {t: c for t, c in zip(model["terms"], row, strict=True) if c != 0.0}
            for s, row in zip(model["states"], model["coefficients"], strict=True)}
    for state in ("dCL", "dCM"):
        truth = free_fit["truth"][state]
        assert set(truth) <= set(coef[state]), (state, coef[state])
        assert not {"dCL", "dCM"} & set(coef[state]), (state, coef[state])
        assert len(set(coef[state]) - set(truth)) <= 1, (state, coef[state])
        for term in ("zW_dot_theta", "zK_dot_ug_uinf"):  # the steady gains
            assert coef[state][term] == pytest.approx(truth[term], rel=0.01), (state, term, coef[state])
        assert coef[state]["zW_dot_hdot_b"] == pytest.approx(truth["zW_dot_hdot_b"], rel=0.02), (state, coef[state])
    errors = model["metadata"]["per_case_nrmse"]
    assert max(max(errors[c]["dCL"], errors[c]["dCM"]) for c in FREE_HOLDOUT) < 3e-3
    assert set(free_fit["note"]["fitted"]) == {"wagner", "kuessner"} and free_fit["note"]["hold"] == "cubic"


APPARENT_MASS_INPUTS = ["theta_dot", "h_ddot_b", "theta_ddot", "zW_dot_theta", "zW_dot_hdot_b", "zW_dot_theta_dot",
                        "ug_dot_uinf", "zK_dot_ug_uinf", "h_dddot_b", "theta_dddot"]
"""The default library's inputs and the apparent-mass terms (docs/PHYSICS.md 5.1), as a config names them."""


@pytest.fixture(scope="module")
def potential_fit(tmp_path_factory: pytest.TempPathFactory) -> dict:
    """The potential-flow preset (free wing, Fluent warts, no noise, 8 gusts, dt 2 ms) run with ``indicial: fit``
    and the apparent-mass terms in the library, otherwise default settings."""
    from svgpipe.synth.design import PAPER_GUST_AMPLITUDE, Design, GustCase, SteadyCase

    tmp = tmp_path_factory.mktemp("potential-fit")
    gusts = tuple(GustCase(f"gust_k{k:g}_{'pos' if i % 2 else 'neg'}".replace(".", "p"), k, 1 if i % 2 else -1,
                           PAPER_GUST_AMPLITUDE, 0.05, 0.3) for i, k in enumerate(FREE_KS))
    synthesize("potential", tmp / "data", warts=True, dt=2e-3,
               design=Design("potential-fit", gusts, (), (SteadyCase("steady", 0.1),)))
    return _fit_to_sindy_grid(tmp, "", "{logspace: [-4, 0, 9]}", "{values: [1.0e-8, 1.0e-5, 1.0e-2]}", FREE_HOLDOUT,
                              library=f"{{indicial: fit, inputs: {json.dumps(APPARENT_MASS_INPUTS)}}}")


def _equations(model: dict) -> dict[str, dict[str, float]]:
    return {s: {t: c for t, c in zip(model["terms"], row, strict=True) if c != 0.0}
            for s, row in zip(model["states"], model["coefficients"], strict=True)}


@pytest.mark.slow
def test_potential_preset_with_apparent_mass_no_load_feedback_and_unseen_gusts(potential_fit) -> None:
    """What issue 26's bar for the potential preset meets (measured 2026-12-24: 8 + 8 terms, held-out NRMSE 2.7e-4):
    no load-feedback term, the unseen gusts < 0.3 % NRMSE, the apparent-mass terms offered to the grid."""
    model = potential_fit["model"]
    assert {"h_dddot_b", "theta_dddot"} <= set(model["terms"])
    for state, eq in _equations(model).items():
        assert not {"dCL", "dCM"} & set(eq), (state, eq)
    errors = model["metadata"]["per_case_nrmse"]
    assert max(max(errors[c]["dCL"], errors[c]["dCM"]) for c in FREE_HOLDOUT) < 3e-3


@pytest.mark.slow
def test_potential_preset_says_its_coefficients_are_not_determined(potential_fit) -> None:
    """Issue 26's support and steady-gain bullets are NOT met on this preset (measured 2026-12-24: theta_dot and
    h_ddot_b selected instead of h_dddot_b, theta_dddot; z_K' 11.5 for the truth's 5.65), and the data say why: the
    free wing's integral-form library is near rank-deficient even with the truth's own functions (normalized column
    singular values 4.7e-7: theta ~ z_K(u_g), the pitch following the gust lift quasi-statically; 6.8e-8 and
    3.5e-8: dC_M = dC_L/4 up to the motion columns, the truth's a = 0). What the run must then do is say so: the
    model file records a column condition above the warning level (571 measured) and the stage warned."""
    from svgpipe.ident.sindy.conditioning import COND_WARN

    adm = potential_fit["model"]["metadata"]["admissibility"]
    assert adm["column_condition_warn"] == COND_WARN
    assert max(adm["column_condition"].values()) > COND_WARN, adm["column_condition"]
