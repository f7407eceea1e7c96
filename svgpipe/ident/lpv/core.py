"""One output-error fit of an LPV model with a given support (which scheduled blocks are free).

Starts: the OKID/ERA poles and generic pole sets, each scored by one residual evaluation; the best
``n_starts`` get ``screen_nfev`` iterations, the best of those runs to convergence (``ident.lpv.starts``). Or a
warm start from a previous fit of a neighbouring support (the selection's refits). The optimiser is
``scipy.optimize.least_squares`` (trust-region reflective, Jacobian scaling) with the exact Jacobian of
``ident.lpv.problem``.
"""

from __future__ import annotations

import contextlib
import ctypes
from collections.abc import Sequence
from dataclasses import dataclass, field

import numpy as np

from svgpipe.ident.lpv.param import CompanionParametrisation, LpvParametrisation, modal_form
from svgpipe.ident.lpv.problem import LpvSupport, OutputErrorProblem
from svgpipe.ident.lpv.sensitivity import ScheduledCase
from svgpipe.ident.lpv.starts import screened_starts
from svgpipe.physics.lpv import MultiLpvModel

_MEMORY_RETAINED: list[bool] = []


def retain_freed_memory() -> None:
    """Let glibc's malloc keep freed memory for reuse in this process instead of handing it back to the system
    (once per process; nothing elsewhere). A fit allocates the same few-megabyte temporaries thousands of times
    (step maps, Frechet derivatives, sensitivities); by default each comes as fresh pages (mmap, or a heap top
    trimmed after the last free) that the kernel zeroes on first touch, which cost as much as the arithmetic (the
    sensitivities of a 4-state fit 1.6x slower, measured). The process keeps its peak memory; no number changes."""
    if _MEMORY_RETAINED:
        return
    _MEMORY_RETAINED.append(True)
    try:
        mallopt = ctypes.CDLL(None).mallopt
    except (OSError, AttributeError):  # pragma: no cover - not glibc
        return
    m_trim_threshold, m_top_pad, m_mmap_threshold = -1, -2, -3  # glibc's malloc.h
    mallopt(m_mmap_threshold, 32 << 20)  # its maximum: below it, blocks come from the heap
    mallopt(m_trim_threshold, 1 << 30)
    mallopt(m_top_pad, 64 << 20)


def single_threaded_blas() -> contextlib.AbstractContextManager:
    """Limit BLAS to one thread while fitting: the work is thousands of tiny matrix products, for which
    OpenBLAS threading only adds overhead (5x slower fits measured on 2 busy cores). Uses threadpoolctl when
    it is installed (it comes with scikit-learn, a pysindy dependency), else does nothing. Also
    ``retain_freed_memory`` (every LPV fit, search and check runs inside this)."""
    retain_freed_memory()
    try:
        from threadpoolctl import threadpool_limits
    except ImportError:  # pragma: no cover - optional
        return contextlib.nullcontext()
    return threadpool_limits(limits=1, user_api="blas")


@dataclass(frozen=True)
class SupportFit:
    """Result of ``fit_support``: the model over all candidate signals (zero blocks outside the support), the
    state parameters theta of its problem, cost = mean over cases and outputs of sum |y - yhat|^2 / sum |y|^2
    plus the stability penalty, and the optimiser's counters (residual and Jacobian evaluations). ``offset``:
    the constant output offset (n_y,) fitted with the output matrices (zeros unless the problem has one; not part
    of ``model``)."""

    n_states: int
    support: LpvSupport
    model: MultiLpvModel
    theta: np.ndarray
    cost: float
    success: bool
    message: str
    n_evals: int
    n_jacobians: int
    problem: OutputErrorProblem = field(repr=False)
    offset: np.ndarray | None = None


def _least_squares(problem: OutputErrorProblem, theta0: np.ndarray, max_nfev: int, tol: float):
    import scipy.optimize  # lazy: scipy.optimize costs CLI start-up

    return scipy.optimize.least_squares(
        problem.residuals, theta0, jac=problem.jacobian, method="trf", x_scale="jac", ftol=tol, xtol=tol,
        gtol=tol, max_nfev=max_nfev,
    )


def _start(problem: OutputErrorProblem, A: np.ndarray, parametrisation: str
           ) -> tuple[OutputErrorProblem, np.ndarray]:
    """The problem reparametrised around the start matrix A, and the start theta (scheduled blocks zero)."""
    n = A.shape[0]
    param: LpvParametrisation
    if parametrisation == "modal":
        param, Am, _, _, _ = modal_form(A, np.eye(n)[:, -1:], np.zeros((1, n)), np.zeros((1, 1)))
    elif parametrisation == "companion":
        param, Am = CompanionParametrisation.for_matrix(A), A
    else:
        raise ValueError(f"unknown parametrization {parametrisation!r}")
    prob = problem.reparametrised(param)
    return prob, np.concatenate([param.params(Am), np.zeros(prob.n_theta - n)])


def fit_support(
    cases: Sequence[ScheduledCase],
    n_states: int,
    support: LpvSupport,
    *,
    p_points: np.ndarray,
    stability_margin: float,
    stability_weight: float = 10.0,
    init_A: np.ndarray | None = None,
    warm: SupportFit | None = None,
    n_starts: int = 3,
    screen_nfev: int = 10,
    max_nfev: int = 100,
    tol: float = 1e-10,
    parametrisation: str = "companion",
    lti_kw: dict | None = None,
    offset: bool = False,
    start_poles: Sequence[np.ndarray] | None = None,
) -> SupportFit:
    """Output-error fit of the LPV model with ``n_states`` states and the free blocks of ``support``.

    cases: (t, P (n_t, n_p), u (n_t,), y (n_t, n_y)), every case from rest; p_points (k, n_p): scheduling
    points of the frozen-stability penalty, whose hinge acts on max Re eig(A(p)) + stability_margin (1/s).
    Start from ``warm`` (a fit with the same n_states: its parametrisation and the values of the blocks both
    supports free, new blocks at zero; one run of up to ``max_nfev``), from ``init_A`` (its poles), or from
    the screened starts (module docstring). ``max_nfev``/``screen_nfev`` count residual evaluations of
    least_squares; every iteration also costs one exact Jacobian (about four residual evaluations).
    ``offset``: fit a constant output offset shared by all cases (``ident.lpv.problem``); ``start_poles``: the
    candidate pole sets of the screened starts (default ``ident.lpv.starts.candidate_poles`` of the cases).

    Defaults (every fit of the lpv stage uses them): ``n_starts`` = 3 screened starts of ``screen_nfev`` = 10
    residual evaluations each, the best continued to ``max_nfev`` = 100; ``tol`` = 1e-10 is least_squares' ftol,
    xtol and gtol alike; the frozen-stability hinge's ``stability_weight`` = 10. The starts are scored on the
    problem without the margin (0) and with the weight 10 (a start is judged by its fit, a mildly unstable one
    not thrown away before its first iterations). The problem's placeholder parametrisation (companion, omega 1)
    is replaced by every run's own (the start's matrix, or the warm fit's).
    """
    base = OutputErrorProblem(cases, CompanionParametrisation(n_states, 1.0), support, p_points,
                              stability_margin, stability_weight, offset)
    runs: list[tuple[OutputErrorProblem, np.ndarray]]
    if warm is not None:
        prob = base.reparametrised(warm.problem.param)
        runs = [(prob, transfer_theta(warm, prob))]
    elif init_A is not None:
        runs = [_start(base, np.asarray(init_A, dtype=float), parametrisation)]
    else:
        screen = OutputErrorProblem(cases, base.param, support, p_points, 0.0, 10.0, offset)
        starts = screened_starts(screen, cases, dict(lti_kw or {}), n_starts, start_poles)
        runs = [_start(base, A, parametrisation) for A in starts]
    best = None
    n_evals = n_jac = 0
    for prob, theta0 in runs:
        sol = _least_squares(prob, theta0, screen_nfev if len(runs) > 1 else max_nfev, tol)
        n_evals, n_jac = n_evals + prob.n_evals, n_jac + prob.n_jacobians
        if best is None or sol.cost < best[0].cost:
            best = (sol, prob)
    assert best is not None
    sol, prob = best
    if len(runs) > 1 and sol.status == 0:  # stopped by the screening budget: continue (its Jacobian is kept)
        prob.n_evals = prob.n_jacobians = 0
        sol = _least_squares(prob, sol.x, max_nfev, tol)
        n_evals, n_jac = n_evals + prob.n_evals, n_jac + prob.n_jacobians
    _, coef = prob.outputs(prob.simulate(sol.x).x)
    return SupportFit(n_states, support, prob.model(sol.x), sol.x.copy(), float(2.0 * sol.cost),
                      bool(sol.success), str(sol.message), n_evals, n_jac, prob, prob.output_offset(coef))


def transfer_theta(warm: SupportFit, problem: OutputErrorProblem) -> np.ndarray:
    """Start parameters for ``problem`` from a fit of another support with the same states and
    parametrisation: A0/B0 parameters and every scheduled state block free in both are copied, new ones are 0."""
    if warm.n_states != problem.n:
        raise ValueError(f"warm start has {warm.n_states} states, the problem {problem.n}")
    n = problem.n
    A0, Ap, B0, Bp = warm.problem.state_matrices(warm.theta)
    values = {}
    for k, i in enumerate(warm.problem.used):
        values[(i, "A")] = Ap[k].ravel()
        values[(i, "B")] = Bp[k, :, 0]
    theta = [warm.theta[:n]]
    for k, block in problem.state_blocks:
        i = problem.used[k]
        size = n * n if block == "A" else n
        theta.append(values.get((i, block), np.zeros(size)) if (i, block) in warm.support.state_blocks()
                     else np.zeros(size))
    return np.concatenate(theta)
