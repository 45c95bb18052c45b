"""The runtime settings of the C/GMRES engine, validated once for every caller.

:class:`EngineSettings` is the one statement of the engine's knobs, their
defaults and their ranges: an application's controller settings hold one
(e.g. :class:`quadmpc.quadrotor.solvers.cgmres.CgmresSettings`) instead of
repeating its fields, so a value is accepted or refused the same way wherever
it is set. Changing a setting compiles nothing (:class:`quadmpc.engine.solver.Engine`
writes them into its settings buffer).
"""

from __future__ import annotations

import dataclasses
from types import MappingProxyType
from typing import ClassVar, Mapping

from quadmpc.engine.validation import FieldError, Flag, Int, OneOf, OrNone, Real, Spec, check_fields

__all__ = ["EngineSettings", "JVP_MODES", "LYAPUNOV_RULES", "PRECONDITIONERS"]

#: Contraction-check rules of :attr:`EngineSettings.lyapunov`.
LYAPUNOV_RULES = ("strict", "ball", "off")
#: How :attr:`EngineSettings.jvp` forms the products F_U v.
JVP_MODES = ("fd", "ad")
#: Values of :attr:`EngineSettings.preconditioner`.
PRECONDITIONERS = ("jacobi", "none")


@dataclasses.dataclass(frozen=True)
class EngineSettings:
    """Runtime settings of the C/GMRES engine (changing them compiles nothing).

    Parameters
    ----------
    dt : float or None
        Update period Δt in s: the continuation step ``U ← U + Δt U̇`` and the
        aux law's integration step, set apart from the shooting interval δ;
        default None = the description's fixed step δ (required with the
        growing horizon); range (0, 10].
    zeta : float or None
        Continuation gain ζ in 1/s, default None = 1/Δt; range (0, 1e6].
    kmax : int
        GMRES iterations per update, default 5, in [1, 100000] here and in
        [1, N nu] for the horizon N (checked by the engine, or by an
        application that knows N).
    jvp : {"fd", "ad"}
        ``F_U v`` by forward difference (default) or exact forward-mode AD.
    fd_step : float
        Forward-difference step h, default 1e-6, in (0, 1e-2].
    predictor : bool
        Add the parameter-rate terms ``F_x ẋ + F_p ṗ + F_{u_prev} u̇_prev`` to
        the right-hand side (default False: a correction at the current parameters).
    lyapunov : {"strict", "ball", "off"}
        Contraction-check rule, default ``off``; ``strict``/``ball`` need the
        description's :class:`~quadmpc.engine.description.LyapunovCheck`.
    v_min : float
        Ball radius of the ``ball`` rule (units of V), default 1e-4, ≥ 0.
    eps0, eps_min, omega : float
        Barrier continuation ε_{n+1} = ω ε_n from eps0 (default 1, > 0) to
        eps_min (default 1e-3, in (0, eps0]) at reset; ω default 0.4 in (0, 1).
        The updates run at eps_min.
    newton_tol : float
        Initialisation tolerance on ‖F‖, default 1e-8, > 0.
    newton_max_iter : int
        Newton iterations per ε, default 50, in [1, 1000].
    gmres_tol : float
        Relative GMRES tolerance, default 1e-12, ≥ 0 (0: always k_max iterations).
    diverge_norm : float
        ‖F‖ above which the iterate restarts and the aux law flies, default 1e6, > 0.
    boundary_fraction : float
        τ of the fraction-to-boundary rule (an input whose step would leave the
        box moves τ of its remaining distance to the bound), default 0.5, in (0, 1).
    preconditioner : {"jacobi", "none"}
        Right Jacobi preconditioner diag(F_U) (default) or none.
    precond_refresh : int
        Recompute diag(F_U) every this many updates (n exact products each);
        default 0 = at reset only (exact for a linear model), in [0, 1e6].
    shift_stages : int
        Move U and U̇ on by this many stages before every update (the last
        stage repeated), for Δt = k δ with long horizons; default 0 (the
        C/GMRES literature's continuous tracking, no shift), in [0, 500].
    """

    dt: float | None = None
    zeta: float | None = None
    kmax: int = 5
    jvp: str = "fd"
    fd_step: float = 1e-6
    predictor: bool = False
    lyapunov: str = "off"
    v_min: float = 1e-4
    eps0: float = 1.0
    eps_min: float = 1e-3
    omega: float = 0.4
    newton_tol: float = 1e-8
    newton_max_iter: int = 50
    gmres_tol: float = 1e-12
    diverge_norm: float = 1e6
    boundary_fraction: float = 0.5
    preconditioner: str = "jacobi"
    precond_refresh: int = 0
    shift_stages: int = 0

    #: Valid values of each field (see :mod:`quadmpc.engine.validation`); eps_min ≤ eps0 follows in __post_init__.
    FIELD_SPECS: ClassVar[Mapping[str, Spec]] = MappingProxyType({
        "dt": OrNone(Real(lo=0.0, hi=10.0, lo_open=True, unit="s")),
        "zeta": OrNone(Real(lo=0.0, hi=1e6, lo_open=True, unit="1/s")),
        "kmax": Int(lo=1, hi=100000),
        "jvp": OneOf(JVP_MODES),
        "fd_step": Real(lo=0.0, hi=1e-2, lo_open=True),
        "predictor": Flag(),
        "lyapunov": OneOf(LYAPUNOV_RULES),
        "v_min": Real(lo=0.0),
        "eps0": Real(lo=0.0, lo_open=True),
        "eps_min": Real(lo=0.0, lo_open=True),
        "omega": Real(lo=0.0, hi=1.0, lo_open=True, hi_open=True),
        "newton_tol": Real(lo=0.0, lo_open=True),
        "newton_max_iter": Int(lo=1, hi=1000),
        "gmres_tol": Real(lo=0.0),
        "diverge_norm": Real(lo=0.0, lo_open=True),
        "boundary_fraction": Real(lo=0.0, hi=1.0, lo_open=True, hi_open=True),
        "preconditioner": OneOf(PRECONDITIONERS),
        "precond_refresh": Int(lo=0, hi=1000000),
        "shift_stages": Int(lo=0, hi=500),
    })

    def __post_init__(self):
        check_fields(self, **self.FIELD_SPECS)
        if self.eps_min > self.eps0:
            raise FieldError("EngineSettings.eps_min", f"EngineSettings.eps_min must be in (0, eps0] = "
                             f"(0, {self.eps0:g}], got {self.eps_min!r}")

    def replace(self, **changes) -> "EngineSettings":
        """A copy with some fields changed (validated again)."""
        return dataclasses.replace(self, **changes)
