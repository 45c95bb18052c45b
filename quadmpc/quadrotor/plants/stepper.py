"""The stepper runtime: a compiled plant kernel advancing one outer period per native call."""

from __future__ import annotations

import math
from typing import TYPE_CHECKING, Any, NamedTuple, Optional, Union

import numpy as np

from quadmpc.engine import native
from quadmpc.quadrotor.disturbances import Disturbance
from quadmpc.quadrotor.plants.forcing import DisturbanceInputs, disturbance_inputs

if TYPE_CHECKING:
    from quadmpc.quadrotor.plants.point_mass import PointMassPlant
    from quadmpc.quadrotor.plants.rigid_body import RigidBodyPlant

__all__ = ["PeriodResult", "PlantStepper"]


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
    library : quadmpc.engine.native.NativeLibrary
        The shared library.
    """

    def __init__(self, plant: "Union[RigidBodyPlant, PointMassPlant]", library: native.NativeLibrary) -> None:
        self.plant = plant
        self.library = library
        self._fn = library.function(plant.advance_function_name)
        # The rigid body has an inner (PID) state and takes yaw_d; the point mass has neither.
        self._rigid = plant.inner_size > 0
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
