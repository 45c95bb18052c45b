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
command: collective thrust ``‖u‖`` and the attitude whose body z
axis is ``u/‖u‖`` with the reference yaw (``b3 = u/‖u‖``,
``b2 = b3 × c1/‖b3 × c1‖`` with ``c1 = (cos ψ, sin ψ, 0)``, ``b1 = b2 × b3``,
rotorpy's ``SE3Control`` construction). With ``thrust="projected"`` the
thrust is ``u · b3`` at every inner step instead, as rotorpy's own
``SE3Control`` computes it (used to fly that controller at the inner rate).

quadmpc's inner loop instead (``inner="quadmpc"``: quadmpc's
inner loop feeding rotorpy's motor commands). Step 1 is replaced by the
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

import dataclasses
from dataclasses import dataclass, field
from types import MappingProxyType
from typing import Any, ClassVar, Mapping, Optional

import casadi as ca
import numpy as np

from quadmpc.engine.validation import FieldError, InstanceOf, Int, OneOf, OrNone, Spec
from quadmpc.quadrotor.inner import PidGains, decouple_casadi, wrap_angle_casadi
from quadmpc.quadrotor.params import VehicleParams
from quadmpc.quadrotor.names import ROTORPY_INNER_LOOPS
from quadmpc.quadrotor.plants.base import INNER_DT, OUTER_DT, Plant, gust_inputs, gust_symbols, initial_state_12
from quadmpc.quadrotor.plants.stepper import KernelLayout
from quadmpc.quadrotor.timing import PLANT_INNER_DT
from quadmpc.quadrotor.rotorpy.dynamics import ctatt_moment, motor_speeds, multirotor_rhs, pid_moment
from quadmpc.quadrotor.rotorpy.rotations import (
    body_rates, desired_rotation, euler_to_quat, euler_view, quat_pitch, quat_to_rot,
)
from quadmpc.quadrotor.rotorpy.vehicle import RotorpyVehicle, hover_rotor_speed
from quadmpc.quadrotor.vehicle import Vehicle
from quadmpc.quadrotor.rotorpy.wind import WindSpec, WindStream

__all__ = ["INNER_LOOPS", "ROTORPY_PID_BANDWIDTH", "THRUST_MODES", "RotorpyPlant", "rotorpy_pid_gains"]

#: Valid :attr:`RotorpyPlant.thrust` values.
THRUST_MODES: tuple[str, ...] = ("norm", "projected")
#: Valid :attr:`RotorpyPlant.inner` values: rotorpy's ``cmd_ctatt`` attitude
#: controller, or quadmpc's own inner loop (decoupling + attitude PID) feeding
#: rotorpy's motor-speed commands.
INNER_LOOPS: tuple[str, ...] = ROTORPY_INNER_LOOPS
#: Size of quadmpc's inner-loop state ``[∫e, Θ_d,prev]`` appended to rotorpy's state.
PID_STATE_SIZE = 6
#: Bandwidth (rad/s) of quadmpc's attitude PID behind rotorpy's motors. The rigid plant's 120 rad/s
#: assumes unlimited torque: behind rotorpy's 0–707 rad/s rotors it clipped them 87–94 % of the time
#: and `improved` with the offset-free preset diverged in the 2 m/s wind; 60 rad/s held in every
#: scenario with < 0.4 % clipped (benchmarks/bench_rotorpy_inner.py, docs/rotorpy.md).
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


# ------------------------------------------------------------------------ plant
@dataclass(frozen=True)
class RotorpyPlant(Plant):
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
    airframe : quadmpc.quadrotor.vehicle.Vehicle or None
        The whole vehicle description the plant was built from
        (:func:`quadmpc.quadrotor.plant_factory.make_plant`); its ``params``
        must be ``params`` and its ``rotors``
        ``vehicle``. Recorded in results; default None.

    Raises
    ------
    ValueError
        If a field is outside its valid range; the message names the field.
    """

    params: VehicleParams = field(default_factory=VehicleParams)
    vehicle: RotorpyVehicle = field(default_factory=RotorpyVehicle)
    wind: WindSpec = field(default_factory=WindSpec)
    inner_dt: float = PLANT_INNER_DT["rotorpy"]
    outer_dt: float = 0.1
    substeps: int = 2
    thrust: str = "norm"
    inner: str = "rotorpy"
    gains: Optional[PidGains] = None
    airframe: Optional[Vehicle] = None

    #: Plant name used in results.
    name = "rotorpy"
    #: Size of the state the simulator sees, ``[p, v, Θ, Θ̇]``.
    state_size = 12

    @property
    def inner_size(self) -> int:
        """Size of the inner state: rotorpy's full state (17), plus ``[∫e, Θ_d,prev]`` (6) with ``inner="quadmpc"``."""
        return ROTORPY_STATE_SIZE + (PID_STATE_SIZE if self.inner == "quadmpc" else 0)

    #: Valid values of each field (see :mod:`quadmpc.engine.validation`); ``gains`` None is filled in after.
    FIELD_SPECS: ClassVar[Mapping[str, Spec]] = MappingProxyType({
        "params": InstanceOf(VehicleParams),
        "vehicle": InstanceOf(RotorpyVehicle),
        "wind": InstanceOf(WindSpec),
        "outer_dt": OUTER_DT,
        "inner_dt": INNER_DT,
        "substeps": Int(lo=1, hi=100),
        "thrust": OneOf(THRUST_MODES, bare=True),
        "inner": OneOf(INNER_LOOPS, bare=True),
        "gains": OrNone(InstanceOf(PidGains)),
        "airframe": OrNone(InstanceOf(Vehicle)),
    })
    #: rotorpy's mixer clips rotor speeds, which would turn a NaN command into a finite one: reject it.
    requires_finite_command = True

    def __post_init__(self) -> None:
        super().__post_init__()
        if self.airframe is not None and self.airframe.rotors != self.vehicle:
            raise FieldError("RotorpyPlant.airframe", f"RotorpyPlant.airframe ({self.airframe.name}) and vehicle "
                                                      "must describe the same rotors: vehicle must be airframe.rotors")
        if self.gains is None:
            object.__setattr__(self, "gains", rotorpy_pid_gains(self.params))

    def with_vehicle(self, vehicle: Vehicle) -> "RotorpyPlant":
        """The same plant flying ``vehicle`` (its params, rotors and airframe; default PID gains re-placed)."""
        default_gains = self.gains == rotorpy_pid_gains(self.params)
        return dataclasses.replace(self, params=vehicle.params, vehicle=vehicle.require_rotors(), airframe=vehicle,
                                   gains=None if default_gains else self.gains)

    # --------------------------------------------------------------- states
    def initial_state(self, x0: Any) -> np.ndarray:
        """The 12-state ``[p, v, Θ, Θ̇]`` from ``x0`` of shape (6,) (level, at rest in rotation) or (12,)."""
        return initial_state_12(x0)

    def initial_rotorpy_state(self, x: Any) -> np.ndarray:
        """rotorpy's state (17,) for a 12-state: quaternion of Θ, body rates ``W(Θ) Θ̇``, rotors at hover speed."""
        x = np.asarray(x, dtype=float).reshape(12)
        w_body = body_rates(x[6:9], x[9:12])
        hover = hover_rotor_speed(self.params, self.vehicle)
        hover = min(max(hover, self.vehicle.rotor_speed_min), self.vehicle.rotor_speed_max)
        return np.concatenate([x[0:6], euler_to_quat(x[6:9]), w_body, np.full(4, hover)])

    @staticmethod
    def rotorpy_state(inner: Any) -> dict[str, np.ndarray]:
        """rotorpy's state dict (``x, v, q, w, wind, rotor_speeds``) of an inner state (17,) (or longer)."""
        s = np.asarray(inner, dtype=float)
        return {"x": s[0:3].copy(), "v": s[3:6].copy(), "q": s[6:10].copy(), "w": s[10:13].copy(),
                "wind": np.zeros(3), "rotor_speeds": s[13:17].copy()}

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
        return self._description(
            {"substeps": self.substeps, "thrust": self.thrust, "inner": self.inner,
             **({"gains": self.gains.to_dict()} if self.inner == "quadmpc" else {})},
            {"vehicle": self.vehicle.to_dict(), "wind": self.wind.to_dict(),
             "hover_rotor_speed": hover_rotor_speed(self.params, self.vehicle)},
        )

    # --------------------------------------------------------------- kernel
    @property
    def kernel_tag(self) -> str:
        """``rotorpy``, or ``rotorpy_qinner`` with quadmpc's inner loop (the two kernels differ)."""
        return f"rotorpy{'_qinner' if self.inner == 'quadmpc' else ''}"

    def kernel_layout(self) -> KernelLayout:
        """``advance(s, u, yaw_d, wind, f_const, wind_q, drag) -> (s_next, x, thrust, torque, euler_d, f_ext,
        max_abs_pitch, saturated_steps)`` (:meth:`advance_function`): no state input (the kernel integrates the
        inner state, rotorpy's, and outputs its 12-state view)."""
        return KernelLayout(inner=0, u=1, yaw_d=2, wind=3, f_const=4, gust_wind=5, drag=6, out_inner=0, out_x=1,
                            out_thrust=2, out_torque=3, out_euler_d=4, out_f_ext=5, out_max_abs_pitch=6,
                            out_saturated=7)

    def wind_source(self) -> WindStream:
        """The wind flown by a stepper: :attr:`wind` at the inner step (or a record played on it)."""
        return WindStream(self.wind, self.inner_dt)

    def mixer_function(self) -> ca.Function:
        """The plant's mapping of collective thrust and body moment to rotor speed commands (for tests).

        ``mixer(thrust, moment) -> (speeds, saturated)``: ``thrust`` N,
        ``moment`` (3,1) N·m body frame; ``speeds`` (4,1) rad/s clipped to
        ``[ω_min, ω_max]`` (rotorpy's ``TM_to_f``, ``k_eta``), ``saturated``
        1 if a command was clipped, else 0.
        """
        f, m = ca.SX.sym("thrust"), ca.SX.sym("moment", 3)
        speeds, sat = motor_speeds(self.vehicle, f, m)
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
        fc, wq, kd = gust_symbols()
        x = s[0:ROTORPY_STATE_SIZE]
        pmax, nsat = s[ROTORPY_STATE_SIZE + extra], s[ROTORPY_STATE_SIZE + extra + 1]

        # 1. The attitude loop at the start of the step: body moment and motor-speed commands.
        R = quat_to_rot(x[6:10])
        thrust_cmd = ca.norm_2(u) if self.thrust == "norm" else ca.dot(u, R[:, 2])
        if quadmpc_inner:
            moment, integral_next = pid_moment(self.gains, self.inner_dt, x,
                                               s[ROTORPY_STATE_SIZE:ROTORPY_STATE_SIZE + 3], att_d, att_d_rate)
        else:
            moment = ctatt_moment(veh, par, x, desired_rotation(u, yaw))
        clipped, saturated = motor_speeds(veh, thrust_cmd, moment)
        lo, hi = veh.rotor_speed_min, veh.rotor_speed_max

        # 2. RK4 of the ODE with the commands and the wind held.
        def rhs(xx: ca.SX) -> tuple[ca.SX, ca.SX]:
            return multirotor_rhs(veh, par, xx, clipped, wind, fc, kd, wq)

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
        pitch = quat_pitch(q_next)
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
        FC, WQ, KD = gust_inputs(n)
        q0 = S0[6:10] / ca.norm_2(S0[6:10])
        pitch0 = quat_pitch(q0)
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
        euler, rates = euler_view(quat_to_rot(xs_sym[6:10]), xs_sym[10:13])
        view = ca.Function("rotorpy_view", [xs_sym], [ca.vertcat(xs_sym[0:6], euler, rates)])
        u_sym, yaw_sym = ca.SX.sym("u", 3), ca.SX.sym("yaw")
        rd = desired_rotation(u_sym, yaw_sym)
        euler_d, _ = euler_view(rd, ca.SX.zeros(3))
        desired = ca.Function("rotorpy_desired", [u_sym, yaw_sym], [euler_d])
        return ca.Function(
            self.advance_function_name,
            [S0, U, YAW, W, FC, WQ, KD],
            [inner_end, view(x_end), ca.sum2(thrust_all) / n, ca.sum2(moment_all) / n,
             ATT if quadmpc_inner else desired(U, YAW), ca.sum2(f_all) / n, pmax_end, nsat_end],
            ["s", "u", "yaw_d", "wind", "f_const", "wind_q", "drag"],
            ["s_next", "x", "thrust", "torque", "euler_d", "f_ext", "max_abs_pitch", "saturated_steps"],
        )
