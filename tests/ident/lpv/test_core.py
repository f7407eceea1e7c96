"""``ident.lpv.core.retain_freed_memory``: freed blocks stay in the process, so a fit's next temporaries reuse pages
already touched (glibc only)."""

from __future__ import annotations

import platform
import resource

import numpy as np
import pytest

from svgpipe.ident.lpv.core import retain_freed_memory


@pytest.mark.skipif(platform.system() != "Linux" or platform.libc_ver()[0] != "glibc", reason="glibc's mallopt")
def test_freed_temporaries_are_reused_without_new_page_faults():
    """Four 12 MB temporaries alive at once, then freed, five times over: with glibc's defaults each round maps or
    regrows fresh pages (~10,000 faults in all, measured), with the memory kept almost none."""
    retain_freed_memory()
    retain_freed_memory()  # once per process: a second call changes nothing
    size = 12 << 20

    def work() -> float:
        a, b, c = np.ones(size // 8), np.ones(size // 8), np.ones(size // 8)
        return float((a + b + c).sum())

    work()
    before = resource.getrusage(resource.RUSAGE_SELF).ru_minflt
    for _ in range(5):
        work()
    faults = resource.getrusage(resource.RUSAGE_SELF).ru_minflt - before
    assert faults < 0.05 * 5 * 4 * size / 4096  # fresh pages: 3072 faults per temporary


# --- fit_support, _start and transfer_theta against their docstrings (issue 33; mutmut on ident/lpv/core.py) ---

def _fit_cases():
    """Two SVG schedules of the paper-like truth, p = u = z_K(theta_SVG): (t, P (n_t, 1), u, y) each."""
    from svgpipe.synth.svg_truth import SVG_SCHEDULES, paper_like_svg_truth, svg_angle, synthetic_svg_case

    t = np.arange(0.0, 0.6 + 1e-9, 2e-3)
    out = []
    for knots in list(SVG_SCHEDULES.values())[:2]:
        tt, p, u, y = synthetic_svg_case(paper_like_svg_truth(), t, svg_angle(t, knots))
        out.append((tt, np.asarray(p).reshape(len(tt), 1), np.asarray(u).reshape(len(tt)), y))
    return out


@pytest.fixture(scope="module")
def one_run():
    from svgpipe.ident.lpv.core import fit_support
    from svgpipe.ident.lpv.problem import LpvSupport

    cases = _fit_cases()
    fit = fit_support(cases, 2, LpvSupport(("A",)), p_points=np.array([[0.0], [1.5]]), stability_margin=0.0,
                      init_A=np.diag([-5.0, -20.0]), max_nfev=4)
    counted = (fit.n_evals, fit.n_jacobians, fit.problem.n_evals, fit.problem.n_jacobians)
    return cases, fit, counted


def test_one_start_runs_to_max_nfev_counts_its_evaluations_and_reports_its_cost(one_run):
    """From ``init_A`` (one run of up to ``max_nfev`` residual evaluations): the counters are that run's, the cost
    is sum(residuals^2) at the result (scipy's cost is half of it), no offset by default, the companion form."""
    from svgpipe.ident.lpv.param import CompanionParametrisation

    _, fit, (n_evals, n_jac, prob_evals, prob_jac) = one_run
    assert 0 < n_evals == prob_evals <= 5 and 0 < n_jac == prob_jac
    assert fit.cost == pytest.approx(float(np.sum(fit.problem.residuals(fit.theta) ** 2)), rel=1e-12)
    assert not np.any(fit.offset) and isinstance(fit.problem.param, CompanionParametrisation)


@pytest.mark.parametrize("form", ["companion", "modal"])
def test_a_start_has_the_poles_of_its_matrix(one_run, form):
    from svgpipe.ident.lpv.core import _start

    _, fit, _ = one_run
    A = np.array([[-3.0, 40.0], [-40.0, -3.0]])
    prob, theta = _start(fit.problem, A, form)
    A0, Ap, _, Bp = prob.state_matrices(theta)
    np.testing.assert_allclose(np.sort_complex(np.linalg.eigvals(A0)), np.sort_complex(np.linalg.eigvals(A)),
                               rtol=1e-10)
    assert not Ap.any() and not Bp.any()  # the scheduled blocks start at zero
    with pytest.raises(ValueError, match="^unknown parametrization 'other'$"):
        _start(fit.problem, A, "other")


def test_a_warm_start_copies_the_shared_blocks_and_zeros_the_new_ones(one_run):
    from svgpipe.ident.lpv.core import transfer_theta
    from svgpipe.ident.lpv.problem import LpvSupport, OutputErrorProblem

    cases, fit, _ = one_run
    wider = OutputErrorProblem(cases, fit.problem.param, LpvSupport(("AB",)), np.array([[0.0], [1.5]]), 0.0, 10.0,
                               False)
    theta = transfer_theta(fit, wider)
    A0, Ap, B0, Bp = wider.state_matrices(theta)
    wA0, wAp, wB0, _ = fit.problem.state_matrices(fit.theta)
    np.testing.assert_array_equal(A0, wA0)
    np.testing.assert_array_equal(B0, wB0)
    np.testing.assert_array_equal(Ap, wAp)  # the A block of the signal both supports free: copied
    assert not Bp.any()  # its B block is new: zero
    from svgpipe.ident.lpv.param import CompanionParametrisation

    three = OutputErrorProblem(cases, CompanionParametrisation(3, 1.0), LpvSupport(("AB",)), np.array([[0.0]]), 0.0,
                               10.0, False)
    with pytest.raises(ValueError, match="^warm start has 2 states, the problem 3$"):
        transfer_theta(fit, three)


def test_screened_starts_run_the_screening_budget_then_the_best_continues(monkeypatch):
    """Several starts: each runs ``screen_nfev`` evaluations; the best (lowest cost, the first on a tie) continues
    from its end point for ``max_nfev`` when the budget stopped it (status 0); the counters add every run's."""
    import svgpipe.ident.lpv.core as core
    from svgpipe.ident.lpv.problem import LpvSupport

    calls = []
    real = core._least_squares

    def recording(prob, theta0, max_nfev, tol):
        before = (prob.n_evals, prob.n_jacobians)
        sol = real(prob, theta0, max_nfev, tol)
        calls.append((prob, max_nfev, theta0.copy(), sol, prob.n_evals - before[0], prob.n_jacobians - before[1]))
        return sol

    monkeypatch.setattr(core, "_least_squares", recording)
    fit = core.fit_support(_fit_cases(), 2, LpvSupport(("A",)), p_points=np.array([[0.0], [1.5]]),
                           stability_margin=0.0, n_starts=2, screen_nfev=2, max_nfev=3)
    screening = [c for c in calls if c[1] == 2]
    assert len(screening) == len(calls) - (1 if calls[-1][1] == 3 else 0) >= 2
    costs = [c[3].cost for c in screening]
    best = screening[int(np.argmin(costs))]
    if best[3].status == 0:  # the budget stopped it: it continues
        prob, nfev, theta0, *_ = calls[-1]
        assert nfev == 3 and prob is best[0] and np.array_equal(theta0, best[3].x) and fit.problem is best[0]
    assert fit.n_evals == sum(c[4] for c in calls) and fit.n_jacobians == sum(c[5] for c in calls)


def test_a_warm_fit_is_one_run_from_the_transferred_parameters(one_run, monkeypatch):
    import svgpipe.ident.lpv.core as core
    from svgpipe.ident.lpv.problem import LpvSupport

    cases, fit, _ = one_run
    calls = []
    real = core._least_squares
    monkeypatch.setattr(core, "_least_squares", lambda prob, theta0, n, tol: calls.append((theta0.copy(), n)) or
                        real(prob, theta0, n, tol))
    warm = core.fit_support(cases, 2, LpvSupport(("AB",)), p_points=np.array([[0.0], [1.5]]), stability_margin=0.0,
                            warm=fit, max_nfev=2)
    (theta0, n), = calls
    assert n == 2 and np.array_equal(theta0, core.transfer_theta(fit, warm.problem))


def test_a_support_fit_is_a_value(one_run):
    import dataclasses

    _, fit, _ = one_run
    with pytest.raises(dataclasses.FrozenInstanceError):
        fit.cost = 0.0  # type: ignore[misc]


def test_a_warm_start_copies_a_b_block_and_zeros_a_new_a_block(one_run):
    from svgpipe.ident.lpv.core import fit_support, transfer_theta
    from svgpipe.ident.lpv.problem import LpvSupport, OutputErrorProblem

    cases, fit, _ = one_run
    only_b = fit_support(cases, 2, LpvSupport(("B",)), p_points=np.array([[0.0], [1.5]]), stability_margin=0.0,
                         init_A=np.diag([-5.0, -20.0]), max_nfev=3)
    _, wAp, wB0, wBp = only_b.problem.state_matrices(only_b.theta)
    assert wBp.any()
    both = OutputErrorProblem(cases, only_b.problem.param, LpvSupport(("AB",)), np.array([[0.0], [1.5]]), 0.0, 10.0,
                              False)
    _, Ap, B0, Bp = both.state_matrices(transfer_theta(only_b, both))
    assert Ap.shape == (1, 2, 2) and not Ap.any()  # the new A block: zeros of n x n
    np.testing.assert_array_equal(Bp, wBp)
    np.testing.assert_array_equal(B0, wB0)


def test_the_documented_defaults_reach_the_optimiser(monkeypatch):
    """fit_support's docstring: 3 screened starts of 10 evaluations, the best continued to 100, tol 1e-10, the
    hinge weight 10; the starts scored without the margin and with the weight 10. The optimiser is replaced by one
    that stops at once with the budget spent (status 0, each run's cost its number), so only the calls are looked
    at."""
    import types

    import svgpipe.ident.lpv.core as core
    from svgpipe.ident.lpv.problem import LpvSupport

    problems, starts, runs = [], [], []
    real_problem, real_starts = core.OutputErrorProblem, core.screened_starts

    def problem(cases, param, support, p_points, margin, weight, offset):
        problems.append((margin, weight))
        return real_problem(cases, param, support, p_points, margin, weight, offset)

    def screened(prob, cases, lti_kw, n_starts, start_poles):
        starts.append((prob.margin, prob.stab_w, n_starts))
        return real_starts(prob, cases, lti_kw, n_starts, start_poles)

    def least_squares(prob, theta0, max_nfev, tol):
        runs.append((max_nfev, tol, prob.margin, prob.stab_w))
        return types.SimpleNamespace(x=theta0.copy(), cost=float(len(runs)), status=0, success=False, message="")

    monkeypatch.setattr(core, "OutputErrorProblem", problem)
    monkeypatch.setattr(core, "screened_starts", screened)
    monkeypatch.setattr(core, "_least_squares", least_squares)
    core.fit_support(_fit_cases(), 2, LpvSupport(("A",)), p_points=np.array([[0.0], [1.5]]), stability_margin=0.3)
    assert problems == [(0.3, 10.0), (0.0, 10.0)]  # the fit's own problem, then the screening's
    assert starts == [(0.0, 10.0, 3)]
    assert runs[:-1] == [(10, 1e-10, 0.3, 10.0)] * 3  # three screened runs on the fit's problem (with its margin)
    assert runs[-1] == (100, 1e-10, 0.3, 10.0)  # the best (the first: the lowest cost) continued


def test_the_tolerance_is_ftol_xtol_and_gtol_alike(monkeypatch):
    import types

    import scipy.optimize

    import svgpipe.ident.lpv.core as core
    from svgpipe.ident.lpv.problem import LpvSupport

    seen = []

    def scipy_lsq(fun, x0, **kw):
        seen.append({k: kw[k] for k in ("ftol", "xtol", "gtol", "max_nfev", "method", "x_scale")})
        return types.SimpleNamespace(x=x0.copy())

    monkeypatch.setattr(scipy.optimize, "least_squares", scipy_lsq)
    prob = core.OutputErrorProblem(_fit_cases(), core.CompanionParametrisation(2, 1.0), LpvSupport(("A",)),
                                   np.array([[0.0]]), 0.0, 10.0, False)
    core._least_squares(prob, np.zeros(prob.n_theta), 7, 3e-9)
    assert seen == [{"ftol": 3e-9, "xtol": 3e-9, "gtol": 3e-9, "max_nfev": 7, "method": "trf", "x_scale": "jac"}]
