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
import math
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


def seq_dot(a: np.ndarray, b: np.ndarray) -> float:
    """Inner product in the C kernel's summation order (eight interleaved partial sums).

    numpy's BLAS sums in another order; with forward-difference products a
    rounding difference in the Krylov vectors is amplified by 1/h, so the
    Python driver reproduces the kernel's order to agree with it to 1e-9
    rather than 1e-7.
    """
    # Element-wise products are exact IEEE operations in numpy as in C; only
    # the summation order matters.
    p = (a * b).tolist()
    n = len(p)
    n8 = n - n % 8
    s = [0.0] * 8
    for i in range(0, n8, 8):
        for j in range(8):
            s[j] += p[i + j]
    for i in range(n8, n):
        s[0] += p[i]
    return ((s[0] + s[1]) + (s[2] + s[3])) + ((s[4] + s[5]) + (s[6] + s[7]))


def gmres(
    matvec: Callable[[np.ndarray], np.ndarray],
    b: np.ndarray,
    x0: np.ndarray,
    kmax: int,
    tol: float = 1e-12,
    minv: np.ndarray | None = None,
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
    minv : (n,) array, optional
        Diagonal right preconditioner M⁻¹: GMRES runs on A M⁻¹ and returns
        ``x0 + M⁻¹ V y``.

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
    beta = math.sqrt(seq_dot(r, r))
    if not (math.isfinite(beta) and beta > 0.0):
        return x, GmresInfo(0, beta, beta)
    bnorm = math.sqrt(seq_dot(b, b))
    thresh = tol * (bnorm if bnorm > 0.0 else 1.0)
    V = np.empty((k_lim + 1, n))
    # The small Hessenberg/Givens algebra runs on Python floats: numpy
    # scalars cost ~10x more per operation at these sizes.
    H = [[0.0] * (k_lim + 1) for _ in range(k_lim)]  # H[k] is column k
    cs = [0.0] * k_lim
    sn = [0.0] * k_lim
    g = [0.0] * (k_lim + 1)
    g[0] = beta
    np.multiply(r, 1.0 / beta, out=V[0])  # as engine.c: one reciprocal
    iters = 0
    gres = beta
    for k in range(k_lim):
        w = np.array(matvec(V[k] if minv is None else minv * V[k]), dtype=float)
        col = H[k]
        for j in range(k + 1):  # modified Gram-Schmidt, as in engine.c
            hj = seq_dot(w, V[j])
            col[j] = hj
            w -= hj * V[j]
        hnext = math.sqrt(seq_dot(w, w))
        for j in range(k):
            a, c = col[j], col[j + 1]
            col[j] = cs[j] * a + sn[j] * c
            col[j + 1] = -sn[j] * a + cs[j] * c
        den = math.sqrt(col[k] * col[k] + hnext * hnext)  # as in engine.c
        if den == 0.0:
            cs[k], sn[k] = 1.0, 0.0
        else:
            cs[k], sn[k] = col[k] / den, hnext / den
        col[k] = den
        g[k + 1] = -sn[k] * g[k]
        g[k] = cs[k] * g[k]
        iters = k + 1
        gres = abs(g[k + 1])
        if not hnext > 1e-14 * beta or gres <= thresh:
            break
        np.multiply(w, 1.0 / hnext, out=V[k + 1])
    y = [0.0] * iters
    for i in range(iters - 1, -1, -1):
        acc = g[i]
        for j in range(i + 1, iters):
            acc -= H[j][i] * y[j]
        y[i] = acc / H[i][i] if H[i][i] != 0.0 else 0.0
    z = np.zeros(n)
    for j in range(iters):
        z += y[j] * V[j]
    x += z if minv is None else minv * z
    return x, GmresInfo(iters, float(gres), beta)
