"""The improved C/GMRES controller (paper §3.2, Algorithms 1–2).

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

The controller is the paper's quadrotor as one instance of the general engine
(:mod:`quadmpc.engine`): :func:`quadmpc.quadrotor.description.quadrotor_description`
describes the OCP with the reference samples, the weights, the mass and the
acceleration bias as runtime parameters, so a new trajectory, CSV, weights or
mass compile nothing. Two paths run the update: ``fused`` (one call into the
engine's C loops, ``engine.c``) and ``python`` (the engine's numpy twin over the
compiled residual and products). They agree to 1e-9 relative.

Adaptive horizon (Algorithm 2's N_min, N_max, ΔN; the rule is
:class:`quadmpc.quadrotor.solvers.adaptive.AdaptiveHorizon`): on a change of N
the iterate is resampled onto the new horizon (new stages take the reference
feed-forward) and refined by dense Newton. One engine library serves every
N ≤ N_max (the largest horizon of the rule).

The solver's knobs are the engine's (:class:`quadmpc.engine.settings.EngineSettings`,
held by :class:`CgmresSettings`); the quadrotor's defaults differ from the
engine's only in the Lyapunov rule (:func:`paper_engine_settings`).
"""

from __future__ import annotations

import dataclasses
import logging
import math
import time
from types import MappingProxyType
from typing import ClassVar, Mapping

import numpy as np

from quadmpc.engine import native
from quadmpc.engine.generate import engine_spec
from quadmpc.engine.program import stage_program
from quadmpc.engine.settings import EngineSettings
from quadmpc.engine.solver import Engine
from quadmpc.engine.validation import Flag, InstanceOf, OneOf, OrNone, Real, Spec, Text, check_fields, check_kmax
from quadmpc.quadrotor.controller import Controller, validate_reset
from quadmpc.quadrotor.description import GLOBAL_LAYOUT, global_parameters, quadrotor_description, stage_parameters
from quadmpc.quadrotor.ocp import Ocp
from quadmpc.quadrotor.solvers.adaptive import AdaptiveHorizon
from quadmpc.quadrotor.aux_law import SmcSettings

log = logging.getLogger("quadmpc.cgmres")

#: Values of :attr:`CgmresSettings.path`.
PATHS = ("fused", "python")


def paper_engine_settings(**changes) -> EngineSettings:
    """The quadrotor controller's engine settings: the engine's defaults with the paper's Lyapunov check.

    The one place the quadrotor's defaults differ from the engine's:
    ``lyapunov="strict"`` (Algorithm 2, lines 9–10; the engine's own default
    is ``off``). ``changes`` are further :class:`EngineSettings` fields.
    """
    return EngineSettings(**{"lyapunov": "strict", **changes})


@dataclasses.dataclass(frozen=True)
class CgmresSettings:
    """Settings of the C/GMRES controller (defaults: the paper's §4.1 and docs/interpretations.md).

    The solver's knobs are the held :class:`~quadmpc.engine.settings.EngineSettings`
    (``engine``: k_max, ζ, Δt, the Jacobi preconditioner, the Lyapunov rule,
    the barrier continuation, ...; validated there); the fields here are the
    quadrotor controller's own. ``settings.with_engine(kmax=3)`` changes engine
    fields and keeps the others.

    Parameters
    ----------
    ocp : Ocp
        The OCP; its ``horizon`` is the (initial) N.
    engine : EngineSettings
        The engine's runtime settings. Default :func:`paper_engine_settings`:
        the engine's defaults (Δt = ``ocp.step``, the paper's δ = Δt = 0.1 s;
        ζ = 1/Δt; k_max = 5, the paper's d_max; forward-difference products,
        the paper's FDGMRES; no predictor; Jacobi preconditioner; ε from 1 to
        1e-3) with the paper's contraction check ``lyapunov="strict"``.
        ``engine.kmax`` must be in [1, 3N] (with an adaptive horizon, its
        smallest N). Notes on the quadrotor: without the predictor the update
        corrects U to the *current* parameters and the applied input is the
        solution at t; with it, ``U + U̇Δt`` solves the problem of ``t + Δt``
        but is applied at t, and with Δt = δ = 0.1 s this one-period lead
        raised the closed-loop cost by 9 % over the converged NMPC (25.4 vs
        23.3 on the point-mass lissajous, N = 10), while the correction alone
        is within 0.1 %. Near an active bound the barrier makes F_U stiff:
        k_max ≤ 3 unpreconditioned iterations diverged with |F_x|, |F_y| ≤ 1 N,
        preconditioned they track. The ``ball`` rule's V = ½sᵀs is in (m/s)².
    disturbance_gain : float
        Offset-free prediction (beyond the paper): gain α of the estimate
        ``d̂ ← d̂ + α (a_meas − d̂)`` of a constant acceleration bias from the
        velocity prediction error of the last period; the prediction model
        becomes ``v̇ = u/m − g e3 + d̂`` (and u_r shifts by −m d̂), which removes
        the steady offset of a wrong mass or a steady wind. Default 0 (off,
        the paper's scheme), range [0, 1].
    smc : SmcSettings
        Gains of ζ_aux.
    model_drag : bool
        Describe the linear drag term ``−D∘v/m`` in the prediction model,
        ζ_aux and V̇ (beyond the paper), with D a runtime global parameter
        (:meth:`CgmresController.set_drag`; D changes compile nothing).
        Default False: the kernel is the paper's model without the term (a
        runtime parameter costs work even when zero); ``set_drag`` then
        accepts only D = 0.
    aux_leak : float
        Washout rate λ of ζ_aux's integrator state c (beyond the paper), 1/s,
        in [0, 1000]; default 0 (the paper's ``ċ = u_nom/m``). With λ > 0,
        before each update ``c ← c + (1 − e^{−λΔt})(e2 − c)``, i.e.
        ``ċ = u_nom/m + λ s``: the sliding variable s = e2 − c forgets the
        model mismatch it integrates (force lag, the NMPC's own input) at the
        rate λ instead of keeping it, so that the check's
        ``V̇(u*) − V̇(ζ) = sᵀ(u* − ζ)/m`` compares along the recent mismatch,
        not along a drifted, stale s. Applied in Python on the engine state
        (an exported kernel does not carry it).
    path : {"fused", "python"}
        One native call per update (default) or the numpy driver.
    adaptive : AdaptiveHorizon or None
        Adaptive horizon rule; None (default) keeps N fixed.
    name : str
        Registry name reported in results, default ``"cgmres"``.
    """

    ocp: Ocp = dataclasses.field(default_factory=Ocp)
    engine: EngineSettings = dataclasses.field(default_factory=paper_engine_settings)
    disturbance_gain: float = 0.0
    smc: SmcSettings = dataclasses.field(default_factory=SmcSettings)
    model_drag: bool = False
    aux_leak: float = 0.0
    path: str = "fused"
    adaptive: AdaptiveHorizon | None = None
    name: str = "cgmres"

    #: Valid values of each field (see :mod:`quadmpc.engine.validation`); the engine's fields are
    #: :attr:`EngineSettings.FIELD_SPECS`, k_max ≤ 3N and the adaptive horizons follow in __post_init__.
    FIELD_SPECS: ClassVar[Mapping[str, Spec]] = MappingProxyType({
        "ocp": InstanceOf(Ocp),
        "engine": InstanceOf(EngineSettings),
        "disturbance_gain": Real(lo=0.0, hi=1.0),
        "smc": InstanceOf(SmcSettings),
        "model_drag": Flag(),
        "aux_leak": Real(lo=0.0, hi=1000.0, unit="1/s"),
        "path": OneOf(PATHS),
        "adaptive": OrNone(InstanceOf(AdaptiveHorizon)),
        "name": Text(),
    })

    def __post_init__(self):
        check_fields(self, **self.FIELD_SPECS)
        # GMRES cannot take more iterations than the 3N unknowns of the smallest horizon.
        n_min = self.ocp.nu if self.adaptive is None else 3 * self.adaptive.n_min
        check_kmax("CgmresSettings.engine.kmax", self.engine.kmax, n_min)
        if self.adaptive is not None and self.ocp.horizon not in self.adaptive.horizons():
            raise ValueError(
                f"ocp.horizon={self.ocp.horizon} must be one of the adaptive horizons {self.adaptive.horizons()}"
            )

    @property
    def update_period(self) -> float:
        """The update period Δt in s: ``engine.dt``, or the OCP's step δ when that is None (as the engine)."""
        return float(self.ocp.step if self.engine.dt is None else self.engine.dt)

    def horizons(self) -> tuple:
        """Every N this controller may use."""
        return (self.ocp.horizon,) if self.adaptive is None else self.adaptive.horizons()

    def replace(self, **changes) -> "CgmresSettings":
        """A copy with some fields changed (validated again)."""
        return dataclasses.replace(self, **changes)

    def with_engine(self, **changes) -> "CgmresSettings":
        """A copy whose held engine settings have some fields changed (the others kept; validated again)."""
        return dataclasses.replace(self, engine=self.engine.replace(**changes))


def controller_description(settings: CgmresSettings):
    """The engine description of a controller configuration (N_max = its largest horizon)."""
    return quadrotor_description(settings.ocp, settings.smc, max_horizon=max(settings.horizons()),
                                 drag=settings.model_drag)


def kernel_spec(ocp: Ocp, smc: SmcSettings | None = None):
    """The native kernel description of the quadrotor engine for ``ocp`` (any N, reference, weights, mass)."""
    return engine_spec(quadrotor_description(ocp, smc))


def build_kernels(settings: CgmresSettings, build_dir=None) -> dict:
    """Compile (or reuse) the engine library of the settings: one library serves every horizon.

    Returns
    -------
    dict
        ``{"engine": quadmpc.engine.native.NativeLibrary}`` (a dict, so that callers may merge
        the libraries of several configurations).
    """
    return {"engine": native.build(engine_spec(controller_description(settings)), build_dir=build_dir)}


class CgmresController(Controller):
    """Improved C/GMRES NMPC through the controller interface (the quadrotor instance of the engine).

    Parameters
    ----------
    settings : CgmresSettings
        Everything; validated at construction.
    build_dir : path, optional
        Kernel cache directory (default :func:`quadmpc.engine.native.default_build_dir`).
    libraries : dict, optional
        Already built libraries (from :func:`build_kernels`, e.g. shared by a test session).
    """

    def __init__(self, settings: CgmresSettings | None = None, build_dir=None, libraries: dict | None = None):
        super().__init__()
        self.settings = settings if settings is not None else CgmresSettings()
        if not isinstance(self.settings, CgmresSettings):
            raise ValueError("settings must be a CgmresSettings")
        self.name = self.settings.name
        s = self.settings
        desc = controller_description(s)
        if libraries is not None:
            if "engine" not in libraries:
                raise ValueError("libraries must hold the engine library under 'engine' (see build_kernels)")
            lib = libraries["engine"]
        else:
            lib = native.build(engine_spec(desc), build_dir=build_dir)
        self._engine = Engine(desc, s.engine, library=lib)
        ocp = s.ocp
        self._configure(s.update_period, ocp.u_min, ocp.u_max, ocp.params.hover_force)
        self._calm = 0
        self._fused = s.path == "fused"
        # Read at every step: settings are frozen, and out is the engine's one output buffer.
        self._adaptive = s.adaptive
        self._gain = s.disturbance_gain
        oi = self._engine.oi
        self._out_u = self._engine.out[oi["u"]]
        self._out_slots = (oi["residual_norm"], oi["iterations"], oi["fallback"], oi["kernel_ns"])
        self._ready = False
        self._mass = ocp.params.mass
        self._g = np.array([0.0, 0.0, ocp.params.gravity])
        self._bias = self._engine.p_global[GLOBAL_LAYOUT["bias"]]
        self._drag = self._engine.p_global[GLOBAL_LAYOUT["drag"]]
        # Offset-free estimate (disturbance_gain > 0): previous measurement and whether it is usable.
        self._xprev = np.zeros(6)
        self._have_prev = False
        self._external_bias = np.zeros(3)
        # An external bias estimate (set_disturbance) enters ζ_aux and V̇ too (w = 1); the built-in
        # one-step estimate does not (w = 0, its behaviour before, engine/quadrotor.py).
        self._engine.p_global[:] = global_parameters(ocp, aux_bias=0.0 if s.disturbance_gain > 0.0 else 1.0)
        self._drag_m = np.zeros(3)  # D/m, for the one-step estimate
        # The reference runs inside the engine as a program of its CasADi expression (no compile);
        # one the interpreter cannot run is sampled in Python at every update instead.
        try:
            self._engine.set_stage_program(stage_program(ocp.reference.function(), columns=(0, 3, 6, None)))
            self._sample_in_python = False
        except ValueError as exc:
            log.info("reference sampled in Python: %s", exc)
            self._sample_in_python = True
        # Nothing for Python to do before the fused call: the state goes to the engine as given (it
        # converts or rejects it), the update's only Python work.
        self._plain = self._fused and self._gain == 0.0 and not self._sample_in_python

    # ------------------------------------------------------------ interface
    @property
    def engine(self) -> Engine:
        """The engine instance (buffers, settings, description)."""
        return self._engine

    @property
    def horizon(self) -> int:
        """Current N."""
        return self._engine.N

    @property
    def U(self) -> np.ndarray:
        """Current iterate U (3N,), N (a copy)."""
        return self._engine.U.copy()

    @property
    def Udot(self) -> np.ndarray:
        """Current U̇ (3N,), N/s (a copy)."""
        return self._engine.W.copy()

    @property
    def disturbance(self) -> np.ndarray:
        """The acceleration bias d̂ (3,) in m/s² in the prediction model ``v̇ = u/m − g e3 + d̂`` (a copy)."""
        return self._bias.copy()

    def set_disturbance(self, d) -> None:
        """Acceleration bias d (3,) m/s² (world frame) for the next updates' prediction.

        The prediction model becomes ``v̇ = u/m − g e3 + d`` (and u_r moves by
        −m d; ζ_aux by −m d and the Lyapunov check's V̇ by sᵀd, so that the
        auxiliary law answers the same disturbance): d enters the engine as a
        global parameter (no compile) and
        stays until changed (reset keeps it). Meant for an external estimator
        (:class:`quadmpc.quadrotor.estimation.OffsetFreeController`); not with the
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
        self._external_bias[:] = arr
        self._bias[:] = arr

    @property
    def drag(self) -> np.ndarray:
        """The linear drag D (3,) in N·s/m (world axes) of the prediction model ``v̇ = u/m − g e3 + d − D∘v/m``
        (a copy; zero unless set)."""
        return self._drag.copy()

    def set_drag(self, D) -> None:
        """Linear drag D (3,) N·s/m (world axes) in the prediction model, the Lyapunov check and ζ_aux.

        The prediction becomes ``v̇ = u/m − g e3 + d − D∘v/m`` (u_r and the
        initial guess move by +D∘v_r, ζ_aux by +D∘v): D enters the engine as a
        global parameter, nothing recompiles, and it stays until changed
        (reset keeps it). Needs a kernel described with the term
        (``CgmresSettings.model_drag``; ``ControllerConfig.model_drag`` sets
        it); without, only D = 0 is accepted.

        Raises
        ------
        ValueError
            ``D`` not 3 finite numbers in [0, 100] N·s/m, or D ≠ 0 with
            ``CgmresSettings.model_drag`` False.
        """
        try:
            arr = np.asarray(D, dtype=float)
        except (TypeError, ValueError):
            arr = np.full(1, np.nan)
        if arr.shape != (3,) or not np.all(np.isfinite(arr)) or np.any(arr < 0.0) or np.any(arr > 100.0):
            raise ValueError(f"D (model drag) must be 3 finite numbers in [0, 100] N·s/m, got {D!r}")
        if not self.settings.model_drag and np.any(arr != 0.0):
            raise ValueError("D (model drag) ≠ 0 needs CgmresSettings.model_drag = True: this kernel is described "
                             "without the drag term (ControllerConfig.model_drag sets it)")
        self._drag[:] = arr
        self._drag_m[:] = arr / self._mass

    def describe(self) -> dict:
        """The configuration as a JSON-serialisable dict (for result files)."""
        s = self.settings
        return {
            "controller": self.name,
            "N": s.ocp.horizon,
            "kmax": s.engine.kmax,
            "jvp": s.engine.jvp,
            "lyapunov": s.engine.lyapunov,
            "rho": s.ocp.rho,
            "path": s.path,
            "discretization": s.ocp.discretization,
            "control_cost": s.ocp.control_cost,
            "barrier": s.ocp.barrier,
            "adaptive": None if s.adaptive is None else dataclasses.asdict(s.adaptive),
            "disturbance_gain": s.disturbance_gain,
            "model_drag": [float(v) for v in self._drag],
            "dt": s.update_period,
            "engine": self._engine.lib.path.name,
            **s.ocp.vehicle_settings(),
            "smc_gains": dataclasses.asdict(s.smc),
            **({"aux_leak": s.aux_leak} if s.aux_leak else {}),
        }

    def _stage_parameters(self, t: float) -> None:
        e = self._engine
        ocp = self.settings.ocp
        stage_parameters(ocp.reference, t, e.N, ocp.step, out=e.p_stage,
                         first_step=None if ocp.uniform else ocp.first_step)

    def reset(self, t0: float, x0) -> None:
        """Solve ``F(U, x0, t0) = 0`` along the ε sequence and prepare U̇ (Algorithm 2, lines 1–4)."""
        t0, x0 = validate_reset(t0, x0)
        s = self.settings
        e = self._engine
        self._records.clear()
        self._calm = 0
        e.set_horizon(s.ocp.horizon)
        self._have_prev = False
        self._bias[:] = 0.0 if s.disturbance_gain > 0.0 else self._external_bias
        self._stage_parameters(t0)
        # Initial guess: the feed-forward m(a_r + g e3 − d) at every stage (the description's
        # initial input, evaluated by the engine; = Ocp.feedforward), strictly inside the box.
        info = e.reset(t0, x0, u_prev=self._hover)
        if not info.converged:
            log.warning("initial Newton did not converge: ‖F‖ = %.3g after %d iterations",
                        info.residual_norm, info.iterations)
        if info.singular:
            log.warning("F_U singular at reset: the first GMRES starts from U̇ = 0")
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
            raise RuntimeError("call reset(t0, x0) before step()")
        if self._adaptive is not None:
            self._adapt(t, x)
        e = self._engine
        t_start = time.perf_counter_ns()
        if self.settings.aux_leak > 0.0:
            self._leak_aux_state(t, x)
        if self._plain:
            u = e.update_input(t, x)
        else:
            x = np.asarray(x, dtype=float)
            gain = self._gain
            if gain > 0.0 or self._sample_in_python:
                finite = math.isfinite(t) and bool(np.isfinite(x).all())
                if gain > 0.0:
                    self._estimate_bias(x, finite, gain)
                if finite and self._sample_in_python:
                    self._stage_parameters(t)
            if self._fused:
                e.update(t, x)
            else:
                e.update_python(t, x)
            u = self._out_u.copy()
        t_end = time.perf_counter_ns()
        out = e.out
        i_res, i_it, i_fb, i_ns = self._out_slots
        self._records.append(t, out[i_res], int(out[i_it]), int(out[i_fb]), e.N,
                             t_end - t_start, int(out[i_ns]) if self._fused else t_end - t_start)
        return u

    def _leak_aux_state(self, t: float, x) -> None:
        """``c ← c + (1 − e^{−λΔt})(e2 − c)`` with e2 = v − v_r(t) (``CgmresSettings.aux_leak``)."""
        x = np.asarray(x, dtype=float)
        if not (math.isfinite(t) and bool(np.isfinite(x).all())):
            return  # the engine's safe law takes a non-finite state; c stays
        v_r = np.asarray(self.settings.ocp.reference.evaluate(np.array([t])).v, dtype=float).reshape(-1)
        z = self._engine.z
        z += -math.expm1(-self.settings.aux_leak * self.dt) * ((x[3:6] - v_r) - z)

    def _estimate_bias(self, x, finite: bool, gain: float) -> None:
        """d̂ ← d̂ + α (a_meas − d̂) from the last period's velocity prediction error (offset-free prediction)."""
        if not finite:
            self._have_prev = False  # the next estimate needs two good measurements
            return
        if self._have_prev:
            with np.errstate(all="ignore"):
                ainn = ((x[3:6] - self._xprev[3:6]) / self.dt - (self._engine.u_prev / self._mass - self._g)
                        + self._drag_m * self._xprev[3:6])
            self._bias += np.where(np.isfinite(ainn), gain * (ainn - self._bias), 0.0)
        self._xprev[:] = x
        self._have_prev = True

    def last_output(self) -> dict:
        """Details of the last update: u*, ζ_aux, V, V̇(u*), V̇(ζ), GMRES residual, error (copies)."""
        e = self._engine
        out, oi = e.out, e.oi
        return {
            "u": out[oi["u"]].copy(), "u_star": out[oi["u_star"]].copy(), "zeta": out[oi["u_aux"]].copy(),
            "residual_norm": float(out[oi["residual_norm"]]), "iterations": int(out[oi["iterations"]]),
            "gmres_residual": float(out[oi["gmres_residual"]]), "fallback": int(out[oi["fallback"]]),
            "V": float(out[oi["V"]]), "Vdot_star": float(out[oi["Vdot_star"]]),
            "Vdot_zeta": float(out[oi["Vdot_aux"]]), "error_m": float(out[oi["error"]]),
        }

    # ------------------------------------------------------------ adaptive horizon
    def _adapt(self, t, x) -> None:
        """Apply the adaptive-horizon rule before the update (see the module docstring)."""
        rule = self.settings.adaptive
        e = self._engine
        if not len(self._records):
            return
        oi = e.oi
        N = e.N
        target, self._calm = rule.next_horizon(N, e.out[oi["error"]], e.out[oi["residual_norm"]], self._calm)
        if target == N or not (math.isfinite(t) and np.all(np.isfinite(x))):
            return
        n_keep = min(N, target)
        U_old, W_old = e.U.copy(), e.W.copy()
        e.set_horizon(target)
        ocp = self.settings.ocp.replace(horizon=target)
        U = np.empty(3 * target)
        U[: 3 * n_keep] = U_old[: 3 * n_keep]
        if target > N:
            # New stages start from the reference feed-forward at their times.
            U[3 * n_keep:] = ocp.feedforward(t)[3 * n_keep:]
        W = np.zeros(3 * target)
        W[: 3 * n_keep] = W_old[: 3 * n_keep]
        e.U[:] = e.project_inside(U)
        e.W[:] = W
        self._stage_parameters(t)
        e.refine(t, np.asarray(x, dtype=float), rule.newton_iterations)
