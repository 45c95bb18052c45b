"""Benchmark of the closed-loop simulator (a script, not a test).

Times a 30 s lissajous run on the rigid-body plant (attitude PID and RK4 at
1 kHz, 100 inner steps per 0.1 s outer period, one native call per period)
and prints the wall time of the closed loop (``SimResult.sim_wall_s``:
controller updates + plant kernel + bookkeeping, compilation excluded), the
real-time factor and the position RMSE after 5 s. Target: <= 0.3 s wall for
30 s simulated.

The controller is any registered one (default ``improved`` at N = 10).

Usage::

    .venv/bin/python benchmarks/bench_sim.py [--controller improved|smc|...]
        [--duration 30] [--repeat 5] [--plant rigid_body|point_mass]
"""

from __future__ import annotations

import argparse
import statistics
import time

import numpy as np

from quadmpc.quadrotor.controllers import ControllerConfig, make_controller
from quadmpc.quadrotor.names import CONTROLLER_NAMES
from quadmpc.quadrotor.params import VehicleParams
from quadmpc.quadrotor.plants import PointMassPlant, RigidBodyPlant
from quadmpc.quadrotor.references import Lissajous
from quadmpc.quadrotor.sim import simulate

def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--controller", choices=CONTROLLER_NAMES, default="improved")
    parser.add_argument("--plant", choices=("rigid_body", "point_mass"), default="rigid_body")
    parser.add_argument("--duration", type=float, default=30.0)
    parser.add_argument("--repeat", type=int, default=5)
    args = parser.parse_args()

    t_build = time.perf_counter()
    plant = (RigidBodyPlant() if args.plant == "rigid_body" else PointMassPlant()).compile()
    controller = make_controller(ControllerConfig(name=args.controller, horizon=10))
    label = f"{args.controller} N=10"
    build_s = time.perf_counter() - t_build
    reference = Lissajous()

    walls, result = [], None
    for _ in range(max(1, args.repeat)):
        result = simulate(controller, reference, plant, duration=args.duration)
        walls.append(result.sim_wall_s)
    metrics = result.metrics()

    # The plant kernel alone: one outer period (100 inner RK4 steps + PID).
    x = plant.initial_state(np.zeros(6))
    inner = plant.initial_inner_state(x)
    row = np.zeros(10)
    u = np.array([0.1, -0.1, VehicleParams().hover_force])
    n_calls = 2000
    t0 = time.perf_counter()
    for _ in range(n_calls):
        plant.advance_into(x.copy(), inner.copy(), u, 0.0, None, row)
    kernel_us = (time.perf_counter() - t0) / n_calls * 1e6

    wall = min(walls)
    print(f"plant              : {plant.name}, inner step {plant.inner_dt * 1e3:g} ms, "
          f"{plant.n_inner} steps per {plant.outer_dt:g} s period")
    print(f"controller         : {label}")
    print(f"build/load (untimed): {build_s:.2f} s")
    print(f"status             : {result.status.value} {result.message}")
    print(f"simulated          : {args.duration:g} s, {len(result)} controller updates")
    print(f"wall (closed loop) : best {wall:.4f} s, median {statistics.median(walls):.4f} s over {len(walls)} runs")
    print(f"real-time factor   : {args.duration / wall:.0f}x")
    print(f"per period         : {wall / len(result) * 1e6:.1f} us total, plant kernel {kernel_us:.1f} us, "
          f"controller median {metrics['median_update_us']:.1f} us")
    print(f"position RMSE > 5 s: {metrics['rmse_after_5s_m'] * 1e3:.3f} mm "
          f"(whole run {metrics['rmse_m'] * 1e3:.2f} mm, max {metrics['max_error_m'] * 1e3:.1f} mm)")
    print(f"target <= 0.3 s    : {'met' if wall <= 0.3 else 'NOT met'}")


if __name__ == "__main__":
    main()
