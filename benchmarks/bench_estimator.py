"""Offset-free NMPC on rotorpy and on the own rigid plant (docs/rotorpy.md; a script, not a test).

Flies the paper's lissajous (30 s, N = 10, k_max = 5) on

* rotorpy (``quadmpc.quadrotor.rotorpy.RotorpyPlant``: the issue-10 vehicle, rotorpy's
  default attitude gains, aerodynamics on) without wind, in a constant 2 m/s
  x wind and in Dryden turbulence (mean 2 m/s x, σ = (1, 1, 0.5) m/s
  stationary, seed 0; ``--dryden-seeds`` adds further seeds for the preset
  and ``smc``);
* the own rigid plant (attitude PID at 120 rad/s, no drag), nominal;

with these controllers:

==========================  =====================================================
label                       configuration
==========================  =====================================================
cgmres (paper)              Δt = δ = 0.1 s, Euler (the paper's controller)
cgmres (paper)+KF           the same + the [p, v, d] Kalman filter of
                            quadmpc.quadrotor.estimation at its default bandwidth
                            (1.5 rad/s; 2 rad/s is its limit at 10 Hz)
cgmres 100 Hz               update rate 100 Hz, δ = 0.1 s, RK4, paper weights
cgmres 100 Hz+KF            the same + the filter (4 rad/s, the plant's force
                            lag, rotorpy's linear rotor drag D in the filter
                            only, its thrust limit)
cgmres 100 Hz+KF+D          the same with D in the prediction model too
improved 100 Hz+KF+D        the same with the strict Lyapunov check
cgmres preset, no KF        the ``offset-free`` preset (quadmpc.quadrotor.presets) without
                            its filter (D in the prediction kept)
cgmres preset, D in KF only the preset with model_drag = 0
**cgmres preset**           ``preset_config("offset-free", plant)``: 100 Hz, RK4,
                            first interval Δt, Q position × 4, filter 4 rad/s,
                            D in the prediction, ζ_aux gains k1 = 6, k2 = 7
**improved preset**         the same with the strict Lyapunov check
improved preset, paper ζ    the same with the paper's ζ_aux gains (4, 4)
smc                         ζ_aux alone at 10 Hz and at 100 Hz (paper gains)
smc 100 Hz, preset gains    ζ_aux alone, k1 = 6, k2 = 7
==========================  =====================================================

and prints, per scenario, RMSE after 5 s (max error after 5 s) in mm and the
fallback rate (share of updates flown by ζ_aux). ``--out`` writes the table
(Markdown) and ``--json`` the numbers.

Usage::

    .venv/bin/python benchmarks/bench_estimator.py [--duration 30] [--dryden-seeds 0 1 2 3 4]
                                                   [--out FILE.md] [--json FILE.json]
"""

from __future__ import annotations

import argparse
import dataclasses
import json
import time

import numpy as np

from quadmpc.quadrotor.controllers import ControllerConfig, make_controller
from quadmpc.quadrotor.derive import force_lag
from quadmpc.quadrotor.estimation import EstimatorSettings, estimator_for_plant
from quadmpc.quadrotor.inner import PidGains
from quadmpc.engine.io import atomic_write_text, strict_json
from quadmpc.quadrotor.params import PAPER_Q, VehicleParams
from quadmpc.quadrotor.plants import RigidBodyPlant
from quadmpc.quadrotor.presets import OFFSET_FREE_BANDWIDTH, preset_config
from quadmpc.quadrotor.sim import simulate
from quadmpc.quadrotor.aux_law import SmcSettings
from quadmpc.quadrotor.vehicle import vehicle_from_name

#: The former "fast" tuning (position weights × 10, filter 2 rad/s; improved falls short with it).
FAST_Q = tuple(10.0 * q if i < 3 else q for i, q in enumerate(PAPER_Q))
FAST = dict(rate=100.0, discretization="rk4", first_interval="update", Q=FAST_Q)

#: First-order force lag of each plant's inner loop in the filter's model, s: rotorpy's
#: 23 rad/s attitude loop (derive.force_lag of the paper vehicle, 0.0557 s) and the own plant's 120 rad/s PID
#: (K_D/K_P).
LAG = {"rotorpy": force_lag(vehicle_from_name("paper")), "own": PidGains().kd[0] / PidGains().kp[0]}

#: Labels flown on the extra Dryden seeds.
SEED_LABELS = ("cgmres preset", "improved preset", "smc 100 Hz")


def controllers(plant) -> dict:
    """The configurations flown, for the nominal ``plant`` (its lag, drag and thrust limit)."""
    kf_paper = estimator_for_plant(plant)  # 1.5 rad/s
    kf = estimator_for_plant(plant, OFFSET_FREE_BANDWIDTH)
    drag = tuple(kf.drag)
    hz100 = dict(rate=100.0, discretization="rk4")
    preset = preset_config("offset-free", plant)
    return {
        "cgmres (paper)": ControllerConfig(name="cgmres"),
        "cgmres (paper)+KF": ControllerConfig(name="cgmres", estimator=kf_paper),
        "cgmres 100 Hz": ControllerConfig(name="cgmres", **hz100),
        "cgmres 100 Hz+KF": ControllerConfig(name="cgmres", estimator=kf, **hz100),
        "cgmres 100 Hz+KF+D": ControllerConfig(name="cgmres", estimator=kf, model_drag=drag, **hz100),
        "improved 100 Hz+KF+D": ControllerConfig(name="improved", estimator=kf, model_drag=drag, **hz100),
        "cgmres preset, no KF": dataclasses.replace(preset, estimator=None),
        "cgmres preset, D in KF only": dataclasses.replace(preset, model_drag=(0.0, 0.0, 0.0)),
        "cgmres preset": preset,
        "improved preset": preset_config("offset-free", plant, name="improved"),
        "improved preset, paper ζ": preset_config("offset-free", plant, name="improved", smc_gains=None),
        "smc": ControllerConfig(name="smc"),
        "smc 100 Hz": ControllerConfig(name="smc", rate=100.0),
        "smc 100 Hz, preset gains": ControllerConfig(name="smc", rate=100.0, smc_gains=SmcSettings(k1=6.0, k2=7.0)),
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
    parser.add_argument("--dryden-seeds", type=int, nargs="*", default=[0, 1, 2, 3, 4],
                        help="Dryden seeds for the preset and smc (seed 0 is flown by every configuration)")
    parser.add_argument("--out", default=None, help="write the Markdown table here")
    parser.add_argument("--json", default=None, help="write the numbers here")
    args = parser.parse_args()

    from quadmpc.quadrotor.rotorpy.plant import RotorpyPlant
    from quadmpc.quadrotor.rotorpy.vehicle import RotorpyVehicle
    from quadmpc.quadrotor.rotorpy.wind import WindSpec

    params = VehicleParams()
    vehicle = RotorpyVehicle()
    nominal = {"rotorpy": RotorpyPlant(params=params, vehicle=vehicle), "own": RigidBodyPlant()}
    drag = estimator_for_plant(nominal["rotorpy"]).drag

    def dryden(seed):
        return WindSpec(kind="dryden", mean=(2.0, 0.0, 0.0), sigma=(1.0, 1.0, 0.5), seed=seed)

    winds = {"rotorpy, no wind": WindSpec(), "rotorpy, constant 2 m/s": WindSpec(kind="constant", mean=(2.0, 0.0, 0.0)),
             "rotorpy, Dryden": dryden(0)}
    winds.update({f"rotorpy, Dryden seed {s}": dryden(s) for s in args.dryden_seeds if s != 0})
    steppers: dict = {}

    def stepper(scenario: str, dt: float):
        key = (scenario, round(dt, 12))
        if key not in steppers:
            if scenario == "own rigid, nominal":
                steppers[key] = RigidBodyPlant(outer_dt=dt).compile()
            else:
                steppers[key] = RotorpyPlant(params=params, vehicle=vehicle, wind=winds[scenario], outer_dt=dt).compile()
        return steppers[key]

    scenarios = ["rotorpy, no wind", "rotorpy, constant 2 m/s", "rotorpy, Dryden", "own rigid, nominal"]
    seed_scenarios = [s for s in winds if s.startswith("rotorpy, Dryden seed")]
    results: dict = {}
    t0 = time.perf_counter()
    for scenario in scenarios + seed_scenarios:
        configs = controllers(nominal["own" if scenario.startswith("own") else "rotorpy"])
        if scenario in seed_scenarios:
            configs = {k: v for k, v in configs.items() if k in SEED_LABELS}
        results[scenario] = {}
        for label, config in configs.items():
            row = fly(config, stepper(scenario, config.update_period), args.duration)
            results[scenario][label] = row
            print(f"{scenario:30s} {label:28s} {row['status']:>4s} {row['rmse_after_5s_mm']:8.2f} "
                  f"({row['max_after_5s_mm']:.2f}) mm  fallback {100 * row['fallback_rate']:5.1f} %", flush=True)
    labels = list(controllers(nominal["rotorpy"]))
    lines = ["| controller | " + " | ".join(scenarios) + " |", "|---" * (len(scenarios) + 1) + "|"]
    for label in labels:
        cells = []
        for scenario in scenarios:
            r = results[scenario][label]
            fb = f", ζ_aux {100 * r['fallback_rate']:.0f} %" if r["fallback_rate"] > 0 else ""
            cells.append(f"{r['rmse_after_5s_mm']:.2f} ({r['max_after_5s_mm']:.1f}){fb}")
        lines.append(f"| {label} | " + " | ".join(cells) + " |")
    if seed_scenarios:
        seeds = ["rotorpy, Dryden"] + seed_scenarios
        lines += ["", "| controller | " + " | ".join(f"Dryden seed {s}" for s in [0] + [int(x.split()[-1]) for x in
                                                                                    seed_scenarios]) + " | mean |",
                  "|---" * (len(seeds) + 2) + "|"]
        for label in SEED_LABELS:
            vals = [results[s][label]["rmse_after_5s_mm"] for s in seeds]
            lines.append(f"| {label} | " + " | ".join(f"{v:.2f}" for v in vals) + f" | {np.mean(vals):.2f} |")
        ratio = [results[s]["improved preset"]["rmse_after_5s_mm"] / results[s]["cgmres preset"]["rmse_after_5s_mm"]
                 for s in seeds]
        lines.append(f"\nimproved preset / cgmres preset over the Dryden seeds: worst {max(ratio):.3f}")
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
