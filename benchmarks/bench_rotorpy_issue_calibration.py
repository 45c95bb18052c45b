"""Issue 10's Dryden calibration, reproduced (a script, not a test).

Issue 10 flew rotorpy's ``DrydenGust`` from rest (its filter starts at zero)
with the σ handed to it scaled by ~150 (until one flight's measured gust had
σ ≈ (1, 1, 0.5) m/s). This script builds that wind — rotorpy's recursion
(:func:`quadmpc.quadrotor.rotorpy.wind.dryden_filter`), U(−1, 1) noise per seed, σ × 150,
no burn-in, mean 2 m/s along x — plays it on the rotorpy plant
(``PlantStepper.play_wind``) and prints RMSE / max error after 5 s, the
measured gust standard deviation per flight, and writes JSON. Compare with
``bench_rotorpy.py``, whose turbulence has stationary σ = (1, 1, 0.5) exactly
(scale ≈ 97 at 1 ms, burn-in; see quadmpc/quadrotor/rotorpy/wind.py).

Usage::

    .venv/bin/python benchmarks/bench_rotorpy_issue_calibration.py [--seeds 0 1 2 3 4]
        [--controllers cgmres smc] [--out build/reports/bench_rotorpy_issue_calibration.json]
"""

from __future__ import annotations

import argparse
import json
from pathlib import Path

import numpy as np
from scipy.signal import lfilter

from quadmpc.quadrotor.controllers import ControllerConfig, make_controller
from quadmpc.engine.io import atomic_write_text, strict_json
from quadmpc.quadrotor.rotorpy.plant import RotorpyPlant
from quadmpc.quadrotor.rotorpy.wind import dryden_filter, dryden_scale_lengths
from quadmpc.quadrotor.sim import simulate

SCALE = 150.0
DT = 1e-3


def issue_wind(seed: int, n: int) -> np.ndarray:
    """Mean (2, 0, 0) m/s + rotorpy's Dryden gust from rest, σ = 150 × (1, 1, 0.5), shape (n, 3)."""
    noise = np.random.default_rng(seed).uniform(-1.0, 1.0, (n, 3))
    wind = np.tile([2.0, 0.0, 0.0], (n, 1))
    for axis, (length, sigma) in enumerate(zip(dryden_scale_lengths(2.0), (1.0, 1.0, 0.5))):
        b, a = dryden_filter(length, SCALE * sigma, DT)
        wind[:, axis] += lfilter(b, a, noise[:, axis])
    return wind


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--seeds", nargs="+", type=int, default=[0, 1, 2, 3, 4])
    parser.add_argument("--controllers", nargs="+", default=["cgmres", "smc"])
    parser.add_argument("--duration", type=float, default=30.0)
    parser.add_argument("--out", default="build/reports/bench_rotorpy_issue_calibration.json")
    args = parser.parse_args()
    stepper = RotorpyPlant().compile()
    n = int(round(args.duration / DT))
    report = {"scale": SCALE, "seeds": args.seeds, "runs": {}}
    for name in args.controllers:
        rows = []
        for seed in args.seeds:
            wind = issue_wind(seed, n)
            stepper.play_wind(wind)
            config = ControllerConfig(name=name)
            result = simulate(make_controller(config), config.reference, stepper, args.duration)
            late = result.t >= 5.0 - 1e-9
            err = np.linalg.norm(result.position_error, axis=1)
            rows.append({"seed": seed, "status": result.status.value,
                         "rmse_after_5s_mm": 1e3 * result.metrics()["rmse_after_5s_m"],
                         "max_error_after_5s_mm": 1e3 * float(np.max(err[late])),
                         "gust_std_measured": wind.std(axis=0).tolist()})
        report["runs"][name] = rows
        rmse = [r["rmse_after_5s_mm"] for r in rows]
        print(f"{name}: RMSE after 5 s {min(rmse):.1f}–{max(rmse):.1f} mm, mean {np.mean(rmse):.1f}; per seed "
              + ", ".join(f"{r['seed']}: {r['rmse_after_5s_mm']:.1f} ({r['max_error_after_5s_mm']:.0f}), "
                          f"σ {np.round(r['gust_std_measured'], 2).tolist()}" for r in rows))
    stepper.play_wind(None)
    out = Path(args.out)
    out.parent.mkdir(parents=True, exist_ok=True)
    atomic_write_text(out, json.dumps(strict_json(report), indent=2) + "\n")
    print(f"wrote {out}")


if __name__ == "__main__":
    main()
