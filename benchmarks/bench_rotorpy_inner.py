"""rotorpy's attitude controller against quadmpc's inner loop on the rotorpy plant (docs/rotorpy.md; a script, not a test).

Flies the paper's lissajous (30 s, N = 10, k_max = 5) on the rotorpy plant
(``quadmpc.quadrotor.rotorpy.RotorpyPlant``: the issue-10 vehicle, aerodynamics on,
5 ms motors) with each attitude loop:

* ``rotorpy``: rotorpy's ``cmd_ctatt`` controller (kp_att 544, kd_att 46.64,
  about 23 rad/s), the default;
* ``quadmpc``: quadmpc's own inner loop (decoupling + the rigid plant's
  attitude PID, 120 rad/s, ζ = 0.9) whose thrust and body moment go through
  rotorpy's allocation to its motor-speed commands (``inner="quadmpc"``);

without wind, in a constant 2 m/s x wind and in Dryden turbulence (mean
2 m/s x, σ = (1, 1, 0.5) m/s, seeds ``--seeds``), with

=============  ===============================================================
label          configuration
=============  ===============================================================
cgmres+KF      cgmres at 100 Hz, RK4 prediction, the [p, v, d] Kalman filter
               of quadmpc.quadrotor.estimation (bandwidth 4 rad/s, rotorpy's linear
               rotor drag and thrust limit; as benchmarks/bench_estimator.py)
               with the force lag of the attitude loop flown: rotorpy's
               derived lag (quadmpc.quadrotor.derive.force_lag, 0.0557 s),
               quadmpc's K_D/K_P + τ_m (0.0198 s)
cgmres+KF,     quadmpc's inner loop only: the same filter with rotorpy's lag
rotorpy lag    (what the filter's lag is worth)
cgmres preset  ``quadmpc.quadrotor.presets.preset_config("offset-free", plant)``: 100 Hz,
improved       RK4, first interval Δt, position weights × 4, the filter at
preset         4 rad/s with the plant's lag (per attitude loop, as above),
               rotor drag in the filter and the prediction, ζ_aux k1 = 6,
               k2 = 7 (strict Lyapunov check for improved)
smc            ζ_aux alone, 10 Hz, and at 100 Hz (the preset's baseline)
=============  ===============================================================

and prints RMSE after 5 s (max error after 5 s) in mm, the status and the
rotor saturation share. ``--pid-bandwidth W`` flies quadmpc's inner loop
with ``PidGains.from_bandwidth(VehicleParams(), W)`` (ζ = 0.9, integral pole
1 rad/s) instead of the rotorpy plant's default (W = ROTORPY_PID_BANDWIDTH = 60 rad/s). ``--json`` writes the
numbers.

Usage::

    .venv/bin/python benchmarks/bench_rotorpy_inner.py [--duration 30] [--seeds 0] [--pid-bandwidth W] [--json FILE.json]
"""

from __future__ import annotations

import argparse
import json
import time

import numpy as np

from quadmpc.quadrotor.controllers import ControllerConfig, make_controller
from quadmpc.quadrotor.derive import force_lag
from quadmpc.quadrotor.estimation import EstimatorSettings, rotor_drag_coefficients, rotor_thrust_limit
from quadmpc.quadrotor.inner import PidGains
from quadmpc.engine.io import atomic_write_text, strict_json
from quadmpc.quadrotor.params import VehicleParams
from quadmpc.quadrotor.presets import preset_config
from quadmpc.quadrotor.rotorpy.plant import ROTORPY_PID_BANDWIDTH, RotorpyPlant
from quadmpc.quadrotor.rotorpy.vehicle import RotorpyVehicle
from quadmpc.quadrotor.rotorpy.wind import WindSpec
from quadmpc.quadrotor.sim import simulate
from quadmpc.quadrotor.vehicle import vehicle_from_name

def configs(inner: str, gains: PidGains) -> dict:
    """The controllers flown with attitude loop ``inner`` (quadmpc's with PID ``gains``)."""
    params, vehicle = VehicleParams(), RotorpyVehicle()
    drag, limit = rotor_drag_coefficients(params, vehicle), rotor_thrust_limit(vehicle)
    fast = dict(rate=100.0, discretization="rk4")
    # Force lag of quadmpc's inner loop on rotorpy: the PID's K_D/K_P plus the motor time constant.
    rotorpy_lag = force_lag(vehicle_from_name("paper"))
    lag = rotorpy_lag if inner == "rotorpy" else gains.kd[0] / gains.kp[0] + vehicle.tau_m
    out = {"cgmres+KF": ControllerConfig(name="cgmres", estimator=EstimatorSettings(
        bandwidth=4.0, lag=lag, drag=drag, max_thrust=limit), **fast)}
    if inner == "quadmpc":
        out["cgmres+KF, rotorpy lag"] = ControllerConfig(name="cgmres", estimator=EstimatorSettings(
            bandwidth=4.0, lag=rotorpy_lag, drag=drag, max_thrust=limit), **fast)
    nominal = RotorpyPlant(inner=inner, gains=gains)
    out["cgmres preset"] = preset_config("offset-free", nominal, name="cgmres")
    out["improved preset"] = preset_config("offset-free", nominal, name="improved")
    out["smc"] = ControllerConfig(name="smc")
    out["smc 100 Hz"] = ControllerConfig(name="smc", rate=100.0)
    return out


def fly(config: ControllerConfig, stepper, duration: float) -> dict:
    result = simulate(make_controller(config), config.reference, stepper, duration=duration)
    m = result.metrics()
    late = result.t >= 5.0
    err = np.linalg.norm(result.x[late, 0:3] - result.ref_p[late], axis=1)
    return {
        "status": result.status.value,
        "rmse_after_5s_mm": 1e3 * m["rmse_after_5s_m"],
        "max_after_5s_mm": 1e3 * float(np.max(err)) if err.size else float("nan"),
        "degraded": bool(m.get("degraded", False)),
        "rotor_saturation_share": m.get("rotor_saturation_share"),
        "wall_s": result.sim_wall_s,
    }


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--duration", type=float, default=30.0)
    parser.add_argument("--seeds", type=int, nargs="+", default=[0], help="Dryden seeds (mean over them)")
    parser.add_argument("--pid-bandwidth", type=float, default=None,
                        help="bandwidth of quadmpc's attitude PID, rad/s (default: the rotorpy plant's, ROTORPY_PID_BANDWIDTH = 60 rad/s)")
    parser.add_argument("--json", default=None, help="write the numbers here")
    args = parser.parse_args()
    bandwidth = ROTORPY_PID_BANDWIDTH if args.pid_bandwidth is None else args.pid_bandwidth
    gains = PidGains.from_bandwidth(VehicleParams(), bandwidth)

    winds = {"no wind": [WindSpec()], "constant 2 m/s": [WindSpec(kind="constant", mean=(2.0, 0.0, 0.0))],
             "Dryden": [WindSpec(kind="dryden", mean=(2.0, 0.0, 0.0), sigma=(1.0, 1.0, 0.5), seed=s)
                        for s in args.seeds]}
    results: dict = {}
    t0 = time.perf_counter()
    for inner in ("rotorpy", "quadmpc"):
        for label, config in configs(inner, gains).items():
            key = f"{label} [{inner} inner]"
            results[key] = {}
            for scenario, specs in winds.items():
                rows = []
                for spec in specs:
                    plant = RotorpyPlant(wind=spec, inner=inner, gains=gains, outer_dt=config.update_period)
                    rows.append(fly(config, plant.compile(), args.duration))
                row = {"runs": rows, "status": ",".join(sorted({r["status"] for r in rows})),
                       "rmse_after_5s_mm": float(np.mean([r["rmse_after_5s_mm"] for r in rows])),
                       "max_after_5s_mm": float(np.mean([r["max_after_5s_mm"] for r in rows])),
                       "rotor_saturation_share": float(np.max([r["rotor_saturation_share"] for r in rows])),
                       "degraded": any(r["degraded"] for r in rows)}
                results[key][scenario] = row
                print(f"{key:34s} {scenario:15s} {row['status']:>4s} {row['rmse_after_5s_mm']:8.2f} "
                      f"({row['max_after_5s_mm']:.2f}) mm  rotor saturation {100 * row['rotor_saturation_share']:.2f} %"
                      f"{'  DEGRADED' if row['degraded'] else ''}", flush=True)
    lines = ["| controller [attitude loop] | " + " | ".join(winds) + " |", "|---" * (len(winds) + 1) + "|"]
    for key, by_scenario in results.items():
        cells = [f"{r['rmse_after_5s_mm']:.2f} ({r['max_after_5s_mm']:.1f}), sat. {100 * r['rotor_saturation_share']:.1f} %"
                 for r in by_scenario.values()]
        lines.append(f"| {key} | " + " | ".join(cells) + " |")
    print()
    print(f"RMSE after 5 s (max error after 5 s) in mm, rotor saturation share; lissajous {args.duration:g} s; "
          f"Dryden seeds {args.seeds}; {time.perf_counter() - t0:.0f} s wall")
    print("\n".join(lines))
    if args.json:
        atomic_write_text(args.json, json.dumps(strict_json({"seeds": args.seeds, "pid_gains": gains.to_dict(),
                                                             "results": results}), indent=2) + "\n")


if __name__ == "__main__":
    main()
