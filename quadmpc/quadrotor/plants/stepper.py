"""The one stepper runtime: a compiled plant kernel advancing one outer period per native call.

Every plant (:class:`~quadmpc.quadrotor.plants.point_mass.PointMassPlant`,
:class:`~quadmpc.quadrotor.plants.rigid_body.RigidBodyPlant`,
:class:`~quadmpc.quadrotor.rotorpy.plant.RotorpyPlant`) compiles to a
:class:`PlantStepper`. The plants' kernels differ in which inputs and outputs
they have; each plant states where they are in a :class:`KernelLayout`, and
the stepper loads and unloads the kernel's buffers by it. This module imports
no plant (the plants import it).
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import TYPE_CHECKING, Any, NamedTuple, Optional, Protocol

import numpy as np

from quadmpc.engine import native
from quadmpc.quadrotor.disturbances import Disturbance
from quadmpc.quadrotor.plants.forcing import DisturbanceInputs, disturbance_inputs

if TYPE_CHECKING:
    from quadmpc.quadrotor.plants.base import Plant

__all__ = ["KernelLayout", "PeriodResult", "PlantStepper", "WindSource"]


class PeriodResult(NamedTuple):
    """What one outer period of the plant produced (copies, safe to keep).

    Attributes
    ----------
    x : numpy.ndarray, shape (12,) or (6,)
        Plant state at the end of the period.
    inner : numpy.ndarray, shape (inner_size,)
        Inner state at the end (rigid body: ``[∫e (rad·s), Θ_d (rad)]``;
        point mass: empty; rotorpy: its full state).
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


@dataclass(frozen=True)
class KernelLayout:
    """Where a plant kernel keeps each quantity: input and output positions (None: the kernel has none).

    Inputs: ``x`` the state (None when the kernel integrates the inner state
    alone), ``inner`` the inner state, ``u`` the world force (3,) N,
    ``yaw_d`` rad, ``wind`` the plant's own wind (3, n) m/s (played by a
    :class:`WindSource`), and the gust inputs ``f_const`` (3, n) N,
    ``gust_wind`` (3, n) m/s, ``drag`` (1, n) N·s/m
    (:class:`~quadmpc.quadrotor.plants.forcing.DisturbanceInputs`).

    Outputs: ``out_x`` the state, ``out_inner`` the inner state,
    ``out_thrust`` N (None: ``‖u‖``), ``out_torque`` N·m and ``out_euler_d``
    rad (None: zeros), ``out_f_ext`` N, ``out_max_abs_pitch`` rad (None: 0)
    and ``out_saturated`` (the count of inner steps with a clipped actuator
    command; None: the plant has no actuator limits).
    """

    u: int
    f_const: int
    gust_wind: int
    drag: int
    out_x: int
    out_f_ext: int
    x: Optional[int] = None
    inner: Optional[int] = None
    yaw_d: Optional[int] = None
    wind: Optional[int] = None
    out_inner: Optional[int] = None
    out_thrust: Optional[int] = None
    out_torque: Optional[int] = None
    out_euler_d: Optional[int] = None
    out_max_abs_pitch: Optional[int] = None
    out_saturated: Optional[int] = None


class WindSource(Protocol):
    """The wind a plant with a ``wind`` kernel input flies, inner step by inner step (rotorpy's wind)."""

    def restart(self) -> None:
        """Start a run: the next sample is that of t = 0."""

    def take(self, n: int) -> np.ndarray:
        """The next ``n`` samples, m/s, shape (n, 3)."""

    def play(self, record: Optional[Any]) -> None:
        """Fly a given record (m/s, shape (n, 3)) from every restart on; None: back to the plant's own wind."""


def _fill(buffer: np.ndarray, rows: np.ndarray) -> None:
    """Copy per-inner-step ``rows`` (n, k) into a kernel input (k, n).

    Kernel inputs are column-major, one column per inner step; with n = 1 (or
    k = 1) the buffer is 1-D, hence the reshape.
    """
    buffer[...] = rows.T.reshape(buffer.shape)


class PlantStepper:
    """A compiled plant: advances one outer period per native call.

    Built by ``plant.compile()`` for every plant; it owns preallocated
    buffers (one stepper per concurrent simulation).

    Attributes
    ----------
    plant : quadmpc.quadrotor.plants.base.Plant
        The settings it was compiled from.
    library : quadmpc.engine.native.NativeLibrary
        The shared library.
    """

    def __init__(self, plant: "Plant", library: native.NativeLibrary) -> None:
        self.plant = plant
        self.library = library
        self._fn = library.function(plant.advance_function_name)
        self._layout = layout = plant.kernel_layout()
        ins = self._fn.inputs
        self._x_in = None if layout.x is None else ins[layout.x]
        self._inner_in = None if layout.inner is None else ins[layout.inner]
        self._yaw_in = None if layout.yaw_d is None else ins[layout.yaw_d]
        self._u_in = ins[layout.u]
        self._fc_in, self._gust_in, self._drag_in = ins[layout.f_const], ins[layout.gust_wind], ins[layout.drag]
        self._wind_in = None if layout.wind is None else ins[layout.wind]
        self._wind: Optional[WindSource] = None if layout.wind is None else plant.wind_source()
        # Run statistics exist for plants with a wind or actuator limits (rotorpy), not for the others.
        self._reports_run = layout.wind is not None or layout.out_saturated is not None
        # True while the disturbance buffers may hold nonzero values.
        self._dist_dirty = False
        self._reset_counters()

    # ----------------------------------------------------------- plant properties
    @property
    def name(self) -> str:
        """Plant name, ``"rigid_body"``, ``"point_mass"`` or ``"rotorpy"``."""
        return self.plant.name

    @property
    def outer_dt(self) -> float:
        """Outer (controller) period, s."""
        return self.plant.outer_dt

    @property
    def inner_dt(self) -> float:
        """Inner (attitude loop and integration) step, s."""
        return self.plant.inner_dt

    @property
    def n_inner(self) -> int:
        """Inner steps per outer period."""
        return self.plant.n_inner

    @property
    def state_size(self) -> int:
        """Size of the plant state the simulator sees, 12 or 6."""
        return self.plant.state_size

    def initial_state(self, x0: Any) -> np.ndarray:
        """See the plant's ``initial_state``."""
        return self.plant.initial_state(x0)

    def initial_inner_state(self, x: Any) -> np.ndarray:
        """The plant's ``initial_inner_state``; also starts a run (restarts the wind and the counters)."""
        self._reset_counters()
        if self._wind is not None:
            self._wind.take(0)  # draw the wind up front, outside the timed loop
        return self.plant.initial_inner_state(x)

    def disturbance_inputs(self, disturbance: Optional[Disturbance], t_start: float) -> Optional[DisturbanceInputs]:
        """:func:`disturbance_inputs` for this plant's period, inner step and mass."""
        return disturbance_inputs(disturbance, t_start, self.n_inner, self.inner_dt, self.plant.params.mass)

    # ------------------------------------------------------------------- wind
    def play_wind(self, record: Optional[Any]) -> None:
        """Fly a given wind record instead of the plant's own wind (None: back to it).

        Parameters
        ----------
        record : array_like, shape (n, 3), or None
            World wind at each inner step from t = 0, m/s, finite; every run
            (each :meth:`initial_inner_state`) starts it again. A run longer
            than ``n`` steps raises ValueError.

        Raises
        ------
        ValueError
            If the plant has no wind input, or ``record`` is not a finite (n, 3) array.
        """
        if self._wind is None:
            raise ValueError(f"the {self.name} plant has no wind input to play a record on")
        self._wind.play(record)

    def _reset_counters(self) -> None:
        self._steps = 0
        self._saturated = 0
        self._wind_sum = np.zeros(3)
        self._wind_sq = np.zeros(3)
        if self._wind is not None:
            self._wind.restart()

    # ---------------------------------------------------------------- the step
    def advance(
        self,
        x: Any,
        inner: Any,
        u: Any,
        yaw_d: float = 0.0,
        dist: Optional[DisturbanceInputs] = None,
    ) -> PeriodResult:
        """Advance the plant over one outer period (one native call), returning copies.

        Parameters
        ----------
        x : array_like, shape (state_size,)
            Plant state at the start of the period (see the plant class).
        inner : array_like, shape (inner_size,), or None
            Inner state (rigid body: ``[∫e, Θ_d,prev]``; ignored, may be
            None, for the point mass, which has none).
        u : array_like, shape (3,)
            World force commanded for the whole period, N.
        yaw_d : float
            Desired yaw over the period, rad (ignored by the point mass).
        dist : DisturbanceInputs or None
            External-force inputs of the period (None: no external force).

        Returns
        -------
        PeriodResult
        """
        x_out = np.array(x, dtype=float)
        inner_out = np.zeros(0) if self.plant.inner_size == 0 else np.array(inner, dtype=float)
        row = np.zeros(10)
        max_abs_pitch = self.advance_into(x_out, inner_out, u, yaw_d, dist, row)
        return PeriodResult(x=x_out, inner=inner_out, thrust=float(row[0]), torque=row[1:4].copy(),
                            euler_d=row[4:7].copy(), f_ext=row[7:10].copy(), max_abs_pitch=max_abs_pitch)

    def advance_into(
        self,
        x: np.ndarray,
        inner: np.ndarray,
        u: Any,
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
        lay = self._layout
        if self.plant.requires_finite_command:
            u = np.asarray(u, dtype=float)
            if u.shape != (3,) or not np.all(np.isfinite(u)):
                # Never hand a non-finite command to the motors (the simulator checks
                # the controller's output before; this guards direct callers).
                raise ValueError(f"u must be 3 finite numbers (N), got {u!r}")
        self._load(x, inner, u, yaw_d, dist)
        self._fn.call()
        out = self._fn.outputs
        if lay.out_inner is not None:
            inner[:] = out[lay.out_inner]
        x[:] = out[lay.out_x]
        if lay.out_thrust is not None:
            row[0] = out[lay.out_thrust][0]
        else:
            u_arr = self._u_in
            row[0] = math.hypot(u_arr[0], u_arr[1], u_arr[2])
        if lay.out_torque is not None:
            row[1:4] = out[lay.out_torque]
        else:
            row[1:4] = 0.0
        if lay.out_euler_d is not None:
            row[4:7] = out[lay.out_euler_d]
        else:
            row[4:7] = 0.0
        row[7:10] = out[lay.out_f_ext]
        self._steps += self.n_inner
        if lay.out_saturated is not None:
            self._saturated += int(round(float(out[lay.out_saturated][0])))
        return 0.0 if lay.out_max_abs_pitch is None else float(out[lay.out_max_abs_pitch][0])

    def _load(self, x: Any, inner: Any, u: Any, yaw_d: float, dist: Optional[DisturbanceInputs]) -> None:
        if self._x_in is not None:
            self._x_in[:] = x
        if self._inner_in is not None:
            self._inner_in[:] = inner
        self._u_in[:] = u
        if self._yaw_in is not None:
            self._yaw_in[0] = yaw_d
        if self._wind is not None:
            wind = self._wind.take(self.n_inner)
            _fill(self._wind_in, wind)
            self._wind_sum += wind.sum(axis=0)
            self._wind_sq += (wind * wind).sum(axis=0)
        if dist is not None:
            if dist.n_steps != self.n_inner:
                raise ValueError(
                    f"dist has {dist.n_steps} inner steps, the plant takes {self.n_inner} per period"
                )
            _fill(self._fc_in, dist.f_const)
            _fill(self._gust_in, dist.wind)
            _fill(self._drag_in, dist.drag[:, None])
            self._dist_dirty = True
        elif self._dist_dirty:
            self._fc_in[...] = 0.0
            self._gust_in[...] = 0.0
            self._drag_in[...] = 0.0
            self._dist_dirty = False

    # ------------------------------------------------------------ statistics
    def run_info(self) -> Optional[dict[str, Any]]:
        """Statistics of the run so far (for ``SimResult.info["plant_run"]``), or None for a plant without any.

        Returns
        -------
        dict or None
            None for the plants without a wind or actuator limits (rigid
            body, point mass). Otherwise ``inner_steps``;
            ``rotor_saturation_share`` (fraction of inner steps in which at
            least one rotor command was clipped to its speed limits);
            ``wind_mean`` and ``wind_std`` (m/s, per world axis, of the wind
            flown, the gust "measured at the vehicle").
        """
        if not self._reports_run:
            return None
        n = self._steps
        mean = self._wind_sum / n if n else np.full(3, math.nan)
        var = self._wind_sq / n - mean * mean if n else np.full(3, math.nan)
        return {
            "inner_steps": int(n),
            "rotor_saturation_share": float(self._saturated / n) if n else math.nan,
            "wind_mean": mean.tolist(),
            "wind_std": np.sqrt(np.maximum(var, 0.0)).tolist(),
        }
