"""The improved C/GMRES controller (paper §3.2, Algorithms 1–2; SPEC §5).

One update at time t with measured state x:

1. ``F0 = F(U, x, t, u_prev, ε)``.
2. Continuation right-hand side ``b = −ζ F0 − F_x ẋ − F_t − F_{u_prev} u̇_prev``
   with ``ẋ = f(x, u_0)`` and ``u̇_prev = (u_0 − u_prev)/Δt`` (``predictor``;
   without it ``b = −ζ F0``, a real-time Newton step for ζΔt = 1).
3. GMRES(k_max) on ``F_U U̇ = b``, warm-started from the previous U̇;
   products ``F_U v`` by forward differences at the shifted point (the
   paper's FDGMRES) or by exact forward-mode AD.
4. ``U ← U + U̇ Δt``, pulled strictly inside the box; ``u* = u_0``.
5. Lyapunov contraction check (Algorithm 2, lines 9–10): apply ``u*`` if
   ``V̇(u*) ≤ V̇(ζ_aux)``, otherwise ζ_aux (rule ``strict``); ``ball`` skips the
   check while ``V ≤ V_min``; ``off`` always applies ``u*``.
6. Safety: a non-finite state gives the bounded hover force; a non-finite or
   diverging residual restarts the iterate and applies ζ_aux. Both are flagged.

Two paths run this algorithm: ``fused`` (one call into the compiled template
``codegen/templates/cgmres.c``) and ``python`` (numpy GMRES over the compiled
F, F·v, ẋ and ζ_aux). They agree to 1e-9 relative.

Adaptive horizon (Algorithm 2's N_min, N_max, ΔN): N grows by ΔN when the
position error exceeds ``grow_error`` or ‖F‖ exceeds ``grow_residual``, and
shrinks by ΔN after ``calm_updates`` consecutive updates with the error below
``shrink_error``. The iterate is resampled onto the new horizon (new stages
take the reference feed-forward) and refined by dense Newton. Kernels for
every N in the range are compiled when the controller is built.
"""

from __future__ import annotations

import ctypes
import dataclasses
import logging
import math
import time
from types import MappingProxyType

import numpy as np

from quadmpc import native
from quadmpc.codegen import KernelSpec
from quadmpc.controller import (
    FALLBACK_DIVERGED,
    FALLBACK_LYAPUNOV,
    FALLBACK_NONE,
    FALLBACK_NONFINITE,
    Controller,
    validate_state,
)
from quadmpc.ocp import Ocp, interior_margin, project_inside
from quadmpc.solvers.gmres import gmres, seq_dot
from quadmpc.solvers.initializer import epsilon_sequence, newton_continuation
from quadmpc.solvers.smc import SmcSettings, smc_function

def _real(value) -> float:
    """``value`` as a float, or NaN when it is not a real number (bools included),
    so that every range check below fails with its own ValueError."""
    if isinstance(value, bool) or not isinstance(value, (int, float, np.integer, np.floating)):
        return math.nan
    return float(value)


log = logging.getLogger("quadmpc.cgmres")

LYAPUNOV_RULES = ("strict", "ball", "off")
JVP_MODES = ("fd", "ad")
PATHS = ("fused", "python")

# Index of each setting in the double vector read by cgmres.c (QS_* there).
_QS = MappingProxyType(dict(dt=0, zeta=1, fd_step=2, gmres_tol=3, mass=4, gravity=5, umin=6, umax=9, margin=12,
           diverge=15, vmin=16, kmax=17, jvp_ad=18, predictor=19, lyapunov=20, barrier=21, tau=22, precond=23, delta=24, dgain=25, exact=26,
                          devcost=27, delta0=28))
_QS_SIZE = 29
# Value of the dgain setting that means "d̂ is set from outside" (set_disturbance):
# the kernel shifts R by d̂ but runs no estimate of its own.
_DGAIN_EXTERNAL = -1.0
# Output layout (QO_* in cgmres.c).
_QO_U, _QO_USTAR, _QO_ZETA, _QO_RES, _QO_ITERS, _QO_GMRES_RES, _QO_FALLBACK = 0, 3, 6, 9, 10, 11, 12
_QO_V, _QO_VDOT_STAR, _QO_VDOT_ZETA, _QO_KERNEL_NS, _QO_ERR, _QO_SIZE = 13, 14, 15, 16, 17, 18


@dataclasses.dataclass(frozen=True)
class AdaptiveHorizon:
    """Rule moving N within [n_min, n_max] by ``delta`` (SPEC §5).

    Parameters
    ----------
    n_min, n_max : int
        Horizon range, default 5 and 15; 1 ≤ n_min ≤ n_max ≤ 100.
    delta : int
        Step ΔN, default 5, ≥ 1; (n_max − n_min) must be a multiple of it.
    grow_error : float
        Position error ‖p − p_r‖ (m) above which N grows, default 0.05, > 0.
    grow_residual : float
        ‖F‖ above which N grows, default 1.0, > 0.
    shrink_error : float
        Error (m) below which an update counts as calm, default 0.005, in (0, grow_error].
    calm_updates : int
        Consecutive calm updates before N shrinks, default 20, ≥ 1.
    newton_iterations : int
        Dense Newton refinements after a change of N, default 3, in [0, 50].
    """

    n_min: int = 5
    n_max: int = 15
    delta: int = 5
    grow_error: float = 0.05
    grow_residual: float = 1.0
    shrink_error: float = 0.005
    calm_updates: int = 20
    newton_iterations: int = 3

    def __post_init__(self):
        for name in ("n_min", "n_max", "delta", "calm_updates", "newton_iterations"):
            v = getattr(self, name)
            if isinstance(v, bool) or not isinstance(v, (int, np.integer)):
                raise ValueError(f"AdaptiveHorizon.{name} must be an integer, got {v!r}")
        if not 1 <= self.n_min <= self.n_max <= 100:
            raise ValueError(f"AdaptiveHorizon needs 1 <= n_min <= n_max <= 100, got {self.n_min}, {self.n_max}")
        if self.delta < 1 or (self.n_max - self.n_min) % self.delta:
            raise ValueError(f"AdaptiveHorizon.delta must be >= 1 and divide n_max - n_min, got {self.delta}")
        if not (math.isfinite(_real(self.grow_error)) and self.grow_error > 0):
            raise ValueError(f"AdaptiveHorizon.grow_error must be > 0 m, got {self.grow_error!r}")
        if not (math.isfinite(_real(self.grow_residual)) and self.grow_residual > 0):
            raise ValueError(f"AdaptiveHorizon.grow_residual must be > 0, got {self.grow_residual!r}")
        if not (0 < _real(self.shrink_error) <= self.grow_error):
            raise ValueError(f"AdaptiveHorizon.shrink_error must be in (0, grow_error], got {self.shrink_error!r}")
        if self.calm_updates < 1:
            raise ValueError(f"AdaptiveHorizon.calm_updates must be >= 1, got {self.calm_updates}")
        if not 0 <= self.newton_iterations <= 50:
            raise ValueError(f"AdaptiveHorizon.newton_iterations must be in [0, 50], got {self.newton_iterations}")

    def horizons(self) -> tuple:
        return tuple(range(self.n_min, self.n_max + 1, self.delta))


@dataclasses.dataclass(frozen=True)
class CgmresSettings:
    """Settings of the C/GMRES controller (defaults: SPEC §4–5).

    Parameters
    ----------
    ocp : Ocp
        The OCP; its ``horizon`` is the (initial) N.
    dt : float or None
        Control period Δt in s; default None = ``ocp.step`` (paper: δ = Δt = 0.1 s); range (0, 10].
    zeta : float or None
        Continuation gain ζ in 1/s; default None = 1/Δt; range (0, 1e6].
    kmax : int
        GMRES iterations per update (the paper's d_max), default 5, in [1, 3N].
    jvp : {"fd", "ad"}
        ``F_U v`` by forward difference (the paper's FDGMRES, default) or exact AD.
    fd_step : float
        Forward-difference step h, default 1e-6, in (0, 1e-2].
    predictor : bool
        Include the parameter-rate terms ``F_x ẋ + F_t + F_{u_prev} u̇_prev``
        in the right-hand side (the paper's literal Algorithm 2). Default
        False: the update then corrects U to the *current* parameters and the
        applied input is the solution at t. With the predictor, ``U + U̇Δt``
        solves the problem of ``t + Δt`` but is applied at t; with
        Δt = δ = 0.1 s this one-period lead raised the closed-loop cost by
        9 % over the converged NMPC (25.4 vs 23.3 on the point-mass
        lissajous, N = 10), while the correction alone is within 0.1 %.
    lyapunov : {"strict", "ball", "off"}
        Contraction-check rule, default ``strict`` (the paper's Algorithm 2).
    v_min : float
        Ball radius of the ``ball`` rule: the check is skipped while V = ½sᵀs ≤ v_min
        ((m/s)²), default 1e-4, ≥ 0.
    eps0, eps_min, omega : float
        Barrier continuation ε_{n+1} = ω ε_n from eps0 (default 1) to eps_min
        (default 1e-3) during initialisation; ω default 0.4 in (0, 1). The run uses eps_min.
    newton_tol : float
        Initialisation tolerance on ‖F‖, default 1e-8, > 0.
    newton_max_iter : int
        Newton iterations per ε, default 50, ≥ 1.
    gmres_tol : float
        Relative GMRES tolerance, default 1e-12, ≥ 0 (0: always k_max iterations).
    diverge_norm : float
        ‖F‖ above which the iterate is restarted and ζ_aux flies, default 1e6, > 0.
    preconditioner : {"jacobi", "none"}
        Right diagonal preconditioner of GMRES: ``diag(F_U)`` (the exact
        barrier diagonal plus the barrier-free diagonal taken at reset),
        default ``jacobi``; ``none`` is the paper's plain FDGMRES. Near an
        active bound the barrier makes F_U stiff and k_max ≤ 3 unpreconditioned
        iterations diverged with |F_x|, |F_y| ≤ 1 N; preconditioned they track.
    disturbance_gain : float
        Offset-free prediction (beyond the paper): gain α of the estimate
        ``d̂ ← d̂ + α (a_meas − d̂)`` of a constant acceleration bias from the
        velocity prediction error of the last period; the prediction model
        becomes ``v̇ = u/m − g e3 + d̂`` (and u_r shifts by −m d̂), which removes
        the steady offset of a wrong mass or a steady wind. Default 0 (off,
        the paper's scheme), range [0, 1].
    boundary_fraction : float
        τ of the fraction-to-boundary rule: an input whose step would leave
        the box moves τ of its remaining distance to the bound instead,
        default 0.5, range (0, 1).
    smc : SmcSettings
        Gains of ζ_aux.
    path : {"fused", "python"}
        One native call per update (default) or the numpy driver.
    adaptive : AdaptiveHorizon or None
        Adaptive horizon rule; None (default) keeps N fixed.
    name : str
        Registry name reported in results, default ``"cgmres"``.
    """

    ocp: Ocp = dataclasses.field(default_factory=Ocp)
    dt: float | None = None
    zeta: float | None = None
    kmax: int = 5
    jvp: str = "fd"
    fd_step: float = 1e-6
    predictor: bool = False
    lyapunov: str = "strict"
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
    disturbance_gain: float = 0.0
    smc: SmcSettings = dataclasses.field(default_factory=SmcSettings)
    path: str = "fused"
    adaptive: AdaptiveHorizon | None = None
    name: str = "cgmres"

    def __post_init__(self):
        if not isinstance(self.ocp, Ocp):
            raise ValueError("CgmresSettings.ocp must be an Ocp")
        dt = self.ocp.step if self.dt is None else self.dt
        if not (math.isfinite(_real(dt)) and 0 < dt <= 10):
            raise ValueError(f"CgmresSettings.dt must be in (0, 10] s, got {self.dt!r}")
        object.__setattr__(self, "dt", float(dt))
        zeta = 1.0 / self.dt if self.zeta is None else self.zeta
        if not (math.isfinite(_real(zeta)) and 0 < zeta <= 1e6):
            raise ValueError(f"CgmresSettings.zeta must be in (0, 1e6] 1/s, got {self.zeta!r}")
        object.__setattr__(self, "zeta", float(zeta))
        n_min = self.ocp.nu if self.adaptive is None else 3 * self.adaptive.n_min
        if isinstance(self.kmax, bool) or not isinstance(self.kmax, (int, np.integer)) or not 1 <= self.kmax <= n_min:
            raise ValueError(f"CgmresSettings.kmax must be an integer in [1, 3N] = [1, {n_min}], got {self.kmax!r}")
        if self.jvp not in JVP_MODES:
            raise ValueError(f"CgmresSettings.jvp must be one of {JVP_MODES}, got {self.jvp!r}")
        if not (math.isfinite(_real(self.fd_step)) and 0 < self.fd_step <= 1e-2):
            raise ValueError(f"CgmresSettings.fd_step must be in (0, 1e-2], got {self.fd_step!r}")
        if self.lyapunov not in LYAPUNOV_RULES:
            raise ValueError(f"CgmresSettings.lyapunov must be one of {LYAPUNOV_RULES}, got {self.lyapunov!r}")
        if not (math.isfinite(_real(self.v_min)) and self.v_min >= 0):
            raise ValueError(f"CgmresSettings.v_min must be >= 0, got {self.v_min!r}")
        epsilon_sequence(self.eps0, self.eps_min, self.omega)  # validates the three
        if not (math.isfinite(_real(self.newton_tol)) and self.newton_tol > 0):
            raise ValueError(f"CgmresSettings.newton_tol must be > 0, got {self.newton_tol!r}")
        if isinstance(self.newton_max_iter, bool) or not isinstance(self.newton_max_iter, int) or self.newton_max_iter < 1:
            raise ValueError(f"CgmresSettings.newton_max_iter must be an integer >= 1, got {self.newton_max_iter!r}")
        if not (math.isfinite(_real(self.gmres_tol)) and self.gmres_tol >= 0):
            raise ValueError(f"CgmresSettings.gmres_tol must be >= 0, got {self.gmres_tol!r}")
        if not (0.0 <= _real(self.disturbance_gain) <= 1.0):
            raise ValueError(f"CgmresSettings.disturbance_gain must be in [0, 1], got {self.disturbance_gain!r}")
        if self.preconditioner not in ("jacobi", "none"):
            raise ValueError(f"CgmresSettings.preconditioner must be 'jacobi' or 'none', got {self.preconditioner!r}")
        if not (0.0 < _real(self.boundary_fraction) < 1.0):
            raise ValueError(f"CgmresSettings.boundary_fraction must be in (0, 1), got {self.boundary_fraction!r}")
        if not (_real(self.diverge_norm) > 0):
            raise ValueError(f"CgmresSettings.diverge_norm must be > 0, got {self.diverge_norm!r}")
        if not isinstance(self.smc, SmcSettings):
            raise ValueError("CgmresSettings.smc must be an SmcSettings")
        if self.path not in PATHS:
            raise ValueError(f"CgmresSettings.path must be one of {PATHS}, got {self.path!r}")
        if self.adaptive is not None:
            if not isinstance(self.adaptive, AdaptiveHorizon):
                raise ValueError("CgmresSettings.adaptive must be an AdaptiveHorizon or None")
            if self.ocp.horizon not in self.adaptive.horizons():
                raise ValueError(
                    f"ocp.horizon={self.ocp.horizon} must be one of the adaptive horizons {self.adaptive.horizons()}"
                )
        object.__setattr__(self, "predictor", bool(self.predictor))
        if not isinstance(self.name, str) or not self.name:
            raise ValueError("CgmresSettings.name must be a non-empty string")

    def horizons(self) -> tuple:
        """Every N this controller may use."""
        return (self.ocp.horizon,) if self.adaptive is None else self.adaptive.horizons()

    def replace(self, **changes) -> "CgmresSettings":
        return dataclasses.replace(self, **changes)


def bias_response(ocp: Ocp) -> tuple:
    """Response of the predicted position and velocity to a unit constant acceleration bias.

    Returns
    -------
    dp : (N+1,) array
        Position shift per stage per m/s² of bias, s² (RK4: ½T_i², exact; Euler: ½δ² i(i−1)
        on the uniform grid, ``δ((i−1)δ_0 + δ(i−1)(i−2)/2)`` with a first interval δ_0).
    dv : (N+1,) array
        Velocity shift per stage, s: T_i, the stage's time offset (iδ on the uniform grid).

    The arithmetic is the one of cgmres.c, so both paths agree bitwise.
    """
    d = ocp.step
    rk4 = ocp.discretization == "rk4"
    if ocp.uniform:
        dp = np.array([0.5 * (i * d) * (i * d) if rk4 else 0.5 * d * d * i * (i - 1)
                       for i in range(ocp.horizon + 1)])
        dv = np.array([i * d for i in range(ocp.horizon + 1)])
        return dp, dv
    d0 = ocp.first_step
    ts = [0.0 if i == 0 else d0 + (i - 1) * d for i in range(ocp.horizon + 1)]
    dp = np.array([0.5 * ts[i] * ts[i] if rk4 else (0.0 if i == 0 else d * ((i - 1) * d0 + 0.5 * d * (i - 1) * (i - 2)))
                   for i in range(ocp.horizon + 1)])
    return dp, np.array(ts)


def kernel_spec(ocp: Ocp, smc: SmcSettings) -> KernelSpec:
    """The native kernel description of one horizon: F, F·v, F_U, J, ẋ, ζ_aux and the fused update."""
    F, _, F_U = ocp.residual_pieces()
    ref, ref_dot, F_r, F_r_jvp = ocp.sampled_pieces()
    return KernelSpec(
        name=f"cgmres_n{ocp.horizon}",
        functions=(ref, ref_dot, F_r, F_r_jvp, F, F_U, ocp.cost_function(), ocp.rate_function(),
                   smc_function(smc, ocp.reference, ocp.params)),
        templates=("cgmres.c",),
        defines=(("QM_NU", str(ocp.nu)), ("QM_NR", str(ocp.n_ref))),
    )


class _Kernel:
    """Buffers and entry points of one horizon's library."""

    def __init__(self, lib: native.NativeLibrary, ocp: Ocp, settings: CgmresSettings):
        self.lib = lib
        self.ocp = ocp
        self.N = ocp.horizon
        self.nu = ocp.nu
        raw = lib.raw
        for fname in ("qm_work_size", "qm_iwork_size", "qm_nu", "qm_layout"):
            getattr(raw, fname).restype = ctypes.c_longlong
        raw.qm_layout.argtypes = [ctypes.c_longlong]
        if raw.qm_nu() != self.nu or raw.qm_layout(0) != _QS_SIZE or raw.qm_layout(2) != _QO_SIZE:
            raise RuntimeError(f"native kernel {lib.path.name} does not match this quadmpc version")
        margin = interior_margin(ocp)
        # Box of the iterate, kept strictly inside the bounds (the barrier's domain).
        self.U_lo = np.tile(np.asarray(ocp.u_min) + margin, self.N)
        self.U_hi = np.tile(np.asarray(ocp.u_max) - margin, self.N)
        self.settings_vec = np.zeros(_QS_SIZE)
        self.inp = np.zeros(7)
        self.state = np.zeros(raw.qm_layout(1))
        self.out = np.zeros(_QO_SIZE)
        self.work = np.zeros(raw.qm_work_size())
        self.iwork = np.zeros(raw.qm_iwork_size(), dtype=np.int64)
        self._ctx = np.array([a.ctypes.data for a in (self.settings_vec, self.inp, self.state, self.out,
                                                      self.work, self.iwork)], dtype=np.uintp)
        self.ctxp = int(self._ctx.ctypes.data)
        self.update = raw.qm_update_ctx
        self.update.restype = ctypes.c_int
        self.update.argtypes = [ctypes.c_void_p]
        self.F = lib.function("F")
        self.ref = lib.function("ref")
        self.ref_dot = lib.function("ref_dot")
        self.F_r = lib.function("F_r")
        self.F_r_jvp = lib.function("F_r_jvp")
        self.F_U = lib.function("F_U")
        self.J = lib.function("J")
        self.xdot = lib.function("xdot")
        self.smc = lib.function("smc")
        s = settings
        sv = self.settings_vec
        sv[_QS["dt"]] = s.dt
        sv[_QS["zeta"]] = s.zeta
        sv[_QS["fd_step"]] = s.fd_step
        sv[_QS["gmres_tol"]] = s.gmres_tol
        sv[_QS["mass"]] = ocp.params.mass
        sv[_QS["gravity"]] = ocp.params.gravity
        sv[_QS["umin"]:_QS["umin"] + 3] = ocp.u_min
        sv[_QS["umax"]:_QS["umax"] + 3] = ocp.u_max
        sv[_QS["margin"]:_QS["margin"] + 3] = interior_margin(ocp)
        sv[_QS["diverge"]] = s.diverge_norm
        sv[_QS["vmin"]] = s.v_min
        sv[_QS["kmax"]] = s.kmax
        sv[_QS["jvp_ad"]] = 1.0 if s.jvp == "ad" else 0.0
        sv[_QS["predictor"]] = 1.0 if s.predictor else 0.0
        sv[_QS["lyapunov"]] = {"off": 0.0, "strict": 1.0, "ball": 2.0}[s.lyapunov]
        sv[_QS["barrier"]] = 1.0 if ocp.barrier else 0.0
        sv[_QS["tau"]] = s.boundary_fraction
        sv[_QS["precond"]] = 1.0 if s.preconditioner == "jacobi" else 0.0
        sv[_QS["delta"]] = ocp.step
        sv[_QS["delta0"]] = ocp.steps[0]
        sv[_QS["dgain"]] = s.disturbance_gain
        sv[_QS["exact"]] = 1.0 if ocp.discretization == "rk4" else 0.0
        sv[_QS["devcost"]] = 1.0 if ocp.control_cost == "deviation" else 0.0
        self.bias_dp, self.bias_dv = bias_response(ocp)
        self.steps3 = np.repeat(np.asarray(ocp.steps), 3)  # interval of every entry of U, s
        self.lo3 = np.tile(np.asarray(ocp.u_min), self.N)
        self.hi3 = np.tile(np.asarray(ocp.u_max), self.N)

    # Views of the state vector: U | W | u_prev | c | eps
    @property
    def U(self):
        return self.state[: self.nu]

    @property
    def W(self):
        return self.state[self.nu: 2 * self.nu]

    @property
    def uprev(self):
        return self.state[2 * self.nu: 2 * self.nu + 3]

    @property
    def cint(self):
        return self.state[2 * self.nu + 3: 2 * self.nu + 6]

    def set_eps(self, eps: float) -> None:
        self.state[2 * self.nu + 6] = eps

    @property
    def D0(self):
        return self.state[2 * self.nu + 7: 3 * self.nu + 7]

    @property
    def bias_state(self):
        """d̂ (3) | previous x (6) | have-previous flag (1): the offset-free estimator."""
        return self.state[3 * self.nu + 7: 3 * self.nu + 17]

    @property
    def dhat(self):
        return self.state[3 * self.nu + 7: 3 * self.nu + 10]

    def shift_reference(self, R, params_mass: float, deviation: bool) -> None:
        """R ← R − (bias response of the prediction, and −m d̂ on u_r), in place."""
        n1 = self.N + 1
        dh = self.dhat
        Rx = R[: 6 * n1].reshape(n1, 6)
        Rx[:, 0:3] -= self.bias_dp[:, None] * dh[None, :]
        Rx[:, 3:6] -= self.bias_dv[:, None] * dh[None, :]
        if deviation:
            R[6 * n1:].reshape(self.N, 3)[:] -= params_mass * dh[None, :]

    def set_preconditioner_base(self, x, t) -> None:
        """D0 = diag(F_U) without the barrier at the current iterate (constant for a linear model)."""
        self.D0[:] = np.diag(self.F_U(self.U, x, t, self.uprev, 0.0)[0])


def build_kernels(settings: CgmresSettings, build_dir=None) -> dict:
    """Compile (or reuse) the kernel of every horizon the settings may use.

    Returns
    -------
    dict
        ``N -> quadmpc.native.NativeLibrary``.
    """
    libs = {}
    for N in settings.horizons():
        ocp = settings.ocp.replace(horizon=N)
        libs[N] = native.build(kernel_spec(ocp, settings.smc), build_dir=build_dir)
    return libs


class CgmresController(Controller):
    """Improved C/GMRES NMPC through the controller interface.

    Parameters
    ----------
    settings : CgmresSettings
        Everything; validated at construction.
    build_dir : path, optional
        Kernel cache directory (default :func:`quadmpc.native.default_build_dir`).
    libraries : dict, optional
        Already built ``N -> NativeLibrary`` (e.g. shared by a test session).
    """

    def __init__(self, settings: CgmresSettings | None = None, build_dir=None, libraries: dict | None = None):
        super().__init__()
        self.settings = settings if settings is not None else CgmresSettings()
        if not isinstance(self.settings, CgmresSettings):
            raise ValueError("settings must be a CgmresSettings")
        self.name = self.settings.name
        libs = libraries if libraries is not None else build_kernels(self.settings, build_dir)
        self._kernels = {}
        for N in self.settings.horizons():
            if N not in libs:
                raise ValueError(f"no kernel for horizon N={N}")
            self._kernels[N] = _Kernel(libs[N], self.settings.ocp.replace(horizon=N), self.settings)
        self._k = self._kernels[self.settings.ocp.horizon]
        ocp = self.settings.ocp
        self._configure(self.settings.dt, ocp.u_min, ocp.u_max, ocp.params.hover_force)
        self._eps = self.settings.eps_min
        self._calm = 0
        self._fused = self.settings.path == "fused"
        self._ready = False

    # ------------------------------------------------------------ interface
    @property
    def horizon(self) -> int:
        """Current N."""
        return self._k.N

    @property
    def U(self) -> np.ndarray:
        """Current iterate U (3N,), N (a copy)."""
        return self._k.U.copy()

    @property
    def Udot(self) -> np.ndarray:
        """Current U̇ (3N,), N/s (a copy)."""
        return self._k.W.copy()

    def describe(self) -> dict:
        """The configuration as a JSON-serialisable dict (for result files)."""
        s = self.settings
        return {
            "controller": self.name,
            "N": s.ocp.horizon,
            "kmax": s.kmax,
            "jvp": s.jvp,
            "lyapunov": s.lyapunov,
            "rho": s.ocp.rho,
            "path": s.path,
            "discretization": s.ocp.discretization,
            "control_cost": s.ocp.control_cost,
            "barrier": s.ocp.barrier,
            "adaptive": None if s.adaptive is None else dataclasses.asdict(s.adaptive),
            "disturbance_gain": s.disturbance_gain,
            "dt": s.dt,
        }

    def reset(self, x0, t0: float = 0.0) -> None:
        """Solve ``F(U, x0, t0) = 0`` along the ε sequence and prepare U̇ (Algorithm 2, lines 1–4)."""
        x0 = validate_state(x0)
        if not math.isfinite(t0):
            raise ValueError(f"t0 must be finite, got {t0!r}")
        s = self.settings
        self._records.clear()
        self._k = self._kernels[s.ocp.horizon]
        self._calm = 0
        for k in self._kernels.values():
            k.state[:] = 0.0
        k = self._k
        k.uprev[:] = self._hover
        self._eps = s.eps_min
        U, info = self._newton(k, x0, t0, project_inside(k.ocp.feedforward(t0), k.ocp),
                               epsilon_sequence(s.eps0, s.eps_min, s.omega) if k.ocp.barrier else (s.eps_min,),
                               s.newton_max_iter)
        k.U[:] = U
        k.set_eps(self._eps)
        k.set_preconditioner_base(x0, t0)
        # U̇ consistent with the continuation at t0: the warm start of the first GMRES.
        b = self._rhs(k, x0, t0)
        J = k.F_U(k.U, x0, t0, k.uprev, self._eps)[0]
        try:
            k.W[:] = np.linalg.solve(J, b)
        except np.linalg.LinAlgError:
            # Only the warm start of the first GMRES is lost; the update still runs.
            log.warning("F_U singular at reset: the first GMRES starts from U̇ = 0")
            k.W[:] = 0.0
        ref = k.ocp.reference.evaluate(t0)
        k.cint[:] = x0[3:6] - ref.v  # s(0) = 0
        self.init_info = info
        self._ready = True

    def step(self, t: float, x) -> np.ndarray:
        """One C/GMRES update at time ``t`` (s) with the measured state ``x`` (6,) [p; v].

        Returns
        -------
        u : (3,) array
            The applied world force in N (u*, or ζ_aux / the hover force on a
            fallback, flagged in :meth:`records`), always finite and in the box.
        """
        if not self._ready:
            raise RuntimeError("call reset(x0, t0) before step()")
        if self.settings.adaptive is not None:
            self._adapt(t, x)
        k = self._k
        t_start = time.perf_counter_ns()
        if self._fused:
            inp = k.inp
            inp[0] = t
            inp[1:7] = x
            if k.update(k.ctxp):
                raise RuntimeError(f"native C/GMRES update of {k.lib.path.name} failed")
            out = k.out
        else:
            out = self._python_update(k, t, x)
        u = out[0:3].copy()
        t_end = time.perf_counter_ns()
        self._records.append(t, out[_QO_RES], int(out[_QO_ITERS]), int(out[_QO_FALLBACK]), k.N,
                             t_end - t_start, int(out[_QO_KERNEL_NS]) if self._fused else t_end - t_start)
        return u

    def set_disturbance(self, d) -> None:
        """Acceleration bias d (3,) m/s² (world frame) for the next updates' prediction.

        The prediction model becomes ``v̇ = u/m − g e3 + d`` (and u_r moves by
        −m d): as the model is linear this is the unbiased OCP with the
        reference samples shifted by the bias response, which both paths
        apply. Meant for an external estimator
        (:class:`quadmpc.estimation.OffsetFreeController`); not with the
        built-in one-step estimate (``disturbance_gain > 0``).

        Raises
        ------
        ValueError
            ``d`` not 3 finite numbers, or ``disturbance_gain > 0``.
        """
        if self.settings.disturbance_gain > 0.0:
            raise ValueError("set_disturbance needs CgmresSettings.disturbance_gain = 0 "
                             "(the built-in one-step estimate would overwrite d)")
        try:
            arr = np.asarray(d, dtype=float)
        except (TypeError, ValueError):
            arr = np.full(1, np.nan)
        if arr.shape != (3,) or not np.all(np.isfinite(arr)):
            raise ValueError(f"d must be 3 finite numbers (m/s²), got {d!r}")
        d = arr
        for k in self._kernels.values():
            k.settings_vec[_QS["dgain"]] = _DGAIN_EXTERNAL
            k.dhat[:] = d

    def last_output(self) -> dict:
        """Details of the last update: u*, ζ_aux, V, V̇(u*), V̇(ζ), GMRES residual, error (copies)."""
        out = self._k.out
        return {
            "u": out[0:3].copy(), "u_star": out[3:6].copy(), "zeta": out[6:9].copy(),
            "residual_norm": float(out[_QO_RES]), "iterations": int(out[_QO_ITERS]),
            "gmres_residual": float(out[_QO_GMRES_RES]), "fallback": int(out[_QO_FALLBACK]),
            "V": float(out[_QO_V]), "Vdot_star": float(out[_QO_VDOT_STAR]),
            "Vdot_zeta": float(out[_QO_VDOT_ZETA]), "error_m": float(out[_QO_ERR]),
        }

    # ------------------------------------------------------------ pieces
    def _newton(self, k: _Kernel, x, t, U0, eps_values, max_iter):
        lo = np.tile(np.asarray(k.ocp.u_min), k.N)
        hi = np.tile(np.asarray(k.ocp.u_max), k.N)
        up = k.uprev.copy()
        barrier = k.ocp.barrier
        return newton_continuation(
            lambda U, e: k.F(U, x, t, up, e)[0].copy(),
            lambda U, e: k.F_U(U, x, t, up, e)[0].copy(),
            U0, eps_values,
            lower=lo if barrier else None, upper=hi if barrier else None,
            tol=self.settings.newton_tol, max_iter=max_iter,
        )

    def _rhs(self, k: _Kernel, x, t):
        """Continuation right-hand side with exact AD (used at reset)."""
        R = k.ref(t)[0].copy()
        F0 = k.F_r(k.U, x, R, k.uprev, self._eps)[0].copy()
        if not self.settings.predictor:
            return -self.settings.zeta * F0
        Rd = k.ref_dot(t)[0].copy()
        xd = k.xdot(x, k.U[0:3])[0].copy()
        upd = (k.U[0:3] - k.uprev) / self.settings.dt
        jv = k.F_r_jvp(k.U, x, R, k.uprev, self._eps, np.zeros(k.nu), xd, Rd, upd)[0].copy()
        return -self.settings.zeta * F0 - jv

    def _python_update(self, k: _Kernel, t, x) -> np.ndarray:
        """The readable driver: the same algorithm as cgmres.c, in numpy."""
        # Absurd measurements overflow on the way to the divergence check,
        # exactly as in C; the check, not a warning, handles them.
        with np.errstate(all="ignore"):
            return self._python_update_body(k, t, x)

    def _python_update_body(self, k: _Kernel, t, x) -> np.ndarray:
        s = self.settings
        ocp = k.ocp
        out = k.out
        out[:] = 0.0
        m, g0 = ocp.params.mass, ocp.params.gravity
        umin, umax = self._u_min, self._u_max
        x = np.asarray(x, dtype=float)
        U, W, uprev, cint = k.U, k.W, k.uprev, k.cint
        eps = self._eps
        if not (math.isfinite(t) and np.all(np.isfinite(x))):
            out[0:3] = self._hover
            uprev[:] = self._hover
            k.bias_state[9] = 0.0
            out[_QO_FALLBACK] = FALLBACK_NONFINITE
            out[_QO_RES] = np.nan
            out[_QO_ERR] = np.nan
            return out
        zraw, sv, unom, ar, e1 = (a.copy() for a in k.smc(x, t, cint))
        zc = np.clip(zraw, umin, umax)
        if not np.all(np.isfinite(zc)):
            zc = self._hover.copy()
        out[_QO_ERR] = math.sqrt(seq_dot(e1, e1))
        if s.disturbance_gain > 0.0:  # offset-free prediction, as in cgmres.c
            bs = k.bias_state
            dh, xprev = bs[0:3], bs[3:9]
            if bs[9] != 0.0:
                ainn = (x[3:6] - xprev[3:6]) / s.dt - (uprev / m - np.array([0.0, 0.0, g0]))
                dh += np.where(np.isfinite(ainn), s.disturbance_gain * (ainn - dh), 0.0)
            xprev[:] = x
            bs[9] = 1.0
        R = k.ref(t)[0].copy()
        if k.settings_vec[_QS["dgain"]] != 0.0:  # own estimate, or d̂ from set_disturbance
            k.shift_reference(R, m, ocp.control_cost == "deviation")
        F0 = k.F_r(U, x, R, uprev, eps)[0].copy()
        fnorm = math.sqrt(seq_dot(F0, F0))
        out[_QO_RES] = fnorm
        diverged = not math.isfinite(fnorm) or fnorm > s.diverge_norm
        iters, gres = 0, 0.0
        if not diverged:
            h = s.fd_step
            xd = np.zeros(6)
            upd = np.zeros(3)
            Rd = np.zeros(R.size)
            if s.predictor:
                xd = k.xdot(x, U[0:3])[0].copy()
                upd = (U[0:3] - uprev) / s.dt
                Rd = k.ref_dot(t)[0].copy()
            tdot = 1.0 if s.predictor else 0.0
            Uc, upc = U.copy(), uprev.copy()
            if s.jvp == "ad":
                zeros_u = np.zeros(k.nu)
                zeros_r = np.zeros(R.size)
                if s.predictor:
                    b = -s.zeta * F0 - k.F_r_jvp(Uc, x, R, upc, eps, zeros_u, xd, Rd, upd)[0]
                else:
                    b = -s.zeta * F0

                def matvec(v):
                    return k.F_r_jvp(Uc, x, R, upc, eps, v, np.zeros(6), zeros_r, np.zeros(3))[0].copy()
            else:
                xs, Rs, ups = x + h * xd, R + h * tdot * Rd, uprev + h * upd
                Fs = k.F_r(Uc, xs, Rs, ups, eps)[0].copy() if s.predictor else F0
                b = -s.zeta * F0 - (Fs - F0) / h

                fr = k.F_r
                fin, fout = fr.inputs, fr.outputs[0]
                fin[1][:], fin[2][:], fin[3][:], fin[4][...] = xs, Rs, ups, eps

                def matvec(v):
                    # Only U changes between products: write it in place.
                    np.multiply(v, h, out=fin[0])
                    fin[0] += Uc
                    fr.call()
                    return (fout - Fs) / h
            minv = None
            if s.preconditioner == "jacobi":
                mm = k.D0.copy()
                if ocp.barrier:
                    a, bb = U - k.lo3, k.hi3 - U
                    mm = mm + (k.steps3 * eps) * (1.0 / (a * a) + 1.0 / (bb * bb))
                minv = np.where(mm > 0.0, 1.0 / np.where(mm > 0.0, mm, 1.0), 1.0)
            Wn, info = gmres(matvec, b, W, s.kmax, s.gmres_tol, minv=minv)
            iters, gres = info.iterations, info.residual
            W[:] = Wn
            Ut = U + s.dt * W
            diverged = not np.all(np.isfinite(Ut))
        if diverged:
            U[:] = np.tile(self._hover, k.N)
            W[:] = 0.0
            out[0:3] = zc
            out[3:6] = np.nan
            out[_QO_FALLBACK] = FALLBACK_DIVERGED
        else:
            if ocp.barrier:
                # Fraction to the boundary, as in cgmres.c.
                tau = s.boundary_fraction
                Ut = np.where(Ut > k.U_hi, U + tau * (k.U_hi - U), Ut)
                Ut = np.where(Ut < k.U_lo, U + tau * (k.U_lo - U), Ut)
                np.clip(Ut, k.U_lo, k.U_hi, out=U)
            else:
                U[:] = Ut
            ustar = np.clip(U[0:3], umin, umax)
            base = -ar - unom / m - np.array([0.0, 0.0, g0])
            vdot_s = seq_dot(sv, ustar / m + base)
            vdot_z = seq_dot(sv, zc / m + base)
            V = 0.5 * seq_dot(sv, sv)
            use_zeta = False
            if s.lyapunov == "strict" or (s.lyapunov == "ball" and V > s.v_min):
                use_zeta = vdot_s > vdot_z
            out[3:6] = ustar
            out[0:3] = zc if use_zeta else ustar
            out[_QO_FALLBACK] = FALLBACK_LYAPUNOV if use_zeta else FALLBACK_NONE
            out[_QO_V], out[_QO_VDOT_STAR], out[_QO_VDOT_ZETA] = V, vdot_s, vdot_z
        out[6:9] = zc
        uprev[:] = out[0:3]
        cint += unom / m * s.dt
        out[_QO_ITERS] = iters
        out[_QO_GMRES_RES] = gres
        return out

    def _adapt(self, t, x) -> None:
        """Apply the adaptive-horizon rule before the update (see the module docstring)."""
        rule = self.settings.adaptive
        k = self._k
        if not len(self._records):
            return
        err = k.out[_QO_ERR]
        res = k.out[_QO_RES]
        target = k.N
        if (math.isfinite(err) and err > rule.grow_error) or (math.isfinite(res) and res > rule.grow_residual):
            target = min(k.N + rule.delta, rule.n_max)
            self._calm = 0
        elif math.isfinite(err) and err < rule.shrink_error:
            self._calm += 1
            if self._calm >= rule.calm_updates:
                target = max(k.N - rule.delta, rule.n_min)
                self._calm = 0
        else:
            self._calm = 0
        if target == k.N or not (math.isfinite(t) and np.all(np.isfinite(x))):
            return
        new = self._kernels[target]
        n_keep = min(k.N, target)
        U = np.empty(new.nu)
        U[: 3 * n_keep] = k.U[: 3 * n_keep]
        W = np.zeros(new.nu)
        W[: 3 * n_keep] = k.W[: 3 * n_keep]
        if target > k.N:
            # New stages start from the reference feed-forward at their times.
            U[3 * n_keep:] = new.ocp.feedforward(t)[3 * n_keep:]
        new.uprev[:] = k.uprev
        new.cint[:] = k.cint
        new.bias_state[:] = k.bias_state
        new.out[:] = k.out
        new.set_eps(self._eps)
        x = np.asarray(x, dtype=float)
        if rule.newton_iterations:
            U, _ = self._newton(new, x, t, project_inside(U, new.ocp), (self._eps,), rule.newton_iterations)
        new.U[:] = U
        new.W[:] = W
        new.set_preconditioner_base(x, t)
        self._k = new
