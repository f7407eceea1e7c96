"""The closed loop against control/closed_loop.py's docstrings, typed in here (issue 33; mutmut on
control/closed_loop.py): the gust spec's defaults, limits and label; the loop (measure at t_n, the preview from
t_n, the plant advanced to t_(n+1) with the command); the measurement noise the controller sees, seeded, and the
true signals in the result; the batch path of a measurement-free controller equal to stepping; a period that
differs from the plant's refused."""

from __future__ import annotations

import math
import re

import numpy as np
import pytest

from svgpipe.control.closed_loop import EASA_AMPLITUDE, GustSpec, simulate_closed_loop, time_grid
from svgpipe.control.mpc import SolveStats
from svgpipe.control.plant import MEASURED, CoupledPlant
from svgpipe.control.svg import SvgSubsystem
from svgpipe.synth.truth import SVG_SCHEDULING_FILTER, resolve_truth

TRUTH = resolve_truth("paper-eq14")
REF = TRUTH.reference
SVG = SvgSubsystem(TRUTH.lpv, SVG_SCHEDULING_FILTER, REF)
DT = 2e-3


def test_the_gust_specs_defaults_and_label():
    g = GustSpec(0.4, -1)
    assert (g.amplitude, g.t0, g.tail) == (EASA_AMPLITUDE, 0.5, 1.0) and EASA_AMPLITUDE == 7.62
    assert g.label == "k0.4-" and GustSpec(1.25, 1).label == "k1.25+"
    assert g.t_end(REF) == pytest.approx(0.5 + 2 * (math.pi * REF.b / 0.4) / REF.u_inf, rel=1e-12)


@pytest.mark.parametrize(("kw", "message"), [
    ({"k": 0.0}, "gust k must be > 0, got 0.0"), ({"k": math.inf}, "gust k must be > 0, got inf"),
    ({"k": math.nan}, "gust k must be > 0, got nan"), ({"sign": 0}, "gust sign must be +1 or -1, got 0"),
    ({"sign": 2}, "gust sign must be +1 or -1, got 2"),
    ({"amplitude": 0.0}, "gust amplitude must be > 0 (m/s), got 0.0"),
    ({"amplitude": math.inf}, "gust amplitude must be > 0 (m/s), got inf"),
])
def test_a_bad_gust_spec_is_refused_naming_the_value(kw, message):
    GustSpec(0.3, 1, amplitude=0.5)  # a weak gust is a gust
    args = {"k": 0.3, "sign": 1, **kw}
    with pytest.raises(ValueError, match="^" + re.escape(message) + "$"):
        GustSpec(**args)


class Recorder:
    """A controller that records what it is given and commands a fixed ramp."""

    def __init__(self, preview_steps: int = 3, uses_measurements: bool = True) -> None:
        self.dt, self.preview_steps, self.uses_measurements = DT, preview_steps, uses_measurements
        self.reset()

    def reset(self) -> None:
        self.seen, self.previews, self.stats, self._n = [], [], SolveStats(), 0

    def step(self, y, preview):
        self.seen.append(None if y is None else dict(y))
        self.previews.append(np.array(preview, dtype=float))
        self._n += 1
        return min(0.002 * self._n, 0.6)


def test_the_loop_measures_previews_and_commands_period_by_period():
    gust = GustSpec(0.8, 1, t0=0.01, tail=0.05)
    plant = CoupledPlant(TRUTH.gust_model, SVG, DT)
    ctrl = Recorder()
    res = simulate_closed_loop(ctrl, plant, gust)
    t = time_grid(gust, REF, DT)
    n_t = len(t)
    np.testing.assert_array_equal(res.t, t)
    assert len(ctrl.seen) == n_t - 1  # no command after the last level
    ug, _ = gust.signal(np.arange(n_t + 3) * DT, REF)
    for n, p in enumerate(ctrl.previews):
        np.testing.assert_array_equal(p, ug[n:n + 3])
    np.testing.assert_allclose(res.theta_svg, [0.0] + [min(0.002 * (n + 1), 0.6) for n in range(n_t - 1)],
                               rtol=1e-12)
    for n, y in enumerate(ctrl.seen):  # the controller saw the true signals at t_n
        assert y == {k: res.signals[k][n] for k in MEASURED}
    np.testing.assert_array_equal(res.u_g, ug[:n_t])
    assert res.stats is ctrl.stats


def test_the_noise_is_what_the_controller_sees_and_not_what_the_result_holds():
    gust = GustSpec(0.8, 1, t0=0.01, tail=0.02)
    std = {"dCL": 0.01, "h": 1e-3}
    clean = simulate_closed_loop(Recorder(), CoupledPlant(TRUTH.gust_model, SVG, DT), gust)
    ctrl = Recorder()
    noisy = simulate_closed_loop(ctrl, CoupledPlant(TRUTH.gust_model, SVG, DT), gust, noise=(std, 7))
    for k in MEASURED:  # the commands do not depend on y: the plants are the same
        np.testing.assert_array_equal(noisy.signals[k], clean.signals[k])
    rng = np.random.default_rng(7)
    for n, y in enumerate(ctrl.seen):
        for k in y:  # in the measurement's order, one draw per signal, zero std for the unnamed ones
            assert y[k] == clean.signals[k][n] + std.get(k, 0.0) * rng.standard_normal()


def test_a_measurement_free_controller_in_one_batch_equals_stepping():
    gust = GustSpec(0.5, 1, t0=0.01, tail=0.05)
    batch = simulate_closed_loop(Recorder(uses_measurements=False), CoupledPlant(TRUTH.gust_model, SVG, DT), gust)
    stepped = simulate_closed_loop(Recorder(), CoupledPlant(TRUTH.gust_model, SVG, DT), gust)
    np.testing.assert_array_equal(batch.theta_svg, stepped.theta_svg)
    for k in MEASURED:
        scale = np.max(np.abs(stepped.signals[k]))
        assert np.max(np.abs(batch.signals[k] - stepped.signals[k])) <= 1e-10 * scale, k


def test_a_controller_period_other_than_the_plants_is_refused():
    ctrl = Recorder()
    with pytest.raises(ValueError, match=r"^controller period 0\.002 s and plant step 0\.001 s differ$"):
        simulate_closed_loop(ctrl, CoupledPlant(TRUTH.gust_model, SVG, 1e-3), GustSpec(0.5, 1))
    ctrl.dt = DT * (1 + 1e-13)  # round-off is not a difference
    simulate_closed_loop(ctrl, CoupledPlant(TRUTH.gust_model, SVG, DT), GustSpec(0.5, 1, t0=0.01, tail=0.01))
    ctrl.dt = DT * (1 + 1e-11)  # more than 1e-12 relative is
    with pytest.raises(ValueError, match="differ$"):
        simulate_closed_loop(ctrl, CoupledPlant(TRUTH.gust_model, SVG, DT), GustSpec(0.5, 1))


def test_in_turbulence_the_plant_takes_the_gust_samples_of_each_level():
    """No analytic form (TurbulenceSpec.exact is None): the plant is forced by the samples u_g(t_n) -- stepping
    from the first level's and batch alike -- and the loop hands the controller the same samples as preview."""
    import dataclasses

    from svgpipe.control.disturbance import TurbulenceSpec

    spec = TurbulenceSpec("dryden", 2.0, 150.0, duration=0.3, ramp=0.02, warmup=0.05, seed=3)
    gm = TRUTH.gust_model
    j = gm.model.terms.index("ug_dot_uinf")
    coef = gm.model.coefficients.copy()
    coef[:, j] = 0.05, -0.01  # u_g' acts too (the Eq.-14 truth's coefficient of it is zero)
    gm = dataclasses.replace(gm, model=dataclasses.replace(gm.model, coefficients=coef))
    batch = simulate_closed_loop(Recorder(uses_measurements=False), CoupledPlant(gm, SVG, DT), spec)
    ctrl = Recorder()
    stepped = simulate_closed_loop(ctrl, CoupledPlant(gm, SVG, DT), spec)
    n_t = len(stepped.t)
    ug, _ = spec.signal(np.arange(n_t + 3) * DT, REF)
    assert np.max(np.abs(ug)) > 0.5
    for n, p in enumerate(ctrl.previews):
        np.testing.assert_array_equal(p, ug[n:n + 3])
    for k in MEASURED:
        scale = np.max(np.abs(stepped.signals[k]))
        assert np.max(np.abs(batch.signals[k] - stepped.signals[k])) <= 1e-10 * scale, k


def test_a_gust_spec_and_a_result_are_values():
    import dataclasses

    with pytest.raises(dataclasses.FrozenInstanceError):
        GustSpec(0.5, 1).k = 0.6  # type: ignore[misc]
    res = simulate_closed_loop(Recorder(), CoupledPlant(TRUTH.gust_model, SVG, DT), GustSpec(0.8, 1, t0=0.01,
                                                                                             tail=0.01))
    with pytest.raises(dataclasses.FrozenInstanceError):
        res.t = None  # type: ignore[misc]
