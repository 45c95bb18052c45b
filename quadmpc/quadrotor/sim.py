"""Closed-loop simulation: a controller, a reference and a plant, and the run's metrics.

:func:`simulate` runs the sampled-data loop at the controller period
``Δt = controller.dt``: at every instant ``t_k = t0 + k Δt`` it measures the
outer state ``x = [p; v]`` from the plant, asks the controller for the world
force ``u_k = controller.step(t_k, x)``, and advances the plant over
``[t_k, t_k + Δt)`` with ``u_k`` held, in one native call of the plant kernel
(inner loop and RK4 at the inner rate, :mod:`quadmpc.quadrotor.plants`).

Row k of the returned :class:`~quadmpc.quadrotor.results.SimResult` holds the state
measured at ``t_k``, the input ``u_k``, the reference at ``t_k`` and the means
of thrust, torque and external force over the period that starts at ``t_k``.
A run that completes has one row per controller update. A run stopped by its
measured state (``DIVERGED``, ``ATTITUDE_SINGULAR``) or by a controller
exception (``CONTROLLER_ERROR``) ends with one *terminal row*: the finite
state that triggered the stop, with the last applied input, thrust, torque
and desired attitude repeated and a zero external force (no input was
applied from it; if the stop happens at the very first instant, before any
input, there is no row at all). Non-finite values are never stored: on
``NON_FINITE_STATE`` the series ends at the last fully finite row.

The simulator never imports :mod:`quadmpc.quadrotor.solvers`; controllers never import
this module. They meet through :class:`quadmpc.quadrotor.controller.Controller`.
"""

from __future__ import annotations

import math
import time
from collections.abc import Mapping
from typing import Any, Callable, Optional, Union

import numpy as np

from quadmpc.engine.interrupt import interrupt_pending, interrupt_probe
from quadmpc.engine.progress import Heartbeat, chunks
from quadmpc.engine.validation import Real
from quadmpc.engine.violations import input_bound_violations, verdict
from quadmpc.quadrotor.disturbances import Disturbance
from quadmpc.quadrotor.measurement import Measurement, MeasurementSettings
from quadmpc.quadrotor.params import DEFAULT_X0, DIVERGENCE_LIMIT
from quadmpc.quadrotor.plants import DisturbanceInputs, Plant, PlantStepper
from quadmpc.quadrotor.references import Reference, ReferenceSample
from quadmpc.quadrotor.results import ExitStatus, SimResult, UpdateRecords

__all__ = [
    "ATTITUDE_LIMIT",
    "DIVERGENCE_LIMIT",
    "simulate",
]

#: ``|θ|`` (rad) beyond which the run stops with ``ATTITUDE_SINGULAR``: the
#: ZYX Euler model is singular at π/2 ≈ 1.5708 rad.
ATTITUDE_LIMIT = 1.45

#: Default largest violation of the force box (N) a run may show and still be ``ok``.
CONSTRAINT_TOLERANCE = 1e-3

# Relative tolerance when matching the plant's outer period to controller.dt
# and when rounding duration/dt to a whole number of periods.
_PERIOD_RTOL = 1e-9


# A control period, s.
_POSITIVE = Real(lo=0.0, lo_open=True, unit="s")


def _check_controller(controller: Any) -> float:
    """Validate the controller interface; return its period dt in s."""
    for attr in ("reset", "step", "records"):
        if not callable(getattr(controller, attr, None)):
            raise ValueError(
                f"controller must implement quadmpc.quadrotor.controller.Controller (missing {attr}()), "
                f"got {type(controller).__name__}"
            )
    try:
        dt = controller.dt
    except Exception as exc:  # a broken property is a broken controller
        raise ValueError(f"controller.dt could not be read: {exc}") from exc
    return _POSITIVE.check("controller.dt", dt)


def _bounds(controller: Any) -> tuple[Optional[np.ndarray], Optional[np.ndarray]]:
    """The controller's box (3,) arrays in N, or None where it declares none."""
    out = []
    for name in ("u_min", "u_max"):
        value = getattr(controller, name, None)
        if value is None:
            out.append(None)
            continue
        arr = np.asarray(value, dtype=float)
        if arr.shape != (3,):
            raise ValueError(f"controller.{name} must have shape (3,), got {arr.shape}")
        out.append(arr.copy())
    return out[0], out[1]


def _describe(controller: Any) -> dict:
    describe = getattr(controller, "describe", None)
    if not callable(describe):
        return {"controller": getattr(controller, "name", type(controller).__name__)}
    desc = describe()
    if not isinstance(desc, Mapping):
        raise ValueError(f"controller.describe() must return a dict, got {type(desc).__name__}")
    desc = dict(desc)
    vehicle = getattr(controller, "model_vehicle", None)
    if vehicle is not None:
        desc.setdefault("model_vehicle", vehicle.to_dict())
    return desc


def _box_violation(t: np.ndarray, u: np.ndarray, u_min, u_max, tolerance: float) -> str:
    """The message of the force box's worst violation past ``tolerance`` (N), or "" when none is.

    The violations are the engine's (:func:`~quadmpc.engine.violations.input_bound_violations`, as
    ``SimResult.violations``) over the finite commanded forces; only the time of the worst is found here."""
    if (u_min is None and u_max is None) or not len(u):
        return ""
    lo = np.full(3, -np.inf) if u_min is None else np.asarray(u_min, dtype=float)
    hi = np.full(3, np.inf) if u_max is None else np.asarray(u_max, dtype=float)
    finite = np.all(np.isfinite(u), axis=1)
    t, u = t[finite], u[finite]
    name, worst, bad = verdict(input_bound_violations(u, lo.tolist(), hi.tolist()), tolerance)
    if not bad:
        return ""
    j = int(name[6:-1])
    excess = lo[j] - u[:, j] if name.startswith("u_min") else u[:, j] - hi[j]
    return (f"force box {name} exceeded by {worst:.4g} N (tolerance {tolerance:g} N) at "
            f"t = {float(t[int(np.argmax(excess))]):.3f} s")


# Instants of the reference sampled per call before the loop: a long run samples in pieces and says how far
# it is (quadmpc.engine.progress), a run of up to this many updates in one call as before.
_SAMPLE_CHUNK = 50_000


def _sample_reference(reference: Reference, times: np.ndarray) -> ReferenceSample:
    """``reference.evaluate(times)`` (times (n,), s), in pieces of :data:`_SAMPLE_CHUNK` with a heartbeat."""
    n = times.shape[0]
    if n <= _SAMPLE_CHUNK:
        return reference.evaluate(times)
    beat = Heartbeat(f"sampling the reference at {n:,} instants")
    parts = []
    for lo, hi in chunks(n, _SAMPLE_CHUNK):
        parts.append(reference.evaluate(times[lo:hi]))
        beat(hi, n)
    return ReferenceSample(t=times, **{name: np.concatenate([getattr(s, name) for s in parts])
                                       for name in ("p", "v", "a", "yaw")})


def _heartbeat(beat: Heartbeat) -> Callable[[int, int], None]:
    """``progress(k, K)`` that asks ``beat`` every 1000 updates (a clock read per update would cost more)."""

    def progress(k: int, total: int) -> None:
        if not k % 1000:
            beat(k, total)

    return progress


def simulate(
    controller: Any,
    reference: Reference,
    plant: Union[Plant, PlantStepper],
    duration: float = 30.0,
    x0: Any = None,
    t0: float = 0.0,
    disturbance: Optional[Disturbance] = None,
    progress: Optional[Callable[[int, int], Any]] = None,
    divergence_limit: float = DIVERGENCE_LIMIT,
    info: Optional[Mapping[str, Any]] = None,
    constraint_tolerance: float = CONSTRAINT_TOLERANCE,
    measurement: Optional[MeasurementSettings] = None,
) -> SimResult:
    """Run a closed-loop simulation.

    Parameters
    ----------
    controller : quadmpc.quadrotor.controller.Controller
        Implements ``reset(t0, x0)``, ``step(t, x) -> u``, ``records()``,
        ``dt``, ``u_min``, ``u_max`` and ``describe()``. It is reset here.
    reference : quadmpc.quadrotor.references.Reference
        Trajectory tracked; its yaw is the inner loop's ψ_d.
    plant : quadmpc.quadrotor.plants.Plant or PlantStepper
        Plant settings (RigidBodyPlant, PointMassPlant, RotorpyPlant; compiled
        here, outside the timed loop; the kernel cache makes a repeated build
        a load) or an already compiled stepper
        from ``plant.compile()`` (reused across runs). Its ``outer_dt`` must
        equal ``controller.dt`` (relative tolerance 1e-9).
    duration : float
        Length of the run, s; finite, > 0. The run has
        ``K = ceil(duration / dt)`` controller updates (``duration / dt`` is
        rounded when within 1e-9 relative of an integer).
    x0 : array_like, shape (6,) or (12,), optional
        Initial state ``[p, v]`` (level attitude and zero rates added for the
        rigid body) or ``[p, v, Θ, Θ̇]``; m, m/s, rad, rad/s; finite. Default
        ``[0.1, 0.01, 0.01, 0, 0, 0]`` (paper §4.1).
    t0 : float
        Initial time, s; finite. Default 0.
    disturbance : Disturbance, optional
        Gusts acting on the plant (:mod:`quadmpc.quadrotor.disturbances`); default none.
    progress : callable, optional
        ``progress(k, K)`` called after every controller update k = 1..K
        (e.g. to drive a progress bar). Its time is included in
        ``sim_wall_s``. Default: a line a second on the ``quadmpc`` logger
        once the flight has lasted a second (:mod:`quadmpc.engine.progress`).
    divergence_limit : float
        Stop with ``DIVERGED`` when ``‖p − p_r‖`` exceeds it at a controller
        instant, m; finite, > 0. Default 5.
    info : mapping, optional
        Extra entries for ``SimResult.info`` (override the simulator's).
    constraint_tolerance : float
        Largest violation of the controller's force box (``u_min``/``u_max``,
        N) that a run may show and still be ``OK``; past it a run that reached
        its end is ``CONSTRAINT_VIOLATED``, the message naming the bound
        (``SimResult.violations`` has every bound's largest violation).
        Default 1e-3 N, range [0, 1e6].
    measurement : MeasurementSettings, optional
        Noise and delay of what the controller sees
        (:mod:`quadmpc.quadrotor.measurement`); default None = the true
        state. The controller is reset at the true start state; the result
        keeps the true states.

    Returns
    -------
    SimResult
        ``status`` is ``OK``, ``CONSTRAINT_VIOLATED`` (see ``constraint_tolerance``), ``DIVERGED``, ``ATTITUDE_SINGULAR``
        (``|θ| > 1.45 rad`` at an inner step), ``NON_FINITE_STATE``,
        ``CONTROLLER_ERROR`` (the controller raised, or returned a force that
        is not 3 finite numbers) or ``INTERRUPTED`` (KeyboardInterrupt; the
        partial run is returned). ``info`` merges ``controller.describe()``
        with ``plant`` (the plant's description), ``plant_name``,
        ``trajectory`` (``reference.key()``), ``duration``, ``dt``, ``t0``,
        ``x0``, ``mass`` and ``gravity`` (of the plant: the feed-forward
        ``m(a_r + g e3)`` of the closed-loop cost uses the true vehicle),
        ``disturbance`` (``Disturbance.to_dict()`` or None),
        ``divergence_limit``, ``n_updates``, ``final_state`` (the plant
        state at the end, when finite), ``reset_wall_s``, for a plant whose
        stepper reports run statistics ``plant_run`` (the rotorpy plant:
        :meth:`quadmpc.quadrotor.plants.PlantStepper.run_info`), and ``info``.
        ``records`` is ``controller.records()``; ``u_min``/``u_max`` are the
        controller's bounds; ``sim_wall_s`` is the wall time of the
        closed loop alone (controller updates, plant kernel, bookkeeping),
        without compilation or ``controller.reset``.

    Raises
    ------
    ValueError
        On an invalid argument (the message names it), or when the plant's
        outer period differs from ``controller.dt``.
    """
    # ------------------------------------------------------------- validation
    dt = _check_controller(controller)
    if not isinstance(reference, Reference):
        raise ValueError(f"reference must be a quadmpc.quadrotor.references.Reference, got {type(reference).__name__}")
    if not isinstance(plant, (Plant, PlantStepper)):
        raise ValueError(
            "plant must be a RigidBodyPlant, PointMassPlant, RotorpyPlant or a compiled stepper of one, "
            f"got {type(plant).__name__}"
        )
    duration = Real(lo=0.0, lo_open=True, unit="s").check("duration", duration)
    t0 = Real(unit="s").check("t0", t0)
    divergence_limit = Real(lo=0.0, lo_open=True, unit="m").check("divergence_limit", divergence_limit)
    constraint_tolerance = Real(lo=0.0, hi=1e6, unit="N").check("constraint_tolerance", constraint_tolerance)
    if disturbance is not None and not isinstance(disturbance, Disturbance):
        raise ValueError(f"disturbance must be a Disturbance or None, got {type(disturbance).__name__}")
    if progress is not None and not callable(progress):
        raise ValueError(f"progress must be callable(k, K) or None, got {type(progress).__name__}")
    if info is not None and not isinstance(info, Mapping):
        raise ValueError(f"info must be a mapping or None, got {type(info).__name__}")
    if measurement is not None and not isinstance(measurement, MeasurementSettings):
        raise ValueError(f"measurement must be a MeasurementSettings or None, got {type(measurement).__name__}")
    x0_arr = np.asarray(DEFAULT_X0 if x0 is None else x0, dtype=float)
    if x0_arr.shape not in ((6,), (12,)):
        raise ValueError(f"x0 must have shape (6,) or (12,), got {x0_arr.shape}")
    if not np.all(np.isfinite(x0_arr)):
        raise ValueError(f"x0 must be finite, got {x0_arr.tolist()}")
    settings = plant.plant if isinstance(plant, PlantStepper) else plant
    if abs(settings.outer_dt - dt) > _PERIOD_RTOL * dt:
        raise ValueError(
            f"plant outer_dt ({settings.outer_dt!r} s) must equal controller.dt ({dt!r} s)"
        )
    ratio = duration / dt
    K = int(round(ratio)) if abs(ratio - round(ratio)) <= _PERIOD_RTOL * max(1.0, ratio) else int(math.ceil(ratio))
    K = max(K, 1)
    x = settings.initial_state(x0_arr)  # ValueError naming x0 for a bad point-mass x0
    u_min, u_max = _bounds(controller)
    sensor = Measurement(measurement, dt) if measurement is not None and measurement.active else None
    if sensor is not None:
        sensor.reset(x[:6])

    # -------------------------------------------------- preparation (untimed)
    stepper = plant if isinstance(plant, PlantStepper) else plant.compile()
    inner = stepper.initial_inner_state(x)
    times = t0 + dt * np.arange(K + 1)
    ref = _sample_reference(reference, times)
    mass = settings.params.mass
    # Disturbance inputs of the periods a gust overlaps, computed up front so
    # the loop only looks them up.
    schedule: dict[int, DisturbanceInputs] = {}
    if disturbance is not None:
        beat = Heartbeat(f"scheduling the gusts over {K:,} periods")
        for k in range(K):
            d = stepper.disturbance_inputs(disturbance, float(times[k]))
            if d is not None:
                schedule[k] = d
            if not k % _SAMPLE_CHUNK:
                beat(k, K)
    rows = K + 1  # room for a terminal row
    t_out = np.zeros(rows)
    x_out = np.zeros((rows, 12))
    u_out = np.zeros((rows, 3))
    period_out = np.zeros((rows, 10))  # [thrust, torque(3), euler_d(3), f_ext(3)]
    state_size = x.shape[0]
    ref_p, ref_yaw = ref.p, ref.yaw
    hold_pitch = settings.hold_pitch

    status = ExitStatus.OK
    message = ""
    n_rows = 0
    final_state: Optional[np.ndarray] = None

    t_reset = time.perf_counter()
    try:
        controller.reset(float(t0), x[:6].copy())
    except KeyboardInterrupt:
        status, message = ExitStatus.INTERRUPTED, f"interrupted before the first of {K} controller updates"
    except Exception as exc:  # any controller failure is reported, not raised
        status = ExitStatus.CONTROLLER_ERROR
        message = f"controller.reset raised {type(exc).__name__}: {exc}"
    if interrupt_pending():
        # Ctrl-C swallowed by native code (CasADi) while preparing or resetting.
        status, message = ExitStatus.INTERRUPTED, f"interrupted before the first of {K} controller updates"
    reset_wall_s = time.perf_counter() - t_reset

    def stop_reason(k: int, state: np.ndarray, max_pitch: float) -> tuple[Optional[ExitStatus], str]:
        """Status and message if the state measured at instant k ends the run."""
        if not np.all(np.isfinite(state)):
            if max_pitch > ATTITUDE_LIMIT:
                return ExitStatus.ATTITUDE_SINGULAR, (
                    f"|θ| reached {max_pitch:.4g} rad > {ATTITUDE_LIMIT} rad before t = {times[k]:.6g} s "
                    "and the state became non-finite (Euler-angle singularity at π/2)"
                )
            return ExitStatus.NON_FINITE_STATE, (
                f"the plant state (or its means over the period) became non-finite before t = {times[k]:.6g} s"
            )
        pitch = max(max_pitch, abs(state[7])) if state_size == 12 else 0.0
        # A plant holding its state (|θ| >= hold_pitch, see quadmpc.quadrotor.plants.rigid_body) has
        # stopped integrating: stop too, even if hold_pitch < ATTITUDE_LIMIT.
        if pitch > ATTITUDE_LIMIT or pitch >= hold_pitch:
            return ExitStatus.ATTITUDE_SINGULAR, (
                f"|θ| reached {pitch:.4g} rad, beyond the limit {min(ATTITUDE_LIMIT, hold_pitch):.4g} rad, "
                f"by t = {times[k]:.6g} s (ZYX Euler angles are singular at π/2)"
            )
        err = math.sqrt(float(np.sum((state[0:3] - ref_p[k]) ** 2)))
        if err > divergence_limit:
            return ExitStatus.DIVERGED, (
                f"position error {err:.4g} m > divergence_limit {divergence_limit:g} m at t = {times[k]:.6g} s"
            )
        return None, ""

    def record_terminal(k: int, state: np.ndarray) -> int:
        """Append the stopping state as a terminal row (see the module doc); return rows."""
        if k == 0 or n_rows == 0:
            return n_rows
        t_out[n_rows] = times[k]
        x_out[n_rows, :state_size] = state
        u_out[n_rows] = u_out[n_rows - 1]
        period_out[n_rows, 0:7] = period_out[n_rows - 1, 0:7]
        period_out[n_rows, 7:10] = 0.0
        return n_rows + 1

    # ------------------------------------------------------------ closed loop
    interrupted = interrupt_probe()  # once per update: one attribute read
    if progress is None:
        # No bar: a long flight still says how far it is, a line a second after its first (quiet if short).
        progress = _heartbeat(Heartbeat(f"flying {getattr(controller, 'name', 'the controller')}, {K:,} updates"))
    t_loop = time.perf_counter()
    k = 0
    if status is ExitStatus.OK:
        reason, why = stop_reason(0, x, 0.0)
        if reason is not None:
            status, message = reason, why
    try:
        while status is ExitStatus.OK and k < K:
            t_k = float(times[k])
            try:
                u_raw = controller.step(t_k, x[:6].copy() if sensor is None else sensor.measure(x[:6]))
                u = np.asarray(u_raw, dtype=float)
                if u.shape != (3,) or not np.all(np.isfinite(u)):
                    raise ValueError(f"controller returned u = {u_raw!r}; expected 3 finite numbers (N)")
            except Exception as exc:  # reported as a status, with the state kept
                if interrupt_pending():
                    # The controller's native code turned Ctrl-C into another error.
                    raise KeyboardInterrupt from exc
                status = ExitStatus.CONTROLLER_ERROR
                message = f"controller.step raised {type(exc).__name__} at t = {t_k:.6g} s: {exc}"
                n_rows = record_terminal(k, x)
                break
            row = n_rows
            t_out[row] = t_k
            x_out[row, :state_size] = x
            u_out[row] = u
            max_pitch = stepper.advance_into(x, inner, u, float(ref_yaw[k]), schedule.get(k), period_out[row])
            k += 1
            if np.all(np.isfinite(period_out[row])):
                n_rows = row + 1
            else:
                # Means over a period that blew up are not data: drop the row
                # (the series ends at the last fully finite one).
                n_rows = row
                if np.all(np.isfinite(x)):
                    x[:] = np.nan  # the period is unusable even if its end looks finite
            reason, why = stop_reason(k, x, max_pitch)
            if reason is not None:
                status, message = reason, why
                if reason is not ExitStatus.NON_FINITE_STATE and np.all(np.isfinite(x)):
                    n_rows = record_terminal(k, x)
                break
            if progress is not None:
                progress(k, K)
            if interrupted():
                # Ctrl-C that native code (CasADi) swallowed during this update.
                raise KeyboardInterrupt
    except KeyboardInterrupt:
        status = ExitStatus.INTERRUPTED
        message = f"interrupted after {k} of {K} controller updates"
    if status is not ExitStatus.INTERRUPTED and interrupt_pending():
        # Ctrl-C swallowed during the last update, or one that ended the run otherwise.
        status = ExitStatus.INTERRUPTED
        message = f"interrupted after {k} of {K} controller updates"
    sim_wall_s = time.perf_counter() - t_loop
    if status is ExitStatus.OK and np.all(np.isfinite(x)):
        final_state = x.copy()

    # --------------------------------------------------------------- result
    try:
        records = controller.records()
    except Exception as exc:  # keep the run even if the records are broken
        records = UpdateRecords.empty()
        message = (message + "; " if message else "") + f"controller.records raised {type(exc).__name__}: {exc}"
    if not isinstance(records, UpdateRecords):
        records = UpdateRecords.empty()
    run_info: dict[str, Any] = _describe(controller)
    plant_description = settings.to_dict()
    run_info.update(
        {
            "plant": plant_description,
            "plant_vehicle": plant_description.get("vehicle_description"),
            "plant_name": settings.name,
            "trajectory": reference.key(),
            "duration": duration,
            "dt": dt,
            "t0": t0,
            "x0": x0_arr.tolist(),
            "mass": mass,
            "gravity": settings.params.gravity,
            "disturbance": None if disturbance is None else disturbance.to_dict(),
            "divergence_limit": divergence_limit,
            "n_updates": k,
            "final_state": None if final_state is None else final_state.tolist(),
            "reset_wall_s": reset_wall_s,
        }
    )
    if measurement is not None:
        run_info["measurement"] = measurement.to_dict()
    plant_run = stepper.run_info()
    if plant_run is not None:  # plants with run statistics (rotorpy: rotor saturation, wind flown)
        run_info["plant_run"] = plant_run
    if info is not None:
        run_info.update(info)
    n = n_rows
    if status is ExitStatus.OK:
        why = _box_violation(t_out[:n], u_out[:n], u_min, u_max, constraint_tolerance)
        if why:
            status, message = ExitStatus.CONSTRAINT_VIOLATED, why
    return SimResult(
        t=t_out[:n],
        x=x_out[:n],
        u=u_out[:n],
        thrust=period_out[:n, 0],
        torque=period_out[:n, 1:4],
        euler_d=period_out[:n, 4:7],
        f_ext=period_out[:n, 7:10],
        ref_p=ref.p[:n],
        ref_v=ref.v[:n],
        ref_a=ref.a[:n],
        ref_yaw=ref.yaw[:n],
        records=records,
        status=status,
        message=message,
        info=run_info,
        sim_wall_s=sim_wall_s,
        u_min=u_min,
        u_max=u_max,
    )
