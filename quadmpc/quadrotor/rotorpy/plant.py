"""rotorpy's ``Multirotor`` as a compiled fixed-step plant for quadmpc's simulator.

rotorpy (UPenn's multirotor simulator) integrates its vehicle with
``scipy.integrate.solve_ivp`` (RK45), about 15 ms of wall time per 1 ms
step. :class:`RotorpyPlant` is the same model written as CasADi expressions
and compiled like quadmpc's own plants (:mod:`quadmpc.quadrotor.plants`): one native
call advances one controller period, with rotorpy's per-step structure
reproduced at the inner rate (1 kHz by default):

1. rotorpy's ``cmd_ctatt`` attitude controller at the state at the start of
   the step: ``e_R = vee(½ (R_dᵀR − RᵀR_d))``,
   ``M = I (−kp_att e_R − kd_att ω) + ω × I ω``; thrust and moment through
   rotorpy's allocation matrix to rotor thrusts, rotor speeds
   ``sign(f/k_eta) sqrt(|f/k_eta|)`` clipped to ``[ω_min, ω_max]``
   (``Multirotor.get_cmd_motor_speeds`` and ``step``);
2. the ODE of ``Multirotor._s_dot_fn`` with those commands and the wind held:
   first-order motors (``τ_m``), rotor thrust ``k_eta ω²``, rotorpy's
   aerodynamics when on (frame drag ``−‖v_a‖ C_D v_a``, rotor H-force
   ``−ω_i diag(k_d, k_d, k_z) v_i``, translational lift ``k_h (v_ix² + v_iy²)``,
   flapping moment), quaternion kinematics, Euler's rotation equation;
   integrated by classical RK4 with :attr:`RotorpyPlant.substeps` steps per
   inner step;
3. the quaternion renormalised and the rotor speeds clipped, as
   ``Multirotor.step`` does.

The commanded world force ``u`` of a period becomes rotorpy's ``cmd_ctatt``
command (issue 10): collective thrust ``‖u‖`` and the attitude whose body z
axis is ``u/‖u‖`` with the reference yaw (``b3 = u/‖u‖``,
``b2 = b3 × c1/‖b3 × c1‖`` with ``c1 = (cos ψ, sin ψ, 0)``, ``b1 = b2 × b3``,
rotorpy's ``SE3Control`` construction). With ``thrust="projected"`` the
thrust is ``u · b3`` at every inner step instead, as rotorpy's own
``SE3Control`` computes it (used to fly that controller at the inner rate).

quadmpc's inner loop instead (``inner="quadmpc"``, issue 10: "quadmpc's
inner loop feeding rotorpy's motor commands"). Step 1 is replaced by the
inner loop of quadmpc's own rigid plant (:mod:`quadmpc.quadrotor.inner`): per period
``u`` is decoupled into ``f = ‖u‖`` and ``Θ_d = (φ_d, θ_d, ψ_d)``
(:func:`~quadmpc.quadrotor.inner.decouple_casadi`); at every inner step the attitude
PID (:func:`~quadmpc.quadrotor.inner.pid_torque_casadi`, gains
:attr:`RotorpyPlant.gains`, by default :func:`rotorpy_pid_gains`: 60 rad/s) acts on the ZYX
Euler angles and rates of rotorpy's state and gives the generalised torque
``τ`` conjugate to ``Θ``; the body moment is ``M = W(Θ)^{-T} τ`` (the
kinetic energy ``½ ωᵀIω`` with ``ω = W Θ̇`` makes ``J = WᵀIW`` and
``τ = WᵀM``, so the PID sees exactly the rigid plant's rotational
dynamics). ``[f, M]`` goes through rotorpy's allocation matrix ``TM_to_f``
(the vehicle's arm geometry and ``k_m/k_eta``) to rotor thrusts, rotor
speeds ``sign(f_i/k_eta) sqrt(|f_i/k_eta|)`` clipped to
``[ω_min, ω_max]``: rotorpy's ``cmd_motor_speeds`` abstraction, fed to the
same motor dynamics (``τ_m``) and vehicle model. The inner state then also
carries the PID's ``[∫e, Θ_d,prev]``; a clipped rotor command counts as
rotor saturation as in the default mode.

What the simulator sees. The full rotorpy state ``[p, v, q (x, y, z, w),
ω_body, rotor speeds]`` (17,) is the plant's *inner* state, opaque to the
simulator; the state ``x`` is the 12-vector ``[p, v, Θ, Θ̇]`` (ZYX Euler
angles of the quaternion and their rates) that :class:`~quadmpc.quadrotor.results.
SimResult` stores. Wind (:class:`~quadmpc.quadrotor.rotorpy.wind.WindSpec`) acts
through the airspeed ``v − w``; quadmpc's own gusts
(:class:`~quadmpc.quadrotor.disturbances.Disturbance`) act as on the other plants, as
an external force ``f_const + k_d (w_g − v)`` added to the translational
dynamics. The stepper counts the inner steps in which a rotor command was
clipped (rotor saturation) and records the wind it flew.

Agreement with rotorpy: ``tests/test_rotorpy.py`` flies the same commands
through rotorpy's ``Multirotor.step`` and this kernel and compares.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any, Optional, Union

import casadi as ca
import numpy as np

from quadmpc.engine import native
from quadmpc.engine.codegen import KernelSpec
from quadmpc.quadrotor.disturbances import Disturbance
from quadmpc.quadrotor.inner import PidGains, decouple_casadi, pid_torque_casadi, wrap_angle_casadi
from quadmpc.quadrotor.params import VehicleParams
from quadmpc.quadrotor.plants.base import MAX_INNER_STEPS
from quadmpc.quadrotor.plants.forcing import DisturbanceInputs, disturbance_inputs
from quadmpc.quadrotor.rotorpy.vehicle import ROTOR_DIRECTIONS, RotorpyVehicle, allocation_matrix, hover_rotor_speed
from quadmpc.quadrotor.rotorpy.wind import WindSpec

__all__ = ["INNER_LOOPS", "THRUST_MODES", "RotorpyPlant", "RotorpyStepper", "euler_rates", "euler_to_quat",
           "quat_to_euler"]

#: Valid :attr:`RotorpyPlant.thrust` values.
THRUST_MODES: tuple[str, ...] = ("norm", "projected")
#: Valid :attr:`RotorpyPlant.inner` values: rotorpy's ``cmd_ctatt`` attitude
#: controller, or quadmpc's own inner loop (decoupling + attitude PID) feeding
#: rotorpy's motor-speed commands.
INNER_LOOPS: tuple[str, ...] = ("rotorpy", "quadmpc")
#: Size of quadmpc's inner-loop state ``[∫e, Θ_d,prev]`` appended to rotorpy's state.
PID_STATE_SIZE = 6
#: Bandwidth (rad/s) of quadmpc's attitude PID behind rotorpy's motors. The rigid plant's 120 rad/s
#: assumes unlimited torque: behind rotorpy's 0–707 rad/s rotors it clipped them 87–94 % of the time
#: and `improved` with the offset-free preset diverged in the 2 m/s wind; 60 rad/s held in every
#: scenario with < 0.4 % clipped (benchmarks/bench_rotorpy_inner.py, README "rotorpy").
ROTORPY_PID_BANDWIDTH = 60.0


def rotorpy_pid_gains(params: VehicleParams) -> PidGains:
    """The default attitude PID of ``inner="quadmpc"``: :meth:`PidGains.from_bandwidth` at :data:`ROTORPY_PID_BANDWIDTH`.

    Parameters
    ----------
    params : VehicleParams
        The vehicle flown (its principal inertia, kg·m², places the poles).
    """
    return PidGains.from_bandwidth(params, ROTORPY_PID_BANDWIDTH)

#: Size of rotorpy's state vector ``[p, v, q, ω, rotor speeds]``.
ROTORPY_STATE_SIZE = 17

# Below this force norm (N) the commanded direction is undefined: level attitude.
_MIN_FORCE = 1e-9


# ----------------------------------------------------------------- numpy helpers
def euler_to_quat(euler: Any) -> np.ndarray:
    """Quaternion ``[x, y, z, w]`` of ZYX Euler angles ``(φ, θ, ψ)`` (rad), ``R = Rz Ry Rx``."""
    phi, theta, psi = (0.5 * float(a) for a in np.asarray(euler, dtype=float).reshape(3))
    cf, sf = math.cos(phi), math.sin(phi)
    ct, st = math.cos(theta), math.sin(theta)
    cp, sp = math.cos(psi), math.sin(psi)
    return np.array([
        sf * ct * cp - cf * st * sp,
        cf * st * cp + sf * ct * sp,
        cf * ct * sp - sf * st * cp,
        cf * ct * cp + sf * st * sp,
    ])


def quat_to_euler(q: Any) -> np.ndarray:
    """ZYX Euler angles ``(φ, θ, ψ)`` (rad) of a quaternion ``[x, y, z, w]``."""
    x, y, z, w = (float(a) for a in np.asarray(q, dtype=float).reshape(4))
    n = math.sqrt(x * x + y * y + z * z + w * w)
    x, y, z, w = x / n, y / n, z / n, w / n
    phi = math.atan2(2 * (w * x + y * z), 1 - 2 * (x * x + y * y))
    theta = math.asin(max(-1.0, min(1.0, 2 * (w * y - z * x))))
    psi = math.atan2(2 * (w * z + x * y), 1 - 2 * (y * y + z * z))
    return np.array([phi, theta, psi])


def euler_rates(euler: Any, w: Any) -> np.ndarray:
    """ZYX Euler-angle rates (rad/s) of body rates ``w`` (3,) rad/s at angles ``euler`` (φ, θ, ψ) rad: ``W(Θ)^{-1} ω``."""
    phi, theta = float(euler[0]), float(euler[1])
    sf, cf, tt, ct = math.sin(phi), math.cos(phi), math.tan(theta), math.cos(theta)
    w = np.asarray(w, dtype=float).reshape(3)
    yz = w[1] * sf + w[2] * cf
    return np.array([w[0] + yz * tt, w[1] * cf - w[2] * sf, yz / ct])


# ---------------------------------------------------------------- casadi helpers
def _quat_to_rot(q: ca.SX) -> ca.SX:
    """Rotation matrix (body to world) of a quaternion ``[x, y, z, w]``, normalised first (as scipy does)."""
    q = q / ca.norm_2(q)
    x, y, z, w = q[0], q[1], q[2], q[3]
    return ca.vertcat(
        ca.horzcat(1 - 2 * (y * y + z * z), 2 * (x * y - z * w), 2 * (x * z + y * w)),
        ca.horzcat(2 * (x * y + z * w), 1 - 2 * (x * x + z * z), 2 * (y * z - x * w)),
        ca.horzcat(2 * (x * z - y * w), 2 * (y * z + x * w), 1 - 2 * (x * x + y * y)),
    )


def _hat(v: ca.SX) -> ca.SX:
    return ca.vertcat(ca.horzcat(0, -v[2], v[1]), ca.horzcat(v[2], 0, -v[0]), ca.horzcat(-v[1], v[0], 0))


def _desired_rotation(u: ca.SX, yaw: ca.SX) -> ca.SX:
    """rotorpy's SE3 construction of ``R_d`` from a force direction and a yaw."""
    norm = ca.norm_2(u)
    b3 = ca.if_else(norm > _MIN_FORCE, u / ca.fmax(norm, _MIN_FORCE), ca.DM([0.0, 0.0, 1.0]))
    c1 = ca.vertcat(ca.cos(yaw), ca.sin(yaw), 0)
    b2 = ca.cross(b3, c1)
    b2 = b2 / ca.norm_2(b2)
    b1 = ca.cross(b2, b3)
    return ca.horzcat(b1, b2, b3)


def _euler_view(R: ca.SX, omega: ca.SX) -> tuple[ca.SX, ca.SX]:
    """ZYX Euler angles of ``R`` and their rates from the body rates ``ω``."""
    phi = ca.atan2(R[2, 1], R[2, 2])
    theta = -ca.asin(ca.fmin(ca.fmax(R[2, 0], -1.0), 1.0))
    psi = ca.atan2(R[1, 0], R[0, 0])
    cf, sf = ca.cos(phi), ca.sin(phi)
    ct = ca.cos(theta)
    tt = ca.tan(theta)
    yz = omega[1] * sf + omega[2] * cf
    rates = ca.vertcat(omega[0] + yz * tt, omega[1] * cf - omega[2] * sf, yz / ct)
    return ca.vertcat(phi, theta, psi), rates


# ------------------------------------------------------------------------ plant
@dataclass(frozen=True)
class RotorpyPlant:
    """rotorpy's ``Multirotor`` under its ``cmd_ctatt`` attitude controller, compiled (module docstring).

    Parameters
    ----------
    params : VehicleParams
        The true vehicle's mass (kg), gravity (m/s²) and principal inertia
        (kg·m²). Default the paper's (1.12 kg; 0.01, 0.0082, 0.0148).
    vehicle : RotorpyVehicle
        Rotor, arm, drag, motor and attitude-gain values. Default the issue-10
        vehicle (:mod:`quadmpc.quadrotor.rotorpy.vehicle`).
    wind : WindSpec
        Wind model. Default none.
    inner_dt : float
        rotorpy's simulator step (attitude controller rate, 1/``sim_rate``),
        s. Default 1e-3 (1 kHz). Valid: finite, in (0, outer_dt], dividing
        ``outer_dt`` into a whole number of steps (at most 100 000).
    outer_dt : float
        Controller period, s; must equal the controller's ``dt``. Default 0.1.
        Valid: finite, in (0, 10].
    substeps : int
        RK4 steps per inner step. Default 2 (agreement with rotorpy's RK45
        ``Multirotor.step`` to about 3e-8 m over 0.4 s; 1 step gives 4e-7 m).
        Valid: 1 to 100.
    thrust : {"norm", "projected"}
        Collective thrust command from the world force ``u``: ``‖u‖``
        (default, held over the period) or ``u · b3`` at every inner step
        (rotorpy's ``SE3Control``).
    inner : {"rotorpy", "quadmpc"}
        Attitude loop: rotorpy's ``cmd_ctatt`` controller (default, gains
        ``vehicle.kp_att``/``kd_att``) or quadmpc's inner loop (decoupling and
        attitude PID with :attr:`gains`) whose torque and thrust are mapped
        to rotorpy's motor-speed commands (module docstring).
    gains : PidGains or None
        Attitude PID gains of ``inner="quadmpc"`` (unused otherwise). Default
        None: :func:`rotorpy_pid_gains` of :attr:`params` (ω = 60 rad/s,
        ζ = 0.9, integral pole 1 rad/s; the rigid plant's 120 rad/s saturates
        rotorpy's rotors).

    Raises
    ------
    ValueError
        If a field is outside its valid range; the message names the field.
    """

    params: VehicleParams = field(default_factory=VehicleParams)
    vehicle: RotorpyVehicle = field(default_factory=RotorpyVehicle)
    wind: WindSpec = field(default_factory=WindSpec)
    inner_dt: float = 1e-3
    outer_dt: float = 0.1
    substeps: int = 2
    thrust: str = "norm"
    inner: str = "rotorpy"
    gains: Optional[PidGains] = None

    #: Plant name used in results.
    name = "rotorpy"
    #: Size of the state the simulator sees, ``[p, v, Θ, Θ̇]``.
    state_size = 12

    @property
    def inner_size(self) -> int:
        """Size of the inner state: rotorpy's full state (17), plus ``[∫e, Θ_d,prev]`` (6) with ``inner="quadmpc"``."""
        return ROTORPY_STATE_SIZE + (PID_STATE_SIZE if self.inner == "quadmpc" else 0)

    def __post_init__(self) -> None:
        for name, cls in (("params", VehicleParams), ("vehicle", RotorpyVehicle), ("wind", WindSpec)):
            if not isinstance(getattr(self, name), cls):
                raise ValueError(f"RotorpyPlant.{name} must be a {cls.__name__}, got {type(getattr(self, name)).__name__}")
        for name, upper in (("outer_dt", 10.0), ("inner_dt", None)):
            value = getattr(self, name)
            hi = float(self.outer_dt) if upper is None else upper
            try:
                number = float(value)
            except (TypeError, ValueError):
                number = math.nan
            if isinstance(value, bool) or not math.isfinite(number) or not 0.0 < number <= hi:
                raise ValueError(f"RotorpyPlant.{name} must be a finite number in (0, {hi:g}] s, got {value!r}")
            object.__setattr__(self, name, number)
        ratio = self.outer_dt / self.inner_dt
        n = int(round(ratio))
        if n < 1 or abs(ratio - n) > 1e-9 * max(1.0, ratio) or n > MAX_INNER_STEPS:
            raise ValueError(
                f"RotorpyPlant.inner_dt ({self.inner_dt!r} s) must divide outer_dt ({self.outer_dt!r} s) into a whole "
                f"number of steps between 1 and {MAX_INNER_STEPS}, got outer_dt/inner_dt = {ratio!r}"
            )
        if isinstance(self.substeps, bool) or not isinstance(self.substeps, (int, np.integer)) or not 1 <= self.substeps <= 100:
            raise ValueError(f"RotorpyPlant.substeps must be an integer in [1, 100], got {self.substeps!r}")
        object.__setattr__(self, "substeps", int(self.substeps))
        if self.thrust not in THRUST_MODES:
            raise ValueError(f"RotorpyPlant.thrust must be one of {', '.join(THRUST_MODES)}; got {self.thrust!r}")
        if self.inner not in INNER_LOOPS:
            raise ValueError(f"RotorpyPlant.inner must be one of {', '.join(INNER_LOOPS)}; got {self.inner!r}")
        if self.gains is None:
            object.__setattr__(self, "gains", rotorpy_pid_gains(self.params))
        if not isinstance(self.gains, PidGains):
            raise ValueError(f"RotorpyPlant.gains must be a PidGains or None, got {type(self.gains).__name__}")

    @property
    def n_inner(self) -> int:
        """Inner steps per controller period."""
        return int(round(self.outer_dt / self.inner_dt))

    # --------------------------------------------------------------- states
    def initial_state(self, x0: Any) -> np.ndarray:
        """The 12-state ``[p, v, Θ, Θ̇]`` from ``x0`` of shape (6,) (level, at rest in rotation) or (12,)."""
        x = np.asarray(x0, dtype=float)
        if x.shape not in ((6,), (12,)) or not np.all(np.isfinite(x)):
            raise ValueError(f"x0 must be a finite array of shape (6,) or (12,), got shape {x.shape}")
        return np.concatenate([x, np.zeros(6)]) if x.shape == (6,) else x.copy()

    def initial_rotorpy_state(self, x: Any) -> np.ndarray:
        """rotorpy's state (17,) for a 12-state: quaternion of Θ, body rates ``W(Θ) Θ̇``, rotors at hover speed."""
        x = np.asarray(x, dtype=float).reshape(12)
        phi, theta, _ = x[6:9]
        rates = x[9:12]
        w_body = np.array([
            rates[0] - math.sin(theta) * rates[2],
            math.cos(phi) * rates[1] + math.sin(phi) * math.cos(theta) * rates[2],
            -math.sin(phi) * rates[1] + math.cos(phi) * math.cos(theta) * rates[2],
        ])
        hover = hover_rotor_speed(self.params, self.vehicle)
        hover = min(max(hover, self.vehicle.rotor_speed_min), self.vehicle.rotor_speed_max)
        return np.concatenate([x[0:6], euler_to_quat(x[6:9]), w_body, np.full(4, hover)])

    def initial_inner_state(self, x: Any) -> np.ndarray:
        """The inner state at the start of a run, shape (:attr:`inner_size`,).

        :meth:`initial_rotorpy_state`; with ``inner="quadmpc"`` followed by the
        PID's zero integral and ``Θ_d,prev = Θ`` (as the rigid plant starts).
        """
        s = self.initial_rotorpy_state(x)
        if self.inner != "quadmpc":
            return s
        return np.concatenate([s, np.zeros(3), np.asarray(x, dtype=float).reshape(12)[6:9]])

    def to_dict(self) -> dict[str, Any]:
        """JSON-serialisable description (stored in ``SimResult.info["plant"]``)."""
        return {
            "name": self.name, "inner_dt": self.inner_dt, "outer_dt": self.outer_dt, "n_inner": self.n_inner,
            "substeps": self.substeps, "thrust": self.thrust, "inner": self.inner,
            **({"gains": self.gains.to_dict()} if self.inner == "quadmpc" else {}),
            "params": {"mass": self.params.mass, "gravity": self.params.gravity, "inertia": list(self.params.inertia)},
            "vehicle": self.vehicle.to_dict(), "wind": self.wind.to_dict(),
            "hover_rotor_speed": hover_rotor_speed(self.params, self.vehicle),
        }

    # --------------------------------------------------------------- kernel
    def _kernel_name(self) -> str:
        return f"qm_plant_rotorpy{'_qinner' if self.inner == 'quadmpc' else ''}_n{self.n_inner}"

    @property
    def advance_function_name(self) -> str:
        """Name of the compiled function."""
        return f"{self._kernel_name()}_advance"

    def kernel_spec(self) -> KernelSpec:
        """The :class:`~quadmpc.engine.codegen.KernelSpec` of the plant kernel."""
        return KernelSpec(name=self._kernel_name(), functions=(self.advance_function(),))

    def compile(self, build_dir: Union[str, Path, None] = None) -> "RotorpyStepper":
        """Build (or load from the cache) the kernel and return a stepper."""
        return RotorpyStepper(self, native.build(self.kernel_spec(), build_dir=build_dir))

    def _rhs(self, s: ca.SX, cmd: ca.SX, wind: ca.SX, fc: ca.SX, kd: ca.SX, wq: ca.SX) -> tuple[ca.SX, ca.SX]:
        """``Multirotor._s_dot_fn`` (17,) and the aerodynamic + external world force (3,)."""
        veh, par = self.vehicle, self.params
        v, q, w, rotors = s[3:6], s[6:10], s[10:13], s[13:17]
        R = _quat_to_rot(q)
        inertia = ca.DM(np.diag(par.inertia))
        inv_inertia = ca.DM(np.diag(1.0 / np.asarray(par.inertia)))
        geometry = veh.rotor_positions()
        e3 = ca.DM([0.0, 0.0, 1.0])
        v_air = R.T @ (v - wind)
        force_b = ca.SX.zeros(3)
        aero_b = ca.SX.zeros(3)
        moment_b = ca.SX.zeros(3)
        for i in range(4):
            r_i = ca.DM(geometry[i])
            v_i = v_air + ca.cross(w, r_i)
            thrust_i = veh.k_eta * rotors[i] ** 2
            f_i = thrust_i * e3
            if veh.aero:
                h_i = -rotors[i] * ca.vertcat(veh.k_d * v_i[0], veh.k_d * v_i[1], veh.k_z * v_i[2])
                lift_i = veh.k_h * (v_i[0] ** 2 + v_i[1] ** 2) * e3
                f_i = f_i + h_i + lift_i
                aero_b = aero_b + h_i + lift_i
                if veh.k_flap != 0.0:
                    moment_b = moment_b - veh.k_flap * rotors[i] * ca.cross(v_i, e3)
            force_b = force_b + f_i
            moment_b = moment_b + ca.cross(r_i, f_i) + ROTOR_DIRECTIONS[i] * veh.k_m * rotors[i] ** 2 * e3
        if veh.aero:
            drag = -ca.norm_2(v_air) * ca.vertcat(veh.c_d[0] * v_air[0], veh.c_d[1] * v_air[1], veh.c_d[2] * v_air[2])
            force_b = force_b + drag
            aero_b = aero_b + drag
        f_ext = fc + kd * (wq - v)
        v_dot = ca.vertcat(0, 0, -par.gravity) + (R @ force_b + f_ext) / par.mass
        x0, x1, x2, x3 = q[0], q[1], q[2], q[3]
        G = ca.vertcat(ca.horzcat(x3, x2, -x1, -x0), ca.horzcat(-x2, x3, x0, -x1), ca.horzcat(x1, -x0, x3, -x2))
        q_dot = 0.5 * G.T @ w
        w_dot = inv_inertia @ (moment_b - ca.cross(w, inertia @ w))
        rotor_dot = (cmd - rotors) / veh.tau_m
        return ca.vertcat(v, v_dot, q_dot, w_dot, rotor_dot), R @ aero_b + f_ext

    def _allocation(self) -> np.ndarray:
        """rotorpy's ``TM_to_f``: (thrust, moment) -> rotor thrusts, shape (4, 4)."""
        return allocation_matrix(self.vehicle)

    def _ctatt_moment(self, x: ca.SX, R_d: ca.SX) -> ca.SX:
        """rotorpy's ``cmd_ctatt`` attitude law: body moment (3,1) N·m at rotorpy state ``x`` (17,1)."""
        veh = self.vehicle
        inertia = ca.DM(np.diag(self.params.inertia))
        R = _quat_to_rot(x[6:10])
        w = x[10:13]
        S = 0.5 * (R_d.T @ R - R.T @ R_d)
        att_err = ca.vertcat(-S[1, 2], S[0, 2], -S[0, 1])
        return inertia @ (-veh.kp_att * att_err - veh.kd_att * w) + ca.cross(w, inertia @ w)

    def _pid_moment(self, x: ca.SX, integral: ca.SX, att_d: ca.SX, att_d_rate: ca.SX) -> tuple[ca.SX, ca.SX]:
        """quadmpc's attitude PID on rotorpy's state ``x`` (17,1): body moment (3,1) N·m and the next ``∫e``.

        The PID gives the generalised torque ``τ`` conjugate to the ZYX Euler
        angles; the body moment is ``M = W(Θ)^{-T} τ`` with ``ω = W(Θ) Θ̇``,
        ``W = [[1, 0, −sθ], [0, cφ, sφcθ], [0, −sφ, cφcθ]]`` (det ``cθ``, kept
        at least 1e-6 in magnitude so that a vehicle tipping through
        ``θ = ±π/2`` gets a large but finite command; the simulator stops the
        run at ``|θ|`` = 1.45 rad).
        """
        R = _quat_to_rot(x[6:10])
        euler, rates = _euler_view(R, x[10:13])
        torque, integral_next = pid_torque_casadi(self.gains, att_d, att_d_rate, euler, rates, integral,
                                                  self.inner_dt)
        phi, theta = euler[0], euler[1]
        cf, sf, st = ca.cos(phi), ca.sin(phi), ca.sin(theta)
        ct = ca.cos(theta)
        ct = ca.if_else(ca.fabs(ct) < 1e-6, ca.if_else(ct < 0, -1e-6, 1e-6), ct)
        # M = W^{-T} τ solved by hand: M1 = τ1, cφ M2 − sφ M3 = τ2, sφ M2 + cφ M3 = (τ3 + sθ τ1)/cθ.
        b = (torque[2] + st * torque[0]) / ct
        moment = ca.vertcat(torque[0], cf * torque[1] + sf * b, -sf * torque[1] + cf * b)
        return moment, integral_next

    def _motor_speeds(self, thrust: ca.SX, moment: ca.SX) -> tuple[ca.SX, ca.SX]:
        """rotorpy's allocation: ``[f, M]`` -> rotor speed commands clipped to the limits, and 1 if any was clipped."""
        veh = self.vehicle
        forces = ca.DM(self._allocation()) @ ca.vertcat(thrust, moment)
        speeds = forces / veh.k_eta
        speeds = ca.sign(speeds) * ca.sqrt(ca.fabs(speeds))
        lo, hi = veh.rotor_speed_min, veh.rotor_speed_max
        clipped = ca.fmin(ca.fmax(speeds, lo), hi)
        saturated = ca.SX(0)
        for i in range(4):
            saturated = ca.fmax(saturated, ca.if_else(ca.logic_or(speeds[i] < lo, speeds[i] > hi), 1.0, 0.0))
        return clipped, saturated

    def mixer_function(self) -> ca.Function:
        """The plant's mapping of collective thrust and body moment to rotor speed commands (for tests).

        ``mixer(thrust, moment) -> (speeds, saturated)``: ``thrust`` N,
        ``moment`` (3,1) N·m body frame; ``speeds`` (4,1) rad/s clipped to
        ``[ω_min, ω_max]`` (rotorpy's ``TM_to_f``, ``k_eta``), ``saturated``
        1 if a command was clipped, else 0.
        """
        f, m = ca.SX.sym("thrust"), ca.SX.sym("moment", 3)
        speeds, sat = self._motor_speeds(f, m)
        return ca.Function("rotorpy_mixer", [f, m], [speeds, sat], ["thrust", "moment"], ["speeds", "saturated"])

    def advance_function(self) -> ca.Function:
        """The CasADi function compiled by :meth:`compile`.

        ``advance(s, u, yaw_d, wind, f_const, wind_q, drag) -> (s_next, x12,
        thrust, torque, euler_d, f_ext, max_abs_pitch, saturated_steps)``:
        ``s`` (:attr:`inner_size`,1) the inner state (rotorpy's state (17,),
        with ``inner="quadmpc"`` followed by the PID's ``[∫e, Θ_d,prev]``),
        ``u`` (3,1) world force command N,
        ``yaw_d`` rad, ``wind`` (3,n) rotorpy wind per inner step m/s,
        ``f_const`` (3,n) N, ``wind_q`` (3,n) m/s and ``drag`` (1,n) N·s/m
        quadmpc's gust inputs (:class:`~quadmpc.quadrotor.plants.DisturbanceInputs`);
        outputs: state after the period, its ``[p, v, Θ, Θ̇]`` view, mean rotor
        thrust ``Σ k_eta ω²`` (N), mean commanded body moment of the attitude
        loop (3,1) N·m, desired attitude (ZYX, rad; quadmpc's ``Θ_d`` with
        ``inner="quadmpc"``), mean aerodynamic + external world force
        (3,1) N, largest ``|θ|`` (rad) and the number of inner steps with a
        clipped rotor command.
        """
        veh, par = self.vehicle, self.params
        n, h = self.n_inner, self.inner_dt
        sub = self.substeps
        hs = h / sub
        quadmpc_inner = self.inner == "quadmpc"
        extra = PID_STATE_SIZE // 2 if quadmpc_inner else 0  # the PID's integral rides along in the loop

        # rotorpy state, [∫e], max |θ|, saturated steps
        s = ca.SX.sym("s", ROTORPY_STATE_SIZE + extra + 2)
        u = ca.SX.sym("u", 3)
        yaw = ca.SX.sym("yaw")
        att_d = ca.SX.sym("att_d", 3)  # quadmpc's Θ_d (held) ...
        att_d_rate = ca.SX.sym("att_d_rate", 3)  # ... and its rate (the PID's "error" derivative)
        wind = ca.SX.sym("wind", 3)
        fc = ca.SX.sym("f_const", 3)
        wq = ca.SX.sym("wind_q", 3)
        kd = ca.SX.sym("drag")
        x = s[0:ROTORPY_STATE_SIZE]
        pmax, nsat = s[ROTORPY_STATE_SIZE + extra], s[ROTORPY_STATE_SIZE + extra + 1]

        # 1. The attitude loop at the start of the step: body moment and motor-speed commands.
        R = _quat_to_rot(x[6:10])
        thrust_cmd = ca.norm_2(u) if self.thrust == "norm" else ca.dot(u, R[:, 2])
        if quadmpc_inner:
            moment, integral_next = self._pid_moment(x, s[ROTORPY_STATE_SIZE:ROTORPY_STATE_SIZE + 3], att_d,
                                                     att_d_rate)
        else:
            moment = self._ctatt_moment(x, _desired_rotation(u, yaw))
        clipped, saturated = self._motor_speeds(thrust_cmd, moment)
        lo, hi = veh.rotor_speed_min, veh.rotor_speed_max

        # 2. RK4 of the ODE with the commands and the wind held.
        def rhs(xx: ca.SX) -> tuple[ca.SX, ca.SX]:
            return self._rhs(xx, clipped, wind, fc, kd, wq)

        xs = x
        f_sum = ca.SX.zeros(3)
        for _ in range(sub):
            k1, a1 = rhs(xs)
            k2, a2 = rhs(xs + hs / 2 * k1)
            k3, a3 = rhs(xs + hs / 2 * k2)
            k4, a4 = rhs(xs + hs * k3)
            xs = xs + hs / 6 * (k1 + 2 * k2 + 2 * k3 + k4)
            f_sum = f_sum + (a1 + 2 * a2 + 2 * a3 + a4) / 6
        # 3. Multirotor.step: renormalise the quaternion, clip the rotor speeds.
        q_next = xs[6:10] / ca.norm_2(xs[6:10])
        rotors_next = ca.fmin(ca.fmax(xs[13:17], lo), hi)
        x_next = ca.vertcat(xs[0:6], q_next, xs[10:13], rotors_next)
        if quadmpc_inner:
            x_next = ca.vertcat(x_next, integral_next)
        pitch = ca.fabs(ca.asin(ca.fmin(ca.fmax(2 * (q_next[3] * q_next[1] - q_next[2] * q_next[0]), -1.0), 1.0)))
        pmax_next = ca.if_else(pitch > pmax, pitch, pmax)
        rotor_thrust = veh.k_eta * ca.sumsqr(x[13:17])
        step = ca.Function(
            "rotorpy_inner_step",
            [s, u, yaw, att_d, att_d_rate, wind, fc, wq, kd],
            [ca.vertcat(x_next, pmax_next, nsat + saturated), rotor_thrust, moment, f_sum / sub],
        )
        loop = step.mapaccum("rotorpy_inner_loop", n)

        S0 = ca.MX.sym("s", self.inner_size)
        U = ca.MX.sym("u", 3)
        YAW = ca.MX.sym("yaw_d")
        W = ca.MX.sym("wind", 3, n)
        FC = ca.MX.sym("f_const", 3, n)
        WQ = ca.MX.sym("wind_q", 3, n)
        KD = ca.MX.sym("drag", 1, n)
        q0 = S0[6:10] / ca.norm_2(S0[6:10])
        pitch0 = ca.fabs(ca.asin(ca.fmin(ca.fmax(2 * (q0[3] * q0[1] - q0[2] * q0[0]), -1.0), 1.0)))
        if quadmpc_inner:
            # quadmpc's decoupling once per period (u and ψ_d are held), as in the rigid plant; the
            # rate of Θ_d is its jump since the previous period, spread over the first inner step.
            _, phi_d, theta_d = decouple_casadi(U, YAW, par)
            ATT = ca.vertcat(phi_d, theta_d, YAW)
            prev = S0[ROTORPY_STATE_SIZE + 3:ROTORPY_STATE_SIZE + 6]
            jump = wrap_angle_casadi(ATT - prev) / h
            RATE = ca.horzcat(jump, ca.MX.zeros(3, n - 1)) if n > 1 else jump
            s_start = ca.vertcat(S0[0:ROTORPY_STATE_SIZE + 3], pitch0, 0)
        else:
            ATT, RATE = ca.MX.zeros(3), ca.MX.zeros(3, n)
            s_start = ca.vertcat(S0, pitch0, 0)
        s_all, thrust_all, moment_all, f_all = loop(
            s_start, ca.repmat(U, 1, n), ca.repmat(YAW, 1, n), ca.repmat(ATT, 1, n), RATE, W, FC, WQ, KD
        )
        s_end = s_all[:, n - 1]
        x_end = s_end[0:ROTORPY_STATE_SIZE]
        inner_end = ca.vertcat(s_end[0:ROTORPY_STATE_SIZE + 3], ATT) if quadmpc_inner else x_end
        pmax_end, nsat_end = s_end[ROTORPY_STATE_SIZE + extra], s_end[ROTORPY_STATE_SIZE + extra + 1]
        # The simulator's 12-state view and the desired attitude (SX helpers applied to MX).
        xs_sym = ca.SX.sym("x", ROTORPY_STATE_SIZE)
        euler, rates = _euler_view(_quat_to_rot(xs_sym[6:10]), xs_sym[10:13])
        view = ca.Function("rotorpy_view", [xs_sym], [ca.vertcat(xs_sym[0:6], euler, rates)])
        u_sym, yaw_sym = ca.SX.sym("u", 3), ca.SX.sym("yaw")
        rd = _desired_rotation(u_sym, yaw_sym)
        euler_d, _ = _euler_view(rd, ca.SX.zeros(3))
        desired = ca.Function("rotorpy_desired", [u_sym, yaw_sym], [euler_d])
        return ca.Function(
            self.advance_function_name,
            [S0, U, YAW, W, FC, WQ, KD],
            [inner_end, view(x_end), ca.sum2(thrust_all) / n, ca.sum2(moment_all) / n,
             ATT if quadmpc_inner else desired(U, YAW), ca.sum2(f_all) / n, pmax_end, nsat_end],
            ["s", "u", "yaw_d", "wind", "f_const", "wind_q", "drag"],
            ["s_next", "x", "thrust", "torque", "euler_d", "f_ext", "max_abs_pitch", "saturated_steps"],
        )


# ---------------------------------------------------------------------- stepper
class RotorpyStepper:
    """A compiled :class:`RotorpyPlant`: one native call per controller period.

    Same surface as :class:`quadmpc.quadrotor.plants.PlantStepper` (what
    :func:`quadmpc.quadrotor.sim.simulate` uses), plus the wind it plays and the run
    statistics :meth:`run_info`. One stepper per concurrent simulation:
    :meth:`initial_inner_state` starts a run (resets the wind and the counters).
    """

    def __init__(self, plant: RotorpyPlant, library: native.NativeLibrary) -> None:
        self.plant = plant
        self.library = library
        self._fn = library.function(plant.advance_function_name)
        ins = self._fn.inputs
        self._s_in, self._u_in, self._yaw_in = ins[0], ins[1], ins[2]
        self._wind_in, self._fc_in, self._wq_in, self._kd_in = ins[3], ins[4], ins[5], ins[6]
        self._dist_dirty = False
        self._wind_record: Optional[np.ndarray] = None
        self._reset_counters()

    # ------------------------------------------------------------ properties
    name = RotorpyPlant.name

    @property
    def outer_dt(self) -> float:
        """Controller period, s."""
        return self.plant.outer_dt

    @property
    def inner_dt(self) -> float:
        """Inner (attitude controller and integration) step, s."""
        return self.plant.inner_dt

    @property
    def n_inner(self) -> int:
        """Inner steps per controller period."""
        return self.plant.n_inner

    @property
    def state_size(self) -> int:
        """12: the simulator sees ``[p, v, Θ, Θ̇]``."""
        return 12

    def initial_state(self, x0: Any) -> np.ndarray:
        """See :meth:`RotorpyPlant.initial_state`."""
        return self.plant.initial_state(x0)

    def initial_inner_state(self, x: Any) -> np.ndarray:
        """rotorpy's state for a run starting at ``x`` (12,); also restarts the wind and the counters."""
        self._reset_counters()
        self._next_wind(0)  # draw the wind up front, outside the timed loop
        return self.plant.initial_inner_state(x)

    def disturbance_inputs(self, disturbance: Optional[Disturbance], t_start: float) -> Optional[DisturbanceInputs]:
        """quadmpc's gust inputs of the period starting at ``t_start`` (s), as for the other plants."""
        return disturbance_inputs(disturbance, t_start, self.n_inner, self.inner_dt, self.plant.params.mass)

    # ----------------------------------------------------------------- wind
    _CHUNK_S = 60.0

    def _reset_counters(self) -> None:
        self._steps = 0
        self._saturated = 0
        self._wind_sum = np.zeros(3)
        self._wind_sq = np.zeros(3)
        self._wind_all: Optional[np.ndarray] = None
        self._wind_pos = 0

    def play_wind(self, record: Optional[Any]) -> None:
        """Fly a given wind record instead of the plant's :class:`WindSpec` (None: back to the spec).

        Parameters
        ----------
        record : array_like, shape (n, 3), or None
            World wind at each inner step from t = 0, m/s, finite; every run
            (each :meth:`initial_inner_state`) starts it again. A run longer
            than ``n`` steps raises ValueError.
        """
        if record is None:
            self._wind_record = None
            return
        arr = np.array(record, dtype=float)
        if arr.ndim != 2 or arr.shape[1] != 3 or arr.shape[0] < 1 or not np.all(np.isfinite(arr)):
            raise ValueError(f"record must be a finite array of shape (n, 3) (m/s), got shape {arr.shape}")
        self._wind_record = arr

    def _next_wind(self, n: int) -> np.ndarray:
        """The next ``n`` wind samples (m/s, (n, 3)); the whole run's sequence is drawn once, grown as needed."""
        if self._wind_record is not None:
            need = self._wind_pos + n
            if need > self._wind_record.shape[0]:
                raise ValueError(f"the wind record has {self._wind_record.shape[0]} steps, the run needs more")
            out = self._wind_record[self._wind_pos:need]
            self._wind_pos = need
            return out
        spec = self.plant.wind
        if spec.kind != "dryden":
            return np.tile(np.asarray(spec.mean if spec.kind == "constant" else (0.0, 0.0, 0.0)), (n, 1))
        need = self._wind_pos + n
        if self._wind_all is None or self._wind_all.shape[0] < max(need, 1):
            # Regenerate a longer sequence from the same seed (the noise stream is
            # the same, so the samples already flown do not change).
            length = max(need, int(math.ceil(self._CHUNK_S / self.inner_dt)),
                         0 if self._wind_all is None else 2 * self._wind_all.shape[0])
            self._wind_all = spec.sequence(length, self.inner_dt)
        out = self._wind_all[self._wind_pos:need]
        self._wind_pos = need
        return out

    # ----------------------------------------------------------------- step
    def advance_into(
        self,
        x: np.ndarray,
        inner: np.ndarray,
        u: np.ndarray,
        yaw_d: float,
        dist: Optional[DisturbanceInputs],
        row: np.ndarray,
    ) -> float:
        """Advance one controller period (see :meth:`quadmpc.quadrotor.plants.PlantStepper.advance_into`).

        ``inner`` (rotorpy's state, (17,)) and ``x`` (its 12-state view) are
        updated in place; ``row`` (10,) gets ``[thrust, torque(3), euler_d(3),
        f_ext(3)]``. Returns the largest ``|θ|`` of the period, rad.
        """
        u = np.asarray(u, dtype=float)
        if u.shape != (3,) or not np.all(np.isfinite(u)):
            # Never hand a non-finite command to the motors (the simulator checks
            # the controller's output before; this guards direct callers).
            raise ValueError(f"u must be 3 finite numbers (N), got {u!r}")
        self._s_in[:] = inner
        self._u_in[:] = u
        self._yaw_in[0] = yaw_d
        wind = self._next_wind(self.n_inner)
        self._wind_in[...] = wind.T.reshape(self._wind_in.shape)
        self._wind_sum += wind.sum(axis=0)
        self._wind_sq += (wind * wind).sum(axis=0)
        if dist is not None:
            if dist.n_steps != self.n_inner:
                raise ValueError(f"dist has {dist.n_steps} inner steps, the plant takes {self.n_inner} per period")
            # (3, n) kernel inputs are column-major; with n = 1 they are 1-D buffers.
            self._fc_in[...] = dist.f_const.T.reshape(self._fc_in.shape)
            self._wq_in[...] = dist.wind.T.reshape(self._wq_in.shape)
            self._kd_in[...] = dist.drag.reshape(self._kd_in.shape)
            self._dist_dirty = True
        elif self._dist_dirty:
            self._fc_in[...] = 0.0
            self._wq_in[...] = 0.0
            self._kd_in[...] = 0.0
            self._dist_dirty = False
        self._fn.call()
        out = self._fn.outputs
        inner[:] = out[0]
        x[:] = out[1]
        row[0] = out[2][0]
        row[1:4] = out[3]
        row[4:7] = out[4]
        row[7:10] = out[5]
        self._steps += self.n_inner
        self._saturated += int(round(float(out[7][0])))
        return float(out[6][0])

    def rotorpy_state(self, inner: np.ndarray) -> dict[str, np.ndarray]:
        """rotorpy's state dict (``x, v, q, w, wind, rotor_speeds``) of an inner state (17,)."""
        s = np.asarray(inner, dtype=float)
        return {"x": s[0:3].copy(), "v": s[3:6].copy(), "q": s[6:10].copy(), "w": s[10:13].copy(),
                "wind": np.zeros(3), "rotor_speeds": s[13:17].copy()}

    def run_info(self) -> dict[str, Any]:
        """Statistics of the run so far (for ``SimResult.info["plant_run"]``).

        Returns
        -------
        dict
            ``inner_steps``; ``rotor_saturation_share`` (fraction of inner steps
            in which at least one rotor command was clipped to its speed
            limits); ``wind_mean`` and ``wind_std`` (m/s, per world axis, of the
            wind flown, the gust "measured at the vehicle").
        """
        n = self._steps
        mean = self._wind_sum / n if n else np.full(3, math.nan)
        var = self._wind_sq / n - mean * mean if n else np.full(3, math.nan)
        return {
            "inner_steps": int(n),
            "rotor_saturation_share": float(self._saturated / n) if n else math.nan,
            "wind_mean": mean.tolist(),
            "wind_std": np.sqrt(np.maximum(var, 0.0)).tolist(),
        }
