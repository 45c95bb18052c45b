"""Noisy, late measurements on rotorpy: every controller with and without delay compensation (a script, not a test).

Per seed, the scenario of one ``quadmpc track`` command (paper vehicle, rotorpy
plant, lissajous, RMSE after 5 s)::

    quadmpc track --plant rotorpy --controller cgmres --preset offset-free --compare improved smc se3 \\
        --mocap-noise 0.001 0.02 --latency 0.01 --seed SEED [--compensate-latency 0]

once as written (every controller compensates the stated 10 ms) and once
with ``--compensate-latency 0`` (none does: rotorpy's SE3 as it ships). The
flights go through the same functions as the command (``TrackSettings``,
``run_track``, ``track_summary``).

Usage::

    .venv/bin/python benchmarks/bench_latency.py [--duration 30] [--seeds 0 1 2] [--json docs/data/bench_latency.json]
"""

from __future__ import annotations

import argparse
import json
import platform
import time

from quadmpc.engine.io import atomic_write_text, strict_json
from quadmpc.experiments.config import TrackSettings
from quadmpc.experiments.track import run_track, track_summary

CONTROLLERS = ("cgmres", "improved", "smc", "se3")
NOISE = (0.001, 0.02)
LATENCY = 0.01


def command(seed: int, duration: float, compensate: bool) -> str:
    """The ``quadmpc track`` command of one flight set."""
    return (f"quadmpc track --plant rotorpy --controller cgmres --preset offset-free --compare improved smc se3 "
            f"--duration {duration:g} --mocap-noise {NOISE[0]:g} {NOISE[1]:g} --latency {LATENCY:g} --seed {seed}"
            + ("" if compensate else " --compensate-latency 0"))


def fly(seed: int, duration: float, compensate: bool) -> dict:
    """RMSE and max error after 5 s (m) and status of every controller of one command."""
    keys = dict(plant="rotorpy", controller=CONTROLLERS[0], compare=CONTROLLERS[1:], preset="offset-free",
                duration=duration, mocap_noise=NOISE, latency=LATENCY, seed=seed)
    if not compensate:
        keys["compensate_latency"] = 0.0
    settings = TrackSettings.from_keys(**keys)
    summary = track_summary(run_track(settings), None)
    runs = summary["runs"]
    return {name: {"status": runs[name]["status"], "rmse_after_5s_m": runs[name]["rmse_after_5s_m"],
                   "max_error_m": runs[name]["max_error_m"]} for name in CONTROLLERS}


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--duration", type=float, default=30.0)
    parser.add_argument("--seeds", type=int, nargs="+", default=[0, 1, 2])
    parser.add_argument("--json", default=None)
    args = parser.parse_args()
    rows = []
    for seed in args.seeds:
        for compensate in (True, False):
            t0 = time.perf_counter()
            result = fly(seed, args.duration, compensate)
            rows.append({"seed": seed, "compensated": compensate, "command": command(seed, args.duration, compensate),
                         "runs": result, "wall_s": time.perf_counter() - t0})
            cells = "  ".join(f"{n} {1e3 * r['rmse_after_5s_m']:.2f}" for n, r in result.items())
            print(f"seed {seed} {'compensated' if compensate else 'uncompensated':13s} {cells} mm", flush=True)
    doc = {"duration_s": args.duration, "mocap_noise": list(NOISE), "latency_s": LATENCY,
           "controllers": list(CONTROLLERS), "machine": {"python": platform.python_version()}, "rows": rows}
    if args.json:
        atomic_write_text(args.json, json.dumps(strict_json(doc), indent=1) + "\n")


if __name__ == "__main__":
    main()
