"""The point-mass plant: the paper's prediction model itself, no inner loop.

RK4 of ``ṗ = v, v̇ = (u + F_ext)/m − g e3``. For a constant input and no drag
the solution is a quadratic polynomial in time, which RK4 integrates exactly;
with the drag model it is RK4-accurate at the inner rate. State ``[p, v]``
(6,), no inner state.
"""

from __future__ import annotations

from dataclasses import dataclass, field
from types import MappingProxyType
from typing import Any, ClassVar, Mapping, Optional

import casadi as ca
import numpy as np

from quadmpc.engine.validation import InstanceOf, OrNone, Spec
from quadmpc.quadrotor.model import point_mass_rhs
from quadmpc.quadrotor.params import VehicleParams
from quadmpc.quadrotor.vehicle import Vehicle
from quadmpc.quadrotor.plants.base import (
    INNER_DT, OUTER_DT, Plant, check_initial_state, gust_inputs, gust_symbols, rk4_gust,
)
from quadmpc.quadrotor.plants.stepper import KernelLayout
from quadmpc.quadrotor.timing import PLANT_INNER_DT

__all__ = ["PointMassPlant"]


@dataclass(frozen=True)
class PointMassPlant(Plant):
    """The paper's prediction model itself as the plant: no inner loop.

    Parameters
    ----------
    params : VehicleParams
        The true vehicle (mass in kg, gravity in m/s²). Default the paper's
        vehicle.
    inner_dt : float
        RK4 step, s. Default 1e-3. Valid: finite, in (0, outer_dt],
        dividing ``outer_dt`` into an integer number of steps. Without drag
        the integration is exact for any step; the fine step resolves gust
        switches and the drag model.
    outer_dt : float
        Outer (controller) period Δt, s. Default 0.1. Valid: finite, in
        (0, 10].
    airframe : quadmpc.quadrotor.vehicle.Vehicle or None
        The whole vehicle description the plant was built from
        (:func:`quadmpc.quadrotor.plant_factory.make_plant`); its ``params``
        must be ``params``. Recorded in results; default None.

    Raises
    ------
    ValueError
        If a field is outside its valid range; the message names the field.
    """

    params: VehicleParams = field(default_factory=VehicleParams)
    inner_dt: float = PLANT_INNER_DT["pointmass"]
    outer_dt: float = 0.1
    airframe: Optional[Vehicle] = None

    #: Plant name used in results.
    name = "point_mass"
    #: Size of the plant state ``[p, v]``.
    state_size = 6
    #: Size of the inner state (none).
    inner_size = 0

    #: Valid values of each field (see :mod:`quadmpc.engine.validation`).
    FIELD_SPECS: ClassVar[Mapping[str, Spec]] = MappingProxyType(
        {"params": InstanceOf(VehicleParams), "outer_dt": OUTER_DT, "inner_dt": INNER_DT,
         "airframe": OrNone(InstanceOf(Vehicle))}
    )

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
        x = check_initial_state(x0)
        if x.shape == (12,) and np.any(x[6:] != 0.0):
            raise ValueError("x0[6:12] (attitude and rates) must be zero for the point-mass plant, which has no attitude")
        return x[:6].copy()

    def initial_inner_state(self, x: Any) -> np.ndarray:
        """The point mass has no inner state: an empty array."""
        return np.zeros(0)

    def to_dict(self) -> dict[str, Any]:
        """JSON-serialisable description (stored in ``SimResult.info["plant"]``)."""
        return self._description({}, {})

    def kernel_layout(self) -> KernelLayout:
        """``advance(x, u, f_const, wind, drag) -> (x_next, f_ext)`` (:meth:`advance_function`)."""
        return KernelLayout(x=0, u=1, f_const=2, gust_wind=3, drag=4, out_x=0, out_f_ext=1)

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
        fc, wind, kd = gust_symbols()

        x_next, f_mean = rk4_gust(lambda xx, f_ext: point_mass_rhs(xx, u + f_ext, p), x, h, fc, wind, kd)
        step = ca.Function("point_mass_inner_step", [x, u, fc, wind, kd], [x_next, f_mean])
        loop = step.mapaccum("point_mass_inner_loop", n)
        X = ca.MX.sym("x", 6)
        U = ca.MX.sym("u", 3)
        FC, W, KD = gust_inputs(n)
        x_all, f_all = loop(X, ca.repmat(U, 1, n), FC, W, KD)
        return ca.Function(
            f"{self._kernel_name()}_advance",
            [X, U, FC, W, KD],
            [x_all[:, n - 1], ca.sum2(f_all) / n],
            ["x", "u", "f_const", "wind", "drag"],
            ["x_next", "f_ext"],
        )
