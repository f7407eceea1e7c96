"""Output-error fit of the Eq.-18 LPV model of the SVG residual loads, and the sweep over the number of states.

Data: cases (t, p, u, y): t in s (strictly increasing), p (n_t,) and u (n_t,) in rad (the Kuessner-filtered
theta_SVG for both, in the paper), y (n_t, n_y) = [dC_L, dC_M]. Every case starts at rest (x(t0) = 0).

Parametrization (removes the state-coordinate non-uniqueness):
- A0 = omega * companion(alpha), B0 = omega * e_n (controllable canonical form, ``CompanionStructure``): n free
  coefficients alpha of the characteristic polynomial of A0 / omega, with omega (1/s) the geometric mean of the
  initial poles' magnitudes. It passes smoothly through double and complex poles (a modal parametrization,
  ``ModalStructure``, is also available but stalls where two real poles meet);
- A1 (n x n) and B1 (n) free;
- C0, C1, D0, D1 are eliminated by variable projection: for given state matrices the simulated states x(t)
  are fixed and y is linear in (C0, C1, D0, D1), so they are solved by weighted linear least squares inside
  the residual (Golub-Pereyra); ``scipy.optimize.least_squares`` sees only the state parameters.
Residuals are weighted per case and output by 1/sqrt(int y^2), so the cost is the Eq.-11 mean of
int |y - yhat|^2 / int |y|^2; a hinge penalty on max Re eig(A0 + p A1) over the observed p range keeps the
frozen A(p) stable (with a margin of 0.5 / record length). Starts: the OKID/ERA poles (``ident.lti``) and
generic pole sets, each scored by one residual evaluation; the best 3 get 10 iterations, the best of those
runs to convergence (a single OKID/ERA start fails with measurement noise). Jacobians by finite differences.
The fitted model is returned in real modal coordinates of A0 (``to_modal``) when A0 has
distinct eigenvalues, else in the companion coordinates. With ``scheduled=False`` the same machinery fits the
best LTI model (A1 = B1 = C1 = D1 = 0) in the output-error sense, which is the fair LTI baseline.
"""

from __future__ import annotations

import contextlib
from collections.abc import Iterable, Sequence
from dataclasses import dataclass, field

import numpy as np

from svgpipe.ident.lti import ResponseMismatch, fit_lti, response_mismatch
from svgpipe.physics.lpv import (
    LpvModel,
    frozen_poles_zeros,
    frozen_spectral_abscissa,
    is_frozen_stable,
    simulate_lpv,
    transform_lpv,
)

LpvCase = tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray]  # (t, p, u, y)


def single_threaded_blas() -> contextlib.AbstractContextManager:
    """Limit BLAS to one thread while fitting: the work is thousands of tiny matrix products, for which
    OpenBLAS threading only adds overhead (5x slower fits measured on 2 busy cores). Uses threadpoolctl when
    it is installed (it comes with scikit-learn, a pysindy dependency), else does nothing."""
    try:
        from threadpoolctl import threadpool_limits
    except ImportError:  # pragma: no cover - optional
        return contextlib.nullcontext()
    return threadpool_limits(limits=1, user_api="blas")


@dataclass(frozen=True)
class ModalStructure:
    """Modal parametrization: which modes of A0 are real (1 state) and which complex pairs (2 states)."""

    kinds: tuple[str, ...]  # "real" | "complex"

    @property
    def n_states(self) -> int:
        return sum(1 if k == "real" else 2 for k in self.kinds)

    def a0_b0(self, theta: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        return modal_a0_b0(self, theta)

    def params(self, A: np.ndarray) -> np.ndarray:
        """Parameters of a matrix already in this modal form."""
        return modal_params(self, A)


@dataclass(frozen=True)
class CompanionStructure:
    """Controllable canonical parametrization A0 = omega * companion(alpha), B0 = omega * e_n (omega in 1/s).

    alpha = (c_0, ..., c_{n-1}): det(s I - A0/omega) = s^n + c_{n-1} s^{n-1} + ... + c_0."""

    n_states: int
    omega: float

    def a0_b0(self, theta: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        n = self.n_states
        A = np.zeros((n, n))
        A[np.arange(n - 1), np.arange(1, n)] = 1.0
        A[-1, :] = -np.asarray(theta[:n], dtype=float)
        B = np.zeros((n, 1))
        B[-1, 0] = 1.0
        return self.omega * A, self.omega * B

    def params(self, A: np.ndarray) -> np.ndarray:
        """alpha of any matrix A with the same eigenvalues (unstable ones reflected into the left half-plane)."""
        lam = np.linalg.eigvals(np.asarray(A, dtype=float)) / self.omega
        lam = np.where(lam.real >= 0, -np.abs(lam.real) - 1e-3 + 1j * lam.imag, lam)
        return np.real(np.poly(lam))[1:][::-1].copy()

    @classmethod
    def for_matrix(cls, A: np.ndarray) -> CompanionStructure:
        """omega = geometric mean of |eig(A)| (1 if A is zero)."""
        mags = np.abs(np.linalg.eigvals(np.asarray(A, dtype=float)))
        mags = mags[mags > 0]
        return cls(int(np.asarray(A).shape[0]), float(np.exp(np.mean(np.log(mags)))) if len(mags) else 1.0)


Structure = ModalStructure | CompanionStructure


@dataclass(frozen=True)
class LpvFit:
    """Result of ``fit_lpv``.

    nrmse: (n_cases, n_y) sqrt(int |y - yhat|^2 / int |y|^2) per case and output, same case order as the input.
    aic: 2 log(mean of nrmse^2) + 2 n_params (the form of the paper's Eq. 11).
    stable: frozen A(p) stable on the whole p_range (rad). n_function_evals: residual evaluations.
    """

    model: LpvModel
    n_states: int
    scheduled: bool
    nrmse: np.ndarray
    aic: float
    n_params: int
    stable: bool
    p_range: tuple[float, float]
    max_frozen_real_part: float
    n_function_evals: int
    n_samples: int
    success: bool
    message: str
    structure: Structure = field(repr=False)

    def metrics(self) -> dict:
        """JSON-ready fit metrics (floats and lists)."""
        return {
            "n_states": self.n_states,
            "scheduled": self.scheduled,
            "n_params": self.n_params,
            "aic": self.aic,
            "nrmse_per_case": [[float(v) for v in row] for row in self.nrmse],
            "mean_nrmse": float(np.mean(self.nrmse)),
            "frozen_stable": self.stable,
            "p_range_rad": [float(self.p_range[0]), float(self.p_range[1])],
            "max_frozen_real_part_per_s": self.max_frozen_real_part,
            "n_function_evals": self.n_function_evals,
            "optimizer_success": self.success,
            "optimizer_message": self.message,
        }


# --------------------------------------------------------------------------------------------------
# modal form and parameter vector
# --------------------------------------------------------------------------------------------------


def modal_form(
    A: np.ndarray, B: np.ndarray, C: np.ndarray, D: np.ndarray, *, return_transform: bool = False
) -> tuple:
    """Similarity transform x = T xm of a single-input LTI system to real modal form with B normalized as in
    the modal parametrization (1 per real mode, [1, 0] per complex block).
    Returns (structure, A, B, C, D), plus T when ``return_transform``."""
    A, B, C, D = (np.atleast_2d(np.asarray(m, dtype=float)) for m in (A, B, C, D))
    lam, V = np.linalg.eig(A)
    order = np.lexsort((np.abs(lam.imag), -lam.real))  # slow (least negative) first, deterministic
    lam, V = lam[order], V[:, order]
    cols, kinds = [], []
    used = np.zeros(len(lam), bool)
    for i, li in enumerate(lam):
        if used[i]:
            continue
        if abs(li.imag) <= 1e-9 * max(1.0, abs(li)):
            v = V[:, i].real if np.linalg.norm(V[:, i].real) > np.linalg.norm(V[:, i].imag) else V[:, i].imag
            cols.append(v)
            kinds.append("real")
            used[i] = True
        else:
            j = next(
                k for k in range(len(lam)) if not used[k] and k != i and abs(lam[k] - np.conj(li)) < 1e-6 * abs(li)
            )
            v = V[:, i] if li.imag > 0 else V[:, j]
            cols.extend([v.real, v.imag])
            kinds.append("complex")
            used[i] = used[j] = True
    T = np.column_stack(cols)
    Am = np.linalg.solve(T, A @ T)
    Bm = np.linalg.solve(T, B)
    # normalize B per mode
    S = np.eye(len(T))
    k = 0
    for kind in kinds:
        if kind == "real":
            b = Bm[k, 0]
            S[k, k] = b if abs(b) > 1e-12 else 1.0
            k += 1
        else:
            b1, b2 = Bm[k, 0], Bm[k + 1, 0]
            if np.hypot(b1, b2) > 1e-12:
                S[k : k + 2, k : k + 2] = [[b1, -b2], [b2, b1]]
            k += 2
    T2 = T @ S
    Am = np.linalg.solve(T2, A @ T2)
    Bm = np.linalg.solve(T2, B)
    if return_transform:
        return ModalStructure(tuple(kinds)), Am, Bm, C @ T2, D.copy(), T2
    return ModalStructure(tuple(kinds)), Am, Bm, C @ T2, D.copy()


def modal_a0_b0(structure: ModalStructure, theta_a: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """(A0, B0) of the modal parametrization from its n parameters: log(-lambda) per real mode,
    (log(-sigma), omega) per complex block; B0 = 1 per real mode, [1, 0] per complex block."""
    n = structure.n_states
    A0 = np.zeros((n, n))
    B0 = np.zeros((n, 1))
    k = j = 0
    for kind in structure.kinds:
        if kind == "real":
            A0[k, k] = -np.exp(theta_a[j])
            B0[k, 0] = 1.0
            k += 1
            j += 1
        else:
            s, w = -np.exp(theta_a[j]), theta_a[j + 1]
            A0[k : k + 2, k : k + 2] = [[s, w], [-w, s]]
            B0[k, 0] = 1.0
            k += 2
            j += 2
    return A0, B0


def modal_params(structure: ModalStructure, Am: np.ndarray) -> np.ndarray:
    """Inverse of ``modal_a0_b0`` for a modal A (unstable or zero real parts are clipped to a small negative)."""
    out = []
    k = 0
    floor = 1e-3 * max(1.0, float(np.max(np.abs(np.diag(Am)))))
    for kind in structure.kinds:
        if kind == "real":
            out.append(np.log(max(-Am[k, k], floor)))
            k += 1
        else:
            out.extend([np.log(max(-Am[k, k], floor)), Am[k, k + 1]])
            k += 2
    return np.array(out, dtype=float)


def _unpack(structure: Structure, theta: np.ndarray, scheduled: bool):
    n = structure.n_states
    na = n  # n parameters for (A0, B0) in both parametrizations
    A0, B0 = structure.a0_b0(theta[:na])
    if scheduled:
        A1 = theta[na : na + n * n].reshape(n, n)
        B1 = theta[na + n * n : na + n * n + n].reshape(n, 1)
    else:
        A1 = np.zeros((n, n))
        B1 = np.zeros((n, 1))
    return A0, A1, B0, B1


def _n_state_params(n: int, scheduled: bool) -> int:
    return n + (n * n + n if scheduled else 0)


def n_free_params(n_states: int, n_y: int = 2, scheduled: bool = True) -> int:
    """d of the AIC: state parameters (modal A0: n, A1: n^2, B1: n) + output parameters
    (C0, C1: n_y n each, D0, D1: n_y each); without scheduling only A0, C0 and D0."""
    out = n_y * (2 * n_states + 2) if scheduled else n_y * (n_states + 1)
    return _n_state_params(n_states, scheduled) + out


# --------------------------------------------------------------------------------------------------
# residuals with variable projection
# --------------------------------------------------------------------------------------------------


def _as_2d(a: np.ndarray) -> np.ndarray:
    a = np.asarray(a, dtype=float)
    return a[:, None] if a.ndim == 1 else a


def lstsq_tall(M: np.ndarray, b: np.ndarray) -> np.ndarray:
    """min ||M c - b|| for a tall, thin M by column-scaled normal equations plus one step of iterative
    refinement: ~0.05 ms against ~4 ms for ``np.linalg.lstsq``/QR on 4000 x 6 here (the inner solve of the
    variable projection runs for every residual evaluation)."""
    scale = np.sqrt(np.einsum("ij,ij->j", M, M))
    scale[scale == 0] = 1.0
    Ms = M / scale
    G = Ms.T @ Ms
    c = np.linalg.lstsq(G, Ms.T @ b, rcond=1e-14)[0]
    c = c + np.linalg.lstsq(G, Ms.T @ (b - Ms @ c), rcond=1e-14)[0]
    return c / scale


class _Problem:
    def __init__(
        self,
        cases: Sequence[LpvCase],
        structure: Structure,
        scheduled: bool,
        p_grid: np.ndarray,
        stability_margin: float,
        stability_weight: float,
    ) -> None:
        self.cases = [
            (np.asarray(t, float), np.asarray(p, float), np.asarray(u, float).reshape(-1), _as_2d(y))
            for t, p, u, y in cases
        ]
        self.structure = structure
        self.scheduled = scheduled
        self.p_grid = p_grid
        self.margin = stability_margin
        self.stab_w = stability_weight
        self.n_y = self.cases[0][3].shape[1]
        # per case and output weight 1/sqrt(sum y^2 * n_cases * n_y): sum of squares = mean normalized error
        n_terms = len(self.cases) * self.n_y
        self.w = [1.0 / np.sqrt(np.maximum(np.sum(y**2, axis=0), 1e-300) * n_terms) for *_, y in self.cases]
        self.n_evals = 0

    def regressors(self, x: np.ndarray, p: np.ndarray, u: np.ndarray) -> np.ndarray:
        if self.scheduled:
            return np.column_stack([x, p[:, None] * x, u, p * u])
        return np.column_stack([x, u])

    def states(self, theta: np.ndarray) -> tuple[list[np.ndarray], tuple[np.ndarray, ...]]:
        A0, A1, B0, B1 = _unpack(self.structure, theta, self.scheduled)
        n = self.structure.n_states
        dummy = LpvModel(A0, A1, B0, B1, np.zeros((1, n)), np.zeros((1, n)), np.zeros((1, 1)), np.zeros((1, 1)))
        xs = [simulate_lpv(dummy, t, p, u)[1] for t, p, u, _ in self.cases]
        return xs, (A0, A1, B0, B1)

    def solve_outputs(self, xs: list[np.ndarray]) -> np.ndarray:
        """Weighted LS output coefficients, (n_y, n_reg)."""
        Phis = [self.regressors(x, p, u) for x, (_, p, u, _) in zip(xs, self.cases, strict=True)]
        coefs = []
        for o in range(self.n_y):
            M = np.vstack([w[o] * Phi for Phi, w in zip(Phis, self.w, strict=True)])
            b = np.concatenate([w[o] * y[:, o] for (*_, y), w in zip(self.cases, self.w, strict=True)])
            coefs.append(lstsq_tall(M, b))
        return np.array(coefs)

    def model(self, theta: np.ndarray) -> LpvModel:
        xs, (A0, A1, B0, B1) = self.states(theta)
        coef = self.solve_outputs(xs)
        n = self.structure.n_states
        if self.scheduled:
            C0, C1, D0, D1 = coef[:, :n], coef[:, n : 2 * n], coef[:, 2 * n : 2 * n + 1], coef[:, 2 * n + 1 :]
        else:
            C0, D0 = coef[:, :n], coef[:, n:]
            C1, D1 = np.zeros_like(C0), np.zeros_like(D0)
        return LpvModel(A0, A1, B0, B1, C0, C1, D0, D1)

    def residuals(self, theta: np.ndarray) -> np.ndarray:
        self.n_evals += 1
        xs, (A0, A1, _, _) = self.states(theta)
        n_res = sum(len(t) for t, *_ in self.cases) * self.n_y
        if not all(np.all(np.isfinite(x)) and np.max(np.abs(x), initial=0.0) < 1e8 for x in xs):
            return np.full(n_res + len(self.p_grid), 1e3)
        coef = self.solve_outputs(xs)
        res = []
        for x, (_, p, u, y), w in zip(xs, self.cases, self.w, strict=True):
            yhat = self.regressors(x, p, u) @ coef.T
            res.append(((yhat - y) * w).ravel())
        if self.scheduled:
            A = A0[None] + self.p_grid[:, None, None] * A1[None]
            alpha = np.linalg.eigvals(A).real.max(axis=-1)
        else:
            alpha = np.full(len(self.p_grid), np.linalg.eigvals(A0).real.max())
        res.append(self.stab_w * np.maximum(alpha + self.margin, 0.0) / max(abs(A0).max(), 1.0))
        return np.concatenate(res)


# --------------------------------------------------------------------------------------------------
# public API
# --------------------------------------------------------------------------------------------------


def matrix_with_poles(poles: np.ndarray) -> np.ndarray:
    """A real companion matrix with the given (conjugate-closed) poles."""
    coeffs = np.real(np.poly(poles))[1:][::-1]
    return CompanionStructure(len(poles), 1.0).a0_b0(coeffs)[0]


def _lti_init(cases: Sequence[LpvCase], n_states: int, **lti_kw) -> tuple[np.ndarray, ...]:
    """A starting LTI (A, B, C, D); only its poles are used by ``fit_lpv``.

    OKID/ERA (``fit_lti``) of order n_states, else of the highest lower order that gives a stable real
    continuous model, padded with faster real poles; each tried on the full grid and then on grids decimated
    by 2, 5, 10 (noise makes OKID on a fine grid fit Nyquist-frequency poles). Last resort: real poles with
    time constants of 1/4, 1/12, ... of the record length."""
    lti_cases = [(t, u, y) for t, _, u, y in cases]
    n_y = np.atleast_2d(np.asarray(cases[0][3]).T).shape[0]
    ladder = [lti_kw.pop("decimate")] if "decimate" in lti_kw else [1, 2, 5, 10]
    poles: np.ndarray | None = None
    for dec in ladder:
        for r in range(n_states, 0, -1):
            try:
                f = fit_lti(lti_cases, r, decimate=dec, refine=False, **lti_kw)
            except (ValueError, np.linalg.LinAlgError):
                continue
            lam = np.linalg.eigvals(f.A)
            if np.max(lam.real) < 0:
                fastest = float(np.max(np.abs(lam)))
                poles = np.concatenate([lam, -fastest * 2.0 ** np.arange(1, n_states - r + 1)])
                break
        if poles is not None:
            break
    if poles is None:
        duration = float(np.asarray(cases[0][0])[-1] - np.asarray(cases[0][0])[0])
        poles = -(4.0 / duration) * 3.0 ** np.arange(n_states)
    A = matrix_with_poles(poles)
    B = np.zeros((n_states, 1))
    B[-1, 0] = 1.0
    return A, B, np.zeros((n_y, n_states)), np.zeros((n_y, 1))


def candidate_poles(cases: Sequence[LpvCase], n_states: int, lti_kw: dict) -> list[np.ndarray]:
    """Starting pole sets (1/s): the OKID/ERA poles, and generic sets -w r^k (r = 2, 5) and, for n >= 2, a
    complex pair -w (1/2 +- i sqrt(3)/2) plus real poles, for w log-spaced between 2/(record length) and a
    tenth of the Nyquist frequency."""
    cands = [np.linalg.eigvals(_lti_init(cases, n_states, **dict(lti_kw))[0])]
    t = np.asarray(cases[0][0], dtype=float)
    duration = float(t[-1] - t[0])
    dt = float(min(np.min(np.diff(np.asarray(c[0], dtype=float))) for c in cases))
    lo, hi = 2.0 / duration, 0.1 * np.pi / dt
    for w in np.geomspace(lo, hi, 10):
        for r in (2.0, 5.0):
            poles = -w * r ** np.arange(n_states)
            if -poles.min() <= 4.0 * hi:
                cands.append(poles.astype(complex))
        if n_states >= 2:
            pair = -w * np.array([0.5 + 0.866j, 0.5 - 0.866j])
            cands.append(np.concatenate([pair, -w * 3.0 ** np.arange(1, n_states - 1)]).astype(complex))
    return cands


def _screened_starts(
    cases: Sequence[LpvCase], n_states: int, p_grid: np.ndarray, scheduled: bool, lti_kw: dict, n_starts: int
) -> list[np.ndarray]:
    """The ``n_starts`` candidate pole sets (``candidate_poles``) with the lowest cost after one residual
    evaluation with A1 = B1 = 0 (C0, C1, D0, D1 solved), as A matrices. Screening many starts and refining a few
    is needed with measurement noise, where OKID/ERA returns Nyquist-frequency poles and the best LTI fit has an
    integrator pole, both poor starts (tests/ident/test_lpv_fit.py)."""
    scored = []
    for poles in candidate_poles(cases, n_states, lti_kw):
        A = matrix_with_poles(poles)
        st = CompanionStructure.for_matrix(A)
        prob = _Problem(cases, st, scheduled, p_grid, 0.0, 10.0)
        theta = np.concatenate([st.params(A), np.zeros(n_states * n_states + n_states if scheduled else 0)])
        scored.append((float(np.sum(prob.residuals(theta) ** 2)), len(scored), A))
    scored.sort(key=lambda item: item[:2])
    return [A for *_, A in scored[:n_starts]]


def fit_lpv(cases: Sequence[LpvCase], n_states: int = 2, **kw) -> LpvFit:
    """Fit Eq. 18 with ``n_states`` hidden states by output-error least squares (module docstring); keyword
    arguments as ``fit_lpv_single_thread``, which this calls with BLAS limited to one thread."""
    with single_threaded_blas():
        return fit_lpv_single_thread(cases, n_states, **kw)


def fit_lpv_single_thread(
    cases: Sequence[LpvCase],
    n_states: int = 2,
    *,
    init: tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray] | None = None,
    scheduled: bool = True,
    p_range: tuple[float, float] | None = None,
    stability_margin: float | None = None,
    stability_weight: float = 10.0,
    n_p_grid: int = 21,
    n_starts: int = 3,
    screen_nfev: int = 10,
    max_nfev: int = 100,
    tol: float = 1e-10,
    parametrization: str = "companion",
    lti_kw: dict | None = None,
) -> LpvFit:
    """Fit Eq. 18 with ``n_states`` hidden states by output-error least squares (see module docstring).

    init: a continuous LTI (A, B, C, D) (single input) to start from. Only its poles are used (B0 is fixed by
    the parametrization, C0, D0 are solved). Default: the ``n_starts`` best of the OKID/ERA poles
    (``fit_lti``, ``lti_kw`` passed on) and generic pole sets after one screening evaluation each; the fit with
    the lowest cost wins. p_range: range (rad) over which frozen stability is enforced and checked (default:
    the observed range of p over all cases). stability_margin (1/s): the hinge penalty acts on
    max Re eig(A(p)) + margin; default 0.5 / (record length), which keeps poles off the integrator-like slow
    modes that output-error fits otherwise drift to (unidentifiable within the record; the best LTI fit of
    the SVG data does this). parametrization: "companion" (default) or "modal".
    Each start runs ``screen_nfev`` least_squares iterations, the best is continued up to ``max_nfev``
    (least_squares' count; each finite-difference Jacobian costs n_params more evaluations).
    """
    import scipy.optimize  # lazy: scipy.optimize costs CLI start-up

    if not cases:
        raise ValueError("fit_lpv needs at least one case")
    if p_range is None:
        p_all = np.concatenate([np.asarray(p, float) for _, p, _, _ in cases])
        p_range = (float(p_all.min()), float(p_all.max()))
    p_grid = np.linspace(p_range[0], p_range[1], n_p_grid)
    if stability_margin is None:
        stability_margin = 0.5 / max(float(np.ptp(np.asarray(c[0], dtype=float))) for c in cases)
    if init is not None:
        A, B, C, D = init
        if np.asarray(B).ndim > 1 and np.asarray(B).shape[1] != 1:
            raise ValueError("fit_lpv supports a single input")
        if np.asarray(A).shape[0] != n_states:
            raise ValueError(f"init has {np.asarray(A).shape[0]} states, n_states = {n_states}")
        starts = [(np.asarray(A, float), np.asarray(B, float).reshape(-1, 1), C, D)]
    else:
        e = np.eye(n_states)[:, -1:]
        starts = [
            (A, e, np.zeros((1, n_states)), np.zeros((1, 1)))
            for A in _screened_starts(cases, n_states, p_grid, scheduled, dict(lti_kw or {}), n_starts)
        ]
    # every start gets ``screen_nfev`` iterations, the best one is then run to convergence
    best = None
    n_evals = 0
    for A, B, C, D in starts:
        structure: Structure
        if parametrization == "modal":
            structure, Am, _, _, _ = modal_form(A, B, C if np.size(C) else np.zeros((1, n_states)), D)
        elif parametrization == "companion":
            structure, Am = CompanionStructure.for_matrix(A), A
        else:
            raise ValueError(f"unknown parametrization {parametrization!r}")
        prob = _Problem(cases, structure, scheduled, p_grid, stability_margin, stability_weight)
        theta0 = structure.params(Am)
        if scheduled:
            theta0 = np.concatenate([theta0, np.zeros(n_states * n_states + n_states)])
        sol = scipy.optimize.least_squares(
            prob.residuals, theta0, method="trf", x_scale="jac", ftol=tol, xtol=tol, gtol=tol,
            max_nfev=screen_nfev if len(starts) > 1 else max_nfev,
        )
        n_evals += prob.n_evals
        if best is None or sol.cost < best[0].cost:
            best = (sol, prob)
    assert best is not None
    if len(starts) > 1 and best[0].status == 0:  # stopped by the screening budget: continue
        sol, prob = best
        prob.n_evals = 0
        sol = scipy.optimize.least_squares(
            prob.residuals, sol.x, method="trf", x_scale="jac", ftol=tol, xtol=tol, gtol=tol, max_nfev=max_nfev
        )
        n_evals += prob.n_evals
        best = (sol, prob)
    assert best is not None
    sol, prob = best
    model = to_modal(prob.model(sol.x))
    yhats = [simulate_lpv(model, t, p, u)[0] for t, p, u, _ in prob.cases]
    err = np.array(
        [
            np.sqrt(np.sum((yh - y) ** 2, axis=0) / np.maximum(np.sum(y**2, axis=0), 1e-300))
            for yh, (*_, y) in zip(yhats, prob.cases, strict=True)
        ]
    )
    d = n_free_params(n_states, prob.n_y, scheduled)
    aic = float(2.0 * np.log(np.mean(err**2)) + 2.0 * d)
    alpha = float(frozen_spectral_abscissa(model, np.linspace(p_range[0], p_range[1], 201)).max())
    return LpvFit(
        model=model,
        n_states=n_states,
        scheduled=scheduled,
        nrmse=err,
        aic=aic,
        n_params=d,
        stable=is_frozen_stable(model, p_range[0], p_range[1], n=201),
        p_range=(float(p_range[0]), float(p_range[1])),
        max_frozen_real_part=alpha,
        n_function_evals=n_evals,
        n_samples=int(sum(len(t) for t, *_ in prob.cases) * prob.n_y),
        success=bool(sol.success),
        message=str(sol.message),
        structure=prob.structure,
    )


def to_modal(model: LpvModel) -> LpvModel:
    """The same LPV model in the real modal coordinates of A0 with B0 normalized (``modal_form``); returned
    unchanged when A0 has (nearly) repeated eigenvalues or more than one input."""
    lam = np.linalg.eigvals(model.A0)
    gaps = np.where(np.eye(len(lam), dtype=bool), np.inf, np.abs(lam[:, None] - lam[None, :]))
    if model.n_u != 1 or np.min(gaps, initial=np.inf) < 1e-6 * max(1.0, float(np.max(np.abs(lam)))):
        return model
    _, _, _, _, _, T = modal_form(model.A0, model.B0, model.C0, model.D0, return_transform=True)
    if np.linalg.cond(T) > 1e10:
        return model
    return transform_lpv(model, T)


def predict_lpv(fit_or_model: LpvFit | LpvModel, cases: Sequence[LpvCase]) -> tuple[list[np.ndarray], np.ndarray]:
    """Simulated outputs of a fitted model on (possibly held-out) cases and their (n_cases, n_y) NRMSE."""
    model = fit_or_model.model if isinstance(fit_or_model, LpvFit) else fit_or_model
    yhats, errs = [], []
    for t, p, u, y in cases:
        yh = simulate_lpv(model, t, p, u)[0]
        y2 = _as_2d(y)
        yhats.append(yh)
        errs.append(np.sqrt(np.sum((yh - y2) ** 2, axis=0) / np.maximum(np.sum(y2**2, axis=0), 1e-300)))
    return yhats, np.array(errs)


def sweep_states(
    cases: Sequence[LpvCase], states: Iterable[int] = range(1, 5), **fit_kw
) -> list[LpvFit]:
    """``fit_lpv`` for each number of hidden states; the minimum-AIC fit is ``min(result, key=aic)``.
    ``sweep_table`` turns the result into rows for a report table."""
    return [fit_lpv(cases, n, **fit_kw) for n in states]


def sweep_table(fits: Sequence[LpvFit]) -> list[dict]:
    """One row per fit: n_states, n_params, aic (Eq.-11 form), delta_aic (to the minimum), mean_nrmse,
    frozen_stable, and for comparison the classical aic_samples = N log(mean nrmse^2) + 2 d with N the number of
    fitted samples times outputs (Eq. 11 has no N, so its 2 d term dominates: see the report of issue 7)."""
    best = min(f.aic for f in fits)
    return [
        {
            "n_states": f.n_states,
            "n_params": f.n_params,
            "aic": f.aic,
            "delta_aic": f.aic - best,
            "aic_samples": float(f.n_samples * np.log(np.mean(f.nrmse**2)) + 2 * f.n_params),
            "mean_nrmse": float(np.mean(f.nrmse)),
            "frozen_stable": f.stable,
            "n_function_evals": f.n_function_evals,
        }
        for f in fits
    ]


def response_mismatches(fit_or_model: LpvFit | LpvModel, cases: Sequence[LpvCase]) -> list[ResponseMismatch]:
    """Per case: NRMSE, amplitude ratio and lag (s) of the model's simulated response against the data (the
    Fig.-9 diagnosis; use it with the ``scheduled=False`` fit for the best LTI model)."""
    yhats, _ = predict_lpv(fit_or_model, cases)
    return [response_mismatch(t, _as_2d(y), yh) for (t, _, _, y), yh in zip(cases, yhats, strict=True)]


def frozen_pz_table(model: LpvModel, p_values: Sequence[float] | np.ndarray) -> list[dict]:
    """JSON-ready frozen-p analysis: per p (rad) the poles and per-output zeros (1/s) as [re, im] pairs and
    whether each output has a right-half-plane zero (non-minimum phase)."""
    rows = []
    for fr in frozen_poles_zeros(model, p_values):
        rows.append(
            {
                "p_rad": fr.p,
                "poles": [[float(z.real), float(z.imag)] for z in fr.poles],
                "zeros": [[[float(z.real), float(z.imag)] for z in zs] for zs in fr.zeros],
                "rhp_zero": [fr.rhp_zero(i) for i in range(len(fr.zeros))],
            }
        )
    return rows
