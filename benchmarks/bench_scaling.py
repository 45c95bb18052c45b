"""Scaling of the general C/GMRES engine with the horizon N, against IPOPT on the same OCP, in one run.

For each N and each problem:

* **compile**: generate + compile the engine library of the description into
  a fresh, empty build directory (so every N really compiles; the generated
  code does not depend on N, so the time should not either);
* **engine**: a closed-loop run with the fused native update (µs per update
  as seen from Python and inside the kernel, medians), its closed-loop cost;
* **ipopt**: the same OCP with hard bounds solved to convergence at every
  update of the same run, µs per update (median) and closed-loop cost.

Problems:

* **point mass**: the paper's OCP flown the way ``quadmpc track`` flies it:
  the registry's ``cgmres`` (``quadmpc.quadrotor.controllers``; ``CgmresController.step``,
  the reference evaluated inside the fused native call) and the registry's
  ``ipopt`` on the same ``Ocp`` (condensed: U is the only variable, the
  paper's Table 1 baseline), each in ``quadmpc.quadrotor.sim.simulate`` on the native
  point-mass plant; lissajous from X0, bounds on, Lyapunov check off,
  k_max = 5. Besides, the multiple-shooting IPOPT of ``quadmpc.engine.ipopt``
  (the 12-state rows' IPOPT) on the same OCP and flight is timed (RK4 plant of
  ``quadmpc.engine.closed_loop``; its cost is recorded as ``ipopt_ms_cost``).
  The horizon *length* is fixed, T = 1 s (the paper's N δ = 10 × 0.1 s),
  δ = T/N, and the update period is Δt = min(10 ms, δ) (``--rate``). ``--step-pm δ`` keeps δ fixed instead (T = N δ, Δt = δ: the
  former benchmark). Closed-loop cost: ``compute_metrics``' ``closed_loop_cost``.
  The engine flies ``--engine-flights`` times (default 5: half before IPOPT's
  flight, half after; the same closed loop, checked) and its µs are the
  medians of its fastest flight: a slow spell of the shared machine (seconds
  long, doubling the µs) covers a whole ~0.1 s engine flight but only a share
  of IPOPT's many-second flight, which IPOPT's median absorbs. Every flight's
  median is printed and stored (``engine_flight_medians_us``). (Updating the
  engine right after each IPOPT update instead, on IPOPT's states, measured
  it 3-6x slower: IPOPT evicts its code and data from the caches.)
* **12-state**: the quadrotor with rotor-thrust inputs
  (``quadmpc.examples.quadrotor``) with the growing horizon of the C/GMRES
  literature, T(t) = T_f (1 − e^{−αt}), T_f = 0.5 s, α = 20 1/s, δ = T(t)/N,
  Δt = 1 ms, the example's engine settings (predictor on) at k_max = 6 and 15,
  flown by the examples' ``EngineController`` (parameters copied from Python
  at every update) on an RK4 plant of the model (``quadmpc.engine.closed_loop``);
  ``quadmpc.engine.ipopt`` solves the same growing-horizon OCP (once per N).
  ``--alpha-12 0`` keeps δ = T_f/N fixed from t = 0 (the former benchmark
  used that with ``--dt-12 0.005``).

    python benchmarks/bench_scaling.py --N 5 10 20 50 100 --json build/reports/scaling.json \\
        --figure docs/img/scaling.png

Timings on a shared machine are noisy: compare the ratios within one run.
"""

from __future__ import annotations

import argparse
import dataclasses
import json
import platform
import sys
import tempfile
import time

import numpy as np

from quadmpc.quadrotor.controllers import ControllerConfig
from quadmpc.engine.ipopt_settings import IpoptOcpSettings
from quadmpc.engine.settings import EngineSettings
from quadmpc.engine.solver import build_engine
from quadmpc.examples import quadrotor as q12
from quadmpc.engine.closed_loop import ClosedLoopProblem, make_controller, run_closed_loop
from quadmpc.engine.io import atomic_path, atomic_write_text, strict_json


def point_mass_config(name: str, N: int, T: float, dt: float, kmax: int, step: float | None) -> ControllerConfig:
    """Registry controller ``name`` at horizon N: δ = T/N (or ``step``), update period min(dt, δ) (or δ)."""
    delta = T / N if step is None else step
    period = min(dt, delta) if step is None else step
    return ControllerConfig(name=name, horizon=N, dt=delta, rate=1.0 / period, kmax=kmax)


def point_mass_problem(config: ControllerConfig, duration: float) -> ClosedLoopProblem:
    """The registry controller's own OCP (its engine description) as an example-style closed-loop run from X0."""
    from quadmpc.quadrotor.description import global_parameters
    from quadmpc.quadrotor.params import DEFAULT_X0
    from quadmpc.quadrotor.solvers.cgmres import controller_description

    settings = config.settings()
    ocp = settings.ocp
    ref = ocp.reference

    def stage(times):
        smp = ref.evaluate(np.asarray(times, dtype=float))
        return np.hstack([np.atleast_2d(smp.p), np.atleast_2d(smp.v), np.atleast_2d(smp.a)])

    return ClosedLoopProblem(description=controller_description(settings), x0=tuple(DEFAULT_X0), duration=duration,
                             dt=config.update_period, stage_parameters=stage, p_global=tuple(global_parameters(ocp)),
                             substeps=10, u_prev=(0.0, 0.0, ocp.params.hover_force))


def _sim_row(result, prefix: str) -> dict:
    from quadmpc.quadrotor.results import compute_metrics

    m = compute_metrics(result)
    return {f"{prefix}_status": result.status.value, f"{prefix}_median_us": m["median_update_us"],
            f"{prefix}_solver_median_us": m["median_solver_us"], f"{prefix}_p99_us": m["p99_update_us"],
            f"{prefix}_cost": m["closed_loop_cost"], f"{prefix}_fallbacks": m["fallbacks"],
            f"{prefix}_updates": len(result.records), f"{prefix}_max_residual": m["max_residual_norm"]}


def measure_point_mass(N: int, args) -> dict:
    """The registry's ``cgmres`` and ``ipopt`` on the same OCP, flown by ``quadmpc.quadrotor.sim.simulate`` on the
    native point-mass plant (as ``quadmpc track``/``bench`` do), and the engine's compile time."""
    from quadmpc.quadrotor.controllers import make_controller as make_registry_controller
    from quadmpc.quadrotor.params import DEFAULT_X0
    from quadmpc.quadrotor.plant_factory import make_plant
    from quadmpc.quadrotor.sim import simulate
    from quadmpc.quadrotor.solvers.cgmres import build_kernels

    cfg = point_mass_config("cgmres", N, args.T_pm, args.dt_pm, args.kmax_pm, args.step_pm)
    plant = make_plant("pointmass", cfg.params, cfg.update_period)
    ip_cfg = point_mass_config("ipopt", N, args.T_pm, args.dt_pm, args.kmax_pm, args.step_pm)
    with tempfile.TemporaryDirectory(prefix="quadmpc-scaling-") as tmp:
        t0 = time.perf_counter()
        lib = build_kernels(cfg.settings(), build_dir=tmp)["engine"]
        compile_s = time.perf_counter() - t0
        action = lib.report.action

        def fly_engine():
            return simulate(make_registry_controller(cfg, build_dir=tmp), cfg.reference, plant, args.duration_pm,
                            x0=DEFAULT_X0)

        # The engine's flight lasts ~0.1 s, IPOPT's many seconds: a slow spell of the shared machine (they
        # last seconds, and double the µs) hits an engine flight whole but only a share of IPOPT's updates,
        # which its median absorbs. So the engine flies several times, half before IPOPT and half after,
        # and its µs are those of its fastest flight (the timeit rule: interference only adds time).
        n_before = args.engine_flights // 2
        flights = [fly_engine() for _ in range(n_before)]
        r_ip = simulate(make_registry_controller(ip_cfg), ip_cfg.reference, plant, args.duration_pm, x0=DEFAULT_X0)
        flights += [fly_engine() for _ in range(args.engine_flights - n_before)]
    flight_rows = [_sim_row(r, "engine") for r in flights]
    costs = {r["engine_cost"] for r in flight_rows}
    if len(costs) != 1:
        raise RuntimeError(f"the engine's flights differ (closed-loop costs {sorted(costs)}): not deterministic")
    medians = [r["engine_median_us"] for r in flight_rows]
    row = {"compile_s": compile_s, "compile_action": action, **flight_rows[int(np.argmin(medians))],
           **_sim_row(r_ip, "ipopt")}
    row["engine_kernel_median_us"] = row.pop("engine_solver_median_us")
    row["engine_flights"] = len(flights)
    row["engine_flight_medians_us"] = medians
    row["engine_flight_kernel_medians_us"] = [r["engine_solver_median_us"] for r in flight_rows]
    if args.ipopt_ms_updates_pm != 0:
        # The engine's generic IPOPT (quadmpc.engine.ipopt: multiple shooting, the one of the 12-state rows and
        # of the former table) on the same OCP and flight (or its first updates), timed.
        n_ms = args.ipopt_ms_updates_pm
        pr = point_mass_problem(cfg, args.duration_pm if n_ms is None else n_ms * cfg.update_period)
        r_ms = run_closed_loop(pr, make_controller(pr, "ipopt", ipopt=IpoptOcpSettings()), "pointmass", "ipopt")
        row["ipopt_ms_median_us"] = float(np.median(r_ms.records.update_us))
        row["ipopt_ms_updates"] = len(r_ms.records)
        row["ipopt_ms_cost"] = r_ms.cost
        row["speedup_ms"] = row["ipopt_ms_median_us"] / row["engine_median_us"]
    row.update({"problem": "point mass", "N": N, "kmax": cfg.kmax, "dt": cfg.update_period, "step": cfg.dt,
                "horizon_length": N * cfg.dt, "alpha": None, "path": "registry cgmres step(), quadmpc.quadrotor.sim, native plant"})
    return _ratios(row)


def quadrotor12_settings(N: int, duration: float, dt: float, T: float, alpha: float) -> q12.QuadrotorSettings:
    """The 12-state example at horizon N over the horizon length T (growing with rate α, or fixed if α = 0)."""
    return q12.QuadrotorSettings(horizon=N, step=T / N, duration=duration, dt=min(dt, T / N),
                                 horizon_growth=alpha if alpha > 0 else None)


def _engine_row(r_eng, compile_s: float, action: str) -> dict:
    return {"compile_s": compile_s, "compile_action": action, "engine_status": r_eng.status.value,
            "engine_median_us": float(np.median(r_eng.records.update_us)),
            "engine_kernel_median_us": float(np.median(r_eng.records.solver_us)),
            "engine_p99_us": float(np.percentile(r_eng.records.update_us, 99)),
            "engine_cost": r_eng.cost, "engine_fallbacks": r_eng.fallback_count,
            "engine_max_residual": float(np.nanmax(r_eng.records.residual_norm)),
            "engine_median_residual": float(np.nanmedian(r_eng.records.residual_norm)),
            "updates": len(r_eng.records)}


def measure(problem: ClosedLoopProblem, engine: EngineSettings, ipopt_updates: int | None, ipopt_row=None) -> dict:
    """Compile time, engine (the examples' EngineController) and IPOPT closed-loop runs of one example problem
    (IPOPT's numbers copied from ``ipopt_row`` when given: the same problem solved already)."""
    with tempfile.TemporaryDirectory(prefix="quadmpc-scaling-") as tmp:
        t0 = time.perf_counter()
        lib = build_engine(problem.description, build_dir=tmp)
        compile_s = time.perf_counter() - t0
        action = lib.report.action
        ctl = make_controller(problem, "cgmres", engine=engine, library=lib)
        r_eng = run_closed_loop(problem, ctl, problem.description.name, "cgmres")
    row = _engine_row(r_eng, compile_s, action)
    if ipopt_row is not None:
        row.update({k: v for k, v in ipopt_row.items() if k.startswith("ipopt_")})
        return _ratios(row)
    ip_problem = problem
    if ipopt_updates is not None and ipopt_updates < problem.steps:
        # A shorter run for IPOPT (its time per update, not its cost, is what a shorter run measures).
        ip_problem = dataclasses.replace(problem, duration=ipopt_updates * problem.dt)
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
            label = "step()" if problem == "point mass" else "engine"
            ax[0].loglog(Ns, [r["engine_median_us"] for r in rs], marker + "-",
                         label=f"C/GMRES {label}, {problem}, k_max = {k}")
            ax[1].plot(Ns, [r["compile_s"] for r in rs], marker + "-", label=f"{problem}, k_max = {k}")
        if prs:
            first = [r for r in prs if r["kmax"] == prs[0]["kmax"]]
            ip_name = "condensed IPOPT" if problem == "point mass" else "multiple-shooting IPOPT"
            ax[0].loglog([r["N"] for r in first], [r["ipopt_median_us"] for r in first], marker + "--",
                         label=f"{ip_name}, {problem}")
            ms = [r for r in first if "ipopt_ms_median_us" in r]
            if ms:
                ax[0].loglog([r["N"] for r in ms], [r["ipopt_ms_median_us"] for r in ms], marker + ":",
                             label=f"multiple-shooting IPOPT, {problem}")
    ax[0].set_xlabel("horizon N")
    ax[0].set_ylabel("median µs per update (seen from Python)")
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
    ap.add_argument("--N-12", type=int, nargs="+", default=None,
                    help="horizons of the 12-state quadrotor (default: those of --N)")
    ap.add_argument("--problems", nargs="+", choices=["pointmass", "quadrotor12"], default=["pointmass", "quadrotor12"])
    ap.add_argument("--kmax-pm", type=int, default=5, help="k_max of the point mass")
    ap.add_argument("--T-pm", type=float, default=1.0, help="horizon length of the point mass (δ = T/N), s")
    ap.add_argument("--dt-pm", type=float, default=0.01, help="update period of the point mass (at most δ), s")
    ap.add_argument("--step-pm", type=float, default=None,
                    help="fixed shooting interval δ of the point mass instead (T = N δ, Δt = δ), s")
    ap.add_argument("--duration-pm", type=float, default=30.0, help="run length of the point mass, s")
    ap.add_argument("--engine-flights", type=int, default=5,
                    help="point mass: the engine's flights (half before IPOPT's, half after; the fastest is reported)")
    ap.add_argument("--ipopt-ms-updates-pm", type=int, default=None,
                    help="updates over which the multiple-shooting IPOPT of quadmpc.engine.ipopt is also timed on "
                         "the point mass (default: the whole run; 0: not)")
    ap.add_argument("--kmax-12", type=int, nargs="+", default=[6, 15], help="k_max values of the 12-state quadrotor")
    ap.add_argument("--T-12", type=float, default=0.5, help="(final) horizon length of the 12-state quadrotor, s")
    ap.add_argument("--alpha-12", type=float, default=20.0,
                    help="rate α of its growing horizon T(t) = T (1 - exp(-α t)), 1/s; 0: δ = T/N fixed")
    ap.add_argument("--duration-12", type=float, default=1.5, help="run length of the 12-state quadrotor, s")
    ap.add_argument("--dt-12", type=float, default=0.001, help="control period of the 12-state quadrotor, s")
    ap.add_argument("--ipopt-updates-12", type=int, default=None,
                    help="IPOPT updates of the 12-state runs (default: the whole run, which also gives its cost)")
    ap.add_argument("--json", help="write machine info and rows to this file")
    ap.add_argument("--figure", help="write the figure (PNG) to this file")
    args = ap.parse_args(argv)
    if args.engine_flights < 1:
        ap.error(f"--engine-flights must be at least 1, got {args.engine_flights}")
    rows = []
    head = (f"{'problem':<11} {'N':>4} {'kmax':>4} {'compile s':>9} {'engine µs':>9} {'kernel µs':>9} {'ipopt µs':>9} "
            f"{'× ipopt':>8} {'×, kernel':>8} {'cost ratio':>10} {'fb':>3}")
    print(head)

    def emit():
        info = {"machine": platform.processor() or platform.machine(), "python": platform.python_version(),
                "command": "python benchmarks/bench_scaling.py " + " ".join(argv if argv is not None else sys.argv[1:]),
                "settings": vars(args)}
        if args.json:
            atomic_write_text(args.json, json.dumps(strict_json({"info": info, "rows": rows}), indent=2,
                                                    allow_nan=False) + "\n")

    def show(row):
        cr = "-" if row["cost_ratio"] is None else f"{row['cost_ratio']:.4f}"
        ms = f"  multiple-shooting IPOPT {row['ipopt_ms_median_us']:.0f} µs ({row['speedup_ms']:.0f}×)" \
            if "ipopt_ms_median_us" in row else ""
        if "engine_flight_medians_us" in row:
            ms += "  engine flights " + "/".join(f"{v:.1f}" for v in row["engine_flight_medians_us"]) + " µs"
        print(f"{row['problem']:<11} {row['N']:>4} {row['kmax']:>4} {row['compile_s']:>9.2f} {row['engine_median_us']:>9.1f} "
              f"{row['engine_kernel_median_us']:>9.1f} {row['ipopt_median_us']:>9.0f} {row['speedup']:>8.0f} "
              f"{row['kernel_speedup']:>8.0f} {cr:>10} {row['engine_fallbacks']:>3}{ms}", flush=True)
        rows.append(row)
        emit()

    for problem in args.problems:
        if problem == "pointmass":
            for N in args.N:
                show(measure_point_mass(N, args))
            continue
        for N in args.N if args.N_12 is None else args.N_12:
            s = quadrotor12_settings(N, args.duration_12, args.dt_12, args.T_12, args.alpha_12)
            pr = q12.problem(s)
            ip_row = None
            for k in args.kmax_12:
                eng = q12.engine_settings(s).replace(kmax=k)
                row = measure(pr, eng, args.ipopt_updates_12, ipopt_row=ip_row)
                ip_row = row  # IPOPT does not depend on k_max: solved once per N
                d = pr.description
                row.update({"problem": "12-state", "N": N, "kmax": k, "dt": pr.dt, "step": s.step,
                            "horizon_length": N * s.step, "alpha": s.horizon_growth,
                            "path": "examples EngineController (parameters copied from Python)"})
                show(row)
    emit()
    if args.figure:
        with atomic_path(args.figure) as tmp:
            figure(rows).savefig(tmp, dpi=110, format="png")


if __name__ == "__main__":
    main()
