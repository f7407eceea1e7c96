"""Formulas of svgpipe's criteria typed in by plain loops, independently of the package's vectorised code: the
property tests compare the package against these."""

from __future__ import annotations


def rho2_count(r: list[float], window: float = 5.0) -> float:
    """Effective sample count of residuals ``r``, Bayley-Hammersley with Sokal's window, by loops:
    n / (1 + 2 sum_{k<=M} rho_k^2), rho the autocorrelation about zero, M the first lag with M >= window * tau_M."""
    n = len(r)
    s0 = sum(v * v for v in r)
    rho = [sum(r[j] * r[j + k] for j in range(n - k)) / s0 for k in range(n)]
    tau, acc = None, 0.0
    for m in range(n):
        acc += rho[m] ** 2
        tau_m = 2 * acc - 1
        if m >= window * tau_m:
            tau = tau_m
            break
    tau = tau_m if tau is None else tau
    return n / min(max(tau, 1.0), n)
