"""The rigid-body plant under the attitude PID (paper eqs. 1-2, Remark 2): the default plant.

Per outer period the kernel decouples ``u`` into thrust ``f = ‖u‖`` and a
desired attitude ``Θ_d`` (:func:`quadmpc.quadrotor.inner.decouple_casadi`, once, as
``u`` and ``ψ_d`` are held), then for every inner step evaluates the
attitude PID (:func:`quadmpc.quadrotor.inner.pid_torque_casadi`) and takes one RK4
step of :func:`quadmpc.quadrotor.model.rigid_body_rhs` with ``f`` and ``τ`` held
over the step. State ``[p, v, Θ, Θ̇]`` (12,), inner (PID) state
``[∫e, Θ_d,prev]`` (6,).
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field
from types import MappingProxyType
from typing import Any, ClassVar, Mapping, Optional

import casadi as ca
import numpy as np

from quadmpc.engine.validation import InstanceOf, OrNone, Real, Spec
from quadmpc.quadrotor.inner import PidGains, decouple_casadi, pid_torque_casadi, wrap_angle_casadi
from quadmpc.quadrotor.model import rigid_body_rhs
from quadmpc.quadrotor.params import VehicleParams
from quadmpc.quadrotor.vehicle import Vehicle
from quadmpc.quadrotor.plants.base import (
    INNER_DT, OUTER_DT, Plant, gust_inputs, gust_symbols, initial_state_12, rk4_gust,
)
from quadmpc.quadrotor.plants.stepper import KernelLayout
from quadmpc.quadrotor.timing import PLANT_INNER_DT

__all__ = ["RigidBodyPlant"]


@dataclass(frozen=True)
class RigidBodyPlant(Plant):
    """Rigid-body quadrotor under the inner loop (paper eqs. 1-2, Remark 2): the default plant.

    Parameters
    ----------
    params : VehicleParams
        The *true* vehicle (may differ from the controller's model). Default
        the paper's vehicle.
    inner_dt : float
        Inner step h of the attitude PID and of the RK4 integration, s.
        Default 1e-3 (1 kHz). Valid: finite, in (0, outer_dt], dividing
        ``outer_dt`` into an integer number of steps (at most
        :data:`MAX_INNER_STEPS`).
    gains : PidGains
        Attitude PID gains. Default :class:`~quadmpc.quadrotor.inner.PidGains` ().
    outer_dt : float
        Outer (controller) period Δt, s; the simulator requires it to equal
        the controller's ``dt``. Default 0.1. Valid: finite, in (0, 10].
    hold_pitch : float
        ``|θ|`` (rad) at which the kernel stops integrating and holds the
        state, keeping it finite near the Euler singularity ``θ = ±π/2``.
        Default 1.5. Valid: in (0, π/2).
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
    inner_dt: float = PLANT_INNER_DT["rigid"]
    gains: PidGains = field(default_factory=PidGains)
    outer_dt: float = 0.1
    hold_pitch: float = 1.5
    airframe: Optional[Vehicle] = None

    #: Plant name used in results.
    name = "rigid_body"
    #: Size of the plant state ``[p, v, Θ, Θ̇]``.
    state_size = 12
    #: Size of the inner (PID) state ``[∫e, Θ_d,prev]``.
    inner_size = 6

    #: Valid values of each field (see :mod:`quadmpc.engine.validation`).
    FIELD_SPECS: ClassVar[Mapping[str, Spec]] = MappingProxyType({
        "params": InstanceOf(VehicleParams),
        "gains": InstanceOf(PidGains),
        "outer_dt": OUTER_DT,
        "inner_dt": INNER_DT,
        "hold_pitch": Real(lo=0.0, hi=math.pi / 2, lo_open=True, hi_open=True, unit="rad"),
        "airframe": OrNone(InstanceOf(Vehicle)),
    })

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
        return initial_state_12(x0)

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
        return self._description({"hold_pitch": self.hold_pitch}, {"gains": self.gains.to_dict()})

    def kernel_layout(self) -> KernelLayout:
        """``advance(x, inner, u, yaw_d, f_const, wind, drag) -> (x_next, inner_next, thrust, torque, euler_d,
        f_ext, max_abs_pitch)`` (:meth:`advance_function`)."""
        return KernelLayout(x=0, inner=1, u=2, yaw_d=3, f_const=4, gust_wind=5, drag=6, out_x=0, out_inner=1,
                            out_thrust=2, out_torque=3, out_euler_d=4, out_f_ext=5, out_max_abs_pitch=6)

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
        fc, wind, kd = gust_symbols()
        x, integral, pmax = s[0:12], s[12:15], s[15]
        torque, integral_next = pid_torque_casadi(self.gains, euler_d, euler_d_rate, x[6:9], x[9:12], integral, h)

        x_next, f_mean = rk4_gust(lambda xx, f_ext: rigid_body_rhs(xx, thrust, torque, p, f_ext), x, h, fc, wind, kd)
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
        FC, W, KD = gust_inputs(n)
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
