"""The barrier sequence of the initial solution of ``F(U, x(0), t0) = 0`` (Algorithm 2, lines 1–4).

The initial solution is a Newton continuation along the decreasing barrier
weights ``ε_{n+1} = ω ε_n`` (paper Lemmas 2–4), each solve warm-started from
the previous one. The Newton solves themselves are the engine's (its C reset,
:class:`quadmpc.engine.solver.EngineSettings` ``newton_tol``,
``newton_max_iter``); this module states the sequence of weights (and
:class:`quadmpc.quadrotor.solvers.cgmres.CgmresSettings` validates its three numbers with it).
"""

from __future__ import annotations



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
