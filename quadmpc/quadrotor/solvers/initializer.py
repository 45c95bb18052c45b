"""Initial solution of ``F(U, x(0), t0) = 0`` (Algorithm 2, lines 1–4).

Dense Newton on the compiled Jacobian ``F_U`` along the decreasing barrier
sequence ``ε_{n+1} = ω ε_n`` (paper Lemmas 2–4), each solve warm-started from
the previous one. A fraction-to-boundary rule keeps every iterate strictly
inside the box, a backtracking line search on ‖F‖ keeps Newton monotone, and
an already-zero residual simply returns (no Krylov breakdown is possible).
"""

from __future__ import annotations

import dataclasses
from typing import Callable

import numpy as np


def epsilon_sequence(eps0: float, eps_min: float, omega: float) -> tuple:
    """``ε0, ω ε0, ω² ε0, …`` down to ``eps_min`` (which is always the last entry).

    Parameters
    ----------
    eps0 : float
        First barrier weight, > 0.
    eps_min : float
        Final weight, in (0, eps0].
    omega : float
        Ratio, in (0, 1).
    """
    if not (eps0 > 0 and 0 < eps_min <= eps0 and 0 < omega < 1):
        raise ValueError(
            f"need eps0 > 0, 0 < eps_min <= eps0 and 0 < omega < 1; got eps0={eps0}, eps_min={eps_min}, omega={omega}"
        )
    seq = [float(eps0)]
    while seq[-1] * omega > eps_min:
        seq.append(seq[-1] * omega)
    if seq[-1] != eps_min:
        seq.append(float(eps_min))
    return tuple(seq)


@dataclasses.dataclass(frozen=True)
class NewtonInfo:
    """Outcome of :func:`newton_continuation`: total iterations, final ‖F‖, converged flag."""

    iterations: int
    residual_norm: float
    converged: bool


def _max_step_inside(U, dU, lo, hi, tau):
    """Largest α ≤ 1 keeping U + α dU a fraction τ of the way to each bound."""
    alpha = 1.0
    neg = dU < 0
    if np.any(neg):
        alpha = min(alpha, float(np.min(tau * (lo[neg] - U[neg]) / dU[neg])))
    pos = dU > 0
    if np.any(pos):
        alpha = min(alpha, float(np.min(tau * (hi[pos] - U[pos]) / dU[pos])))
    return max(alpha, 0.0)


def newton_continuation(
    residual: Callable[[np.ndarray, float], np.ndarray],
    jacobian: Callable[[np.ndarray, float], np.ndarray],
    U0: np.ndarray,
    eps_values,
    lower: np.ndarray | None = None,
    upper: np.ndarray | None = None,
    tol: float = 1e-8,
    max_iter: int = 50,
) -> tuple[np.ndarray, NewtonInfo]:
    """Newton's method on ``F(U, ε) = 0`` for each ε in turn.

    Parameters
    ----------
    residual : callable
        ``(U (n,), eps) -> F (n,)``.
    jacobian : callable
        ``(U (n,), eps) -> F_U (n, n)``.
    U0 : (n,) array
        Start, strictly inside the bounds when they are given (N).
    eps_values : sequence of float
        Barrier weights, solved in order.
    lower, upper : (n,) arrays, optional
        Box of U; iterates stay strictly inside.
    tol : float
        Stop when ‖F‖ < tol (for each ε), default 1e-8.
    max_iter : int
        Newton iterations per ε, default 50.

    Returns
    -------
    U : (n,) array
    info : NewtonInfo
    """
    U = np.array(U0, dtype=float, copy=True)
    total = 0
    fnorm = np.inf
    converged = False
    for eps in eps_values:
        F = residual(U, eps)
        fnorm = float(np.linalg.norm(F))
        converged = fnorm < tol
        for _ in range(max_iter):
            if converged or not np.isfinite(fnorm):
                break
            J = jacobian(U, eps)
            try:
                dU = np.linalg.solve(J, -F)
            except np.linalg.LinAlgError:
                dU = np.linalg.lstsq(J, -F, rcond=None)[0]
            alpha = 1.0
            if lower is not None and upper is not None:
                alpha = _max_step_inside(U, dU, lower, upper, 0.995)
            # Backtracking on ‖F‖: the barrier makes F nonlinear near the bounds.
            for _ls in range(30):
                Un = U + alpha * dU
                Fn = residual(Un, eps)
                fn = float(np.linalg.norm(Fn))
                if np.isfinite(fn) and fn < fnorm * (1.0 - 1e-4 * alpha) or fn < tol:
                    break
                alpha *= 0.5
            U, F, fnorm = Un, Fn, fn
            total += 1
            converged = fnorm < tol
    return U, NewtonInfo(total, fnorm, bool(converged))
