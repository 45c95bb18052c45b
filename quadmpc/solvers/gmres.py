"""Matrix-free GMRES(k) in numpy: the readable twin of the fused C kernel.

Modified Gram–Schmidt Arnoldi with Givens rotations, warm-started from
``x0``. It stops after ``kmax`` iterations, on convergence
(``|g_{k+1}| ≤ tol·‖b‖``) or on a lucky breakdown (the Krylov space is
invariant: the current iterate is exact). A zero initial residual returns
``x0`` untouched instead of dividing by zero, the Gram–Schmidt breakdown
that C/GMRES codes are known for at their first update.
"""

from __future__ import annotations

import dataclasses
from typing import Callable

import numpy as np


@dataclasses.dataclass(frozen=True)
class GmresInfo:
    """Outcome of one GMRES call.

    Attributes
    ----------
    iterations : int
        Arnoldi steps taken (0 when the initial residual was zero).
    residual : float
        Estimate of ‖b − A x‖ at exit (from the rotated Hessenberg system).
    initial_residual : float
        ‖b − A x0‖.
    """

    iterations: int
    residual: float
    initial_residual: float


def gmres(
    matvec: Callable[[np.ndarray], np.ndarray],
    b: np.ndarray,
    x0: np.ndarray,
    kmax: int,
    tol: float = 1e-12,
) -> tuple[np.ndarray, GmresInfo]:
    """Solve ``A x = b`` approximately in at most ``kmax`` Arnoldi steps.

    Parameters
    ----------
    matvec : callable
        ``v (n,) -> A v (n,)``.
    b : (n,) array
        Right-hand side.
    x0 : (n,) array
        Initial guess (warm start).
    kmax : int
        Maximum number of iterations, in [1, n]; larger values are capped at n.
    tol : float
        Relative tolerance on the residual estimate, ≥ 0.

    Returns
    -------
    x : (n,) array
        The new iterate (a new array).
    info : GmresInfo
    """
    b = np.asarray(b, dtype=float)
    n = b.size
    if kmax < 1:
        raise ValueError(f"kmax must be >= 1, got {kmax}")
    if tol < 0:
        raise ValueError(f"tol must be >= 0, got {tol}")
    k_lim = min(int(kmax), n)
    x = np.array(x0, dtype=float, copy=True)
    r = b - matvec(x)
    beta = float(np.sqrt(r @ r))
    if not (np.isfinite(beta) and beta > 0.0):
        return x, GmresInfo(0, beta, beta)
    bnorm = float(np.sqrt(b @ b))
    thresh = tol * (bnorm if bnorm > 0.0 else 1.0)
    V = np.zeros((k_lim + 1, n))
    H = np.zeros((k_lim + 1, k_lim))
    cs = np.zeros(k_lim)
    sn = np.zeros(k_lim)
    g = np.zeros(k_lim + 1)
    g[0] = beta
    V[0] = r / beta
    iters = 0
    gres = beta
    for k in range(k_lim):
        w = matvec(V[k])
        for j in range(k + 1):
            H[j, k] = w @ V[j]
            w = w - H[j, k] * V[j]
        hnext = float(np.sqrt(w @ w))
        for j in range(k):
            a, c = H[j, k], H[j + 1, k]
            H[j, k] = cs[j] * a + sn[j] * c
            H[j + 1, k] = -sn[j] * a + cs[j] * c
        den = float(np.hypot(H[k, k], hnext))
        if den == 0.0:
            cs[k], sn[k] = 1.0, 0.0
        else:
            cs[k], sn[k] = H[k, k] / den, hnext / den
        H[k, k] = den
        g[k + 1] = -sn[k] * g[k]
        g[k] = cs[k] * g[k]
        iters = k + 1
        gres = abs(g[k + 1])
        if not hnext > 1e-14 * beta or gres <= thresh:
            break
        V[k + 1] = w / hnext
    y = np.zeros(iters)
    for i in range(iters - 1, -1, -1):
        acc = g[i] - H[i, i + 1: iters] @ y[i + 1: iters]
        y[i] = acc / H[i, i] if H[i, i] != 0.0 else 0.0
    x += y @ V[:iters]
    return x, GmresInfo(iters, float(gres), beta)
