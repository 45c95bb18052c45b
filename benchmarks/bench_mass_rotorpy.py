"""Mass mismatch ±30 % on rotorpy for C/GMRES with the [p, v, d] Kalman filter (docs/rotorpy.md; a script, not a test).

Each run flies the paper's lissajous (30 s) on rotorpy (issue-10 vehicle, no
wind) whose mass is the model's × U(0.7, 1.3) (inertia unchanged; numpy
``default_rng(seed)``); the controller keeps the nominal model. Reported per
configuration: runs ending ``ok`` and not ``degraded``, and the RMSE after 5 s
median / p90 / worst. Configurations: the ``offset-free`` preset
(``quadmpc.quadrotor.presets``; ``cgmres preset`` and ``improved preset``, built for the
*nominal* plant) and, as before, ``cgmres 100 Hz+KF`` (100 Hz, RK4, paper
weights, filter at 4 rad/s, drag in the filter only).

Usage::

    .venv/bin/python benchmarks/bench_mass_rotorpy.py [--runs 200] [--seed 0] [--json FILE]
"""

from __future__ import annotations

import argparse
import json
import time

import numpy as np

from bench_estimator import fly  # noqa: E402  (same folder)
from quadmpc.quadrotor.controllers import ControllerConfig  # noqa: E402
from quadmpc.quadrotor.estimation import estimator_for_plant  # noqa: E402
from quadmpc.engine.io import atomic_write_text, strict_json  # noqa: E402
from quadmpc.quadrotor.params import VehicleParams  # noqa: E402
from quadmpc.quadrotor.presets import preset_config  # noqa: E402


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--runs", type=int, default=200)
    parser.add_argument("--seed", type=int, default=0)
    parser.add_argument("--duration", type=float, default=30.0)
    parser.add_argument("--json", default=None)
    args = parser.parse_args()

    from quadmpc.quadrotor.rotorpy.plant import RotorpyPlant

    scales = np.random.default_rng(args.seed).uniform(0.7, 1.3, args.runs)
    model = VehicleParams()
    nominal = RotorpyPlant(outer_dt=0.01)
    configs = {
        "cgmres preset": preset_config("offset-free", nominal),
        "improved preset": preset_config("offset-free", nominal, name="improved"),
        "cgmres 100 Hz+KF": ControllerConfig(name="cgmres", rate=100.0, discretization="rk4",
                                             estimator=estimator_for_plant(nominal, 4.0)),
    }
    rows: dict = {label: [] for label in configs}
    t0 = time.perf_counter()
    for i, scale in enumerate(scales):
        stepper = RotorpyPlant(params=model.scaled(float(scale), 1.0), outer_dt=0.01).compile()
        for label, config in configs.items():
            row = fly(config, stepper, args.duration)
            row["mass_scale"] = float(scale)
            rows[label].append(row)
        if (i + 1) % 20 == 0:
            print(f"{i + 1}/{args.runs} runs, {time.perf_counter() - t0:.0f} s", flush=True)
    summary = {}
    for label, rs in rows.items():
        rmse = np.array([r["rmse_after_5s_mm"] for r in rs])
        good = sum(r["status"] == "ok" and not r["degraded"] for r in rs)
        summary[label] = {"runs": len(rs), "ok": good, "median_mm": float(np.median(rmse)),
                          "p90_mm": float(np.percentile(rmse, 90)), "worst_mm": float(np.max(rmse)),
                          "worst_mass_scale": rs[int(np.argmax(rmse))]["mass_scale"],
                          "max_rotor_saturation_share": max(r["rotor_saturation_share"] or 0.0 for r in rs)}
        s = summary[label]
        print(f"{label:15s} ok and not degraded {s['ok']}/{s['runs']}  RMSE after 5 s median {s['median_mm']:.2f} / p90 "
              f"{s['p90_mm']:.2f} / worst {s['worst_mm']:.2f} mm (mass × {s['worst_mass_scale']:.3f}); "
              f"max rotor saturation share {s['max_rotor_saturation_share']:.3g}")
    print(f"{time.perf_counter() - t0:.0f} s wall")
    if args.json:
        atomic_write_text(args.json, json.dumps(strict_json({"summary": summary, "runs": rows}), indent=2) + "\n")


if __name__ == "__main__":
    main()
