"""quadmpc controllers in rotorpy's ecosystem, and rotorpy's SE3 controller in quadmpc's.

:class:`RotorpyController`
    Makes any quadmpc :class:`~quadmpc.quadrotor.controller.Controller` a rotorpy
    controller: ``update(t, state, flat_output) -> control dict`` for
    rotorpy's ``Environment`` with a ``Multirotor`` in the ``cmd_ctatt``
    abstraction. The quadmpc controller is stepped every ``controller.dt``
    seconds (at the first simulator step at or after each update instant)
    with the measured ``[x, v]``; its world force ``u`` is held in between
    and sent as collective thrust ``‖u‖`` and the attitude whose body z axis
    is ``u/‖u‖`` with the flat output's yaw (rotorpy's ``SE3Control``
    construction of ``R_d``), exactly what :class:`~quadmpc.quadrotor.rotorpy.plant.
    RotorpyPlant` applies.
:class:`ReferenceTrajectory`
    A quadmpc :class:`~quadmpc.quadrotor.references.Reference` as a rotorpy trajectory
    (``update(t) -> flat outputs``).
:class:`RotorpySE3`
    rotorpy's own ``SE3Control`` (its default gains) as a quadmpc controller:
    it returns SE3's desired force ``F_des`` as the world force; fly it on
    :class:`RotorpyPlant` with ``thrust="projected"`` and
    ``outer_dt = inner_dt`` to reproduce rotorpy's SE3 + ``cmd_ctatt`` loop.

With ``inner="quadmpc"`` the adapter is a ``cmd_motor_speeds`` controller
instead: quadmpc's inner loop (the decoupling of ``u`` into ``‖u‖`` and
``Θ_d``, the attitude PID at every simulator step, ``M = W(Θ)^{-T} τ``) and
rotorpy's allocation give the rotor speeds, exactly what
``RotorpyPlant(inner="quadmpc")`` applies; rotorpy's ``Multirotor`` clips
them to its speed limits.

NaN never reaches the motors: when the wrapped controller raises or returns
a non-finite force, or the measured state is not finite, the adapter sends
the hover thrust ``m g`` with a level attitude (with ``inner="quadmpc"``: the
hover rotor speed) and counts it (:attr:`RotorpyController.fallbacks`,
:attr:`RotorpyController.last_error`).
"""

from __future__ import annotations

import math
import time
from typing import Any, Optional

import numpy as np

from quadmpc.engine.recording import RecordBuffer
from quadmpc.engine.validation import InstanceOf, OneOf, Real
from quadmpc.quadrotor.controller import FALLBACK_NONFINITE, Controller, validate_reset
from quadmpc.quadrotor.inner import PidGains, decouple, wrap_angle
from quadmpc.quadrotor.params import VehicleParams
from quadmpc.quadrotor.references import Reference
from quadmpc.quadrotor.results import UpdateRecords
from quadmpc.quadrotor.rotorpy import require_rotorpy
from quadmpc.quadrotor.rotorpy.plant import INNER_LOOPS, rotorpy_pid_gains
from quadmpc.quadrotor.rotorpy.rotations import euler_rates, euler_to_quat, quat_to_euler
from quadmpc.quadrotor.rotorpy.vehicle import RotorpyVehicle, allocation_matrix, hover_rotor_speed, quad_params

__all__ = ["ReferenceTrajectory", "RotorpyController", "RotorpySE3", "attitude_command"]


def attitude_command(u: Any, yaw: float) -> tuple[float, np.ndarray]:
    """rotorpy's ``cmd_ctatt`` command of a world force.

    Parameters
    ----------
    u : array_like, shape (3,)
        World force, N (finite, non-zero).
    yaw : float
        Desired yaw, rad.

    Returns
    -------
    thrust : float
        ``‖u‖``, N.
    q : numpy.ndarray, shape (4,)
        Desired attitude ``[x, y, z, w]``: ``b3 = u/‖u‖``,
        ``b2 = b3 × c1 / ‖b3 × c1‖`` with ``c1 = (cos ψ, sin ψ, 0)``,
        ``b1 = b2 × b3``.
    """
    from scipy.spatial.transform import Rotation

    u = np.asarray(u, dtype=float).reshape(3)
    norm = float(np.linalg.norm(u))
    b3 = u / norm if norm > 1e-9 else np.array([0.0, 0.0, 1.0])
    b2 = np.cross(b3, np.array([math.cos(yaw), math.sin(yaw), 0.0]))
    b2 /= np.linalg.norm(b2)
    b1 = np.cross(b2, b3)
    return norm, Rotation.from_matrix(np.stack([b1, b2, b3]).T).as_quat()


class ReferenceTrajectory:
    """A quadmpc reference as a rotorpy trajectory object.

    ``update(t)`` returns rotorpy's flat outputs: ``x``, ``x_dot``,
    ``x_ddot`` (m, m/s, m/s²) and ``yaw`` (rad) from the reference;
    ``x_dddot``, ``x_ddddot`` and ``yaw_dot`` are zeros (quadmpc's references
    stop at the acceleration; rotorpy's SE3 controller uses none of them
    except ``yaw_dot``, which is 0 for every quadmpc reference with constant yaw).

    Parameters
    ----------
    reference : Reference
    """

    def __init__(self, reference: Reference) -> None:
        if not isinstance(reference, Reference):
            raise ValueError(f"reference must be a quadmpc.quadrotor.references.Reference, got {type(reference).__name__}")
        self.reference = reference

    def update(self, t: float) -> dict[str, Any]:
        """Flat outputs at time ``t`` (s); ``t = inf`` (rotorpy asks for the end point) gives the value at 1e6 s."""
        tt = 1e6 if not math.isfinite(float(t)) else float(t)
        s = self.reference.evaluate(np.array([tt]))
        return {"x": s.p[0].copy(), "x_dot": s.v[0].copy(), "x_ddot": s.a[0].copy(), "x_dddot": np.zeros(3),
                "x_ddddot": np.zeros(3), "yaw": float(s.yaw[0]), "yaw_dot": 0.0}


class RotorpyController:
    """Any quadmpc controller as a rotorpy controller (``cmd_ctatt``, or ``cmd_motor_speeds`` with quadmpc's inner loop).

    Parameters
    ----------
    controller : quadmpc.quadrotor.controller.Controller
        Stepped every ``controller.dt`` s; reset at the first ``update`` call
        (or by :meth:`reset`).
    params : VehicleParams
        Vehicle of the safe fallback (hover thrust ``m g``). Default the
        paper's.
    inner : {"rotorpy", "quadmpc"}
        ``"rotorpy"`` (default): thrust and attitude for a ``Multirotor`` in
        the ``cmd_ctatt`` abstraction (rotorpy's attitude controller).
        ``"quadmpc"``: rotor speeds for a ``Multirotor`` in the
        ``cmd_motor_speeds`` abstraction from quadmpc's inner loop (module
        docstring); the yaw of the flat output is held from each update.
    vehicle : RotorpyVehicle
        Arm geometry, ``k_eta``/``k_m`` of the allocation (``inner="quadmpc"``).
        Default the issue-10 vehicle.
    gains : PidGains
        Attitude PID of ``inner="quadmpc"``. Default
        :func:`quadmpc.quadrotor.rotorpy.plant.rotorpy_pid_gains` of ``params`` (as
        :class:`~quadmpc.quadrotor.rotorpy.plant.RotorpyPlant`).
    inner_dt : float
        The simulator step (``1/sim_rate``), s, the PID's integration step; the
        adapter must be called once per step (as rotorpy's simulator does).
        Default 1e-3. Valid: finite, in (0, controller.dt].

    Attributes
    ----------
    fallbacks : int
        Number of updates where the safe command was sent instead.
    last_error : str
        Why the last fallback happened ("" if none).
    updates : int
        Number of controller updates so far.

    Examples
    --------
    See docs/rotorpy.md, "quadmpc controllers in rotorpy's own Environment": ``Environment(vehicle=Multirotor(params,
    control_abstraction="cmd_ctatt"), controller=RotorpyController(ctrl),
    trajectory=ReferenceTrajectory(ref), sim_rate=1000).run(t_final=30)``.
    """

    def __init__(self, controller: Controller, params: Optional[VehicleParams] = None, *, inner: str = "rotorpy",
                 vehicle: Optional[RotorpyVehicle] = None, gains: Optional[PidGains] = None,
                 inner_dt: float = 1e-3) -> None:
        for attr in ("reset", "step", "dt"):
            if not hasattr(controller, attr):
                raise ValueError(f"controller must be a quadmpc Controller (missing {attr}), got {type(controller).__name__}")
        self.controller = controller
        self.params = InstanceOf(VehicleParams).check("params", params if params is not None else VehicleParams())
        self.inner = OneOf(INNER_LOOPS, bare=True).check("inner", inner)
        self.vehicle = InstanceOf(RotorpyVehicle).check("vehicle", vehicle if vehicle is not None else RotorpyVehicle())
        self.gains = InstanceOf(PidGains).check("gains", gains if gains is not None else rotorpy_pid_gains(self.params))
        self._dt = float(controller.dt)
        self.inner_dt = Real(lo=0.0, hi=self._dt, lo_open=True, unit="s").check("inner_dt", inner_dt)
        self._alloc = allocation_matrix(self.vehicle)
        self._hover_speed = hover_rotor_speed(self.params, self.vehicle)
        self._integral = np.zeros(3)
        self._att = self._att_prev = None
        self.reset_pending = True
        self.fallbacks = 0
        self.updates = 0
        self.last_error = ""
        self._next_t = 0.0
        self._u = np.array([0.0, 0.0, self.params.hover_force])
        self._hover = self._u.copy()

    def reset(self, t0: float, x0: Any) -> None:
        """Reset the wrapped controller at time ``t0`` (s) and ``[x, v]`` (6,)."""
        t0, x0 = validate_reset(t0, x0)
        self.controller.reset(t0, x0)
        self.reset_pending = False
        self._next_t = t0
        self.fallbacks = 0
        self.updates = 0
        self.last_error = ""
        self._integral = np.zeros(3)
        self._att = self._att_prev = None

    def _fallback(self, why: str) -> None:
        self._u = self._hover.copy()
        self.fallbacks += 1
        self.last_error = why

    def update(self, t: float, state: dict, flat_output: dict) -> dict[str, Any]:
        """rotorpy's controller contract: the control dict for time ``t`` (s) and ``state``.

        Returns
        -------
        dict
            ``cmd_thrust`` (N) and ``cmd_q`` (``[x, y, z, w]``) for
            ``cmd_ctatt``, plus the other keys of rotorpy's controller template
            (``cmd_motor_speeds``, ``cmd_motor_thrusts``, ``cmd_moment``,
            ``cmd_w``, ``cmd_v``, ``cmd_acc``) filled consistently, so
            rotorpy's simulator can stack them; all finite.
        """
        xv = np.concatenate([np.asarray(state["x"], dtype=float), np.asarray(state["v"], dtype=float)])
        if self.reset_pending:
            if np.all(np.isfinite(xv)):
                self.reset(float(t), xv)
            else:
                self._fallback("non-finite initial state")
        updated = float(t) >= self._next_t - 1e-9 * max(1.0, self._dt)
        if updated:
            self._next_t += self._dt
            self.updates += 1
            if not np.all(np.isfinite(xv)):
                self._fallback(f"non-finite state at t = {t:.6g} s")
            else:
                try:
                    u = np.asarray(self.controller.step(float(t), xv), dtype=float)
                    if u.shape != (3,) or not np.all(np.isfinite(u)) or np.linalg.norm(u) <= 1e-9:
                        raise ValueError(f"controller returned u = {u!r}; expected 3 finite numbers (N), not all 0")
                    self._u = u.copy()
                except Exception as exc:  # the motors get the safe command, the reason is kept
                    self._fallback(f"controller.step raised {type(exc).__name__} at t = {t:.6g} s: {exc}")
        yaw = float(flat_output.get("yaw", 0.0)) if isinstance(flat_output, dict) else 0.0
        yaw = yaw if math.isfinite(yaw) else 0.0
        if self.inner == "quadmpc":
            return self._motor_command(state, yaw, updated)
        thrust, q = attitude_command(self._u, yaw)
        per_rotor = thrust / 4.0
        return {
            "cmd_thrust": thrust, "cmd_q": q, "cmd_moment": np.zeros(3), "cmd_w": np.zeros(3),
            "cmd_v": np.asarray(state["v"], dtype=float).copy() if np.all(np.isfinite(xv)) else np.zeros(3),
            "cmd_acc": self._u / self.params.mass, "cmd_motor_thrusts": np.full(4, per_rotor),
            "cmd_motor_speeds": np.full(4, math.sqrt(per_rotor / self.vehicle.k_eta)),
        }

    def _motor_command(self, state: dict, yaw: float, updated: bool) -> dict[str, Any]:
        """quadmpc's inner loop at one simulator step: the ``cmd_motor_speeds`` control dict (all finite)."""
        g, h = self.gains, self.inner_dt
        q = np.asarray(state["q"], dtype=float)
        w = np.asarray(state["w"], dtype=float)
        finite = bool(np.all(np.isfinite(q)) and np.all(np.isfinite(w)) and np.linalg.norm(q) > 0)
        euler = quat_to_euler(q) if finite else np.zeros(3)
        thrust = float(np.linalg.norm(self._u))
        rate = np.zeros(3)
        if updated or self._att is None:
            # The decoupling once per update, as RotorpyPlant(inner="quadmpc"): Θ_d held, its jump over the
            # first step is the PID's "error" derivative.
            _, phi_d, theta_d = decouple(self._u, yaw, self.params)
            att = np.array([float(phi_d), float(theta_d), yaw])
            prev = euler if self._att_prev is None else self._att_prev
            rate = wrap_angle(att - prev) / h
            self._att = self._att_prev = att
        moment = np.zeros(3)
        speeds = np.full(4, self._hover_speed)
        if finite:
            rates = euler_rates(euler, w)
            err = wrap_angle(self._att - euler)
            de = -rates if g.derivative == "measurement" else rate - rates
            tau = np.asarray(g.kp) * err + np.asarray(g.ki) * self._integral + np.asarray(g.kd) * de
            if g.torque_limit is not None:
                tau = np.clip(tau, -np.asarray(g.torque_limit), np.asarray(g.torque_limit))
            self._integral = np.clip(self._integral + err * h, -np.asarray(g.integral_limit),
                                     np.asarray(g.integral_limit))
            cf, sf, st, ct = math.cos(euler[0]), math.sin(euler[0]), math.sin(euler[1]), math.cos(euler[1])
            ct = math.copysign(max(abs(ct), 1e-6), ct)
            b = (tau[2] + st * tau[0]) / ct  # M = W^{-T} τ, as quadmpc.quadrotor.rotorpy.dynamics.pid_moment
            moment = np.array([tau[0], cf * tau[1] + sf * b, -sf * tau[1] + cf * b])
            forces = self._alloc @ np.concatenate([[thrust], moment]) / self.vehicle.k_eta
            speeds = np.sign(forces) * np.sqrt(np.abs(forces))
        if not np.all(np.isfinite(speeds)):
            self.fallbacks += 1
            self.last_error = f"non-finite rotor speeds at the state {q!r}, {w!r}"
            speeds, moment = np.full(4, self._hover_speed), np.zeros(3)
        elif not finite:
            self.fallbacks += 1
            self.last_error = "non-finite attitude or body rates: hover rotor speeds sent"
        xv_ok = np.all(np.isfinite(np.asarray(state["v"], dtype=float)))
        return {
            "cmd_motor_speeds": speeds, "cmd_motor_thrusts": self.vehicle.k_eta * np.sign(speeds) * speeds**2,
            "cmd_thrust": thrust, "cmd_moment": moment, "cmd_q": euler_to_quat(self._att), "cmd_w": np.zeros(3),
            "cmd_v": np.asarray(state["v"], dtype=float).copy() if xv_ok else np.zeros(3),
            "cmd_acc": self._u / self.params.mass,
        }

    def records(self) -> UpdateRecords:
        """The wrapped controller's records."""
        return self.controller.records()


class RotorpySE3(Controller):
    """rotorpy's ``SE3Control`` (its default gains) as a quadmpc controller.

    Each update calls rotorpy's ``SE3Control.update`` with the reference's
    flat outputs and returns ``m × cmd_acc = F_des = m (−k_p e_p − k_d e_v +
    a_r + g e3)`` (``k_p = (6.5, 6.5, 15)``, ``k_d = (4, 4, 9)``) as the world
    force. Its thrust projection ``F_des · b3`` and attitude ``R_d`` are
    applied by :class:`~quadmpc.quadrotor.rotorpy.plant.RotorpyPlant` with
    ``thrust="projected"``.

    Parameters
    ----------
    reference : Reference
    params : VehicleParams
        The controller's model (mass), default the paper's.
    vehicle : RotorpyVehicle
        The rest of rotorpy's parameter dictionary.
    dt : float
        Update period, s; default 1e-3 (rotorpy runs SE3 at its simulator rate).
    """

    name = "rotorpy-se3"

    def __init__(self, reference: Reference, params: Optional[VehicleParams] = None,
                 vehicle: Optional[RotorpyVehicle] = None, dt: float = 1e-3) -> None:
        super().__init__()
        require_rotorpy()
        from rotorpy.controllers.quadrotor_control import SE3Control

        self.params = params if params is not None else VehicleParams()
        self.vehicle = vehicle if vehicle is not None else RotorpyVehicle()
        dt = Real(lo=0.0, hi=10.0, lo_open=True, unit="s").check("RotorpySE3.dt", dt)
        self._se3 = SE3Control(quad_params(self.params, self.vehicle))
        self._traj = ReferenceTrajectory(reference)
        # rotorpy's SE3 has no force box; this one only keeps the records honest.
        big = 1e3 * self.params.hover_force
        self._configure(dt, (-big, -big, -big), (big, big, big), self.params.hover_force)
        self._records = RecordBuffer(capacity=int(min(1e6, 60.0 / dt)) + 1)
        self._identity = {"q": np.array([0.0, 0.0, 0.0, 1.0]), "w": np.zeros(3)}

    def reset(self, t0: float, x0: Any) -> None:
        """Clear the records (SE3 keeps no state between updates); ``t0`` (s) and ``x0`` (6,) are checked."""
        validate_reset(t0, x0)
        self._records.clear()

    def step(self, t: float, x: Any) -> np.ndarray:
        start = time.perf_counter_ns()
        x = np.asarray(x, dtype=float)
        flat = self._traj.update(t)
        # cmd_acc does not depend on the attitude; SE3Control only needs a valid one.
        out = self._se3.update(t, {"x": x[0:3], "v": x[3:6], **self._identity}, flat)
        u = self.params.mass * np.asarray(out["cmd_acc"], dtype=float)
        fallback = 0
        if not np.all(np.isfinite(u)):
            u, fallback = self.hover_input.copy(), FALLBACK_NONFINITE
        elapsed = time.perf_counter_ns() - start
        self._records.append(t, math.nan, 0, fallback, 0, elapsed, elapsed)
        return u

    def describe(self) -> dict:
        return {"controller": self.name, "dt": self.dt, "kp_pos": self._se3.kp_pos.tolist(),
                "kd_pos": self._se3.kd_pos.tolist()}
