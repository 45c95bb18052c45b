"""A flight through rotorpy's own ``Environment`` as a quadmpc :class:`~quadmpc.quadrotor.results.SimResult`.

rotorpy's ``Environment.run`` returns dictionaries of per-step arrays
(``time``, ``state``, ``control``, ``flat``, ``exit``). :func:`environment_result`
turns such a flight of a quadmpc controller (wrapped in
:class:`~quadmpc.quadrotor.rotorpy.adapter.RotorpyController`) into quadmpc's result
object, sampled at the controller's update instants like every
:func:`quadmpc.quadrotor.sim.simulate` result, so that the usual metrics
(:func:`~quadmpc.quadrotor.results.compute_metrics`: RMSE, RMSE after 5 s, closed-loop
cost, update times, rotor saturation share, degraded flag), the result files
and the figures (:mod:`quadmpc.experiments.plotting`) work on it.
"""

from __future__ import annotations

import math
from typing import Any, Mapping, Optional

import numpy as np

from quadmpc.quadrotor.results import ExitStatus, SimResult, UpdateRecords
from quadmpc.quadrotor.rotorpy.rotations import euler_rates, quat_to_euler

__all__ = ["ROTORPY_EXIT_STATUS", "environment_result"]

#: rotorpy's ``ExitStatus`` names -> quadmpc's :class:`~quadmpc.quadrotor.results.ExitStatus`.
ROTORPY_EXIT_STATUS: Mapping[str, ExitStatus] = {
    "COMPLETE": ExitStatus.OK, "TIMEOUT": ExitStatus.OK,
    "INF_VALUE": ExitStatus.NON_FINITE_STATE, "NAN_VALUE": ExitStatus.NON_FINITE_STATE,
    "OVER_SPEED": ExitStatus.DIVERGED, "OVER_SPIN": ExitStatus.DIVERGED, "FLY_AWAY": ExitStatus.DIVERGED,
    "COLLISION": ExitStatus.DIVERGED,
}


def environment_result(env: Any, output: Optional[Mapping[str, Any]] = None, *,
                       info: Optional[Mapping[str, Any]] = None) -> SimResult:
    """Convert a flight of rotorpy's ``Environment`` into a :class:`~quadmpc.quadrotor.results.SimResult`.

    Parameters
    ----------
    env : rotorpy.environments.Environment
        The environment flown; its ``controller`` must be a
        :class:`~quadmpc.quadrotor.rotorpy.adapter.RotorpyController` (its update period,
        records and fallbacks are read) and its ``vehicle`` a rotorpy
        ``Multirotor`` (mass, ``k_eta``, rotor limits and its own motor-speed
        law, re-evaluated at every step to count rotor saturation).
    output : mapping, optional
        What ``env.run(...)`` returned; default ``env.result`` (the last run).
    info : mapping, optional
        Extra entries for ``SimResult.info``.

    Returns
    -------
    SimResult
        One row per controller update ``t_k`` (the first simulator step at or
        after each update instant, as the adapter steps the controller): the
        state ``[p, v, Θ, Θ̇]`` (ZYX Euler angles of rotorpy's quaternion and
        their rates), the force ``u`` the controller returned (``m ×
        cmd_acc``, the hover force where the adapter fell back), the reference
        from rotorpy's flat outputs, the desired attitude of ``cmd_q``, and
        over the period to the next row the mean rotor thrust ``Σ k_eta ω²``
        (N), the mean body moment commanded by the attitude loop (N·m:
        rotorpy's ``f_to_TM`` of its unclipped motor-speed commands, the
        moment the rotor plant records),
        and the mean aerodynamic + wind force ``m Δv/T + m g e3 − mean(R T
        e3)`` (world, N). The last row is the last update instant with a whole
        period after it. ``status``: rotorpy's exit mapped by
        :data:`ROTORPY_EXIT_STATUS` (``TIMEOUT``, the end of a
        ``terminate=False`` run, is ``ok``); ``info`` holds ``plant_name``
        ``"rotorpy-environment"``, ``mass``, ``gravity``, ``dt``,
        ``sim_rate``, ``rotorpy_exit``, ``fallbacks`` (the adapter's safe
        commands), the controller's description and ``plant_run``
        (``inner_steps``, ``rotor_saturation_share``: share of simulator
        steps in which rotorpy clipped a rotor command to its speed limits,
        ``wind_mean``/``wind_std`` of the wind in rotorpy's state, m/s).

    Raises
    ------
    ValueError
        If ``env`` has no adapter controller or Multirotor vehicle, if there
        is no output, or if the output is too short for one update period.
    """
    from quadmpc.quadrotor.rotorpy.adapter import RotorpyController

    adapter = getattr(env, "controller", None)
    vehicle = getattr(env, "vehicle", None)
    if not isinstance(adapter, RotorpyController):
        raise ValueError(f"env.controller must be a quadmpc.quadrotor.rotorpy.adapter.RotorpyController, got "
                         f"{type(adapter).__name__}")
    for attr in ("mass", "k_eta", "rotor_speed_min", "rotor_speed_max", "f_to_TM", "get_cmd_motor_speeds"):
        if not hasattr(vehicle, attr):
            raise ValueError(f"env.vehicle must be a rotorpy Multirotor (missing {attr}), got {type(vehicle).__name__}")
    out = output if output is not None else getattr(env, "result", None)
    if not isinstance(out, Mapping) or not all(k in out for k in ("time", "state", "control", "flat")):
        raise ValueError("output must be what Environment.run returned (time, state, control, flat); run env first")

    time = np.asarray(out["time"], dtype=float)
    state, control, flat = out["state"], out["control"], out["flat"]
    n = time.shape[0]
    dt = float(adapter.controller.dt)
    h = float(np.median(np.diff(time))) if n > 1 else math.nan
    if n < 2 or not math.isfinite(h) or time[-1] - time[0] < dt - 1e-9 * dt:
        raise ValueError(f"the flight ({time[-1] - time[0] if n else 0:g} s) is shorter than one update period "
                         f"({dt:g} s)")
    # Update instants: the first step at or after t0 + k dt (RotorpyController's rule).
    idx = []
    k = 0
    tol = 1e-9 * max(1.0, dt)
    for i, t in enumerate(time):
        if t >= time[0] + k * dt - tol:
            idx.append(i)
            k += 1
    # Keep the rows that have a whole period after them.
    rows = [j for j in range(len(idx)) if j + 1 < len(idx)]
    if not rows:
        raise ValueError(f"the flight ({time[-1] - time[0]:g} s) is shorter than one update period ({dt:g} s)")

    mass = float(vehicle.mass)
    g = float(getattr(vehicle, "g", 9.81))
    pos, vel = np.asarray(state["x"], dtype=float), np.asarray(state["v"], dtype=float)
    quat, omega = np.asarray(state["q"], dtype=float), np.asarray(state["w"], dtype=float)
    speeds = np.asarray(state["rotor_speeds"], dtype=float)
    acc = np.asarray(control["cmd_acc"], dtype=float).reshape(n, 3)
    cmd_q = np.asarray(control["cmd_q"], dtype=float).reshape(n, 4)
    f_to_tm = np.asarray(vehicle.f_to_TM, dtype=float)
    k_eta = float(vehicle.k_eta)
    rotor_thrust = k_eta * np.sum(speeds**2, axis=1)  # (n,), N

    # rotorpy's own motor-speed law re-evaluated at every step flown: the commanded (unclipped) speeds give
    # the attitude loop's commanded [thrust, body moment] (f_to_TM of the signed rotor forces) and the
    # rotor saturation (a command outside the speed limits, which rotorpy clips).
    keys = [key for key in ("x", "v", "q", "w", "wind", "rotor_speeds") if key in state]
    lo, hi = float(vehicle.rotor_speed_min), float(vehicle.rotor_speed_max)
    steps = n - 1
    commanded_tm = np.zeros((n, 4))
    clipped = 0
    for i in range(n):
        s_i = {key: np.asarray(state[key][i], dtype=float) for key in keys}
        c_i = {key: (np.asarray(value[i]) if np.ndim(value) > 1 else value[i]) for key, value in control.items()}
        cmd = np.asarray(vehicle.get_cmd_motor_speeds(s_i, c_i), dtype=float)
        commanded_tm[i] = f_to_tm @ (k_eta * np.sign(cmd) * cmd**2)
        if i < steps:
            clipped += bool(np.any(cmd < lo) or np.any(cmd > hi))

    from scipy.spatial.transform import Rotation

    body_z = Rotation.from_quat(quat).as_matrix()[:, :, 2]  # (n, 3)
    thrust_world = rotor_thrust[:, None] * body_z
    K = len(rows)
    t_out = np.zeros(K)
    x_out = np.zeros((K, 12))
    u_out = np.zeros((K, 3))
    thrust = np.zeros(K)
    torque = np.zeros((K, 3))
    euler_d = np.zeros((K, 3))
    f_ext = np.zeros((K, 3))
    for r, j in enumerate(rows):
        a, b = idx[j], idx[j + 1]
        t_out[r] = time[a]
        euler = quat_to_euler(quat[a])
        x_out[r] = np.concatenate([pos[a], vel[a], euler, euler_rates(euler, omega[a])])
        u_out[r] = mass * acc[a]
        thrust[r] = float(np.mean(rotor_thrust[a:b]))
        torque[r] = np.mean(commanded_tm[a:b, 1:4], axis=0)
        euler_d[r] = quat_to_euler(cmd_q[a])
        period = time[b] - time[a]
        # Mean world force of the period from the momentum change, less gravity and the rotor thrust
        # (trapezoidal mean of R T e3 over the steps).
        thrust_mean = (np.sum(thrust_world[a:b], axis=0) + np.sum(thrust_world[a + 1:b + 1], axis=0)) / (2 * (b - a))
        f_ext[r] = mass * (vel[b] - vel[a]) / period + np.array([0.0, 0.0, mass * g]) - thrust_mean
    sel = np.asarray([idx[j] for j in rows])
    ref_p = np.asarray(flat["x"], dtype=float)[sel]
    ref_v = np.asarray(flat["x_dot"], dtype=float)[sel]
    ref_a = np.asarray(flat["x_ddot"], dtype=float)[sel]
    ref_yaw = np.asarray(flat["yaw"], dtype=float).reshape(n)[sel]

    wind = np.asarray(state["wind"], dtype=float).reshape(n, 3) if "wind" in state else np.zeros((n, 3))

    exit_status = out.get("exit")
    exit_name = getattr(exit_status, "name", None if exit_status is None else str(exit_status))
    status = ROTORPY_EXIT_STATUS.get(exit_name, ExitStatus.OK if exit_name is None else ExitStatus.DIVERGED)
    message = "" if status is ExitStatus.OK else f"rotorpy exit {exit_name}: {getattr(exit_status, 'value', '')}"
    if adapter.fallbacks:
        message = (message + "; " if message else "") + (
            f"{adapter.fallbacks} controller update(s) replaced by the hover command: {adapter.last_error}")
    try:
        records = adapter.records()
        # The adapter also updated at the last instant, which has no period (and no row) after it.
        records = UpdateRecords(**{name: value[:K] for name, value in records.as_dict().items()})
    except Exception:  # noqa: BLE001 - a broken record keeps the flight
        records = UpdateRecords.empty()
    describe = getattr(adapter.controller, "describe", None)
    run_info: dict[str, Any] = dict(describe()) if callable(describe) else {}
    run_info.update({
        "plant_name": "rotorpy-environment", "mass": mass, "gravity": g, "dt": dt, "sim_rate": 1.0 / h,
        "duration": float(time[idx[rows[-1] + 1]] - time[0]), "t0": float(time[0]), "n_updates": K,
        "rotorpy_exit": exit_name, "fallbacks": int(adapter.fallbacks), "disturbance": None,
        "plant_run": {"inner_steps": int(steps), "rotor_saturation_share": clipped / steps if steps else math.nan,
                      "wind_mean": wind[:steps].mean(axis=0).tolist(), "wind_std": wind[:steps].std(axis=0).tolist()},
    })
    if info is not None:
        run_info.update(info)
    return SimResult(t=t_out, x=x_out, u=u_out, ref_p=ref_p, ref_v=ref_v, ref_a=ref_a, thrust=thrust, torque=torque,
                     ref_yaw=ref_yaw, euler_d=euler_d, f_ext=f_ext, records=records, status=status, message=message,
                     info=run_info, u_min=getattr(adapter.controller, "u_min", None),
                     u_max=getattr(adapter.controller, "u_max", None))
