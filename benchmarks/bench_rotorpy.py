"""Issue 10's table on the rotorpy plant (a script, not a test).

Flies the paper's lissajous for 30 s (RMSE and max error after 5 s) with
each controller on quadmpc's compiled copy of rotorpy's Multirotor
(:class:`quadmpc.quadrotor.rotorpy.plant.RotorpyPlant`: the ``paper-hummingbird`` vehicle,
``cmd_ctatt`` at 1 kHz, 5 ms motors, rotorpy's aerodynamics), in three winds
— none, a constant 2 m/s along x, rotorpy's Dryden turbulence about that mean
with σ = (1, 1, 0.5) m/s (calibrated, see quadmpc/quadrotor/rotorpy/wind.py; one
flight per ``--seeds`` value) — and on quadmpc's own rigid plant without
wind. ``rotorpy-se3`` is rotorpy's own SE3Control at 1 kHz (on
``RotorpyPlant(thrust="projected")``, i.e. exactly rotorpy's SE3 +
``cmd_ctatt`` loop).

It also times the plants alone (wall time per simulated second: the
compiled rotorpy plant, quadmpc's rigid plant, and rotorpy's own
``Multirotor.step`` over a short stretch).

Writes everything to a JSON file (atomically) and prints a Markdown table.

Usage::

    .venv/bin/python benchmarks/bench_rotorpy.py [--out build/reports/bench_rotorpy.json]
        [--controllers cgmres mcgmres ipopt improved smc rotorpy-se3] [--seeds 0 1 2] [--duration 30]
        [--vehicle paper-hummingbird|paper-hummingbird-noaero]
"""

from __future__ import annotations

import argparse
import json
import math
import time
from pathlib import Path

import numpy as np

from quadmpc.quadrotor.controllers import ControllerConfig, make_controller
from quadmpc.engine.io import atomic_write_text, strict_json
from quadmpc.quadrotor.params import VehicleParams
from quadmpc.quadrotor.plants import RigidBodyPlant
from quadmpc.quadrotor.references import Lissajous
from quadmpc.quadrotor.rotorpy.adapter import RotorpySE3
from quadmpc.quadrotor.rotorpy.plant import RotorpyPlant
from quadmpc.quadrotor.rotorpy.vehicle import VEHICLE_NAMES, quad_params, vehicle_preset
from quadmpc.quadrotor.rotorpy.wind import WindSpec
from quadmpc.quadrotor.sim import simulate

CONTROLLERS = ("cgmres", "mcgmres", "ipopt", "improved", "smc", "rotorpy-se3")


def _row(result) -> dict:
    m = result.metrics()
    late = result.t >= 5.0 - 1e-9
    err = np.linalg.norm(result.position_error, axis=1)
    run = result.info.get("plant_run", {})
    return {
        "status": result.status.value,
        "rmse_after_5s_mm": 1e3 * m["rmse_after_5s_m"],
        "max_error_after_5s_mm": 1e3 * float(np.max(err[late])) if late.any() else math.nan,
        "fallback_rate": m["fallback_rate"],
        "rotor_saturation_share": m["rotor_saturation_share"],
        "degraded": m["degraded"],
        "wind_mean": run.get("wind_mean"),
        "wind_std": run.get("wind_std"),
        "sim_wall_s": result.sim_wall_s,
    }


def _fly(name: str, wind: WindSpec | None, vehicle: str, duration: float) -> dict:
    reference = Lissajous()
    if name == "rotorpy-se3":
        if wind is None:
            return {}
        plant = RotorpyPlant(vehicle=vehicle_preset(vehicle), wind=wind, outer_dt=1e-3, thrust="projected")
        controller = RotorpySE3(reference, vehicle=vehicle_preset(vehicle))
    else:
        controller = make_controller(ControllerConfig(name=name))
        plant = RigidBodyPlant() if wind is None else RotorpyPlant(vehicle=vehicle_preset(vehicle), wind=wind)
    return _row(simulate(controller, reference, plant.compile(), duration))


def _plant_timing(vehicle: str) -> dict:
    """Wall time per simulated second of the plants alone (hover-ish command, no controller)."""
    out = {}
    u = np.array([0.1, -0.1, VehicleParams().hover_force])
    for label, plant in (("rotorpy_plant", RotorpyPlant(vehicle=vehicle_preset(vehicle))), ("rigid_plant", RigidBodyPlant())):
        stepper = plant.compile()
        x = stepper.initial_state(np.zeros(6))
        inner = stepper.initial_inner_state(x)
        row = np.zeros(10)
        n = 300  # 30 s of 0.1 s periods
        t0 = time.perf_counter()
        for _ in range(n):
            stepper.advance_into(x, inner, u, 0.0, None, row)
        out[f"{label}_wall_per_sim_s"] = (time.perf_counter() - t0) / (n * plant.outer_dt)
    from rotorpy.vehicles.multirotor import Multirotor
    from scipy.spatial.transform import Rotation

    plant = RotorpyPlant(vehicle=vehicle_preset(vehicle))
    s = plant.initial_rotorpy_state(plant.initial_state(np.zeros(6)))
    state = {"x": s[0:3], "v": s[3:6], "q": s[6:10], "w": s[10:13], "wind": np.zeros(3), "rotor_speeds": s[13:17]}
    mr = Multirotor(quad_params(plant.params, plant.vehicle), control_abstraction="cmd_ctatt")
    control = {"cmd_thrust": float(np.linalg.norm(u)), "cmd_q": Rotation.identity().as_quat()}
    steps = 500
    t0 = time.perf_counter()
    for _ in range(steps):
        state = mr.step(state, control, 1e-3)
    out["rotorpy_multirotor_step_wall_per_sim_s"] = (time.perf_counter() - t0) / (steps * 1e-3)
    return out


def _mean(values):
    vals = [v for v in values if v is not None and math.isfinite(v)]
    return float(np.mean(vals)) if vals else math.nan


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--out", default="build/reports/bench_rotorpy.json")
    parser.add_argument("--controllers", nargs="+", choices=CONTROLLERS, default=list(CONTROLLERS))
    parser.add_argument("--seeds", nargs="+", type=int, default=[0, 1, 2], help="Dryden gust seeds (one flight each)")
    parser.add_argument("--duration", type=float, default=30.0)
    parser.add_argument("--vehicle", choices=VEHICLE_NAMES, default="paper-hummingbird")
    args = parser.parse_args()

    scenarios = {"none": [WindSpec()], "constant": [WindSpec(kind="constant", mean=(2.0, 0.0, 0.0))],
                 "dryden": [WindSpec(kind="dryden", mean=(2.0, 0.0, 0.0), sigma=(1.0, 1.0, 0.5), seed=s)
                            for s in args.seeds],
                 "own_rigid": [None]}
    report = {"duration_s": args.duration, "vehicle": vehicle_preset(args.vehicle).to_dict(), "vehicle_name": args.vehicle,
              "dryden_seeds": args.seeds, "runs": {}, "timing": _plant_timing(args.vehicle)}
    for name in args.controllers:
        report["runs"][name] = {}
        for key, winds in scenarios.items():
            rows = [_fly(name, w, args.vehicle, args.duration) for w in winds]
            rows = [r for r in rows if r]
            if not rows:
                continue
            report["runs"][name][key] = {
                "flights": rows,
                "rmse_after_5s_mm": _mean([r["rmse_after_5s_mm"] for r in rows]),
                "max_error_after_5s_mm": _mean([r["max_error_after_5s_mm"] for r in rows]),
                "fallback_rate": _mean([r["fallback_rate"] for r in rows]),
                "rotor_saturation_share": _mean([r["rotor_saturation_share"] for r in rows]),
                "statuses": sorted({r["status"] for r in rows}),
            }
            print(f"{name:12s} {key:9s} RMSE>5s {report['runs'][name][key]['rmse_after_5s_mm']:8.2f} mm "
                  f"(max {report['runs'][name][key]['max_error_after_5s_mm']:7.1f}) "
                  f"{[round(r['rmse_after_5s_mm'], 1) for r in rows]} wall {[round(r['sim_wall_s'], 2) for r in rows]}",
                  flush=True)
    out = Path(args.out)
    out.parent.mkdir(parents=True, exist_ok=True)
    atomic_write_text(out, json.dumps(strict_json(report), indent=2) + "\n")

    def cell(name: str, key: str) -> str:
        r = report["runs"][name].get(key)
        if r is None:
            return "–"
        text = f"{r['rmse_after_5s_mm']:.3g} ({r['max_error_after_5s_mm']:.3g})"
        if name == "improved" and r["fallback_rate"] and r["fallback_rate"] > 0:
            text += f", ζ_aux at {100 * r['fallback_rate']:.0f} %"
        if r["rotor_saturation_share"] and r["rotor_saturation_share"] > 0:
            text += f", sat. {100 * r['rotor_saturation_share']:.1f} %"
        if r["statuses"] != ["ok"]:
            text += f" [{', '.join(r['statuses'])}]"
        return text

    print("\n| controller | no wind | constant wind 2 m/s (x) | Dryden, mean 2 m/s, σ (1, 1, 0.5) m/s, "
          f"mean of seeds {args.seeds} | own rigid plant, no wind |")
    print("|---|---|---|---|---|")
    for name in args.controllers:
        print(f"| {name} | " + " | ".join(cell(name, k) for k in ("none", "constant", "dryden", "own_rigid")) + " |")
    t = report["timing"]
    print(f"\nplant alone, wall s per simulated s: rotorpy plant {t['rotorpy_plant_wall_per_sim_s']:.4f}, rigid plant "
          f"{t['rigid_plant_wall_per_sim_s']:.4f}, rotorpy Multirotor.step {t['rotorpy_multirotor_step_wall_per_sim_s']:.2f}")
    print(f"wrote {out}")


if __name__ == "__main__":
    main()
