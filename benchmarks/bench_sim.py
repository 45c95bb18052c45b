"""Benchmark of the closed-loop simulator (a script, not a test).

Times a 30 s lissajous run on the rigid-body plant (attitude PID and RK4 at
1 kHz, 100 inner steps per 0.1 s outer period, one native call per period)
and prints the wall time of the closed loop (``SimResult.sim_wall_s``:
controller updates + plant kernel + bookkeeping, compilation excluded), the
real-time factor and the position RMSE after 5 s. Target: <= 0.3 s wall for
30 s simulated.

The controller is the improved C/GMRES (``CgmresController`` with
``Ocp(horizon=10)``) when :mod:`quadmpc.solvers.cgmres` imports, else a PD
law with feed-forward; ``--controller`` forces one.

Usage::

    .venv/bin/python benchmarks/bench_sim.py [--controller auto|pd|cgmres]
        [--duration 30] [--repeat 5] [--plant rigid_body|point_mass]
"""

from __future__ import annotations

import argparse
import statistics
import time

import numpy as np

from quadmpc.controller import Controller
from quadmpc.params import VehicleParams
from quadmpc.plants import PointMassPlant, RigidBodyPlant
from quadmpc.references import Lissajous, Reference
from quadmpc.sim import simulate

U_MIN = np.array([-8.0, -8.0, 2.0])
U_MAX = np.array([8.0, 8.0, 22.0])


class PdController(Controller):
    """``u = m (a_r + g e3) − K_p e_p − K_d e_v`` clipped to the default box.

    The same law as the test controller of ``tests/test_sim.py``
    (closed-loop poles at ω = 2 rad/s, ζ = 0.9). The reference samples at the
    controller instants are precomputed in ``reset`` so that the benchmark
    measures the simulator rather than CasADi's per-call overhead.
    """

    name = "pd"

    def __init__(self, reference: Reference, params: VehicleParams = VehicleParams(), dt: float = 0.1,
                 omega: float = 2.0, zeta: float = 0.9, duration: float = 30.0) -> None:
        super().__init__()
        self._reference = reference
        self._params = params
        self._dt = dt
        self._kp = params.mass * omega**2
        self._kd = params.mass * 2.0 * zeta * omega
        self._duration = duration
        self._t0 = 0.0
        self._table = None

    @property
    def dt(self) -> float:
        return self._dt

    @property
    def u_min(self) -> np.ndarray:
        return U_MIN

    @property
    def u_max(self) -> np.ndarray:
        return U_MAX

    def reset(self, x0, t0: float = 0.0) -> None:
        self._records.clear()
        self._t0 = t0
        n = int(round(self._duration / self._dt)) + 2
        ref = self._reference.evaluate(t0 + self._dt * np.arange(n))
        ff = self._params.mass * (ref.a + np.array([0.0, 0.0, self._params.gravity]))
        self._table = (ref.p, ref.v, ff)

    def step(self, t: float, x) -> np.ndarray:
        start = time.perf_counter_ns()
        k = int(round((t - self._t0) / self._dt))
        p, v, ff = self._table
        u = ff[k] - self._kp * (x[:3] - p[k]) - self._kd * (x[3:] - v[k])
        np.clip(u, U_MIN, U_MAX, out=u)
        elapsed = time.perf_counter_ns() - start
        self._records.append(t, np.nan, 0, 0, 0, elapsed, elapsed)
        return u

    def describe(self) -> dict:
        return {"controller": self.name, "kp": self._kp, "kd": self._kd}


def make_controller(kind: str, duration: float):
    """The controller to benchmark and its label (compilation happens here, untimed)."""
    if kind in ("auto", "cgmres"):
        try:
            from quadmpc.ocp import Ocp
            from quadmpc.solvers.cgmres import CgmresController, CgmresSettings
        except ImportError as exc:
            if kind == "cgmres":
                raise
            print(f"(quadmpc.solvers.cgmres unavailable: {exc}; using the PD controller)")
        else:
            return CgmresController(CgmresSettings(ocp=Ocp(horizon=10))), "cgmres N=10"
    return PdController(Lissajous(), duration=duration), "pd"


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--controller", choices=("auto", "pd", "cgmres"), default="auto")
    parser.add_argument("--plant", choices=("rigid_body", "point_mass"), default="rigid_body")
    parser.add_argument("--duration", type=float, default=30.0)
    parser.add_argument("--repeat", type=int, default=5)
    args = parser.parse_args()

    t_build = time.perf_counter()
    plant = (RigidBodyPlant() if args.plant == "rigid_body" else PointMassPlant()).compile()
    controller, label = make_controller(args.controller, args.duration)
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
