"""Settings and ``nlpsol`` options of IPOPT on an engine OCP (one source for every IPOPT controller here).

:class:`IpoptOcpSettings` is the IPOPT reference's settings (tolerances,
iteration limit, warm start, bounds mode); :func:`nlpsol_options` turns them
into CasADi ``nlpsol("ipopt")`` options. The engine's solver and controller
(:mod:`quadmpc.engine.ipopt`) and the quadrotor's Table 1 baseline
(:mod:`quadmpc.quadrotor.solvers.ipopt`, which holds an ``IpoptOcpSettings``)
both use them.
"""

from __future__ import annotations

import dataclasses
import math

from quadmpc.engine.validation import FieldError, Flag, Int, OneOf, OrNone, Real, Text, check_fields

__all__ = ["BOUND_MODES", "SUCCESS_STATUSES", "IpoptOcpSettings", "nlpsol_options", "time_or_nan"]

#: How the IPOPT reference treats the input box and the inequalities.
BOUND_MODES = ("hard", "barrier")
#: IPOPT return statuses accepted as a solution.
SUCCESS_STATUSES = ("Solve_Succeeded", "Solved_To_Acceptable_Level")
_TIME = Real(finite=False, unit="s")


def time_or_nan(t) -> float:
    """The update time ``t`` as a float (s) when it is a number by the shared rule of
    :mod:`quadmpc.engine.validation` (numpy numbers yes, bools and strings no), else NaN.

    The IPOPT controllers record it, and treat a non-finite result as a non-finite update (fallback 2).
    """
    try:
        return _TIME.check("t", t)
    except FieldError:
        return math.nan


def nlpsol_options(print_level: int, tol: float, acceptable_tol: float, acceptable_iter: int,
                   max_iter: int, *, warm: bool, warm_mu_init: float, interior: bool,
                   warm_slacks: bool) -> dict:
    """CasADi ``nlpsol("ipopt")`` options shared by every IPOPT controller here.

    Parameters
    ----------
    print_level, tol, acceptable_tol, acceptable_iter, max_iter
        IPOPT's options of the same names.
    warm : bool
        Options of the warm-started solver (primal and dual start from the
        previous update, bound pushes of 1e-9, ``mu_init = warm_mu_init``).
    interior : bool
        True when the cost holds ln(u − u_min) (the barrier form): every
        iterate stays strictly inside the box (``bound_relax_factor = 0``).
        False for hard bounds: the result is projected back into the box
        (``honor_original_bounds``), since IPOPT relaxes bounds by 1e-8.
    warm_slacks : bool
        Also push the warm start's slacks by 1e-9 (the multiple-shooting
        problems of :mod:`quadmpc.engine.ipopt` have inequality slacks).
    """
    opts = {
        "print_time": False,
        "record_time": True,
        "error_on_fail": False,
        "ipopt.print_level": print_level,
        "ipopt.sb": "yes",
        "ipopt.tol": tol,
        "ipopt.acceptable_tol": acceptable_tol,
        "ipopt.acceptable_iter": acceptable_iter,
        "ipopt.max_iter": max_iter,
    }
    if interior:
        opts["ipopt.bound_relax_factor"] = 0.0
    else:
        opts["ipopt.honor_original_bounds"] = "yes"
    if warm:
        opts.update({
            "ipopt.warm_start_init_point": "yes",
            "ipopt.warm_start_bound_push": 1e-9,
            "ipopt.warm_start_bound_frac": 1e-9,
            "ipopt.warm_start_mult_bound_push": 1e-9,
            "ipopt.mu_init": warm_mu_init,
        })
        if warm_slacks:
            opts.update({
                "ipopt.warm_start_slack_bound_push": 1e-9,
                "ipopt.warm_start_slack_bound_frac": 1e-9,
            })
    return opts


@dataclasses.dataclass(frozen=True)
class IpoptOcpSettings:
    """Settings of the IPOPT reference on an engine OCP.

    Parameters
    ----------
    bounds : {"hard", "barrier"}
        ``hard`` (default): problem P1, box and ``h ≤ 0`` as hard constraints,
        no barrier in the cost. ``barrier``: problem P2, the description's
        log-barrier cost with weight ``eps`` (the function whose gradient the
        C/GMRES residual is).
    eps : float
        Barrier weight ε of ``bounds="barrier"`` (unused for ``hard``), default
        1e-3 (the engine's ε_min default); range (0, 1e3].
    dt : float or None
        Control period Δt in s, used for the warm-start shift; default None =
        the description's δ; range (0, 10].
    tol : float
        IPOPT ``tol`` (desired scaled NLP error), default 1e-10; range [1e-14, 1e-2].
    acceptable_tol : float
        IPOPT ``acceptable_tol``, default 1e-8; range [tol, 1].
    acceptable_iter : int
        IPOPT ``acceptable_iter``, default 15; range [0, 1000].
    max_iter : int
        IPOPT ``max_iter`` per solve, default 500; range [1, 100000]. Reaching
        it is a failure (fallback code 3).
    warm_start : bool
        Start every update but the first from the previous primal and dual
        solution (default True); False: every solve cold from the rollout of
        the previously applied input.
    warm_mu_init : float
        IPOPT ``mu_init`` of warm solves, default 1e-6; range [1e-12, 1]
        (IPOPT's cold default is 0.1).
    shift : bool
        Shift the warm start by one stage when Δt = δ (to 1e-9 relative) and
        the horizon is fixed (default True); otherwise it is reused unshifted.
    print_level : int
        IPOPT ``print_level``, default 0 (silent); range [0, 12].
    name : str
        Name reported in results, default ``"ipopt"``.
    """

    bounds: str = "hard"
    eps: float = 1e-3
    dt: float | None = None
    tol: float = 1e-10
    acceptable_tol: float = 1e-8
    acceptable_iter: int = 15
    max_iter: int = 500
    warm_start: bool = True
    warm_mu_init: float = 1e-6
    shift: bool = True
    print_level: int = 0
    name: str = "ipopt"

    def __post_init__(self):
        check_fields(
            self,
            bounds=OneOf(BOUND_MODES),
            eps=Real(lo=0.0, hi=1e3, lo_open=True),
            dt=OrNone(Real(lo=0.0, hi=10.0, lo_open=True, unit="s")),
            tol=Real(lo=1e-14, hi=1e-2),
            acceptable_iter=Int(lo=0, hi=1000),
            max_iter=Int(lo=1, hi=100000),
            warm_start=Flag(),
            warm_mu_init=Real(lo=1e-12, hi=1.0),
            shift=Flag(),
            print_level=Int(lo=0, hi=12),
        )
        check_fields(self, acceptable_tol=Real(lo=self.tol, hi=1.0), name=Text())

    def replace(self, **changes) -> "IpoptOcpSettings":
        """A copy with some fields changed (validated again)."""
        return dataclasses.replace(self, **changes)

    def ipopt_options(self, warm: bool) -> dict:
        """The ``nlpsol`` options of the cold (``warm=False``) or warm solver."""
        return nlpsol_options(self.print_level, self.tol, self.acceptable_tol, self.acceptable_iter,
                              self.max_iter, warm=warm, warm_mu_init=self.warm_mu_init,
                              interior=self.bounds == "barrier", warm_slacks=True)

