"""The control stage's glue, as properties that must hold whatever the data (issue 33; mutmut on stages/control.py):
the evaluation gust set recomputed from any cases table (every gust case once, as a training gust, its
amplitude's sign and size; the unseen k with both signs at the EASA amplitude unless a training gust has them;
sorted up first, then by k), the data's time step (the smallest of the gust cases; all cases when there is
none), the controller settings (the prediction step rounded to whole periods, at least one; a horizon of exactly
one prediction step accepted, a shorter one refused naming the key) and the turbulence records (intensities x
seeds, named), each against its docstring typed in here. No closed loop is run: these take a second or two."""

from __future__ import annotations

import math

import numpy as np
import pandas as pd
import pytest
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st

from svgpipe.errors import InputError
from svgpipe.stages.control import (
    ControlParams,
    TurbulenceParams,
    data_time_step,
    gust_set,
    settings_for,
    turbulence_specs,
)

EASA = 7.62  # m/s, the EASA design gust amplitude (README, CS-25.341)
KINDS = ("steady", "gust", "svg")


@st.composite
def case_tables(draw: st.DrawFn) -> pd.DataFrame:
    """A cases table: kinds, k (NaN, 0, negative or positive; repeated values likely), signed amplitudes
    (zero too), time steps."""
    n = draw(st.integers(0, 8))
    ks = st.one_of(st.just(float("nan")), st.just(0.0), st.just(-0.4), st.sampled_from([0.3, 0.4, 1.5, 2.0]),
                   st.floats(0.05, 3.0))
    rows = [{"case_id": f"c{i}", "kind": draw(st.sampled_from(KINDS)), "k": draw(ks),
             "gust_amplitude": draw(st.sampled_from([0.0, 3.0, -3.0, EASA, -EASA, 5.5, -1.25])),
             "dt": draw(st.sampled_from([1e-3, 2e-3, 5e-4, 2.5e-3]))} for i in range(n)]
    return pd.DataFrame(rows, columns=["case_id", "kind", "k", "gust_amplitude", "dt"])


def expected_gusts(cases: pd.DataFrame, unseen_k: list[float]) -> dict[tuple[float, int], tuple[float, float, bool]]:
    """gust_set's docstring and ControlParams' (the dataset's gust cases plus ``unseen_k`` with both signs), by
    loops: (k rounded, sign) -> (k, amplitude, training). A later gust case of the same k and sign replaces an
    earlier one; an unseen k never replaces a training gust."""
    out: dict[tuple[float, int], tuple[float, float, bool]] = {}
    for _, row in cases.iterrows():
        if str(row["kind"]) != "gust":
            continue
        k, a = float(row["k"]), float(row["gust_amplitude"])
        if not (math.isfinite(k) and k > 0) or a == 0:
            continue
        sign = 1 if a > 0 else -1
        out[(round(k, 9), sign)] = (k, abs(a), True)
    for k in unseen_k:
        for sign in (1, -1):
            if (round(k, 9), sign) not in out:
                out[(round(k, 9), sign)] = (k, EASA, False)
    return out


@settings(max_examples=40, deadline=None, suppress_health_check=[HealthCheck.too_slow])
@given(cases=case_tables(), unseen=st.lists(st.sampled_from([0.3, 0.4, 1.5, 2.7]), max_size=3, unique=True),
       t0=st.floats(0.0, 2.0), tail=st.floats(0.1, 3.0))
def test_the_default_gust_set_is_the_gust_cases_plus_the_unseen_k(cases, unseen, t0, tail):
    params = ControlParams(unseen_k=unseen, gust_t0=t0, tail=tail)
    want = expected_gusts(cases, unseen)
    if not want:
        with pytest.raises(InputError, match="no gusts to evaluate") as err:
            gust_set(params, cases)
        assert err.value.key == "control.gusts"
        return
    items = gust_set(params, cases)
    got = {(round(g.k, 9), g.sign): (g.k, g.amplitude, training) for g, training in items}
    assert len(items) == len(want) == len(got)
    for key, (k, amp, training) in want.items():
        assert got[key][0] == pytest.approx(k, rel=1e-12) and got[key][1] == amp and got[key][2] is training
    order = [(-g.sign, g.k, g.amplitude) for g, _ in items]
    assert order == sorted(order)  # up first, then by k
    assert all(g.t0 == t0 and g.tail == tail for g, _ in items)
    assert all(isinstance(g.k, float) and isinstance(g.sign, int) for g, _ in items)


def test_listed_gusts_replace_the_default_set_and_are_not_training_gusts():
    cases = pd.DataFrame({"case_id": ["g"], "kind": ["gust"], "k": [0.4], "gust_amplitude": [EASA], "dt": [1e-3]})
    params = ControlParams(gusts=[{"k": 2.0, "sign": -1, "amplitude": 3.0}, {"k": 0.7, "sign": 1}], gust_t0=0.25)
    items = gust_set(params, cases)
    assert [(g.k, g.sign, g.amplitude, g.t0, training) for g, training in items] == [
        (0.7, 1, EASA, 0.25, False), (2.0, -1, 3.0, 0.25, False)]


def test_a_gust_case_with_a_bad_k_or_no_amplitude_is_left_out():
    cases = pd.DataFrame({"case_id": list("abcd"), "kind": ["gust"] * 4, "k": [np.nan, 0.0, 0.5, 0.6],
                          "gust_amplitude": [EASA, EASA, 0.0, -2.0], "dt": [1e-3] * 4})
    items = gust_set(ControlParams(unseen_k=[]), cases)
    assert [(g.k, g.sign, g.amplitude, training) for g, training in items] == [(0.6, -1, 2.0, True)]


@settings(max_examples=30, deadline=None)
@given(cases=case_tables())
def test_the_time_step_is_the_smallest_of_the_gust_cases(cases):
    gusts = cases[cases["kind"] == "gust"]
    pool = gusts if len(gusts) else cases
    if not len(pool):
        with pytest.raises(InputError, match="no time step") as err:
            data_time_step(cases)
        assert err.value.key == "control.dt"
        return
    assert data_time_step(cases) == min(float(v) for v in pool["dt"])


def test_a_time_step_that_is_not_a_number_is_ignored():
    cases = pd.DataFrame({"kind": ["gust", "gust", "svg"], "dt": ["x", "0.002", "0.0001"]})
    assert data_time_step(cases) == 0.002
    with pytest.raises(InputError, match="no time step"):
        data_time_step(pd.DataFrame({"kind": ["gust"], "dt": ["x"]}))


@settings(max_examples=40, deadline=None)
@given(dt=st.sampled_from([2.5e-4, 5e-4, 1e-3, 2e-3, 4e-3]), ratio=st.floats(0.05, 12.0),
       horizon_steps=st.floats(1.0, 30.0), knots=st.integers(1, 4), preview=st.floats(0.0, 40.0),
       sqp=st.integers(1, 10), estimator=st.sampled_from(["filters", "kalman"]))
def test_the_settings_are_the_section_with_the_prediction_step_in_whole_periods(dt, ratio, horizon_steps, knots,
                                                                                preview, sqp, estimator):
    step = ratio * dt
    periods = max(1, round(step / dt))
    horizon = horizon_steps * periods * dt
    params = ControlParams(prediction_step=step, horizon=horizon, knot_steps=knots, preview_distance=preview,
                           sqp_iterations=sqp, estimator=estimator)
    s = settings_for(params, dt)
    assert s.dt == dt
    assert s.prediction_step == pytest.approx(periods * dt, rel=1e-12)
    assert (s.horizon, s.knot_steps, s.preview_distance, s.sqp_iterations, s.estimator) == (
        horizon, knots, preview, sqp, estimator)


def test_a_horizon_of_one_prediction_step_is_accepted_and_a_shorter_one_refused():
    dt = 2.0 ** -10
    s = settings_for(ControlParams(prediction_step=4 * dt, horizon=4 * dt), dt)
    assert s.horizon == s.prediction_step == 4 * dt
    with pytest.raises(InputError, match="at least one prediction step") as err:
        settings_for(ControlParams(prediction_step=4 * dt, horizon=4 * dt * (1 - 1e-9)), dt)
    assert err.value.key == "control.horizon"
    # a prediction step shorter than half a period is one period, not none
    assert settings_for(ControlParams(prediction_step=0.3 * dt, horizon=dt), dt).prediction_step == dt


def test_the_section_settings_reach_the_controller():
    """Weights, limits, on-off and the preview sensor of the section are the controller's (in its units)."""
    params = ControlParams(weights={"dCL": 3.5}, limits={"theta_max_deg": 45.0}, on_off={"threshold": 0.75},
                           preview={"noise_std": 0.25, "delay": 0.01})
    s = settings_for(params, 1e-3)
    assert s.weights.dCL == 3.5
    assert s.limits.theta_max == pytest.approx(math.radians(45.0), rel=1e-12)
    assert s.on_off.threshold == 0.75
    assert (s.preview.noise_std, s.preview.delay) == (0.25, 0.01)


@settings(max_examples=30, deadline=None)
@given(intensities=st.lists(st.one_of(st.sampled_from(["light", "moderate", "severe"]), st.floats(0.1, 5.0)),
                            min_size=1, max_size=3),
       seeds=st.lists(st.integers(0, 1000), min_size=1, max_size=3),
       altitude=st.floats(10.0, 300.0), spectrum=st.sampled_from(["von-karman", "dryden"]))
def test_the_turbulence_records_are_every_intensity_times_every_seed(intensities, seeds, altitude, spectrum):
    from svgpipe.physics.turbulence import turbulence_parameters

    t = TurbulenceParams(intensities=intensities, seeds=seeds, altitude=altitude, spectrum=spectrum, duration=4.0)
    specs = turbulence_specs(t)
    assert len(specs) == len(intensities) * len(seeds)
    for i, intensity in enumerate(intensities):
        sigma, length = turbulence_parameters(intensity, altitude, None)
        name = intensity if isinstance(intensity, str) else f"{sigma:g}m/s"
        for j, seed in enumerate(seeds):
            s = specs[i * len(seeds) + j]
            assert (s.spectrum, s.sigma, s.scale_length, s.duration, s.seed, s.name) == (
                spectrum, sigma, length, 4.0, seed, name)


@pytest.mark.parametrize(("key", "lowest_ok", "refused", "highest_ok", "refused_above"), [
    ("altitude", 1e-6, 0.0, 304.8 * (1 - 1e-12), 304.8),  # m above ground, below 1000 ft (MIL-F-8785C low altitude)
    ("duration", 2.0 + 1e-9, 2.0, 3600.0, None),  # s: longer than the 2 s fade-in
])
def test_the_turbulence_bounds_are_where_the_docstring_puts_them(key, lowest_ok, refused, highest_ok, refused_above):
    from pydantic import ValidationError

    for ok in (lowest_ok, highest_ok):
        assert getattr(TurbulenceParams(**{key: ok}), key) == ok
    for bad in (refused, refused_above):
        if bad is not None:
            with pytest.raises(ValidationError, match=key):
                TurbulenceParams(**{key: bad})


def test_the_turbulence_defaults_are_the_documented_ones():
    """README (control.turbulence) and the section's docstring: von Karman, MIL-F-8785C's moderate intensity at
    150 m (L_w = altitude), seed 0, the stage's period, flown by the open loop, the LQR and the MPC."""
    t = TurbulenceParams()
    assert (t.spectrum, t.intensities, t.altitude, t.scale_length, t.seeds, t.dt) == (
        "von-karman", ["moderate"], 150.0, None, [0], None)
    assert t.controllers == ["open-loop", "lqr", "mpc"]
    assert t.duration > 2.0 and len(t.preview_study) >= 1


@pytest.mark.parametrize(("key", "ok", "bad"), [
    ("knot_steps", 1, 0), ("preview_distance", 0.0, -1e-9), ("sqp_iterations", 10, 11), ("sqp_iterations", 1, 0),
    ("gust_t0", 0.0, -1e-9),
])
def test_the_control_section_bounds(key, ok, bad):
    from pydantic import ValidationError

    assert getattr(ControlParams(**{key: ok}), key) == ok
    with pytest.raises(ValidationError, match=key):
        ControlParams(**{key: bad})


def test_the_control_defaults_are_the_documented_ones():
    """ControlParams' docstrings and README: the run's ROM as the plant, ``truth.json``, the data's time step, the
    filter estimator, one SQP iteration, the dataset's gusts plus k = 0.3 and 1.5, the front at 0.5 s, 1 s of tail,
    previews of 0 and 10 m besides the MPC's own, no turbulence, every controller."""
    p = ControlParams()
    assert (p.plant, p.truth_file, p.dt, p.estimator, p.sqp_iterations, p.gusts) == (
        "rom", "truth.json", None, "filters", 1, None)
    assert (p.unseen_k, p.gust_t0, p.tail, p.preview_study, p.turbulence) == ([0.3, 1.5], 0.5, 1.0, [0.0, 10.0], None)
    assert p.controllers == ["open-loop", "on-off", "optimal", "mpc"]
