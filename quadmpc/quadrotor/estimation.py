"""Offset-free NMPC: a Kalman filter on [p, v, d] whose estimate enters the prediction.

Why this estimator (beyond the paper). The one-step estimate of
``CgmresSettings.disturbance_gain`` reads the last period's velocity
prediction error as the disturbance, at a gain of 0.5 per update. Whatever
the prediction model lacks then comes back within a few updates as a bias,
including the *attitude/motor lag*: the applied force follows the command
some 50–90 ms late on a vehicle with a 23 rad/s attitude loop, the error of
the first period is read as a bias, the bias moves the next command, and the
loop oscillates (a ~1 s limit cycle on rotorpy). The filter here
separates the two time scales instead:

* the disturbance ``d`` (m/s², world frame) is a *random walk* whose
  estimate has a stated bandwidth ω_d (default 1.5 rad/s) well below the
  attitude loop's (23 rad/s on rotorpy, 120 rad/s on the own plant), so the
  lag, which averages out over a period, does not enter d̂;
* the state is estimated from position *and* velocity (p, v measured), so d̂
  is the slow, integrated residual, not one period's velocity error;
* known linear drag ``−D v`` (N·s/m per axis, world frame) is part of the
  filter's model and of the bias handed to the prediction (``d̂ − D v/m``,
  the drag at the measured velocity), so the random walk only has to carry
  what is unknown (wind, mass error);
* optionally a first-order response of the applied force to the command
  (time constant ``lag``) is in the filter's model, so that the lag is
  explained, not estimated as a disturbance.

Model, per axis j (identical for x, y, z except the drag ``c_j = D_j/m``),
continuous time, exactly discretised at the update period Δt
(matrix exponential, input held)::

    ṗ = v,   v̇ = a − c_j v + d (+ f − a with the lag),   ḋ = w,
    (ḟ = (a − f)/τ with the lag),   a = u/m − g e3 (commanded)

measurement ``y = [p, v]`` with noise ``σ_p``, ``σ_v``. The gain is the
steady-state Kalman gain of the discretised model with the random-walk
intensity ``q_d = ω_d⁴ σ_v²`` ((m/s²)²/s), which gives the v–d subsystem the
natural frequency ω_d; the filter is a fixed-gain linear observer (a few
multiply-adds per update) whose error dynamics ``(I − L C) A`` are checked
to be stable at construction.

The estimate reaches the controller through ``set_disturbance(d)`` (m/s²):
the C/GMRES prediction becomes ``v̇ = (u − D_model∘v)/m − g e3 + d`` over the
horizon, where ``D_model`` is the drag the prediction carries itself
(``ControllerConfig.model_drag``, default 0) and ``d = d̂ − (D − D_model)∘v/m``
at the measured v; ζ_aux and the Lyapunov check of ``improved`` use the same
model. The configuration that tracks within a few mm on rotorpy with it is the preset
``offset-free`` of :mod:`quadmpc.quadrotor.presets`.
"""

from __future__ import annotations

import dataclasses
import math
from typing import Any

import numpy as np

from quadmpc.quadrotor.controller import Controller, validate_reset, validate_state
from quadmpc.quadrotor.params import VehicleParams
from quadmpc.engine.validation import InstanceOf, OneOf, OrNone, Real, Vector, check_fields
from quadmpc.quadrotor.latency import LATENCY, InputBuffer, LinearAxisModel

__all__ = [
    "MAX_BANDWIDTH_PERIODS",
    "DisturbanceObserver",
    "EstimatorSettings",
    "FEEDBACKS",
    "OffsetFreeController",
    "estimator_for_plant",
    "rotor_drag_coefficients",
    "rotor_thrust_limit",
]

#: ω_d Δt must not exceed this: a random-walk estimate faster than a fifth of
#: the update rate (in rad per update) has no separation from the loop itself.
MAX_BANDWIDTH_PERIODS = 0.2

#: What :class:`OffsetFreeController` hands its controller (``EstimatorSettings.feedback``).
FEEDBACKS: tuple[str, ...] = ("measured", "filtered")

@dataclasses.dataclass(frozen=True)
class EstimatorSettings:
    """Settings of the [p, v, d] Kalman filter (see the module docstring).

    Parameters
    ----------
    bandwidth : float
        ω_d, natural frequency of the disturbance estimate, rad/s. Default
        1.5. Valid: finite, > 0, and at most 0.2/Δt (checked with the update
        period, :class:`DisturbanceObserver`); the closed-loop stable range
        measured on rotorpy-like dynamics is in docs/rotorpy.md.
    position_noise : float
        σ_p, standard deviation of the position measurement, m. Default 1e-3,
        in (0, 1].
    velocity_noise : float
        σ_v, standard deviation of the velocity measurement, m/s. Default
        1e-2, in (0, 10].
    drag : tuple of 3 float
        Known linear drag D (world x, y, z), N·s/m: the model's force is
        ``−D v``. Default (0, 0, 0); each in [0, 100].
    lag : float
        Time constant τ of the applied force's first-order response to the
        command, s; 0 (default) = the force applies at once. In [0, 1].
    max_thrust : float or None
        Largest collective thrust the vehicle can produce, N (rotorpy's
        issue-10 vehicle: 4 k_η ω_max² = 19.99 N). The filter's input is the
        commanded force scaled down to this norm, so that a command the
        rotors cannot deliver is not read as a disturbance (observer
        anti-windup). Default None (no limit); in (0, 1e4].
    max_disturbance : float
        The estimate is clipped to ``|d̂_j| ≤`` this, m/s² (a safety bound, so
        that a wild transient never reaches the prediction). Default 5, in
        (0, 100].
    feedback : {"measured", "filtered"}
        The state the controller is handed: ``measured`` (default) the
        measurement (predicted over the latency when one is compensated),
        ``filtered`` the filter's estimate [p̂; v̂], so that measurement noise
        is filtered, not passed into the NMPC (for a noisy sensor, with
        ``position_noise`` and ``velocity_noise`` its σ).
    """

    bandwidth: float = 1.5
    position_noise: float = 1e-3
    velocity_noise: float = 1e-2
    drag: tuple = (0.0, 0.0, 0.0)
    lag: float = 0.0
    max_thrust: float | None = None
    max_disturbance: float = 5.0
    feedback: str = "measured"

    def __post_init__(self) -> None:
        check_fields(
            self,
            bandwidth=Real(lo=0.0, lo_open=True, hi=1e4, unit="rad/s"),
            position_noise=Real(lo=0.0, lo_open=True, hi=1.0, unit="m"),
            velocity_noise=Real(lo=0.0, lo_open=True, hi=10.0, unit="m/s"),
            drag=Vector(Real(lo=0.0, hi=100.0, unit="N·s/m"), 3),
            lag=Real(lo=0.0, hi=1.0, unit="s"),
            max_thrust=OrNone(Real(lo=0.0, lo_open=True, hi=1e4, unit="N")),
            max_disturbance=Real(lo=0.0, lo_open=True, hi=100.0, unit="m/s²"),
            feedback=OneOf(FEEDBACKS),
        )

    def to_dict(self) -> dict:
        """JSON-serialisable fields."""
        out = dataclasses.asdict(self)
        out["drag"] = list(self.drag)
        return out


def _axis_continuous(c: float, lag: float) -> tuple[np.ndarray, np.ndarray]:
    """Continuous-time (A, B) of one axis; the state [p, v, (f,) d], the input a (commanded acceleration)."""
    if lag > 0.0:
        # states p, v, f, d; input a (commanded acceleration)
        Ac = np.array([[0.0, 1.0, 0.0, 0.0],
                       [0.0, -c, 1.0, 1.0],
                       [0.0, 0.0, -1.0 / lag, 0.0],
                       [0.0, 0.0, 0.0, 0.0]])
        Bc = np.array([0.0, 0.0, 1.0 / lag, 0.0])
    else:
        Ac = np.array([[0.0, 1.0, 0.0],
                       [0.0, -c, 1.0],
                       [0.0, 0.0, 0.0]])
        Bc = np.array([0.0, 1.0, 0.0])
    return Ac, Bc


def _axis_model(c: float, lag: float, dt: float) -> tuple[np.ndarray, np.ndarray, int]:
    """Exact ZOH discretisation (A, B) of one axis; returns (A, B, index of d)."""
    Ac, Bc = _axis_continuous(c, lag)
    n = Ac.shape[0]
    M = np.zeros((n + 1, n + 1))
    M[:n, :n] = Ac
    M[:n, n] = Bc
    import scipy.linalg  # the filter's design only: the settings (and a command's checks) load no scipy

    E = scipy.linalg.expm(M * dt)
    return E[:n, :n], E[:n, n], n - 1


class DisturbanceObserver:
    """The fixed-gain Kalman filter of :class:`EstimatorSettings` at update period Δt.

    Parameters
    ----------
    settings : EstimatorSettings
    params : VehicleParams
        Mass (kg) and gravity (m/s²) of the model.
    dt : float
        Update period Δt, s, > 0.

    Raises
    ------
    ValueError
        ``bandwidth`` above 0.2/Δt (named, with the range), or an observer
        whose error dynamics are not stable (spectral radius ≥ 1).

    Attributes
    ----------
    gains : (3, n, 2) array
        Steady-state Kalman gain per axis (n = 3, or 4 with the lag).
    spectral_radius : float
        Largest |eigenvalue| of the error dynamics (I − L C) A over the axes, < 1.
    """

    def __init__(self, settings: EstimatorSettings, params: VehicleParams, dt: float) -> None:
        InstanceOf(EstimatorSettings).check("settings", settings)
        InstanceOf(VehicleParams).check("params", params)
        dt = Real(lo=0.0, lo_open=True, hi=10.0, unit="s").check("DisturbanceObserver.dt", dt)
        limit = MAX_BANDWIDTH_PERIODS / dt
        if settings.bandwidth > limit:
            raise ValueError(
                f"EstimatorSettings.bandwidth must be in (0, {MAX_BANDWIDTH_PERIODS:g}/Δt] = (0, {limit:g}] rad/s "
                f"at the update period Δt = {dt:g} s, got {settings.bandwidth!r}"
            )
        self.settings = settings
        self.params = params
        self.dt = dt
        self._m = params.mass
        self._g = np.array([0.0, 0.0, params.gravity])
        self._c = np.asarray(settings.drag, dtype=float) / params.mass
        import scipy.linalg as scipy_linalg  # the filter's design only: the settings load no scipy

        r = np.diag([settings.position_noise ** 2, settings.velocity_noise ** 2])
        q_d = settings.bandwidth ** 4 * settings.velocity_noise ** 2
        A_all, B_all, L_all = [], [], []
        radius = 0.0
        for j in range(3):
            A, B, i_d = _axis_model(float(self._c[j]), settings.lag, dt)
            n = A.shape[0]
            C = np.zeros((2, n))
            C[0, 0] = C[1, 1] = 1.0
            Q = np.zeros((n, n))
            Q[i_d, i_d] = q_d * dt
            Q[1, 1] = 1e-6 * q_d * dt  # a trace of velocity noise keeps the Riccati equation well posed
            P = scipy_linalg.solve_discrete_are(A.T, C.T, Q, r)
            L = P @ C.T @ np.linalg.inv(C @ P @ C.T + r)
            radius = max(radius, float(np.max(np.abs(np.linalg.eigvals((np.eye(n) - L @ C) @ A)))))
            A_all.append(A)
            B_all.append(B)
            L_all.append(L)
        if not radius < 1.0:
            raise ValueError(f"the disturbance observer is not stable (spectral radius {radius:.6g} >= 1); "
                             "lower EstimatorSettings.bandwidth")
        self._A = np.array(A_all)
        self._B = np.array(B_all)
        self.gains = np.array(L_all)
        self.spectral_radius = radius
        self._n = self._A.shape[1]
        self._i_d = self._n - 1
        self._xi = np.zeros((3, self._n))
        self._ready = False
        continuous = [_axis_continuous(float(c_j), settings.lag) for c_j in self._c]
        self.forward = LinearAxisModel([a for a, _ in continuous], [b for _, b in continuous])

    def _accel(self, u: Any) -> np.ndarray:
        """The filter's input a = u/m − g e3 (3,) m/s² of a force (3,) N, scaled to the thrust limit."""
        u = np.asarray(u, dtype=float)
        limit = self.settings.max_thrust
        if limit is not None:
            norm = math.sqrt(float(u @ u)) if u.shape == (3,) else math.nan
            if norm > limit:
                u = u * (limit / norm)
        a = u / self._m - self._g
        return a if np.all(np.isfinite(a)) else np.zeros(3)

    def predicted(self, pieces: list) -> np.ndarray:
        """The filter state (3, n) predicted over input pieces ((duration s, force (3,) N), ...), d̂ held."""
        return self.forward.propagate(self._xi, pieces, self._accel)

    @property
    def estimate(self) -> np.ndarray:
        """d̂ (3,), m/s², world frame (a copy)."""
        return self._xi[:, self._i_d].copy()

    @property
    def state(self) -> np.ndarray:
        """Filter state (3, n): per axis [p, v, (f,) d] (a copy)."""
        return self._xi.copy()

    def reset(self, x0: Any) -> None:
        """Start from the measured ``x0 = [p; v]`` (6,) with d̂ = 0 (and the force at hover)."""
        x0 = validate_state(x0)
        self._xi[:] = 0.0
        self._xi[:, 0] = x0[0:3]
        self._xi[:, 1] = x0[3:6]
        self._ready = True

    def update(self, x: Any, u_prev: Any) -> np.ndarray:
        """One filter step: predict over Δt with the input applied since the last call, correct with ``x``.

        Parameters
        ----------
        x : (6,) array
            Measured [p; v], m and m/s. A non-finite measurement skips the
            correction (the prediction is kept).
        u_prev : (3,) array
            World force applied over the last period, N.

        Returns
        -------
        (3,) array
            d̂, m/s², clipped to ``±max_disturbance``.
        """
        if not self._ready:
            raise RuntimeError("call reset(x0) before update()")
        a = self._accel(u_prev)
        xi = np.einsum("jab,jb->ja", self._A, self._xi) + self._B * a[:, None]
        y = np.asarray(x, dtype=float)
        if y.shape == (6,) and np.all(np.isfinite(y)):
            innov = np.stack([y[0:3] - xi[:, 0], y[3:6] - xi[:, 1]], axis=1)  # (3, 2)
            xi = xi + np.einsum("jab,jb->ja", self.gains, innov)
        lim = self.settings.max_disturbance
        xi[:, self._i_d] = np.clip(xi[:, self._i_d], -lim, lim)
        if np.all(np.isfinite(xi)):
            self._xi = xi
        return self._xi[:, self._i_d].copy()

    def prediction_bias(self, x: Any, model_drag: Any = None) -> np.ndarray:
        """The bias the prediction model should carry, (3,) m/s²: d̂ − (D − D_model)∘v/m at the measured v.

        Parameters
        ----------
        x : (6,) array
            Measured [p; v], m and m/s.
        model_drag : (3,) array, optional
            Linear drag D_model (N·s/m) that the prediction model carries
            itself (:meth:`quadmpc.quadrotor.solvers.cgmres.CgmresController.set_drag`);
            only the rest of the filter's drag is held over the horizon as
            a bias. Default 0 (all of D in the bias).
        """
        v = np.asarray(x, dtype=float)[3:6]
        if not np.all(np.isfinite(v)):
            v = self._xi[:, 1]
        c = self._c if model_drag is None else self._c - np.asarray(model_drag, dtype=float) / self._m
        return self._xi[:, self._i_d] - c * v


class OffsetFreeController(Controller):
    """A controller whose prediction carries the disturbance estimate of a :class:`DisturbanceObserver`.

    Every update: the observer predicts over the last period with the input
    applied then and corrects with the measured state; the bias
    ``d̂ − (D − D_model)∘v/m`` (D_model = ``controller.drag``, the drag its
    prediction carries) goes to ``controller.set_disturbance`` (m/s²); then the
    controller's own update runs. Records, bounds and the update period are
    the controller's; :meth:`estimates` gives d̂ per update.

    With a latency L the measurement arriving at ``t`` is of ``t − L``: the
    observer runs at ``t − L`` (with the inputs that acted then, from a buffer
    of the forces sent), and its state, d̂ and the force lag included, is
    predicted to ``t`` with the forces sent since (:mod:`quadmpc.quadrotor.latency`).
    The controller is handed the measurement moved by that prediction
    (``feedback="measured"``) or the predicted estimate itself (``"filtered"``).

    Parameters
    ----------
    controller : Controller
        A controller with ``set_disturbance(d)`` (the C/GMRES family).
    settings : EstimatorSettings
    params : VehicleParams
        The model vehicle (mass, gravity).
    latency : float
        The measurement's latency L compensated, s, in [0, 10]; default 0.
    """

    def __init__(self, controller: Controller, settings: EstimatorSettings | None = None,
                 params: VehicleParams | None = None, latency: float = 0.0) -> None:
        super().__init__()
        if not isinstance(controller, Controller) or not callable(getattr(controller, "set_disturbance", None)):
            raise ValueError(f"controller must be a quadmpc Controller with set_disturbance(d), "
                             f"got {type(controller).__name__}")
        self.settings = settings if settings is not None else EstimatorSettings()
        self.observer = DisturbanceObserver(self.settings, params if params is not None else VehicleParams(),
                                            controller.dt)
        self.controller = controller
        self.name = controller.name
        self._configure(controller.dt, controller.u_min, controller.u_max, controller.hover_input[2])
        self._u_prev = self._hover.copy()
        self._history: list[np.ndarray] = []
        self.latency = LATENCY.check("latency", latency)
        self._sent = InputBuffer(self.latency + controller.dt, self._hover)

    def reset(self, t0: float, x0) -> None:
        """Reset the observer at ``x0`` (6,) (d̂ = 0), then the controller at ``(t0, x0)``."""
        t0, x0 = validate_reset(t0, x0)  # before the observer, which would name x0 for a swapped call
        self.observer.reset(x0)
        self.controller.set_disturbance(np.zeros(3))
        self.controller.reset(t0, x0)
        self._u_prev = self.controller.hover_input.copy()
        self._history = []
        self._sent.clear()

    def _handed(self, t: float, y: np.ndarray) -> np.ndarray:
        """The state (6,) handed to the controller at ``t`` from the measurement ``y`` of ``t − L``."""
        filtered = self.settings.feedback == "filtered"
        if not (y.shape == (6,) and np.all(np.isfinite(y))) or (self.latency == 0.0 and not filtered):
            return y  # a lost measurement reaches the controller's safe law as it is
        now = self.observer.predicted(self._sent.pieces(t - self.latency, t)) if self.latency else self.observer.state
        if filtered:
            return np.concatenate([now[:, 0], now[:, 1]])
        then = self.observer.state
        return y + np.concatenate([now[:, 0] - then[:, 0], now[:, 1] - then[:, 1]])

    def step(self, t: float, x) -> np.ndarray:
        """Observer update, then the controller's update with the new bias; returns the (3,) force, N."""
        y = np.asarray(x, dtype=float)
        if self._history:  # the first update of a run measures the state the observer was reset at
            late = self.latency > 0.0
            u_then = self._sent.mean(t - self.latency - self.dt, t - self.latency) if late else self._u_prev
            self.observer.update(y, u_then)
        x_hat = self._handed(t, y)
        bias = self.observer.prediction_bias(x_hat, getattr(self.controller, "drag", None))
        self.controller.set_disturbance(bias)
        u = self.controller.step(t, x_hat)
        self._u_prev = np.asarray(u, dtype=float).copy()
        self._sent.push(t, self._u_prev)
        self._history.append(self.observer.estimate)
        return u

    def records(self):
        """The controller's per-update records."""
        return self.controller.records()

    def estimates(self) -> np.ndarray:
        """d̂ after each update since the last reset, (K, 3) m/s²."""
        return np.array(self._history).reshape(-1, 3)

    def describe(self) -> dict:
        out = dict(self.controller.describe())
        out["estimator"] = self.settings.to_dict()
        out["estimator_spectral_radius"] = self.observer.spectral_radius
        if self.latency:
            out["latency_compensation"] = {"latency_s": self.latency}
        return out


def rotor_drag_coefficients(params: VehicleParams, vehicle: Any) -> tuple:
    """rotorpy's rotor H-force ``−ω_i diag(k_d, k_d, k_z) v`` summed over 4 rotors at hover speed.

    Parameters
    ----------
    params : VehicleParams
        Mass (kg) and gravity.
    vehicle : quadmpc.quadrotor.rotorpy.vehicle.RotorpyVehicle
        Read for ``k_eta`` (N/(rad/s)²), ``k_d``, ``k_z`` (N/(m/s)/(rad/s)).

    Returns
    -------
    tuple of 3 float
        Linear drag D = 4 ω_hover (k_d, k_d, k_z), N·s/m (body axes ≈ world
        axes near hover): (0.2495, 0.2495, 0.4864) for the issue-10 vehicle.
    """
    from quadmpc.quadrotor.vehicle import linear_rotor_drag

    return linear_rotor_drag(params.mass, params.gravity, vehicle)


def rotor_thrust_limit(vehicle: Any) -> float:
    """Largest collective thrust 4 k_η ω_max² of a rotorpy vehicle, N (19.99 for the issue-10 vehicle)."""
    return 4.0 * vehicle.k_eta * vehicle.rotor_speed_max ** 2


def estimator_for_plant(plant: Any, bandwidth: float = 1.5) -> EstimatorSettings:
    """Filter settings that know a simulation plant's inner-loop lag, drag and thrust limit.

    Parameters
    ----------
    plant : RigidBodyPlant, PointMassPlant or quadmpc.quadrotor.rotorpy.plant.RotorpyPlant
        Rigid body: lag = K_D/K_P of the roll PID (2ζ/ω of its dominant pair,
        0.0148 s for the default gains), no drag. Point mass: no lag, no drag.
        rotorpy (anything with a ``vehicle``): the force lag of the flown
        vehicle's attitude loop and motors
        (:func:`quadmpc.quadrotor.derive.force_lag` of
        :attr:`~quadmpc.quadrotor.plants.Plant.flown_vehicle`: 0.0557 s for
        the paper vehicle's kp 544, kd 46.64, τ_m 5 ms), the rotor
        drag of :func:`rotor_drag_coefficients` when its aerodynamics are on,
        and the thrust limit of :func:`rotor_thrust_limit`; with quadmpc's
        inner loop on it (``inner="quadmpc"``) the lag is that PID's K_D/K_P
        plus the motor time constant ``tau_m`` (0.0148 + 0.005 s for the
        defaults; docs/rotorpy.md, "quadmpc's inner loop on rotorpy").
    bandwidth : float
        ω_d, rad/s.
    """
    vehicle = getattr(plant, "vehicle", None)
    if vehicle is not None:
        drag = rotor_drag_coefficients(plant.params, vehicle) if getattr(vehicle, "aero", True) else (0.0, 0.0, 0.0)
        if getattr(plant, "inner", "rotorpy") == "quadmpc":
            lag = float(plant.gains.kd[0]) / float(plant.gains.kp[0]) + float(vehicle.tau_m)
        else:
            from quadmpc.quadrotor.derive import force_lag

            lag = force_lag(plant.flown_vehicle)
        return EstimatorSettings(bandwidth=bandwidth, lag=lag, drag=drag,
                                 max_thrust=rotor_thrust_limit(vehicle))
    gains = getattr(plant, "gains", None)
    if gains is not None:
        return EstimatorSettings(bandwidth=bandwidth, lag=float(gains.kd[0]) / float(gains.kp[0]))
    return EstimatorSettings(bandwidth=bandwidth)
