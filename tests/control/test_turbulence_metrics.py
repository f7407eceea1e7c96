"""Turbulence metrics on signals with a known answer; the turbulence disturbance; the robustness perturbations."""

from __future__ import annotations

import numpy as np
import pytest

from svgpipe.control.disturbance import TurbulenceSpec, ramp_window
from svgpipe.control.robustness import PERTURBATIONS, Perturbation, perturbed
from svgpipe.control.svg import SvgSubsystem
from svgpipe.control.turbulence_metrics import exceedance_curve, exceedances, signal_metrics, turbulence_ratios
from svgpipe.physics.reference import Reference
from svgpipe.synth.paper_models import paper_eq14_model
from svgpipe.synth.svg_truth import paper_like_svg_truth
from svgpipe.synth.truth import SVG_SCHEDULING_FILTER

DT = 1e-3


def test_exceedances_of_a_sine():
    """A sine of amplitude A at f Hz crosses +a upward f times and -a downward f times per second, a < A."""
    t = np.arange(0, 10, DT)
    x = 2.0 * np.sin(2 * np.pi * 3.0 * t + 0.1)
    n = exceedances(x, np.array([0.5, 1.9, 2.1]), DT)
    np.testing.assert_allclose(n[:2], 6.0, rtol=0.02)
    assert n[2] == 0.0
    levels, curve = exceedance_curve(x, DT, rms_ref=np.sqrt(2.0))
    assert levels[0] == 0 and np.all(np.diff(curve) <= 1e-12)


def test_signal_metrics_and_ratios():
    t = np.arange(0, 10, DT)
    rng = np.random.default_rng(0)
    sig = {"dCL": rng.normal(0, 0.2, len(t)), "dCM": rng.normal(0, 0.05, len(t)), "h": np.zeros(len(t)),
           "theta": np.zeros(len(t))}
    theta = np.where(t > 5, 0.5, 0.0)
    m = signal_metrics(t, sig, theta, warmup=2.0)
    assert m["rms_dCL"] == pytest.approx(0.2, rel=0.03)
    assert m["p999_dCL"] == pytest.approx(0.2 * 3.29, rel=0.1)  # |N(0, s)|: 99.9 % at 3.29 s
    assert m["p999_dCL"] <= m["peak_dCL"]
    kept = sig["dCL"][t >= 2.0]
    assert (m["peak_dCL_up"], m["peak_dCL_down"]) == (kept.max(), -kept.min())
    assert m["peak_dCL"] == max(m["peak_dCL_up"], m["peak_dCL_down"])
    assert m["svg_travel_deg_per_s"] == pytest.approx(np.degrees(0.5) / 8.0, rel=1e-3)
    half = {k: v / 2 for k, v in sig.items()}
    m2 = signal_metrics(t, half, theta, warmup=2.0)
    rows = turbulence_ratios([({"controller": "open-loop", **m}, sig, t), ({"controller": "mpc", **m2}, half, t)],
                             DT, 2.0)
    assert rows[0]["rms_dCL_ratio"] == 1.0 and rows[1]["rms_dCL_ratio"] == pytest.approx(0.5)
    assert rows[1]["peak_dCL_up_ratio"] == pytest.approx(0.5) and rows[1]["peak_dCL_down_ratio"] == pytest.approx(0.5)
    assert rows[1]["exceedance_ratio_dCL"][1] < 0.2  # half the load crosses 2 open-loop RMS far less often


def test_the_turbulence_disturbance_is_seeded_faded_in_and_independent_of_the_length_asked():
    ref = Reference()
    spec = TurbulenceSpec("dryden", 1.5, 150.0, duration=5.0, seed=2)
    t = np.arange(5000) * DT
    u, du = spec.signal(t, ref)
    u2, _ = spec.signal(np.arange(5300) * DT, ref)
    np.testing.assert_array_equal(u, u2[:5000])
    assert u[0] == 0.0 and np.array_equal(ramp_window(t, 1.0)[t >= 1.0], np.ones(np.sum(t >= 1.0)))
    np.testing.assert_allclose(du[1:-1], (u[2:] - u[:-2]) / (2 * DT))
    other, _ = TurbulenceSpec("dryden", 1.5, 150.0, duration=5.0, seed=3).signal(t, ref)
    assert not np.allclose(u, other)
    assert spec.t_end(ref) == 5.0 and spec.exact(ref) is None and spec.label == "dryden-1.5-s2"
    with pytest.raises(ValueError, match="duration"):
        TurbulenceSpec("dryden", 1.0, 1.0, duration=1.0)


def test_perturbed_plants_scale_what_they_say():
    gust = paper_eq14_model()
    svg = SvgSubsystem(paper_like_svg_truth(), SVG_SCHEDULING_FILTER, gust.reference)
    g2, s2, noise = perturbed(gust, svg, Perturbation("x", frequency=1.1, damping=0.9, svg_gain=0.8, noise=True))
    assert g2.structure.omega_h == pytest.approx(1.1 * gust.structure.omega_h)
    assert g2.structure.zeta_theta == pytest.approx(0.9 * gust.structure.zeta_theta)
    x, p = np.array([0.01, -0.02]), np.array([0.3, 0.3])  # [p, u]
    np.testing.assert_allclose(s2.loads(x, p), 0.8 * svg.loads(x, p))
    assert noise and noise["dCL"] > 0
    assert perturbed(gust, svg, PERTURBATIONS[0])[2] is None
    assert {q.name for q in PERTURBATIONS} >= {"freq-10%", "freq+10%", "damping-10%", "damping+10%",
                                                "svg-gain-20%", "svg-gain+20%", "noise"}
