"""Campaigns on rotorpy with the offset-free estimator (issue 10; a script, not a test).

``quadmpc sweep --plant rotorpy`` flies the registry's controllers; the
estimator configurations of issue 10 (quadmpc.estimation, tuned by
``benchmarks/bench_estimator.py``) are not registry names, so this script
flies them through the same scenario code (:func:`quadmpc.faults.
fault_scenario` / :func:`quadmpc.faults.run_scenario`, seeds from
:func:`quadmpc.sweep.run_seed`, metrics and the degraded rule from
:func:`quadmpc.results.compute_metrics`) on a local Dask cluster.

Configurations (as in bench_estimator.py):

``cgmres+KF``
    cgmres (Lyapunov check off), 100 Hz updates, RK4 prediction, the
    [p, v, d] Kalman filter at 4 rad/s with rotorpy's force lag 0.05 s, its
    linear rotor drag D = 4 ω_hover (k_d, k_d, k_z) and thrust limit 19.99 N.
``improved+KF``
    the same with the strict Lyapunov check.

Usage::

    .venv/bin/python benchmarks/campaign_rotorpy.py [--scenario mass-mismatch] [--runs 200]
        [--rotorpy-wind none|constant|dryden] [--workers 2] [--out build/reports/campaign_rotorpy.json]
"""

from __future__ import annotations

import argparse
import json
import time
from pathlib import Path

import numpy as np

from quadmpc.io import atomic_write_text, strict_json

CONFIGS = ("cgmres+KF", "improved+KF")


def _config(label: str):
    from quadmpc.controllers import ControllerConfig
    from quadmpc.estimation import EstimatorSettings
    from quadmpc.params import VehicleParams
    from quadmpc.rotorpy.vehicle import RotorpyVehicle, hover_rotor_speed

    vehicle = RotorpyVehicle()
    w = 4.0 * hover_rotor_speed(VehicleParams(), vehicle)
    kf = EstimatorSettings(bandwidth=4.0, lag=0.05, drag=(w * vehicle.k_d, w * vehicle.k_d, w * vehicle.k_z),
                           max_thrust=vehicle.max_thrust)
    name = {"cgmres+KF": "cgmres", "improved+KF": "improved"}[label]
    return ControllerConfig(name=name, estimator=kf, rate=100.0, discretization="rk4")


def run(label: str, scenario: str, seed: int, wind: str) -> dict:
    """One flight; returns its record (JSON types)."""
    from quadmpc.faults import fault_scenario, run_scenario
    from quadmpc.rotorpy.wind import WindSpec

    t0 = time.perf_counter()
    spec = WindSpec(kind=wind, mean=(2.0, 0.0, 0.0), sigma=(1.0, 1.0, 0.5), seed=seed)
    try:
        result = run_scenario(fault_scenario(scenario, seed=seed), _config(label), plant="rotorpy", rotorpy_wind=spec)
        m = result.metrics()
        return strict_json({"config": label, "seed": seed, "status": result.status.value, "message": result.message,
                            "mass_scale": result.info["scenario"].get("mass_scale"),
                            "rmse_after_5s_m": m["rmse_after_5s_m"], "max_error_m": m["max_error_m"],
                            "degraded": m["degraded"], "rotor_saturation_share": m["rotor_saturation_share"],
                            "fallback_rate": m["fallback_rate"], "bound_violations": m["bound_violations"],
                            "wall_s": time.perf_counter() - t0})
    except Exception as exc:  # noqa: BLE001 - a failed run is data
        return {"config": label, "seed": seed, "status": "error", "message": f"{type(exc).__name__}: {exc}",
                "wall_s": time.perf_counter() - t0}


def main() -> None:
    from quadmpc.sweep import run_seed

    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--scenario", default="mass-mismatch")
    parser.add_argument("--runs", type=int, default=200)
    parser.add_argument("--configs", nargs="+", choices=CONFIGS, default=list(CONFIGS))
    parser.add_argument("--rotorpy-wind", choices=("none", "constant", "dryden"), default="none")
    parser.add_argument("--seed", type=int, default=0, help="master seed (run i: quadmpc.sweep.run_seed(seed, i))")
    parser.add_argument("--workers", type=int, default=2)
    parser.add_argument("--out", default="build/reports/campaign_rotorpy.json")
    args = parser.parse_args()

    from dask.distributed import Client, LocalCluster

    seeds = [run_seed(args.seed, i) for i in range(args.runs)]
    t0 = time.perf_counter()
    with LocalCluster(n_workers=args.workers, threads_per_worker=1, processes=True) as cluster, Client(cluster) as client:
        futures = [client.submit(run, label, args.scenario, s, args.rotorpy_wind, pure=False)
                   for label in args.configs for s in seeds]
        records = client.gather(futures)
    wall = time.perf_counter() - t0
    summary = {}
    for label in args.configs:
        recs = [r for r in records if r["config"] == label]
        ok = [r for r in recs if r["status"] == "ok" and not r.get("degraded") and r.get("bound_violations") == 0]
        rmse = np.array([r["rmse_after_5s_m"] for r in recs if r.get("rmse_after_5s_m") is not None])
        summary[label] = {
            "runs": len(recs), "successes": len(ok), "statuses": sorted({r["status"] for r in recs}),
            "degraded": sum(bool(r.get("degraded")) for r in recs),
            "rmse_after_5s_mm": {"median": 1e3 * float(np.median(rmse)), "p90": 1e3 * float(np.percentile(rmse, 90)),
                                 "worst": 1e3 * float(np.max(rmse))} if rmse.size else None,
            "fallback_rate_mean": float(np.mean([r["fallback_rate"] for r in recs if r.get("fallback_rate") is not None]
                                                or [float("nan")])),
            "rotor_saturation_share_max": max((r.get("rotor_saturation_share") or 0.0) for r in recs),
        }
        s = summary[label]
        print(f"{label}: {s['successes']}/{s['runs']} successes, statuses {s['statuses']}, degraded {s['degraded']}, "
              f"RMSE after 5 s median/p90/worst {s['rmse_after_5s_mm']}, fallback {s['fallback_rate_mean']:.3f}")
    out = Path(args.out)
    out.parent.mkdir(parents=True, exist_ok=True)
    atomic_write_text(out, json.dumps(strict_json({"args": vars(args), "wall_s": wall, "summary": summary,
                                                   "records": records}), indent=2) + "\n")
    print(f"{len(records)} runs in {wall:.1f} s; wrote {out}")


if __name__ == "__main__":
    main()
