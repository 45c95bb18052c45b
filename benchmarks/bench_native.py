"""Native loader benchmark: call overhead and build/cache times.

    python benchmarks/bench_native.py

1. One call of a small compiled function (the 6-state point-mass ẋ) from
   Python through the native loader vs the same function through
   ``casadi.Function`` (median of many calls, µs).
2. Cold build of the C/GMRES kernels (N = 5, 10, 15) into an empty cache
   directory, then the cache-hit time of the same builds (s).
"""

from __future__ import annotations

import argparse
import tempfile
import time

import numpy as np

from quadmpc.engine import native
from quadmpc.engine.codegen import KernelSpec
from quadmpc.quadrotor.model import point_mass_function
from quadmpc.quadrotor.ocp import Ocp
from quadmpc.quadrotor.params import VehicleParams
from quadmpc.quadrotor.solvers.cgmres import kernel_spec
from quadmpc.quadrotor.aux_law import SmcSettings


def _median_call_us(fn, args, n):
    samples = np.empty(n)
    for i in range(n):
        t0 = time.perf_counter_ns()
        fn(*args)
        samples[i] = time.perf_counter_ns() - t0
    return float(np.median(samples)) / 1e3


def main(argv=None):
    ap = argparse.ArgumentParser(description="native loader benchmark")
    ap.add_argument("--calls", type=int, default=100000)
    args = ap.parse_args(argv)
    f = point_mass_function(VehicleParams())
    x = np.array([0.1, 0.2, 0.3, 0.0, 0.1, 0.0])
    u = np.array([0.0, 0.0, 11.0])
    with tempfile.TemporaryDirectory() as tmp:
        lib = native.build(KernelSpec("bench_call", (f,)), build_dir=tmp)
        nf = lib.function("point_mass")
        np.testing.assert_allclose(nf(x, u)[0], np.array(f(x, u)).ravel(), atol=1e-14)
        nat = _median_call_us(nf, (x, u), args.calls)
        cas = _median_call_us(f, (x, u), max(args.calls // 20, 1000))
        print(f"call point_mass (2 inputs): native {nat:.2f} µs, casadi.Function {cas:.1f} µs, ratio {cas / nat:.0f}x")
        specs = [kernel_spec(Ocp(horizon=N), SmcSettings()) for N in (5, 10, 15)]
        t0 = time.perf_counter()
        for s in specs:
            r = native.build(s, build_dir=tmp).report
            print(f"  cold build {s.name}: {r.seconds:.2f} s")
        cold = time.perf_counter() - t0
        t0 = time.perf_counter()
        for s in specs:
            action = native.build(s, build_dir=tmp).report.action
            if action != "reused":
                raise RuntimeError(f"{s.name}: expected a cache hit on the second build, got {action!r}")
        hit = time.perf_counter() - t0
        print(f"C/GMRES kernels N=5,10,15: cold build {cold:.2f} s, cache hit {hit:.3f} s (generation and compilation skipped)")


if __name__ == "__main__":
    main()
