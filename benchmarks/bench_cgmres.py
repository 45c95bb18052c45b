"""Per-update time and tracking of the C/GMRES controller on the point-mass plant.

Point-mass plant (integrated exactly), paper lissajous, 30 s, Δt = δ = 0.1 s,
bounds on, Lyapunov check off (pure NMPC) unless ``--lyapunov`` says
otherwise. Prints, for each N: the median native kernel time of the fused
update, the median ``step()`` time from Python, the Python-driver median,
and the position RMSE after t = 5 s.

    python benchmarks/bench_cgmres.py --N 5 10 15 --kmax 5
"""

from __future__ import annotations

import argparse
import json

import numpy as np

from quadmpc.engine.io import atomic_write_text
from quadmpc.quadrotor.ocp import Ocp
from quadmpc.engine.settings import EngineSettings
from quadmpc.quadrotor.solvers.cgmres import CgmresController, CgmresSettings, build_kernels


def point_mass_run(controller, duration=30.0, x0=(0.1, 0.01, 0.01, 0.0, 0.0, 0.0)):
    """Closed loop on the exact zero-order-hold point mass; returns (t, x, u)."""
    dt = controller.dt
    m = controller.settings.ocp.params.mass
    g = np.array([0.0, 0.0, controller.settings.ocp.params.gravity])
    x = np.array(x0, dtype=float)
    controller.reset(0.0, x)
    n = int(round(duration / dt))
    ts, xs, us = np.arange(n) * dt, np.empty((n, 6)), np.empty((n, 3))
    for k in range(n):
        u = controller.step(ts[k], x)
        xs[k], us[k] = x, u
        a = u / m - g
        x = np.concatenate([x[:3] + x[3:] * dt + 0.5 * a * dt * dt, x[3:] + a * dt])
    return ts, xs, us


def rmse_after(controller, ts, xs, after=5.0):
    ref = controller.settings.ocp.reference.evaluate(ts)
    e = np.linalg.norm(xs[:, :3] - ref.p, axis=1)
    return float(np.sqrt(np.mean(e[ts >= after] ** 2)))


def main(argv=None):
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--N", type=int, nargs="+", default=[5, 10, 15])
    ap.add_argument("--kmax", type=int, default=5)
    ap.add_argument("--jvp", choices=["fd", "ad"], default="fd")
    ap.add_argument("--discretization", choices=["euler", "rk4"], default="euler")
    ap.add_argument("--lyapunov", choices=["off", "strict", "ball"], default="off")
    ap.add_argument("--repeat", type=int, default=3, help="runs per N; medians over all updates")
    ap.add_argument("--json", help="write the rows to this file")
    args = ap.parse_args(argv)
    rows = []
    print(f"{'N':>3} {'kernel µs':>10} {'step µs':>8} {'python µs':>10} {'RMSE>5s mm':>11} {'fallback %':>10}")
    for N in args.N:
        st = CgmresSettings(ocp=Ocp(horizon=N, discretization=args.discretization),
                            engine=EngineSettings(kmax=args.kmax, jvp=args.jvp, lyapunov=args.lyapunov))
        libs = build_kernels(st)
        kern, step = [], []
        for _ in range(args.repeat):
            c = CgmresController(st, libraries=libs)
            ts, xs, _ = point_mass_run(c)
            r = c.records()
            kern.append(r.solver_ns)
            step.append(r.update_ns)
        rm = rmse_after(c, ts, xs)
        fb = float(np.mean(r.fallback > 0))
        cp = CgmresController(st.replace(path="python"), libraries=libs)
        point_mass_run(cp)
        py = float(np.median(cp.records().update_ns)) / 1e3
        row = dict(N=N, kmax=args.kmax, jvp=args.jvp, kernel_us=float(np.median(np.concatenate(kern))) / 1e3,
                   step_us=float(np.median(np.concatenate(step))) / 1e3, python_us=py, rmse_after_5s_m=rm,
                   fallback_rate=fb)
        rows.append(row)
        print(f"{N:>3} {row['kernel_us']:>10.2f} {row['step_us']:>8.2f} {py:>10.1f} {rm * 1e3:>11.3f} {fb * 100:>10.1f}")
    if args.json:
        atomic_write_text(args.json, json.dumps(rows, indent=1) + "\n")


if __name__ == "__main__":
    main()
