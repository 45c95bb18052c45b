"""Disturbance resampling: the gusts of a :class:`~quadmpc.quadrotor.disturbances.Disturbance` as per-inner-step plant inputs.

The plant kernels take, per inner step j, ``F_ext,j(v) = f_const[j] + drag[j] (wind[j] − v)``
evaluated at every RK4 stage:

* acceleration mode: ``f_const = m_plant × (mean of d over the step)``
  (exact impulse even for a gust that starts inside a step), ``k_d = 0``;
* drag mode: ``w`` = the wind of the gusts active at the step midpoint and
  ``k_d`` = the drag coefficient while a gust is active, 0 otherwise.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Optional

import numpy as np

from quadmpc.engine.validation import real_array
from quadmpc.quadrotor.disturbances import Disturbance

__all__ = ["DisturbanceInputs", "disturbance_inputs"]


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
        # Real numbers only (bools and strings never are), then shapes and ranges.
        f_const = real_array("DisturbanceInputs.f_const", self.f_const, "an array of shape (n, 3) (N)")
        n = f_const.shape[0] if f_const.ndim == 2 else -1
        wind = real_array("DisturbanceInputs.wind", self.wind, "an array of shape (n, 3) (m/s)")
        drag = real_array("DisturbanceInputs.drag", self.drag, "an array of shape (n,) (N·s/m)")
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
        Gusts and how they act (see :mod:`quadmpc.quadrotor.disturbances`).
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
    # Cheap rejection: most periods of a run see no gust at all.
    if not disturbance.overlaps(t_start, t_start + n_steps * h):
        return None
    t_lo = t_start + h * np.arange(n_steps)
    zeros = np.zeros((n_steps, 3))
    if disturbance.mode == "acceleration":
        f_const = mass * disturbance.integrate(t_lo, t_lo + h) / h
        return DisturbanceInputs(f_const=f_const, wind=zeros, drag=np.zeros(n_steps))
    mid = t_lo + 0.5 * h
    wind = disturbance.vector_at(mid)
    drag = np.where(disturbance.active_at(mid), disturbance.drag_coefficient, 0.0)
    return DisturbanceInputs(f_const=zeros, wind=wind, drag=drag)
