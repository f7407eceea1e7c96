"""Properties of ``differentiate.method: auto`` (issue 33), whatever the scores and noise levels (hypothesis): the
choice is the first candidate of lowest finite score; pruning follows the worst signal with the documented
inclusive thresholds; the smoothing classes switch at 21 samples and at Nyquist / 16; the noise estimate is the
median over cases, scales with the signal, and its ratio does not depend on the unit of time."""

from __future__ import annotations

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from svgpipe.ident.signals.derivatives import parse_method
from svgpipe.ident.signals.differentiation_choice import (
    CLEAN_RATIO,
    NOISY_RATIO,
    CandidateScore,
    choose_derivative_method,
    default_candidates,
    noise_levels,
    prune,
    smoothing_class,
)

DT = 1e-3
FAST = settings(max_examples=40, deadline=None)
CANDS = default_candidates(DT)


@FAST
@given(scores=st.lists(st.one_of(st.sampled_from([-3.0, -1.0, 0.0, 2.5]), st.just(np.inf)), min_size=8, max_size=8))
def test_the_choice_is_the_first_candidate_of_lowest_finite_score(scores):
    by_name = {m.describe(1): s for m, s in zip(CANDS, scores, strict=True)}

    def score(m):
        return CandidateScore(m, by_name[m.describe(1)], 3.0)

    finite = [s for s in scores if np.isfinite(s)]
    if not finite:
        with pytest.raises(ValueError, match="no derivative candidate"):
            choose_derivative_method(CANDS, score, {}, DT, prune_by_noise=False)
        return
    choice = choose_derivative_method(CANDS, score, {}, DT, prune_by_noise=False)
    assert choice.chosen == CANDS[scores.index(min(finite))]
    record = choice.to_dict()
    assert [c["chosen"] for c in record["candidates"]].count(True) == 1
    for c, s in zip(record["candidates"], scores, strict=True):
        assert c["delta_score"] == (s - min(finite) if np.isfinite(s) else None)
        assert c["score"] == (s if np.isfinite(s) else None)


@FAST
@given(ratios=st.lists(st.floats(0.0, 0.2), min_size=1, max_size=4))
def test_pruning_follows_the_worst_signal(ratios):
    noise = {f"s{i}": {"sigma": 1.0, "ratio": r} for i, r in enumerate(ratios)}
    kept, pruned = prune(CANDS, noise, DT)
    worst = max(ratios)
    for m in CANDS:
        cls = smoothing_class(m, DT)
        drop = (worst <= CLEAN_RATIO and cls == "heavy") or (worst >= NOISY_RATIO and cls == "none")
        assert (m.describe(1) in pruned) == drop and (m in kept) == (not drop)
    assert len(kept) + len(pruned) == len(CANDS)


def test_the_thresholds_are_inclusive():
    at_clean = prune(CANDS, {"x": {"sigma": 1.0, "ratio": CLEAN_RATIO}}, DT)
    assert len(at_clean[1]) == 3
    above_clean = prune(CANDS, {"x": {"sigma": 1.0, "ratio": CLEAN_RATIO * (1 + 1e-9)}}, DT)
    assert above_clean == (CANDS, {})
    at_noisy = prune(CANDS, {"x": {"sigma": 1.0, "ratio": NOISY_RATIO}}, DT)
    assert list(at_noisy[1]) == ["finite-difference()"]
    below_noisy = prune(CANDS, {"x": {"sigma": 1.0, "ratio": NOISY_RATIO * (1 - 1e-9)}}, DT)
    assert below_noisy == (CANDS, {})
    assert prune(CANDS, {}, DT)[1].keys() == {m.describe(1) for m in CANDS if smoothing_class(m, DT) == "heavy"}
    # custom thresholds are used
    assert prune(CANDS, {"x": {"sigma": 1.0, "ratio": 0.01}}, DT, clean_ratio=0.02)[1] != {}
    assert list(prune(CANDS, {"x": {"sigma": 1.0, "ratio": 0.01}}, DT, noisy_ratio=0.005)[1]) == ["finite-difference()"]


@pytest.mark.parametrize("dt", [1e-3, 2.5e-4])
def test_smoothing_classes_switch_at_21_samples_and_at_a_sixteenth_of_nyquist(dt):
    sg = {w: smoothing_class(parse_method("savitzky-golay", {"window": w, "order": 3}), dt) for w in (7, 19, 21, 23)}
    assert sg == {7: "light", 19: "light", 21: "heavy", 23: "heavy"}
    assert smoothing_class(parse_method("savitzky-golay", {"order": 3}), dt) == "light"  # the default 11 samples
    nyq = 0.5 / dt
    spec = {f: smoothing_class(parse_method("spectral", {"cutoff": nyq / f}), dt) for f in (4, 15.9, 16, 17)}
    assert spec == {4: "light", 15.9: "light", 16: "heavy", 17: "heavy"}
    assert smoothing_class(parse_method("finite-difference"), dt) == "none"
    assert smoothing_class(parse_method("pysindy:SmoothedFiniteDifference"), dt) == "light"
    cands = default_candidates(dt)
    assert [m.kwargs.get("cutoff") for m in cands if m.name == "spectral"] == pytest.approx([nyq / 4, nyq / 16])


def _signal(t):
    return np.sin(2 * np.pi * 3 * t) * np.exp(-t) + 0.3 * np.sin(2 * np.pi * 11 * t)


def test_the_noise_estimate_is_the_median_over_cases_and_skips_short_cases():
    t = np.arange(0.0, 1.0, DT)
    rng = np.random.default_rng(0)
    cases = [_signal(t) + s * rng.standard_normal(t.size) for s in (1e-4, 1e-3, 3e-2)]
    one = [noise_levels({"x": [c]}, DT)["x"] for c in cases]
    got = noise_levels({"x": cases}, DT)["x"]
    assert got["sigma"] == one[1]["sigma"] and got["ratio"] == one[1]["ratio"]
    assert got["sigma"] == pytest.approx(1e-3, rel=0.1)
    short = noise_levels({"x": [cases[1], np.ones(24) * 5.0, cases[1]]}, DT)["x"]
    assert short == one[1]  # a case of 24 samples does not count
    assert noise_levels({"x": [np.arange(25.0) ** 3]}, DT)["x"]["sigma"] == pytest.approx(0.0, abs=1e-9)


@settings(max_examples=15, deadline=None)
@given(scale=st.floats(1e-3, 1e3), dt_factor=st.sampled_from([0.25, 1.0, 4.0]), seed=st.integers(0, 1000))
def test_the_noise_estimate_scales_with_the_signal_and_its_ratio_ignores_the_unit_of_time(scale, dt_factor, seed):
    """Metamorphic: sigma is in the signal's unit; the ratio (sigma / (sqrt 2 dt)) / RMS(x') is dimensionless."""
    t = np.arange(0.0, 1.0, DT)
    x = _signal(t) + 2e-3 * np.random.default_rng(seed).standard_normal(t.size)
    base = noise_levels({"x": [x]}, DT)["x"]
    other = noise_levels({"x": [scale * x]}, DT * dt_factor)["x"]
    assert other["sigma"] == pytest.approx(scale * base["sigma"], rel=1e-9)
    assert other["ratio"] == pytest.approx(base["ratio"], rel=1e-9)
    rms = np.sqrt(np.mean(np.gradient(_signal(t), t) ** 2))
    assert base["ratio"] == pytest.approx(base["sigma"] / (np.sqrt(2) * DT) / rms, rel=0.1)


# ----------------------------------------------------------------------------- killing tests of mutmut survivors


def test_the_documented_thresholds_and_candidates():
    assert (CLEAN_RATIO, NOISY_RATIO) == (1e-3, 5e-2)
    assert [m.describe(1) for m in CANDS] == [
        "finite-difference()", "savitzky-golay(order=3, window=7)", "savitzky-golay(order=3, window=11)",
        "savitzky-golay(order=3, window=21)", "savitzky-golay(order=3, window=41)", "spectral(cutoff=125.0)",
        "spectral(cutoff=31.25)", "pysindy:SmoothedFiniteDifference()"]


def test_the_records_say_what_was_pruned_and_chosen_in_full():
    clean = {"a": {"sigma": 1.0, "ratio": 2e-4}, "b": {"sigma": 1.0, "ratio": 5e-4}}
    _, pruned = prune(CANDS, clean, DT)
    assert pruned["spectral(cutoff=31.25)"] == ("clean signals (largest finite-difference noise ratio 0.0005 "
                                                "<= 0.001): heavy smoothing can only bias")
    _, pruned = prune(CANDS, {"a": {"sigma": 1.0, "ratio": 0.123}}, DT)
    assert pruned == {"finite-difference()": "noisy signal (finite-difference noise ratio 0.12 >= 0.05): no "
                                             "smoothing amplifies the noise"}
    scores = {"finite-difference()": np.inf, "savitzky-golay(order=3, window=7)": -2.0}

    def score(m):
        s = scores.get(m.describe(1), 1.0)
        return CandidateScore(m, s, 4.0 if np.isfinite(s) else None, {"alpha": 0.1}, None if np.isfinite(s) else "x")

    choice = choose_derivative_method(CANDS[:3], score, {}, DT, prune_by_noise=False)
    rec = choice.to_dict()
    assert rec["chosen"] == "savitzky-golay(order=3, window=7)" and rec["chosen_method"] == "savitzky-golay"
    assert rec["chosen_params"] == {"window": 7, "order": 3} and rec["pruned"] == {} and rec["noise"] == {}
    assert rec["candidates"][0] == {"method": "finite-difference", "params": {}, "describe": "finite-difference()",
                                    "score": None, "d": None, "hyperparameters": {"alpha": 0.1}, "error": "x",
                                    "delta_score": None, "chosen": False}
    assert rec["candidates"][1]["d"] == 4.0 and rec["candidates"][2]["delta_score"] == 3.0
    with pytest.raises(ValueError, match=r"^no derivative candidates to choose from$"):
        choose_derivative_method([], score, {}, DT)
    with pytest.raises(ValueError, match=r"^no derivative candidate gave a usable model \(finite-difference\(\): "
                                         r"x; savitzky-golay\(order=3, window=7\): all models diverged\)$"):
        choose_derivative_method(CANDS[:2], lambda m: CandidateScore(m, np.inf, error="x" if m.name[0] == "f"
                                                                    else None), {}, DT, prune_by_noise=False)
    with pytest.raises(ValueError, match=r"^signal 'x': no case has the 25 samples needed to estimate its noise$"):
        noise_levels({"x": [np.ones(24)]}, DT)


def test_the_noise_estimate_is_its_formula_typed_in_also_for_skewed_noise():
    """sigma = 1.4826 MAD(r) / sqrt(1 - 1/3), r = x - (7-sample cubic fit); ratio = sigma / (sqrt 2 dt) / RMS of the
    21-sample cubic Savitzky-Golay derivative. Exponential (skewed) noise: the residual's median is not 0."""
    from scipy.signal import savgol_filter

    t = np.arange(0.0, 1.0, DT)
    x = _signal(t) + 2e-3 * np.random.default_rng(7).exponential(size=t.size)
    r = x - savgol_filter(x, 7, 3, mode="interp")
    assert abs(np.median(r)) > 1e-5
    sigma = 1.4826 * np.median(np.abs(r - np.median(r))) / np.sqrt(2.0 / 3.0)
    deriv = savgol_filter(x, 21, 3, deriv=1, delta=DT, mode="interp")
    got = noise_levels({"x": [x]}, DT)["x"]
    assert got["sigma"] == pytest.approx(sigma, rel=1e-12)
    assert got["ratio"] == pytest.approx(sigma / (np.sqrt(2.0) * DT) / np.sqrt(np.mean(deriv**2)), rel=1e-12)


def test_the_spectral_class_tolerance_is_1e_9_relative():
    nyq16 = 0.5 / DT / 16
    assert smoothing_class(parse_method("spectral", {"cutoff": nyq16 * (1 + 0.5e-9)}), DT) == "heavy"
    assert smoothing_class(parse_method("spectral", {"cutoff": nyq16 * (1 + 1.5e-9)}), DT) == "light"


def test_a_candidate_score_is_a_frozen_record_with_empty_defaults():
    import dataclasses

    s = CandidateScore(CANDS[0], 1.5)
    assert s.d is None and s.error is None and s.hyperparameters == {}
    assert s.to_dict() == {"method": "finite-difference", "params": {}, "describe": "finite-difference()",
                           "score": 1.5, "d": None, "hyperparameters": {}, "error": None}
    with pytest.raises(dataclasses.FrozenInstanceError):
        s.score = 0.0  # type: ignore[misc]
