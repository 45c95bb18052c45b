"""Simulation plants: the rigid body under the attitude PID, and the point mass.

A plant is a frozen settings object (:class:`RigidBodyPlant`,
:class:`PointMassPlant`) whose :meth:`compile` returns a
:class:`PlantStepper`: a compiled CasADi kernel that advances the plant over
one *outer* (controller) period in a single native call, integrating with
classical RK4 at the *inner* rate (1 kHz by default) under a world force
``u`` held constant over the period.

Rigid body (SPEC §2, §6)
    Per outer period the kernel decouples ``u`` into thrust ``f = ‖u‖`` and a
    desired attitude ``Θ_d`` (:func:`quadmpc.inner.decouple_casadi`, once, as
    ``u`` and ``ψ_d`` are held), then for every inner step evaluates the
    attitude PID (:func:`quadmpc.inner.pid_torque_casadi`) and takes one RK4
    step of :func:`quadmpc.model.rigid_body_rhs` with ``f`` and ``τ`` held
    over the step. State ``[p, v, Θ, Θ̇]`` (12,), inner (PID) state
    ``[∫e, Θ_d,prev]`` (6,).
Point mass (SPEC §2)
    RK4 of the prediction model ``ṗ = v, v̇ = (u + F_ext)/m − g e3``. For a
    constant input and no drag the solution is a quadratic polynomial in time,
    which RK4 integrates exactly; with the drag model it is RK4-accurate at
    the inner rate. State ``[p, v]`` (6,), no inner state.

External force. The kernel takes per-inner-step arrays (built by
:func:`disturbance_inputs` from a :class:`quadmpc.disturbances.Disturbance`)
and evaluates ``F_ext = f_const + k_d (w − v)`` at every RK4 stage:

* acceleration mode: ``f_const = m_plant × (mean of d over the step)``
  (exact impulse even for a gust that starts inside a step), ``k_d = 0``;
* drag mode: ``w`` = the wind of the gusts active at the step midpoint and
  ``k_d`` = the drag coefficient while a gust is active, 0 otherwise.

Both are exact for piecewise-constant gusts that start and end on inner-step
boundaries (the paper's gusts at 10, 15, 20 s lasting 0.2 s, with a 1 ms inner
step). The plant uses its own :class:`~quadmpc.params.VehicleParams`, which
may differ from the controller's (model mismatch).

Singularity. The Euler-angle model is singular at ``θ = ±π/2``. The
rigid-body kernel stops integrating (holds the state) once ``|θ|`` reaches
:attr:`RigidBodyPlant.hold_pitch` (1.5 rad), so its output never becomes NaN
because of the singularity, and it reports the largest ``|θ|`` reached, from
which the simulator reports ``ATTITUDE_SINGULAR`` (at 1.45 rad).

This module never imports :mod:`quadmpc.solvers`.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any, NamedTuple, Optional, Union

import casadi as ca
import numpy as np

from quadmpc import native
from quadmpc.codegen import KernelSpec
from quadmpc.disturbances import Disturbance
from quadmpc.inner import PidGains, decouple_casadi, pid_torque_casadi, wrap_angle_casadi
from quadmpc.model import point_mass_rhs, rigid_body_rhs
from quadmpc.params import VehicleParams

__all__ = [
    "MAX_INNER_STEPS",
    "DisturbanceInputs",
    "PeriodResult",
    "PlantStepper",
    "PointMassPlant",
    "RigidBodyPlant",
    "disturbance_inputs",
]

#: Largest number of inner steps per outer period (the kernel loops over
#: them; the bound only keeps buffers and compile inputs reasonable).
MAX_INNER_STEPS = 100_000


# ----------------------------------------------------------------------------- helpers
def _positive_float(value: Any, name: str, upper: float = math.inf) -> float:
    """``value`` as a float in (0, upper], else ValueError naming ``name``."""
    try:
        number = float(value)
    except (TypeError, ValueError):
        raise ValueError(f"{name} must be a finite number in (0, {upper:g}] s, got {value!r}") from None
    if isinstance(value, bool) or not math.isfinite(number) or not 0.0 < number <= upper:
        raise ValueError(f"{name} must be a finite number in (0, {upper:g}] s, got {value!r}")
    return number


def _inner_steps(outer_dt: float, inner_dt: float, owner: str) -> int:
    """Number of inner steps per outer period; ValueError unless it is an integer."""
    ratio = outer_dt / inner_dt
    n = int(round(ratio))
    if n < 1 or abs(ratio - n) > 1e-9 * max(1.0, ratio):
        raise ValueError(
            f"{owner}.inner_dt ({inner_dt!r} s) must divide outer_dt ({outer_dt!r} s) into an "
            f"integer number of steps, got outer_dt/inner_dt = {ratio!r}"
        )
    if n > MAX_INNER_STEPS:
        raise ValueError(
            f"{owner}.inner_dt gives {n} inner steps per outer period; at most {MAX_INNER_STEPS} are allowed"
        )
    return n


def _rk4_pair(rhs: Any, force: Any, x: ca.SX, h: float) -> tuple[ca.SX, ca.SX]:
    """Classical RK4 (same stages as :func:`quadmpc.model.rk4_step`) plus the force quadrature."""
    k1 = rhs(x)
    x2 = x + (h / 2) * k1
    k2 = rhs(x2)
    x3 = x + (h / 2) * k2
    k3 = rhs(x3)
    x4 = x + h * k3
    k4 = rhs(x4)
    x_next = x + (h / 6) * (k1 + 2 * k2 + 2 * k3 + k4)
    f_mean = (force(x) + 2 * force(x2) + 2 * force(x3) + force(x4)) / 6
    return x_next, f_mean


# ------------------------------------------------------------------- disturbance inputs
@dataclass(frozen=True, eq=False)
class DisturbanceInputs:
    """External-force inputs of one outer period, one row per inner step.

    ``F_ext,j(v) = f_const[j] + drag[j] (wind[j] − v)`` acts during inner step
    j (evaluated at every RK4 stage).

    Parameters
    ----------
    f_const : numpy.ndarray, shape (n, 3)
        Velocity-independent force, N, world frame.
    wind : numpy.ndarray, shape (n, 3)
        Wind velocity, m/s, world frame.
    drag : numpy.ndarray, shape (n,)
        Linear drag coefficient k_d, N·s/m, >= 0 (0 where no gust acts).
    """

    f_const: np.ndarray
    wind: np.ndarray
    drag: np.ndarray

    def __post_init__(self) -> None:
        f_const = np.asarray(self.f_const, dtype=float)
        n = f_const.shape[0] if f_const.ndim == 2 else -1
        wind = np.asarray(self.wind, dtype=float)
        drag = np.asarray(self.drag, dtype=float)
        if f_const.shape != (n, 3) or n < 1:
            raise ValueError(f"DisturbanceInputs.f_const must have shape (n, 3), got {f_const.shape}")
        if wind.shape != (n, 3):
            raise ValueError(f"DisturbanceInputs.wind must have shape ({n}, 3), got {wind.shape}")
        if drag.shape != (n,):
            raise ValueError(f"DisturbanceInputs.drag must have shape ({n},), got {drag.shape}")
        for name, arr in (("f_const", f_const), ("wind", wind), ("drag", drag)):
            if not np.all(np.isfinite(arr)):
                raise ValueError(f"DisturbanceInputs.{name} must be finite")
        if np.any(drag < 0.0):
            raise ValueError("DisturbanceInputs.drag must be >= 0 N·s/m")
        object.__setattr__(self, "f_const", f_const)
        object.__setattr__(self, "wind", wind)
        object.__setattr__(self, "drag", drag)

    @property
    def n_steps(self) -> int:
        """Number of inner steps n."""
        return int(self.drag.shape[0])


def disturbance_inputs(
    disturbance: Optional[Disturbance],
    t_start: float,
    n_steps: int,
    inner_dt: float,
    mass: float,
) -> Optional[DisturbanceInputs]:
    """Per-inner-step external-force inputs over ``[t_start, t_start + n_steps × inner_dt)``.

    Parameters
    ----------
    disturbance : Disturbance or None
        Gusts and how they act (see :mod:`quadmpc.disturbances`).
    t_start : float
        Start of the outer period, s.
    n_steps : int
        Inner steps per outer period, >= 1.
    inner_dt : float
        Inner step h, s, > 0.
    mass : float
        Plant mass, kg (acceleration mode: ``F_ext = m d``).

    Returns
    -------
    DisturbanceInputs or None
        None when no gust overlaps the period (the external force is zero).
        Acceleration mode: ``f_const[j] = m ∫_{t_j}^{t_j+h} d dt / h`` (the
        exact impulse of step j), ``wind = 0``, ``drag = 0``. Drag mode: the
        gusts active at the midpoint ``t_j + h/2`` give ``wind[j]`` (their
        sum) and ``drag[j] = k_d``; ``f_const = 0``.
    """
    if disturbance is None or not disturbance.gusts:
        return None
    h = float(inner_dt)
    t_end = t_start + n_steps * h
    starts = np.array([g.start for g in disturbance.gusts])
    ends = np.array([g.end for g in disturbance.gusts])
    vectors = np.array([g.vector for g in disturbance.gusts]).reshape(-1, 3)
    # Cheap rejection: most periods of a run see no gust at all.
    if not np.any((starts < t_end) & (ends > t_start)):
        return None
    t_lo = t_start + h * np.arange(n_steps)
    t_hi = t_lo + h
    zeros = np.zeros((n_steps, 3))
    if disturbance.mode == "acceleration":
        overlap = np.clip(np.minimum(ends[None, :], t_hi[:, None]) - np.maximum(starts[None, :], t_lo[:, None]), 0.0, h)
        f_const = mass * (overlap @ vectors) / h
        return DisturbanceInputs(f_const=f_const, wind=zeros, drag=np.zeros(n_steps))
    mid = t_lo + 0.5 * h
    active = (starts[None, :] <= mid[:, None]) & (mid[:, None] < ends[None, :])
    wind = active.astype(float) @ vectors
    drag = np.where(active.any(axis=1), disturbance.drag_coefficient, 0.0)
    return DisturbanceInputs(f_const=zeros, wind=wind, drag=drag)


# ------------------------------------------------------------------------ period output
class PeriodResult(NamedTuple):
    """What one outer period of the plant produced (copies, safe to keep).

    Attributes
    ----------
    x : numpy.ndarray, shape (12,) or (6,)
        Plant state at the end of the period.
    inner : numpy.ndarray, shape (6,) or (0,)
        Inner-loop state at the end (rigid body: ``[∫e (rad·s), Θ_d (rad)]``).
    thrust : float
        Mean collective thrust over the period, N.
    torque : numpy.ndarray, shape (3,)
        Mean PID torque over the period, N·m (zeros for the point mass).
    euler_d : numpy.ndarray, shape (3,)
        Desired attitude (φ_d, θ_d, ψ_d) of the period, rad (zeros for the
        point mass).
    f_ext : numpy.ndarray, shape (3,)
        Mean external force over the period, N (RK4 quadrature).
    max_abs_pitch : float
        Largest ``|θ|`` at the inner steps of the period, rad (NaN values
        ignored; 0 for the point mass).
    """

    x: np.ndarray
    inner: np.ndarray
    thrust: float
    torque: np.ndarray
    euler_d: np.ndarray
    f_ext: np.ndarray
    max_abs_pitch: float


# ----------------------------------------------------------------------------- stepper
class PlantStepper:
    """A compiled plant: advances one outer period per native call.

    Built by :meth:`RigidBodyPlant.compile` / :meth:`PointMassPlant.compile`;
    it owns preallocated buffers (one stepper per concurrent simulation).

    Attributes
    ----------
    plant : RigidBodyPlant or PointMassPlant
        The settings it was compiled from.
    library : quadmpc.native.NativeLibrary
        The shared library.
    """

    def __init__(self, plant: "Union[RigidBodyPlant, PointMassPlant]", library: native.NativeLibrary) -> None:
        self.plant = plant
        self.library = library
        self._fn = library.function(plant.advance_function_name)
        self._rigid = isinstance(plant, RigidBodyPlant)
        ins = self._fn.inputs
        if self._rigid:
            self._x_in, self._inner_in, self._u_in, self._yaw_in = ins[0], ins[1], ins[2], ins[3]
            self._fc_in, self._wind_in, self._drag_in = ins[4], ins[5], ins[6]
        else:
            self._x_in, self._u_in = ins[0], ins[1]
            self._fc_in, self._wind_in, self._drag_in = ins[2], ins[3], ins[4]
        # True while the disturbance buffers may hold nonzero values.
        self._dist_dirty = False
        self._no_inner = np.zeros(0)
        self._zero3 = np.zeros(3)

    # ----------------------------------------------------------- plant properties
    @property
    def name(self) -> str:
        """Plant name, ``"rigid_body"`` or ``"point_mass"``."""
        return self.plant.name

    @property
    def outer_dt(self) -> float:
        """Outer (controller) period, s."""
        return self.plant.outer_dt

    @property
    def inner_dt(self) -> float:
        """Inner (PID and integration) step, s."""
        return self.plant.inner_dt

    @property
    def n_inner(self) -> int:
        """Inner steps per outer period."""
        return self.plant.n_inner

    @property
    def state_size(self) -> int:
        """Size of the plant state, 12 or 6."""
        return self.plant.state_size

    def initial_state(self, x0: Any) -> np.ndarray:
        """See :meth:`RigidBodyPlant.initial_state` / :meth:`PointMassPlant.initial_state`."""
        return self.plant.initial_state(x0)

    def initial_inner_state(self, x: Any) -> np.ndarray:
        """See :meth:`RigidBodyPlant.initial_inner_state`."""
        return self.plant.initial_inner_state(x)

    def disturbance_inputs(self, disturbance: Optional[Disturbance], t_start: float) -> Optional[DisturbanceInputs]:
        """:func:`disturbance_inputs` for this plant's period, inner step and mass."""
        return disturbance_inputs(disturbance, t_start, self.n_inner, self.inner_dt, self.plant.params.mass)

    # ---------------------------------------------------------------- the step
    def advance(
        self,
        x: Any,
        inner: Any,
        u: Any,
        yaw_d: float = 0.0,
        dist: Optional[DisturbanceInputs] = None,
    ) -> PeriodResult:
        """Advance the plant over one outer period (one native call).

        Parameters
        ----------
        x : array_like, shape (12,) or (6,)
            Plant state at the start of the period (see the plant class).
        inner : array_like, shape (6,) or (0,)
            Inner-loop state (rigid body: ``[∫e, Θ_d,prev]``; point mass:
            empty, ignored).
        u : array_like, shape (3,)
            World force commanded for the whole period, N.
        yaw_d : float
            Desired yaw over the period, rad (rigid body only).
        dist : DisturbanceInputs or None
            External-force inputs of the period (None: no external force).

        Returns
        -------
        PeriodResult
        """
        self._load(x, inner, u, yaw_d, dist)
        self._fn.call()
        out = self._fn.outputs
        if self._rigid:
            return PeriodResult(
                x=out[0].copy(), inner=out[1].copy(), thrust=float(out[2][0]), torque=out[3].copy(),
                euler_d=out[4].copy(), f_ext=out[5].copy(), max_abs_pitch=float(out[6][0]),
            )
        u_arr = self._u_in
        return PeriodResult(
            x=out[0].copy(), inner=self._no_inner, thrust=math.hypot(u_arr[0], u_arr[1], u_arr[2]),
            torque=np.zeros(3), euler_d=np.zeros(3), f_ext=out[1].copy(), max_abs_pitch=0.0,
        )

    def advance_into(
        self,
        x: np.ndarray,
        inner: np.ndarray,
        u: np.ndarray,
        yaw_d: float,
        dist: Optional[DisturbanceInputs],
        row: np.ndarray,
    ) -> float:
        """Allocation-free variant of :meth:`advance` used by the simulator.

        Writes the new state into ``x`` and the inner state into ``inner``
        (in place) and the period outputs into ``row`` =
        ``[thrust, torque(3), euler_d(3), f_ext(3)]`` (shape (10,)).

        Returns
        -------
        float
            Largest ``|θ|`` over the period, rad.
        """
        self._load(x, inner, u, yaw_d, dist)
        self._fn.call()
        out = self._fn.outputs
        x[:] = out[0]
        if self._rigid:
            inner[:] = out[1]
            row[0] = out[2][0]
            row[1:4] = out[3]
            row[4:7] = out[4]
            row[7:10] = out[5]
            return float(out[6][0])
        u_arr = self._u_in
        row[0] = math.hypot(u_arr[0], u_arr[1], u_arr[2])
        row[1:7] = 0.0
        row[7:10] = out[1]
        return 0.0

    def _load(self, x: Any, inner: Any, u: Any, yaw_d: float, dist: Optional[DisturbanceInputs]) -> None:
        self._x_in[:] = x
        self._u_in[:] = u
        if self._rigid:
            self._inner_in[:] = inner
            self._yaw_in[0] = yaw_d
        if dist is not None:
            if dist.n_steps != self.n_inner:
                raise ValueError(
                    f"dist has {dist.n_steps} inner steps, the plant takes {self.n_inner} per period"
                )
            # Kernel inputs are (3, n) column-major: one column per inner step.
            self._fc_in[...] = dist.f_const.T
            self._wind_in[...] = dist.wind.T
            self._drag_in[...] = dist.drag[None, :]
            self._dist_dirty = True
        elif self._dist_dirty:
            self._fc_in[...] = 0.0
            self._wind_in[...] = 0.0
            self._drag_in[...] = 0.0
            self._dist_dirty = False


# -------------------------------------------------------------------------- rigid body
class _CompiledPlant:
    """What both plants share: the kernel's name, description and compilation.

    Subclasses set the class attribute ``name`` and define ``n_inner`` and
    ``advance_function()``.
    """

    def _kernel_name(self) -> str:
        # Exported C symbols must not collide with libc's: glibc exports an
        # ``advance`` (regexp.h) that would interpose on a plain "advance".
        return f"qm_plant_{self.name}_n{self.n_inner}"

    @property
    def advance_function_name(self) -> str:
        """Name of the compiled function, ``qm_plant_<kind>_n<n>_advance``."""
        return f"{self._kernel_name()}_advance"

    def kernel_spec(self) -> KernelSpec:
        """The :class:`~quadmpc.codegen.KernelSpec` of the plant kernel."""
        return KernelSpec(name=self._kernel_name(), functions=(self.advance_function(),))

    def compile(self, build_dir: Union[str, Path, None] = None) -> "PlantStepper":
        """Build (or load from the cache) the kernel and return a stepper.

        Parameters
        ----------
        build_dir : path, optional
            Kernel cache directory, default :func:`quadmpc.native.default_build_dir`.

        Returns
        -------
        PlantStepper
        """
        return PlantStepper(self, native.build(self.kernel_spec(), build_dir=build_dir))


@dataclass(frozen=True)
class RigidBodyPlant(_CompiledPlant):
    """Rigid-body quadrotor under the inner loop (SPEC §2, §6): the default plant.

    Parameters
    ----------
    params : VehicleParams
        The *true* vehicle (may differ from the controller's model). Default
        the SPEC vehicle.
    inner_dt : float
        Inner step h of the attitude PID and of the RK4 integration, s.
        Default 1e-3 (1 kHz). Valid: finite, in (0, outer_dt], dividing
        ``outer_dt`` into an integer number of steps (at most
        :data:`MAX_INNER_STEPS`).
    gains : PidGains
        Attitude PID gains. Default :class:`~quadmpc.inner.PidGains` ().
    outer_dt : float
        Outer (controller) period Δt, s; the simulator requires it to equal
        the controller's ``dt``. Default 0.1. Valid: finite, in (0, 10].
    hold_pitch : float
        ``|θ|`` (rad) at which the kernel stops integrating and holds the
        state, keeping it finite near the Euler singularity ``θ = ±π/2``.
        Default 1.5. Valid: in (0, π/2).

    Raises
    ------
    ValueError
        If a field is outside its valid range; the message names the field.
    """

    params: VehicleParams = field(default_factory=VehicleParams)
    inner_dt: float = 1e-3
    gains: PidGains = field(default_factory=PidGains)
    outer_dt: float = 0.1
    hold_pitch: float = 1.5

    #: Plant name used in results.
    name = "rigid_body"
    #: Size of the plant state ``[p, v, Θ, Θ̇]``.
    state_size = 12
    #: Size of the inner (PID) state ``[∫e, Θ_d,prev]``.
    inner_size = 6

    def __post_init__(self) -> None:
        if not isinstance(self.params, VehicleParams):
            raise ValueError(f"RigidBodyPlant.params must be a VehicleParams, got {type(self.params).__name__}")
        if not isinstance(self.gains, PidGains):
            raise ValueError(f"RigidBodyPlant.gains must be a PidGains, got {type(self.gains).__name__}")
        outer = _positive_float(self.outer_dt, "RigidBodyPlant.outer_dt", 10.0)
        inner = _positive_float(self.inner_dt, "RigidBodyPlant.inner_dt", outer)
        _inner_steps(outer, inner, "RigidBodyPlant")
        try:
            hold = float(self.hold_pitch)
        except (TypeError, ValueError):
            hold = math.nan
        if isinstance(self.hold_pitch, bool) or not 0.0 < hold < math.pi / 2:
            raise ValueError(f"RigidBodyPlant.hold_pitch must be in (0, π/2) rad, got {self.hold_pitch!r}")
        object.__setattr__(self, "outer_dt", outer)
        object.__setattr__(self, "inner_dt", inner)
        object.__setattr__(self, "hold_pitch", hold)

    @property
    def n_inner(self) -> int:
        """Inner steps per outer period, ``outer_dt / inner_dt``."""
        return _inner_steps(self.outer_dt, self.inner_dt, "RigidBodyPlant")

    def initial_state(self, x0: Any) -> np.ndarray:
        """Plant state from an initial condition.

        Parameters
        ----------
        x0 : array_like, shape (6,) or (12,)
            ``[p, v]`` (level attitude, zero rates are added) or the full
            ``[p, v, Θ, Θ̇]``; m, m/s, rad, rad/s. Must be finite.

        Returns
        -------
        numpy.ndarray, shape (12,)
        """
        x = np.asarray(x0, dtype=float)
        if x.shape not in ((6,), (12,)) or not np.all(np.isfinite(x)):
            raise ValueError(f"x0 must be a finite array of shape (6,) or (12,), got shape {x.shape}")
        return np.concatenate([x, np.zeros(6)]) if x.shape == (6,) else x.copy()

    def initial_inner_state(self, x: Any) -> np.ndarray:
        """Inner state at the start of a run: zero integral, ``Θ_d,prev = Θ``.

        Parameters
        ----------
        x : array_like, shape (12,)
            Initial plant state.

        Returns
        -------
        numpy.ndarray, shape (6,)
        """
        x = np.asarray(x, dtype=float).reshape(12)
        return np.concatenate([np.zeros(3), x[6:9]])

    def to_dict(self) -> dict[str, Any]:
        """JSON-serialisable description (stored in ``SimResult.info["plant"]``)."""
        return {
            "name": self.name,
            "inner_dt": self.inner_dt,
            "outer_dt": self.outer_dt,
            "n_inner": self.n_inner,
            "hold_pitch": self.hold_pitch,
            "params": {"mass": self.params.mass, "gravity": self.params.gravity, "inertia": list(self.params.inertia)},
            "gains": self.gains.to_dict(),
        }

    def advance_function(self) -> ca.Function:
        """The CasADi function compiled by :meth:`compile`.

        ``advance(x, inner, u, yaw_d, f_const, wind, drag) ->
        (x_next, inner_next, thrust, torque, euler_d, f_ext, max_abs_pitch)``
        with ``x`` (12,1), ``inner`` (6,1) ``[∫e, Θ_d,prev]``, ``u`` (3,1) N,
        ``yaw_d`` (1,1) rad, ``f_const`` (3,n) N, ``wind`` (3,n) m/s,
        ``drag`` (1,n) N·s/m; outputs: state and inner state after the
        period, mean thrust (N), mean torque (3,1) N·m, desired attitude
        (3,1) rad, mean external force (3,1) N, largest ``|θ|`` (rad).

        Returns
        -------
        casadi.Function
        """
        p = self.params
        h = self.inner_dt
        n = self.n_inner
        # --- one inner step (SX), iterated n times with mapaccum ---
        s = ca.SX.sym("s", 16)  # [x12, ∫e (3), max |θ| so far]
        euler_d = ca.SX.sym("euler_d", 3)
        thrust = ca.SX.sym("thrust")
        euler_d_rate = ca.SX.sym("euler_d_rate", 3)
        fc = ca.SX.sym("f_const", 3)
        wind = ca.SX.sym("wind", 3)
        kd = ca.SX.sym("drag")
        x, integral, pmax = s[0:12], s[12:15], s[15]
        torque, integral_next = pid_torque_casadi(self.gains, euler_d, euler_d_rate, x[6:9], x[9:12], integral, h)

        def force(xx: ca.SX) -> ca.SX:
            return fc + kd * (wind - xx[3:6])

        def rhs(xx: ca.SX) -> ca.SX:
            return rigid_body_rhs(xx, thrust, torque, p, force(xx))

        x_next, f_mean = _rk4_pair(rhs, force, x, h)
        # Hold the state (and the integral) once |θ| reaches hold_pitch, so the
        # singular J(Θ) at θ = ±π/2 is never integrated through. if_else
        # selects without arithmetic, so the unused branch may hold NaN.
        hold = ca.fabs(x[7]) >= self.hold_pitch
        x_next = ca.if_else(hold, x, x_next)
        integral_next = ca.if_else(hold, integral, integral_next)
        pitch = ca.fabs(x_next[7])
        # A comparison with NaN is false, so NaN never replaces the maximum.
        pmax_next = ca.if_else(pitch > pmax, pitch, pmax)
        step = ca.Function(
            "rigid_body_inner_step",
            [s, euler_d, thrust, euler_d_rate, fc, wind, kd],
            [ca.vertcat(x_next, integral_next, pmax_next), torque, f_mean],
        )
        loop = step.mapaccum("rigid_body_inner_loop", n)

        # --- the outer period (MX): decoupling once, then the loop ---
        X = ca.MX.sym("x", 12)
        Z = ca.MX.sym("inner", 6)
        U = ca.MX.sym("u", 3)
        YAW = ca.MX.sym("yaw_d")
        FC = ca.MX.sym("f_const", 3, n)
        W = ca.MX.sym("wind", 3, n)
        KD = ca.MX.sym("drag", 1, n)
        f, phi_d, theta_d = decouple_casadi(U, YAW, p)
        att_d = ca.vertcat(phi_d, theta_d, YAW)
        # Rate of Θ_d: its jump since the previous period, spread over the
        # first inner step (the backward difference a discrete PID sees).
        jump = wrap_angle_casadi(att_d - Z[3:6]) / h
        rate = ca.horzcat(jump, ca.MX.zeros(3, n - 1)) if n > 1 else jump
        s0 = ca.vertcat(X, Z[0:3], ca.fabs(X[7]))
        s_all, tau_all, f_all = loop(
            s0, ca.repmat(att_d, 1, n), ca.repmat(f, 1, n), rate, FC, W, KD
        )
        s_end = s_all[:, n - 1]
        return ca.Function(
            f"{self._kernel_name()}_advance",
            [X, Z, U, YAW, FC, W, KD],
            [
                s_end[0:12],
                ca.vertcat(s_end[12:15], att_d),
                f,
                ca.sum2(tau_all) / n,
                att_d,
                ca.sum2(f_all) / n,
                s_end[15],
            ],
            ["x", "inner", "u", "yaw_d", "f_const", "wind", "drag"],
            ["x_next", "inner_next", "thrust", "torque", "euler_d", "f_ext", "max_abs_pitch"],
        )



# ------------------------------------------------------------------------- point mass
@dataclass(frozen=True)
class PointMassPlant(_CompiledPlant):
    """The prediction model itself as the plant (SPEC §2): no inner loop.

    Parameters
    ----------
    params : VehicleParams
        The true vehicle (mass in kg, gravity in m/s²). Default the SPEC
        vehicle.
    inner_dt : float
        RK4 step, s. Default 1e-3. Valid: finite, in (0, outer_dt],
        dividing ``outer_dt`` into an integer number of steps. Without drag
        the integration is exact for any step; the fine step resolves gust
        switches and the drag model.
    outer_dt : float
        Outer (controller) period Δt, s. Default 0.1. Valid: finite, in
        (0, 10].

    Raises
    ------
    ValueError
        If a field is outside its valid range; the message names the field.
    """

    params: VehicleParams = field(default_factory=VehicleParams)
    inner_dt: float = 1e-3
    outer_dt: float = 0.1

    #: Plant name used in results.
    name = "point_mass"
    #: Size of the plant state ``[p, v]``.
    state_size = 6
    #: Size of the inner state (none).
    inner_size = 0

    def __post_init__(self) -> None:
        if not isinstance(self.params, VehicleParams):
            raise ValueError(f"PointMassPlant.params must be a VehicleParams, got {type(self.params).__name__}")
        outer = _positive_float(self.outer_dt, "PointMassPlant.outer_dt", 10.0)
        inner = _positive_float(self.inner_dt, "PointMassPlant.inner_dt", outer)
        _inner_steps(outer, inner, "PointMassPlant")
        object.__setattr__(self, "outer_dt", outer)
        object.__setattr__(self, "inner_dt", inner)

    @property
    def n_inner(self) -> int:
        """RK4 steps per outer period, ``outer_dt / inner_dt``."""
        return _inner_steps(self.outer_dt, self.inner_dt, "PointMassPlant")

    def initial_state(self, x0: Any) -> np.ndarray:
        """Plant state ``[p, v]`` (6,) from ``x0``.

        Parameters
        ----------
        x0 : array_like, shape (6,) or (12,)
            ``[p, v]``, or a rigid-body state whose attitude part (entries
            6–11) must be zero: the point mass has no attitude.

        Returns
        -------
        numpy.ndarray, shape (6,)
        """
        x = np.asarray(x0, dtype=float)
        if x.shape not in ((6,), (12,)) or not np.all(np.isfinite(x)):
            raise ValueError(f"x0 must be a finite array of shape (6,) or (12,), got shape {x.shape}")
        if x.shape == (12,) and np.any(x[6:] != 0.0):
            raise ValueError("x0[6:12] (attitude and rates) must be zero for the point-mass plant, which has no attitude")
        return x[:6].copy()

    def initial_inner_state(self, x: Any) -> np.ndarray:
        """The point mass has no inner state: an empty array."""
        return np.zeros(0)

    def to_dict(self) -> dict[str, Any]:
        """JSON-serialisable description (stored in ``SimResult.info["plant"]``)."""
        return {
            "name": self.name,
            "inner_dt": self.inner_dt,
            "outer_dt": self.outer_dt,
            "n_inner": self.n_inner,
            "params": {"mass": self.params.mass, "gravity": self.params.gravity, "inertia": list(self.params.inertia)},
        }

    def advance_function(self) -> ca.Function:
        """The CasADi function compiled by :meth:`compile`.

        ``advance(x, u, f_const, wind, drag) -> (x_next, f_ext)`` with ``x``
        (6,1) ``[p, v]``, ``u`` (3,1) N and the per-step external-force inputs
        as in :meth:`RigidBodyPlant.advance_function`; ``f_ext`` (3,1) is the
        mean external force over the period, N.

        Returns
        -------
        casadi.Function
        """
        p = self.params
        h = self.inner_dt
        n = self.n_inner
        x = ca.SX.sym("x", 6)
        u = ca.SX.sym("u", 3)
        fc = ca.SX.sym("f_const", 3)
        wind = ca.SX.sym("wind", 3)
        kd = ca.SX.sym("drag")

        def force(xx: ca.SX) -> ca.SX:
            return fc + kd * (wind - xx[3:6])

        def rhs(xx: ca.SX) -> ca.SX:
            return point_mass_rhs(xx, u + force(xx), p)

        x_next, f_mean = _rk4_pair(rhs, force, x, h)
        step = ca.Function("point_mass_inner_step", [x, u, fc, wind, kd], [x_next, f_mean])
        loop = step.mapaccum("point_mass_inner_loop", n)
        X = ca.MX.sym("x", 6)
        U = ca.MX.sym("u", 3)
        FC = ca.MX.sym("f_const", 3, n)
        W = ca.MX.sym("wind", 3, n)
        KD = ca.MX.sym("drag", 1, n)
        x_all, f_all = loop(X, ca.repmat(U, 1, n), FC, W, KD)
        return ca.Function(
            f"{self._kernel_name()}_advance",
            [X, U, FC, W, KD],
            [x_all[:, n - 1], ca.sum2(f_all) / n],
            ["x", "u", "f_const", "wind", "drag"],
            ["x_next", "f_ext"],
        )

