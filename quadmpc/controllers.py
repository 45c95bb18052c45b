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

from quadmpc.controller import Controller
from quadmpc.ocp import Ocp
from quadmpc.params import VehicleParams
from quadmpc.references import Lissajous, Reference
from quadmpc.solvers.cgmres import AdaptiveHorizon, CgmresController, CgmresSettings
from quadmpc.solvers.ipopt import IpoptController, IpoptSettings
from quadmpc.solvers.smc import SmcController, SmcControllerSettings

CONTROLLER_NAMES = ("improved", "improved-python", "cgmres", "mcgmres", "ipopt", "smc")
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
        N, default 10, in [1, 100].
    kmax : int
        GMRES iterations per update (the paper's d_max), default 5, in [1, 3N].
    dt : float
        Control period Δt = shooting interval δ in s, default 0.1, in (0, 10].
    reference : Reference
        Trajectory, default the paper's lissajous.
    params : VehicleParams
        Vehicle of the prediction model.
    u_min, u_max : tuple of 3 float
        Force box in N, default (−8, −8, 2) and (8, 8, 22).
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
        the paper; C/GMRES controllers only), default False.
    """

    name: str = "improved"
    horizon: int = 10
    kmax: int = 5
    dt: float = 0.1
    reference: Reference = dataclasses.field(default_factory=Lissajous)
    params: VehicleParams = dataclasses.field(default_factory=VehicleParams)
    u_min: tuple = (-8.0, -8.0, 2.0)
    u_max: tuple = (8.0, 8.0, 22.0)
    discretization: str = "euler"
    jvp: str | None = None
    lyapunov: str | None = None
    adaptive: bool = False
    offset_free: bool = False

    def __post_init__(self):
        if self.name not in CONTROLLER_NAMES:
            raise ValueError(f"controller must be one of {', '.join(CONTROLLER_NAMES)}; got {self.name!r}")
        if self.adaptive and self.name not in ("improved", "improved-python", "cgmres"):
            raise ValueError(f"adaptive horizon is available for improved, improved-python and cgmres, not {self.name!r}")
        if self.offset_free and self.name in ("ipopt", "smc"):
            raise ValueError(f"offset_free is available for the C/GMRES controllers, not {self.name!r}")
        if self.adaptive and self.horizon not in (5, 10, 15):
            raise ValueError(f"with adaptive horizon, N must be 5, 10 or 15; got {self.horizon}")
        # Validate everything now (the OCP, then the controller's own settings such
        # as kmax in [1, 3N]), with their own messages, rather than at make_controller.
        self.settings()

    def ocp(self) -> Ocp:
        """The OCP description of this configuration."""
        return Ocp(
            horizon=self.horizon,
            step=self.dt,
            rho=0.0 if self.name == "mcgmres" else 1.0,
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
            return IpoptSettings(ocp=ocp, dt=self.dt, name=self.name)
        if self.name == "smc":
            return SmcControllerSettings(reference=self.reference, params=self.params, dt=self.dt,
                                         u_min=self.u_min, u_max=self.u_max, name=self.name)
        common = dict(ocp=ocp, dt=self.dt, kmax=self.kmax, jvp=self.jvp or "fd", name=self.name,
                      disturbance_gain=OFFSET_FREE_GAIN if self.offset_free else 0.0)
        if self.name == "mcgmres":
            # Same update timing as `improved` (correction at the measured state):
            # with the literal predictor and ρ = 0 the continuation oscillates
            # and diverges at Δt = 0.1 s (README, "Interpretations").
            return CgmresSettings(**common, lyapunov=self.lyapunov or "off", predictor=False,
                                  preconditioner="none", eps0=1e-3, eps_min=1e-3)
        lyap = self.lyapunov or ("off" if self.name == "cgmres" else "strict")
        return CgmresSettings(**common, lyapunov=lyap, path="python" if self.name == "improved-python" else "fused",
                              adaptive=AdaptiveHorizon() if self.adaptive else None)


def make_controller(config: ControllerConfig, build_dir=None) -> Controller:
    """Build the controller of ``config`` (compiling or reusing its native kernels)."""
    settings = config.settings()
    if config.name == "ipopt":
        return IpoptController(settings)
    if config.name == "smc":
        return SmcController(settings, build_dir=build_dir)
    return CgmresController(settings, build_dir=build_dir)
