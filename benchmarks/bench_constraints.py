"""Constraints that stay on an active bound and hold: the barrier and the fb formulation against IPOPT.

    .venv/bin/python benchmarks/bench_constraints.py --json constraints.json            # engine runs only
    .venv/bin/python benchmarks/bench_constraints.py --ipopt --json constraints.json    # and IPOPT (minutes)
    .venv/bin/python benchmarks/bench_constraints.py --examples --json examples.json    # the fragile examples

Flies, each for the example's full run (autogenu's cart-pole: 10 s at Δt = 1 ms, 10 000 updates):

- autogenu's cart-pole (:mod:`quadmpc.examples.autogenu_cartpole`), both models (``notebook``: l θ²,
  ``text``: l θ̇²), with autogenu's growing horizon T(t) = 2 (1 − e^{−t}) s and with the fixed T = 2 s,
  by the engine with the barrier and with the fb formulation (k_max = 5, ζ = 1000, predictor on), and
  with ``--ipopt`` by IPOPT on the same OCP at the same Δt (``--ipopt-dt`` to coarsen it);
- the double integrator (:mod:`quadmpc.examples.double_integrator`, |a| ≤ 1, v ≤ 0.6) by the engine's
  defaults and at k_max = 20, barrier (ε = 1e-3 and 1e-5) and fb, and IPOPT.

``--examples`` flies instead the shipped cart-pole at F_max = 12 and 14 N and l = 0.5 m, and the
unicycle from x = −1.5 m, with each example's own engine settings, both formulations, and IPOPT.

Each row: closed-loop cost (Σ Δt L), swung up / largest constraint excess, the largest excess of the
iterate's first input over the bound (the applied input is clipped into the box), the median time of
the fused update (µs, the kernel's own clock) and the cost ratio to IPOPT's when IPOPT ran. Prints a
Markdown table; ``--json`` writes the rows.
"""

from __future__ import annotations

import argparse
import json
import time

import numpy as np

from quadmpc.engine.closed_loop import make_controller, run_closed_loop
from quadmpc.engine.io import atomic_write_text
from quadmpc.examples import autogenu_cartpole as ac
from quadmpc.examples import double_integrator as di


class _Probe:
    """An engine controller that also records how far the iterate's first input passes the box."""

    def __init__(self, ctl, lo, hi):
        self.ctl, self.lo, self.hi, self.excess = ctl, np.asarray(lo), np.asarray(hi), 0.0

    def reset(self, *a, **k):
        self.excess = 0.0
        return self.ctl.reset(*a, **k)

    def update(self, t, x, p_stage, p_global, p_stage_rate=None):
        step = self.ctl.update(t, x, p_stage, p_global, p_stage_rate=p_stage_rate)
        e = self.ctl.engine
        u = e.U[: e.description.nu]
        self.excess = max(self.excess, float(np.max(np.maximum(u - self.hi, self.lo - u))))
        return step

    def records(self):
        return self.ctl.records()


def _engine_row(name, problem, engine, metrics):
    d = problem.description
    ctl = _Probe(make_controller(problem, "cgmres", engine=engine), d.u_min, d.u_max)
    t0 = time.perf_counter()
    r = run_closed_loop(problem, ctl, name, "cgmres")
    kern = np.asarray(r.records.solver_ns, dtype=float) / 1e3
    return {"status": r.status.value, "cost": r.cost, **metrics(r), "iterate_bound_excess": max(ctl.excess, 0.0),
            "median_update_us": float(np.median(kern)) if kern.size else None,
            "wall_s": time.perf_counter() - t0}


def _ipopt_row(name, problem, metrics):
    t0 = time.perf_counter()
    r = run_closed_loop(problem, make_controller(problem, "ipopt"), name, "ipopt")
    return {"status": r.status.value, "cost": r.cost, **metrics(r), "wall_s": time.perf_counter() - t0}


def cartpole_rows(ipopt: bool, ipopt_dt: float | None) -> list:
    rows = []
    for model in ("notebook", "text"):
        for alpha in (1.0, 0.0):
            base = ac.AutogenuCartPoleSettings(model=model, horizon_alpha=alpha)
            ref = None
            if ipopt:
                si = base.replace(dt=ipopt_dt) if ipopt_dt else base
                ref = _ipopt_row(ac.NAME, ac.problem(si), lambda r, s=si: ac.metrics(r, s))
                rows.append({"case": f"cartpole {model} alpha={alpha:g}", "solver": f"ipopt dt={si.dt:g}", **ref})
            for form in ("barrier", "fb"):
                s = base.replace(constraint_formulation=form)
                row = _engine_row(ac.NAME, ac.problem(s), ac.engine_settings(s), lambda r, s=s: ac.metrics(r, s))
                if ref is not None:
                    row["cost_ratio_ipopt"] = row["cost"] / ref["cost"]
                rows.append({"case": f"cartpole {model} alpha={alpha:g}", "solver": f"cgmres {form}", **row})
    return rows


def double_integrator_rows(ipopt: bool) -> list:
    rows = []
    s0 = di.DoubleIntegratorSettings()
    ref = _ipopt_row(di.NAME, di.problem(s0), lambda r: di.metrics(r, s0)) if ipopt else None
    if ref is not None:
        rows.append({"case": "double integrator", "solver": "ipopt", **ref})
    for form, kmax, eps in (("barrier", 5, 1e-3), ("barrier", 5, 1e-5), ("barrier", 20, 1e-3), ("barrier", 20, 1e-5),
                            ("fb", 5, 1e-3), ("fb", 20, 1e-3)):
        s = s0.replace(constraint_formulation=form)
        eng = di.engine_settings(s).replace(kmax=kmax, eps_min=eps)
        row = _engine_row(di.NAME, di.problem(s), eng, lambda r, s=s: di.metrics(r, s))
        if ref is not None:
            row["cost_ratio_ipopt"] = row["cost"] / ref["cost"]
        rows.append({"case": "double integrator", "solver": f"cgmres {form} kmax={kmax} eps={eps:g}", **row})
    return rows


def example_rows() -> list:
    """The shipped cart-pole and unicycle where the barrier's continuation is known to lose the solution
    (F_max = 12 and 14 N, l = 0.5 m, the unicycle from x = -1.5 m), each example's own engine settings, both
    formulations, against IPOPT."""
    from quadmpc.engine.closed_loop import ClosedLoopProblem
    from quadmpc.examples import cartpole, unicycle

    cases = (("cartpole F_max=12", cartpole, cartpole.CartPoleSettings(force_max=12.0)),
             ("cartpole F_max=14", cartpole, cartpole.CartPoleSettings(force_max=14.0)),
             ("cartpole l=0.5", cartpole, cartpole.CartPoleSettings(pole_length=0.5)),
             ("unicycle x0=-1.5", unicycle, unicycle.UnicycleSettings(x0=(-1.5, 0.0, 0.0))))
    def excess(r):
        return {"h_excess": max(float(np.max(r.h_max)), 0.0)} if r.h_max is not None and r.h_max.size else {}

    rows = []
    for name, module, s in cases:
        pr = module.problem(s)
        ref = _ipopt_row(name, pr, excess)
        rows.append({"case": name, "solver": "ipopt", **ref})
        for form in ("barrier", "fb"):
            p = ClosedLoopProblem(description=pr.description.replace(constraint_formulation=form), x0=pr.x0,
                                  duration=pr.duration, dt=pr.dt, stage_parameters=pr.stage_parameters,
                                  p_global=pr.p_global, substeps=pr.substeps, u_prev=pr.u_prev)
            row = _engine_row(name, p, module.engine_settings(s), excess)
            rows.append({"case": name, "solver": f"cgmres {form}", **row, "cost_ratio_ipopt": row["cost"] / ref["cost"]})
    return rows


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--ipopt", action="store_true", help="also fly IPOPT on every OCP (minutes)")
    ap.add_argument("--ipopt-dt", type=float, default=None, help="IPOPT's control period on the cart-pole, s")
    ap.add_argument("--examples", action="store_true",
                    help="instead: the shipped cart-pole and unicycle in their fragile variants (IPOPT always)")
    ap.add_argument("--json", default=None, help="write the rows to this file")
    a = ap.parse_args()
    if a.examples:
        rows = example_rows()
    else:
        rows = double_integrator_rows(a.ipopt) + cartpole_rows(a.ipopt, a.ipopt_dt)
    keys = ("case", "solver", "status", "cost", "cost_ratio_ipopt", "swung_up", "speed_excess_m_s", "h_excess",
            "iterate_bound_excess", "median_update_us")
    print("| " + " | ".join(keys) + " |")
    print("|" + "---|" * len(keys))
    for r in rows:
        cells = [r.get(k, "") for k in keys]
        print("| " + " | ".join(f"{c:.4g}" if isinstance(c, float) else str(c) for c in cells) + " |")
    if a.json:
        atomic_write_text(a.json, json.dumps({"rows": rows}, indent=1) + "\n")


if __name__ == "__main__":
    main()
