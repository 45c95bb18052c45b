"""Offset-free NMPC on rotorpy and on the own rigid plant (issue 10; a script, not a test).

Flies the paper's lissajous (30 s, N = 10, k_max = 5) on

* rotorpy (``quadmpc.rotorpy.RotorpyPlant``: the issue-10 vehicle, rotorpy's
  default attitude gains, aerodynamics on) without wind, in a constant 2 m/s
  x wind and in Dryden turbulence (mean 2 m/s x, σ = (1, 1, 0.5) m/s as
  measured at the vehicle, seed 0);
* the own rigid plant (attitude PID at 120 rad/s, no drag), nominal;

with these controllers:

=====================  =====================================================
label                  configuration
=====================  =====================================================
cgmres (paper)         Δt = δ = 0.1 s, Euler (today's defaults)
cgmres 100 Hz          update rate 100 Hz, δ = 0.1 s, RK4 prediction
cgmres+KF              the same + the [p, v, d] Kalman filter of
                       quadmpc.estimation (bandwidth 4 rad/s, the plant's
                       force lag (LAG below), rotorpy's linear rotor drag D
                       on rotorpy, D = 0 on the own plant)
cgmres+KF, no drag     the same without D in the filter
improved+KF            the same with the strict Lyapunov check
cgmres (paper)+KF      10 Hz Euler with the filter at its default bandwidth
                       (1.5 rad/s; 2 rad/s is its limit at 10 Hz)
cgmres fast            100 Hz, RK4, "fast" tuning (not the paper's):
                       position weights × 10 (Q = 1000, 1000, 3200, 300,
                       340, 160), first interval = Δt (ρ = 1 as the paper)
cgmres fast+KF         the same + the filter at bandwidth 2 rad/s
improved fast+KF       the same with the strict Lyapunov check
smc                    ζ_aux alone at 10 Hz and at 100 Hz
=====================  =====================================================

and prints, per scenario, RMSE after 5 s (max error after 5 s) in mm and the
fallback rate. ``--out`` writes the table (Markdown) and ``--json`` the numbers.

Usage::

    .venv/bin/python benchmarks/bench_estimator.py [--duration 30] [--out FILE.md] [--json FILE.json]
"""

from __future__ import annotations

import argparse
import json
import time

import numpy as np

from quadmpc.controllers import ControllerConfig, make_controller
from quadmpc.estimation import ROTORPY_LAG, EstimatorSettings, rotor_drag_coefficients, rotor_thrust_limit
from quadmpc.inner import PidGains
from quadmpc.io import atomic_write_text, strict_json
from quadmpc.params import PAPER_Q, VehicleParams
from quadmpc.plants import RigidBodyPlant
from quadmpc.sim import simulate


#: The "fast" tuning (beyond the paper): 100 Hz, RK4, position weights × 10, first interval = Δt.
FAST_Q = tuple(10.0 * q if i < 3 else q for i, q in enumerate(PAPER_Q))
FAST = dict(rate=100.0, discretization="rk4", first_interval="update", Q=FAST_Q)


#: First-order force lag of each plant's inner loop in the filter's model, s: rotorpy's
#: 23 rad/s attitude loop (ROTORPY_LAG) and the own plant's 120 rad/s PID (K_D/K_P).
LAG = {"rotorpy": ROTORPY_LAG, "own": PidGains().kd[0] / PidGains().kp[0]}


def controllers(drag: tuple, lag: float, max_thrust=None) -> dict:
    """The configurations flown, for a plant with linear drag ``drag`` (N·s/m), force lag ``lag`` (s)
    and largest thrust ``max_thrust`` (N, None: unlimited)."""
    kf = EstimatorSettings(bandwidth=4.0, lag=lag, drag=drag, max_thrust=max_thrust)
    kf_fast = EstimatorSettings(bandwidth=2.0, lag=lag, drag=drag, max_thrust=max_thrust)
    fast = dict(rate=100.0, discretization="rk4")
    return {
        "cgmres (paper)": ControllerConfig(name="cgmres"),
        "cgmres (paper)+KF": ControllerConfig(name="cgmres", estimator=EstimatorSettings(drag=drag, lag=lag,
                                                                                      max_thrust=max_thrust)),
        "cgmres 100 Hz": ControllerConfig(name="cgmres", **fast),
        "cgmres+KF": ControllerConfig(name="cgmres", estimator=kf, **fast),
        "cgmres+KF, no drag": ControllerConfig(name="cgmres", estimator=EstimatorSettings(
            bandwidth=4.0, lag=lag, max_thrust=max_thrust), **fast),
        "improved 100 Hz": ControllerConfig(name="improved", **fast),
        "improved+KF": ControllerConfig(name="improved", estimator=kf, **fast),
        "cgmres fast": ControllerConfig(name="cgmres", **FAST),
        "cgmres fast+KF": ControllerConfig(name="cgmres", estimator=kf_fast, **FAST),
        "improved fast+KF": ControllerConfig(name="improved", estimator=kf_fast, **FAST),
        "smc": ControllerConfig(name="smc"),
        "smc 100 Hz": ControllerConfig(name="smc", rate=100.0),
    }


def fly(config: ControllerConfig, stepper, duration: float) -> dict:
    result = simulate(make_controller(config), config.reference, stepper, duration=duration)
    m = result.metrics()
    late = result.t >= 5.0
    err = np.linalg.norm(result.x[late, 0:3] - result.ref_p[late], axis=1)
    run = result.info.get("plant_run") or {}
    return {
        "status": result.status.value,
        "rmse_after_5s_mm": 1e3 * m["rmse_after_5s_m"],
        "max_after_5s_mm": 1e3 * float(np.max(err)) if err.size else float("nan"),
        "fallback_rate": m["fallback_rate"],
        "degraded": bool(m.get("degraded", False)),
        "rotor_saturation_share": run.get("rotor_saturation_share"),
        "wall_s": result.sim_wall_s,
    }


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--duration", type=float, default=30.0)
    parser.add_argument("--out", default=None, help="write the Markdown table here")
    parser.add_argument("--json", default=None, help="write the numbers here")
    args = parser.parse_args()

    from quadmpc.rotorpy.plant import RotorpyPlant
    from quadmpc.rotorpy.vehicle import RotorpyVehicle
    from quadmpc.rotorpy.wind import WindSpec

    params = VehicleParams()
    vehicle = RotorpyVehicle()
    drag = rotor_drag_coefficients(params, vehicle)
    winds = {
        "rotorpy, no wind": WindSpec(),
        "rotorpy, constant 2 m/s": WindSpec(kind="constant", mean=(2.0, 0.0, 0.0)),
        "rotorpy, Dryden": WindSpec(kind="dryden", mean=(2.0, 0.0, 0.0), sigma=(1.0, 1.0, 0.5), seed=0),
    }
    steppers: dict = {}

    def stepper(scenario: str, dt: float):
        key = (scenario, round(dt, 12))
        if key not in steppers:
            if scenario == "own rigid, nominal":
                steppers[key] = RigidBodyPlant(outer_dt=dt).compile()
            else:
                steppers[key] = RotorpyPlant(params=params, vehicle=vehicle, wind=winds[scenario], outer_dt=dt).compile()
        return steppers[key]

    scenarios = list(winds) + ["own rigid, nominal"]
    results: dict = {}
    t0 = time.perf_counter()
    for scenario in scenarios:
        own = scenario.startswith("own")
        d = (0.0, 0.0, 0.0) if own else drag
        results[scenario] = {}
        for label, config in controllers(d, LAG["own" if own else "rotorpy"],
                                         None if own else rotor_thrust_limit(vehicle)).items():
            row = fly(config, stepper(scenario, config.update_period), args.duration)
            results[scenario][label] = row
            print(f"{scenario:26s} {label:18s} {row['status']:>4s} {row['rmse_after_5s_mm']:8.2f} "
                  f"({row['max_after_5s_mm']:.2f}) mm  fallback {100 * row['fallback_rate']:5.1f} %", flush=True)
    labels = list(controllers(drag, LAG["rotorpy"]))
    lines = ["| controller | " + " | ".join(scenarios) + " |", "|---" * (len(scenarios) + 1) + "|"]
    for label in labels:
        cells = []
        for scenario in scenarios:
            r = results[scenario][label]
            fb = f", fallback {100 * r['fallback_rate']:.0f} %" if r["fallback_rate"] > 0 else ""
            cells.append(f"{r['rmse_after_5s_mm']:.2f} ({r['max_after_5s_mm']:.1f}){fb}")
        lines.append(f"| {label} | " + " | ".join(cells) + " |")
    table = "\n".join(lines)
    print()
    print(f"RMSE after 5 s (max error after 5 s) in mm, lissajous {args.duration:g} s; rotorpy linear drag "
          f"D = ({drag[0]:.4f}, {drag[1]:.4f}, {drag[2]:.4f}) N·s/m; {time.perf_counter() - t0:.0f} s wall")
    print(table)
    if args.out:
        atomic_write_text(args.out, table + "\n")
    if args.json:
        atomic_write_text(args.json, json.dumps(strict_json({"drag": drag, "results": results}), indent=2) + "\n")


if __name__ == "__main__":
    main()
