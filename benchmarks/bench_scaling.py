"""Scaling of the general C/GMRES engine with the horizon N, against IPOPT on the same OCP, in one run.

For each N and each problem:

* **compile**: generate + compile the engine library of the description into
  a fresh, empty build directory (so every N really compiles; the generated
  code does not depend on N, so the time should not either);
* **engine**: a closed-loop run with the fused native update (µs per update
  as seen from Python and inside the kernel, medians), its closed-loop cost;
* **ipopt**: the same OCP (hard bounds, ``IpoptOcpSettings`` defaults,
  tol 1e-10) solved to convergence at every update of the same run, µs per
  update (median) and closed-loop cost.

Problems: the paper's point-mass quadrotor (``quadmpc.engine.quadrotor``,
lissajous, δ = Δt = 0.1 s, bounds on, Lyapunov check off, k_max = 5) and the
12-state quadrotor with rotor-thrust inputs (``quadmpc.examples.quadrotor``,
a fixed horizon length T = 0.5 s, δ = T/N, Δt = min(5 ms, δ), k_max = 6 and 15;
IPOPT is solved once per N). Both plants are the
prediction model itself integrated by RK4 (``quadmpc.examples.common``).

    python benchmarks/bench_scaling.py --N 5 10 20 50 100 --json build/reports/scaling.json \\
        --figure docs/img/scaling.png

Timings on a shared machine are noisy: compare the ratios within one run.
"""

from __future__ import annotations

import argparse
import json
import platform
import tempfile
import time

import numpy as np

from quadmpc.engine.ipopt import IpoptOcpSettings
from quadmpc.engine.solver import EngineSettings, build_engine
from quadmpc.examples import quadrotor as q12
from quadmpc.examples.common import ClosedLoopProblem, make_controller, run_closed_loop
from quadmpc.io import atomic_path, atomic_write_text, strict_json


def point_mass_problem(N: int, duration: float) -> ClosedLoopProblem:
    """The paper's point-mass OCP at horizon N on the lissajous from X0 (the engine's quadrotor instance)."""
    from quadmpc.engine.quadrotor import global_parameters, quadrotor_description
    from quadmpc.ocp import Ocp
    from quadmpc.params import DEFAULT_X0

    ocp = Ocp(horizon=N)
    desc = quadrotor_description(ocp, name="pointmass")
    ref = ocp.reference

    def stage(times):
        smp = ref.evaluate(np.asarray(times, dtype=float))
        return np.hstack([np.atleast_2d(smp.p), np.atleast_2d(smp.v), np.atleast_2d(smp.a)])

    return ClosedLoopProblem(description=desc, x0=tuple(DEFAULT_X0), duration=duration, dt=ocp.step,
                             stage_parameters=stage, p_global=tuple(global_parameters(ocp)), substeps=10,
                             u_prev=(0.0, 0.0, ocp.params.hover_force))


def quadrotor12_problem(N: int, duration: float, dt: float, T: float) -> ClosedLoopProblem:
    """The 12-state quadrotor example at horizon N over a fixed horizon length T (δ = T/N), control period dt."""
    s = q12.QuadrotorSettings(horizon=N, step=T / N, duration=duration, dt=min(dt, T / N))
    return q12.problem(s)


def measure(problem: ClosedLoopProblem, engine: EngineSettings, ipopt_updates: int | None, ipopt_row=None) -> dict:
    """Compile time, engine and IPOPT closed-loop runs of one problem (IPOPT's numbers copied from
    ``ipopt_row`` when given: the same problem solved already)."""
    with tempfile.TemporaryDirectory(prefix="quadmpc-scaling-") as tmp:
        t0 = time.perf_counter()
        lib = build_engine(problem.description, build_dir=tmp)
        compile_s = time.perf_counter() - t0
        action = lib.report.action
        ctl = make_controller(problem, "cgmres", engine=engine, library=lib)
        r_eng = run_closed_loop(problem, ctl, problem.description.name, "cgmres")
    row = {"compile_s": compile_s, "compile_action": action, "engine_status": r_eng.status.value,
           "engine_median_us": float(np.median(r_eng.records.update_us)),
           "engine_kernel_median_us": float(np.median(r_eng.records.solver_us)),
           "engine_p99_us": float(np.percentile(r_eng.records.update_us, 99)),
           "engine_cost": r_eng.cost, "engine_fallbacks": r_eng.fallback_count,
           "engine_max_residual": float(np.nanmax(r_eng.records.residual_norm)), "updates": len(r_eng.records)}
    if ipopt_row is not None:
        row.update({k: v for k, v in ipopt_row.items() if k.startswith("ipopt_")})
        return _ratios(row)
    ip_problem = problem
    if ipopt_updates is not None and ipopt_updates < problem.steps:
        # A shorter run for IPOPT (its time per update, not its cost, is what a shorter run measures).
        ip_problem = ClosedLoopProblem(**{**{f: getattr(problem, f) for f in
                                             ("description", "x0", "dt", "stage_parameters", "p_global", "substeps",
                                              "u_prev")}, "duration": ipopt_updates * problem.dt})
    ipc = make_controller(ip_problem, "ipopt", ipopt=IpoptOcpSettings())
    r_ip = run_closed_loop(ip_problem, ipc, problem.description.name, "ipopt")
    row.update({"ipopt_status": r_ip.status.value, "ipopt_median_us": float(np.median(r_ip.records.update_us)),
                "ipopt_solver_median_us": float(np.median(r_ip.records.solver_us)),
                "ipopt_updates": len(r_ip.records), "ipopt_fallbacks": r_ip.fallback_count,
                "ipopt_cost": r_ip.cost if ip_problem is problem else None})
    return _ratios(row)


def _ratios(row: dict) -> dict:
    row["speedup"] = row["ipopt_median_us"] / row["engine_median_us"]
    row["kernel_speedup"] = row["ipopt_median_us"] / row["engine_kernel_median_us"]
    row["cost_ratio"] = (row["engine_cost"] / row["ipopt_cost"]) if row["ipopt_cost"] else None
    return row


def figure(rows: list):
    """µs per update and compile time against N, both problems; a matplotlib Figure."""
    from matplotlib.figure import Figure

    fig = Figure(figsize=(11, 4.2), constrained_layout=True)
    ax = fig.subplots(1, 2)
    for problem, marker in (("point mass", "o"), ("12-state", "s")):
        prs = [r for r in rows if r["problem"] == problem]
        for k in sorted({r["kmax"] for r in prs}):
            rs = [r for r in prs if r["kmax"] == k]
            Ns = [r["N"] for r in rs]
            ax[0].loglog(Ns, [r["engine_kernel_median_us"] for r in rs], marker + "-",
                         label=f"C/GMRES kernel, {problem}, k_max = {k}")
            ax[1].plot(Ns, [r["compile_s"] for r in rs], marker + "-", label=f"{problem}, k_max = {k}")
        if prs:
            first = [r for r in prs if r["kmax"] == prs[0]["kmax"]]
            ax[0].loglog([r["N"] for r in first], [r["ipopt_median_us"] for r in first], marker + "--",
                         label=f"IPOPT, {problem}")
    ax[0].set_xlabel("horizon N")
    ax[0].set_ylabel("median µs per update")
    ax[0].legend(fontsize="small")
    ax[0].grid(True, which="both", alpha=0.3)
    ax[1].axhline(5.0, color="r", ls=":", label="target 5 s")
    ax[1].set_xlabel("horizon N")
    ax[1].set_ylabel("engine compile time [s]")
    ax[1].set_ylim(bottom=0)
    ax[1].legend(fontsize="small")
    ax[1].grid(True, alpha=0.3)
    return fig


def main(argv=None):
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--N", type=int, nargs="+", default=[5, 10, 20, 50, 100])
    ap.add_argument("--problems", nargs="+", choices=["pointmass", "quadrotor12"], default=["pointmass", "quadrotor12"])
    ap.add_argument("--kmax-pm", type=int, default=5, help="k_max of the point mass")
    ap.add_argument("--kmax-12", type=int, nargs="+", default=[6, 15], help="k_max values of the 12-state quadrotor")
    ap.add_argument("--T-12", type=float, default=0.5, help="horizon length of the 12-state quadrotor (δ = T/N), s")
    ap.add_argument("--duration-pm", type=float, default=30.0, help="run length of the point mass, s")
    ap.add_argument("--duration-12", type=float, default=3.0, help="run length of the 12-state quadrotor, s")
    ap.add_argument("--dt-12", type=float, default=0.005, help="control period of the 12-state quadrotor, s")
    ap.add_argument("--ipopt-updates-12", type=int, default=None,
                    help="IPOPT updates of the 12-state runs (default: the whole run, which also gives its cost)")
    ap.add_argument("--json", help="write machine info and rows to this file")
    ap.add_argument("--figure", help="write the figure (PNG) to this file")
    args = ap.parse_args(argv)
    rows = []
    head = (f"{'problem':<11} {'N':>4} {'kmax':>4} {'compile s':>9} {'engine µs':>9} {'kernel µs':>9} {'ipopt µs':>9} "
            f"{'× ipopt':>8} {'×, kernel':>8} {'cost ratio':>10} {'fb':>3}")
    print(head)
    for problem in args.problems:
        for N in args.N:
            if problem == "pointmass":
                pr = point_mass_problem(N, args.duration_pm)
                eng = EngineSettings(kmax=args.kmax_pm)  # the registry's cgmres: correction at the measured state
                todo = [(pr, eng, None, "point mass")]
            else:
                pr = quadrotor12_problem(N, args.duration_12, args.dt_12, args.T_12)
                base = q12.engine_settings(q12.QuadrotorSettings(horizon=N, step=args.T_12 / N))
                todo = [(pr, base.replace(kmax=k), args.ipopt_updates_12, "12-state") for k in args.kmax_12]
            ip_row = None
            for pr, eng, ip_updates, name in todo:
                row = measure(pr, eng, ip_updates, ipopt_row=ip_row)
                ip_row = row  # IPOPT does not depend on k_max: solved once per problem and N
                row.update({"problem": name, "N": N, "kmax": eng.kmax, "dt": pr.dt, "step": pr.description.step})
                rows.append(row)
                cr = "-" if row["cost_ratio"] is None else f"{row['cost_ratio']:.4f}"
                print(f"{name:<11} {N:>4} {eng.kmax:>4} {row['compile_s']:>9.2f} {row['engine_median_us']:>9.1f} "
                      f"{row['engine_kernel_median_us']:>9.1f} {row['ipopt_median_us']:>9.0f} {row['speedup']:>8.0f} "
                      f"{row['kernel_speedup']:>8.0f} {cr:>10} {row['engine_fallbacks']:>3}", flush=True)
    info = {"machine": platform.processor() or platform.machine(), "python": platform.python_version(),
            "command": "python benchmarks/bench_scaling.py " + " ".join(argv if argv is not None else
                                                                         __import__("sys").argv[1:])}
    if args.json:
        atomic_write_text(args.json, json.dumps(strict_json({"info": info, "rows": rows}), indent=2,
                                                allow_nan=False) + "\n")
    if args.figure:
        with atomic_path(args.figure) as tmp:
            figure(rows).savefig(tmp, dpi=110, format="png")


if __name__ == "__main__":
    main()
