"""Registry of named controllers, so the CLI and the benchmarks pick them by name.

=================  ==================================================================
name               configuration
=================  ==================================================================
improved           the paper's scheme: smoothing ρ = 1, log barrier with ε
                   continuation, C/GMRES (fused native update), Lyapunov check
                   ``strict`` (Algorithm 2, lines 9–10); adaptive N on request
improved-python    the same through the readable numpy driver
cgmres             ``improved`` with the Lyapunov check off: the pure NMPC
mcgmres            Shen et al. 2017 (the paper's ref. [28]) as a configuration of
                   the same code: ρ = 0, fixed ε (no continuation), plain FDGMRES
                   (no preconditioner), fixed N, no fallback, first input
                   clipped to the box
ipopt              the same OCP, bounds hard, solved to convergence by IPOPT
                   (the paper's Table 1 "Hamiltonian-based NMPC")
smc                ζ_aux (fixed-time integral sliding mode) alone
=================  ==================================================================
"""

from __future__ import annotations

import dataclasses
from types import MappingProxyType
from typing import ClassVar, Mapping


from quadmpc.quadrotor.controller import Controller
from quadmpc.quadrotor.names import CONTROLLER_NAMES, FIRST_INTERVALS
from quadmpc.quadrotor.estimation import DisturbanceObserver, EstimatorSettings, OffsetFreeController
from quadmpc.quadrotor.latency import LAG, LatencyCompensator, check_latency
from quadmpc.quadrotor.ocp import Ocp
from quadmpc.quadrotor.params import PAPER_U_MAX, PAPER_U_MIN, VehicleParams
from quadmpc.quadrotor.references import Lissajous, Reference
from quadmpc.engine.settings import EngineSettings
from quadmpc.engine.validation import Flag, InstanceOf, Int, OneOf, OrNone, Real, Spec, Vector, check_fields
from quadmpc.quadrotor.solvers.adaptive import AdaptiveHorizon
from quadmpc.quadrotor.solvers.cgmres import CgmresController, CgmresSettings, paper_engine_settings
from quadmpc.quadrotor.solvers.ipopt import IpoptController, IpoptSettings
from quadmpc.quadrotor.aux_law import SmcSettings
from quadmpc.quadrotor.solvers.smc import SmcController, SmcControllerSettings
from quadmpc.quadrotor.derive import derived_weights, smc_gains
from quadmpc.quadrotor.vehicle import Vehicle, force_box
from quadmpc.quadrotor.timing import check_rate, update_period  # noqa: F401 - importable from here too

#: Gain of the acceleration-bias estimate when ``offset_free`` is on: half of
#: the last period's prediction error each update (settles in a few periods
#: without passing the measurement noise straight into the model).
OFFSET_FREE_GAIN = 0.5


@dataclasses.dataclass(frozen=True)
class ControllerConfig:
    """What every named controller is built from.

    Parameters
    ----------
    name : str
        One of :data:`CONTROLLER_NAMES`.
    horizon : int
        N, default 10, in [1, 500] (``Ocp.horizon``, the engine's range).
    kmax : int
        GMRES iterations per update (the paper's d_max), default 5, in [1, 3N].
    dt : float
        Shooting interval δ of the prediction in s, default 0.1, in (0, 10];
        also the update period when ``rate`` is None (the paper: Δt = δ).
    rate : float or None
        Update rate 1/Δt in Hz, set apart from δ (e.g. 100): the controller
        is called every Δt = 1/rate s while it predicts over N intervals of δ.
        Default None = 1/δ (the paper's timing, Δt = δ). Valid: finite,
        > 0 and not slower than the shooting interval (1/rate ≤ δ, relative
        tolerance 1e-9); that it divides the inner-loop rate into a whole
        number of inner steps is checked with the plant
        (:func:`check_rate`).
    first_interval : {"step", "update"}
        Length of the prediction's first interval: ``step`` (default) = δ, the
        uniform grid; ``update`` = the update period Δt (``Ocp.first_step``),
        so that u_0 is the input of exactly the time it is applied (beyond
        the paper; identical to ``step`` when Δt = δ).
    reference : Reference
        Trajectory, default the paper's lissajous.
    params : VehicleParams or None
        Vehicle of the prediction model (mass, gravity, inertia); None
        (default) = ``vehicle.params``, or the paper's without ``vehicle``.
        With ``vehicle`` it must be ``vehicle.params``.
    u_min, u_max : tuple of 3 float or None
        Force box in N; None (default) = the box of ``vehicle``
        (:func:`~quadmpc.quadrotor.vehicle.force_box`), or the paper's
        (−8, −8, 2) and (8, 8, 22) without ``vehicle``.
    vehicle : quadmpc.quadrotor.vehicle.Vehicle or None
        The whole model vehicle (its description goes into results as
        ``model_vehicle``); default None (the paper's ``params`` and box).
    discretization : {"euler", "rk4"}
        Prediction model, default ``euler``.
    jvp : {"fd", "ad"} or None
        Products F_U v; None = the configuration's own (``fd``).
    lyapunov : {"strict", "ball", "off"} or None
        Override of the contraction-check rule (None = the configuration's own).
    adaptive : bool
        Adaptive horizon N ∈ {5, 10, 15} (improved/cgmres only), default False.
    offset_free : bool
        Offset-free prediction with an estimated acceleration bias (beyond
        the paper; C/GMRES controllers only), default False: the one-step
        estimate of ``CgmresSettings.disturbance_gain``.
    Q : tuple of 6 float or None
        Stage weights on the [p; v] error (``Ocp.Q``); None = the paper's
        ``diag(100, 100, 320, 300, 340, 160)``.
    R : tuple of 3 float or None
        Input weights (``Ocp.R``), 1/(N² s); None = the paper's (1, 1, 1),
        with ``vehicle`` scaled by ``(1.12 kg/m)²``
        (:func:`~quadmpc.quadrotor.derive.derived_weights`).
    P : tuple of 6 float or None
        Terminal weights (``Ocp.P``); None = the paper's.
    rho : float or None
        Smoothing weight ρ (``Ocp.rho``); None = the configuration's own (1,
        0 for ``mcgmres``), with ``vehicle`` scaled as ``R``.
    estimator : EstimatorSettings or None
        Offset-free prediction through the Kalman filter on [p, v, d] of
        :mod:`quadmpc.quadrotor.estimation` (C/GMRES controllers only; not with
        ``offset_free``). Default None (off).
    model_drag : tuple of 3 float
        Linear drag D (world x, y, z), N·s/m, in the C/GMRES prediction
        model ``v̇ = u/m − g e3 + d − D∘v/m``, its Lyapunov check and ζ_aux
        (a runtime parameter of the engine: nothing recompiles; beyond the
        paper). Default (0, 0, 0) = the paper's model (its kernel is described
        without the term, ``CgmresSettings.model_drag``); each in [0, 100];
        C/GMRES controllers only. With ``estimator``, the filter's
        own drag that the prediction does not carry is held over the horizon
        as a bias (:meth:`DisturbanceObserver.prediction_bias`).
    smc_gains : SmcSettings or None
        Gains of ζ_aux: the auxiliary law of the C/GMRES controllers'
        Lyapunov check (``CgmresSettings.smc``) and the law of ``smc``
        (``SmcControllerSettings.gains``); not for ``ipopt``. Default None =
        the paper's :class:`SmcSettings` (k1 = k2 = 4, ...), with ``vehicle``
        in its mass and attitude time scale
        (:func:`~quadmpc.quadrotor.derive.smc_gains`).
    aux_leak : float
        Washout rate of ζ_aux's integrator state in 1/s
        (``CgmresSettings.aux_leak``), in [0, 1000]; default 0 (the paper's
        law); C/GMRES controllers only. The ``offset-free`` preset sets the
        filter's bandwidth ω_d.
    precond_refresh : int
        Recompute the Jacobi preconditioner diag(F_U) every this many updates
        (``EngineSettings.precond_refresh``); default 0 = at reset only;
        C/GMRES controllers only.
    shift_stages : int
        Move the iterate on by this many stages before every update
        (``EngineSettings.shift_stages``); default 0 (no shift); C/GMRES
        controllers only.
    latency : float
        The measurement latency L the controller compensates, s: the late
        state is predicted forward over L with the model and the forces
        already sent (:mod:`quadmpc.quadrotor.latency`; with ``estimator``
        inside the filter). Default 0 (none); in [0, N·δ), shorter than the
        prediction horizon.
    latency_lag : float
        Time constant τ of the applied force's response to the command in
        the compensation's model, s (without ``estimator``; the filter has
        its own ``EstimatorSettings.lag``). Default 0; in [0, 1].
    """

    name: str = "improved"
    horizon: int = 10
    kmax: int = 5
    dt: float = 0.1
    rate: float | None = None
    first_interval: str = "step"
    reference: Reference = dataclasses.field(default_factory=Lissajous)
    params: VehicleParams | None = None
    u_min: tuple | None = None
    u_max: tuple | None = None
    discretization: str = "euler"
    jvp: str | None = None
    lyapunov: str | None = None
    adaptive: bool = False
    offset_free: bool = False
    Q: tuple | None = None
    R: tuple | None = None
    P: tuple | None = None
    rho: float | None = None
    estimator: EstimatorSettings | None = None
    model_drag: tuple = (0.0, 0.0, 0.0)
    smc_gains: SmcSettings | None = None
    aux_leak: float = 0.0
    precond_refresh: int = 0
    shift_stages: int = 0
    vehicle: Vehicle | None = None
    latency: float = 0.0
    latency_lag: float = 0.0

    #: Valid values of the fields checked here on their own (messages name the bare field); the OCP's and
    #: the solver's fields are checked by Ocp and the controller's settings (:meth:`settings`).
    FIELD_SPECS: ClassVar[Mapping[str, Spec]] = MappingProxyType({
        "name": OneOf(CONTROLLER_NAMES),
        # The OCP's own ranges, named by this class's fields (dt is the OCP's step δ).
        "horizon": Ocp.FIELD_SPECS["horizon"],
        "dt": Ocp.FIELD_SPECS["step"],
        "first_interval": OneOf(FIRST_INTERVALS),
        "adaptive": Flag(),
        "offset_free": Flag(),
        "estimator": OrNone(InstanceOf(EstimatorSettings)),
        "model_drag": Vector(Real(lo=0.0, hi=100.0, unit="N·s/m"), 3),
        "smc_gains": OrNone(InstanceOf(SmcSettings)),
        "aux_leak": Real(lo=0.0, hi=1000.0, unit="1/s"),
        "vehicle": OrNone(InstanceOf(Vehicle)),
        "latency_lag": LAG,
        "params": OrNone(InstanceOf(VehicleParams)),
        # Integers here; EngineSettings states their ranges.
        "precond_refresh": Int(),
        "shift_stages": Int(),
    })

    def __post_init__(self):
        check_fields(self, owner="", **self.FIELD_SPECS)
        object.__setattr__(self, "latency", check_latency("latency", self.latency, self.horizon, self.dt))
        self._resolve_vehicle()
        if self.adaptive and self.name not in ("improved", "improved-python", "cgmres"):
            raise ValueError(f"adaptive horizon is available for improved, improved-python and cgmres, not {self.name!r}")
        if self.offset_free and self.name in ("ipopt", "smc"):
            raise ValueError(f"offset_free is available for the C/GMRES controllers, not {self.name!r}")
        if self.rate is not None:
            update_period(self.rate, self.dt)  # ValueError naming `rate`
            object.__setattr__(self, "rate", float(self.rate))
        if self.estimator is not None:
            if self.name in ("ipopt", "smc"):
                raise ValueError(f"estimator is available for the C/GMRES controllers, not {self.name!r}")
            if self.offset_free:
                raise ValueError("estimator and offset_free are two estimators of the same bias: choose one")
            # The bandwidth's range depends on the update period: check it now.
            DisturbanceObserver(self.estimator, self.params, self.update_period)
        if any(self.model_drag) and self.name in ("ipopt", "smc"):
            raise ValueError(f"model_drag is available for the C/GMRES controllers, not {self.name!r}")
        if self.aux_leak and self.name in ("ipopt", "smc"):
            raise ValueError(f"aux_leak is available for the C/GMRES controllers, not {self.name!r}")
        if self.smc_gains is not None and self.name == "ipopt":
            raise ValueError("smc_gains is available for the C/GMRES controllers and smc, not 'ipopt'")
        if (self.precond_refresh or self.shift_stages) and self.name in ("ipopt", "smc"):
            raise ValueError(f"precond_refresh and shift_stages are available for the C/GMRES controllers, "
                             f"not {self.name!r}")
        if self.adaptive and self.horizon not in (5, 10, 15):
            raise ValueError(f"with adaptive horizon, N must be 5, 10 or 15; got {self.horizon}")
        # Validate everything now (the OCP, then the controller's own settings such
        # as kmax in [1, 3N]), with their own messages, rather than at make_controller.
        self.settings()

    def _resolve_vehicle(self) -> None:
        """Fill ``params``, the force box and, with ``vehicle``, R, ρ and ζ_aux's gains from ``vehicle`` (or the
        paper's), and check ``params`` agrees with it."""
        set_ = lambda key, value: object.__setattr__(self, key, value)  # noqa: E731
        if self.vehicle is None:
            if self.params is None:
                set_("params", VehicleParams())
            box = (PAPER_U_MIN, PAPER_U_MAX)
        else:
            if self.params is None:
                set_("params", self.vehicle.params)
            elif self.params != self.vehicle.params:
                raise ValueError(f"params and vehicle must describe the same model vehicle: vehicle "
                                 f"{self.vehicle.name!r} has {self.vehicle.params}, params is {self.params} "
                                 "(leave params out, or pass the vehicle scaled as wanted)")
            box = force_box(self.vehicle)
            # The paper's R, ρ and ζ_aux gains are in newtons of a 1.12 kg vehicle: scaled to this one
            # (quadmpc.quadrotor.derive), written into the fields so that results state them.
            weights = derived_weights(self.vehicle, rho=0.0 if self.name == "mcgmres" else 1.0)
            if self.R is None:
                set_("R", weights["R"])
            if self.rho is None:
                set_("rho", weights["rho"])
            if self.smc_gains is None and self.name != "ipopt":
                set_("smc_gains", smc_gains(self.vehicle, SmcSettings()))
        if self.u_min is None:
            set_("u_min", tuple(box[0]))
        if self.u_max is None:
            set_("u_max", tuple(box[1]))

    @property
    def update_period(self) -> float:
        """The update period Δt in s: 1/rate, or δ when ``rate`` is None."""
        return self.dt if self.rate is None else update_period(self.rate, self.dt)

    def ocp(self) -> Ocp:
        """The OCP description of this configuration."""
        return Ocp(
            horizon=self.horizon,
            step=self.dt,
            first_step=self.update_period if self.first_interval == "update" else None,
            rho=(0.0 if self.name == "mcgmres" else 1.0) if self.rho is None else self.rho,
            **{k: v for k, v in (("Q", self.Q), ("R", self.R), ("P", self.P)) if v is not None},
            u_min=self.u_min,
            u_max=self.u_max,
            discretization=self.discretization,
            params=self.params,
            reference=self.reference,
        )

    def settings(self):
        """The frozen settings object of the underlying controller class."""
        ocp = self.ocp()
        if self.name == "ipopt":
            return IpoptSettings(ocp=ocp, dt=self.update_period, name=self.name)
        if self.name == "smc":
            return SmcControllerSettings(reference=self.reference, params=self.params, dt=self.update_period,
                                         u_min=self.u_min, u_max=self.u_max, name=self.name,
                                         **({} if self.smc_gains is None else {"gains": self.smc_gains}))
        return CgmresSettings(ocp=ocp, engine=self.engine_settings(), name=self.name,
                              disturbance_gain=OFFSET_FREE_GAIN if self.offset_free else 0.0,
                              model_drag=any(v != 0.0 for v in self.model_drag), aux_leak=self.aux_leak,
                              path="python" if self.name == "improved-python" else "fused",
                              adaptive=AdaptiveHorizon() if self.adaptive else None,
                              **({} if self.smc_gains is None else {"smc": self.smc_gains}))

    def engine_settings(self) -> EngineSettings:
        """The engine settings of a C/GMRES controller of this configuration (one EngineSettings per controller)."""
        if self.name in ("ipopt", "smc"):
            raise ValueError(f"{self.name!r} runs no C/GMRES engine")
        knobs = dict(dt=self.update_period, kmax=self.kmax, jvp=self.jvp or "fd",
                     precond_refresh=self.precond_refresh, shift_stages=self.shift_stages)
        if self.name == "mcgmres":
            # Same update timing as `improved` (correction at the measured state):
            # with the literal predictor and ρ = 0 the continuation oscillates
            # and diverges at Δt = 0.1 s (docs/interpretations.md, "Continuation and input timing"). Plain
            # FDGMRES and a fixed ε as Shen et al.
            return EngineSettings(**knobs, lyapunov=self.lyapunov or "off", predictor=False,
                                  preconditioner="none", eps0=1e-3, eps_min=1e-3)
        if self.lyapunov is not None:
            knobs["lyapunov"] = self.lyapunov
        elif self.name == "cgmres":
            knobs["lyapunov"] = "off"  # the pure NMPC
        return paper_engine_settings(**knobs)


def make_controller(config: ControllerConfig, build_dir=None) -> Controller:
    """Build the controller of ``config`` (compiling or reusing its native kernels)."""
    settings = config.settings()
    if config.name == "ipopt":
        controller = IpoptController(settings)
    elif config.name == "smc":
        controller = SmcController(settings, build_dir=build_dir)
    else:
        controller = CgmresController(settings, build_dir=build_dir)
        controller.set_drag(config.model_drag)
        if config.estimator is not None:
            controller = OffsetFreeController(controller, config.estimator, config.params, latency=config.latency)
    if config.latency and not isinstance(controller, OffsetFreeController):
        controller = LatencyCompensator(controller, config.latency, config.params, lag=config.latency_lag,
                                        drag=config.model_drag if config.name not in ("ipopt", "smc") else (0.0,) * 3)
    controller.model_vehicle = config.vehicle
    return controller
