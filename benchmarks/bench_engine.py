"""The general engine against the former whole-horizon fused kernel, side by side in one run.

    .venv/bin/python benchmarks/bench_engine.py --old-checkout /tmp/oldmain --N 5 10 15 --rounds 3

``--old-checkout`` is a throwaway checkout of the commit before the engine
(``git worktree add /tmp/oldmain f1246d4``); the script links its
``codegen/templates`` as ``quadmpc/templates`` (so that it imports without an
editable install) and builds its kernels into a temporary cache. Each (implementation, N) runs in its own worker process,
alternating old/new for ``--rounds`` rounds so that the machine's drift hits
both alike; a worker flies the ``improved`` controller (N, k_max = 5, bounds
on, Lyapunov check strict) on the exact zero-order-hold point mass along the
paper's lissajous and reports the median of the native kernel's own time
(``solver_ns``) and of the whole ``step()`` (``update_ns``). The engine is
additionally timed at ``--engine-only`` horizons (e.g. 100), and the compile
time of the point-mass and the 12-state engine is measured from a fresh cache
(wall time and the compilers' CPU time; the wall time depends on the load of
the machine, which is printed). Prints a Markdown table; ``--json``
writes the numbers.
"""

from __future__ import annotations

import argparse
import json
import os
import resource
import subprocess
import sys
import sysconfig
import tempfile
import time
from pathlib import Path

WORKER = r"""
import json, sys, time
import numpy as np
from quadmpc.quadrotor.ocp import Ocp
from quadmpc.engine.settings import EngineSettings
from quadmpc.quadrotor.solvers.cgmres import CgmresController, CgmresSettings
N, updates = int(sys.argv[1]), int(sys.argv[2])
t0 = time.perf_counter()
c = CgmresController(CgmresSettings(ocp=Ocp(horizon=N), engine=EngineSettings(kmax=5, lyapunov="strict")))
build_s = time.perf_counter() - t0
m, g, dt = 1.12, np.array([0.0, 0.0, 9.81]), c.dt
kernel, step = [], []
for rep in range(max(1, updates // 300)):
    x = np.array([0.1, 0.01, 0.01, 0.0, 0.0, 0.0])
    c.reset(0.0, x)
    for k in range(300):
        u = c.step(k * dt, x)
        a = u / m - g
        x = np.concatenate([x[:3] + x[3:] * dt + 0.5 * a * dt * dt, x[3:] + a * dt])
    r = c.records()
    kernel.append(np.asarray(r.solver_ns)); step.append(np.asarray(r.update_ns))
kernel, step = np.concatenate(kernel), np.concatenate(step)
print(json.dumps({"kernel_us": float(np.median(kernel)) / 1e3, "step_us": float(np.median(step)) / 1e3,
                  "kernel_p99_us": float(np.percentile(kernel, 99)) / 1e3, "build_s": build_s,
                  "fallbacks": int(np.sum(r.fallback == 1))}))
"""


def _worker(checkout: Path | None, build_dir: Path, N: int, updates: int) -> dict:
    env = dict(os.environ, QUADMPC_BUILD_DIR=str(build_dir))
    cmd = [sys.executable, "-c", WORKER, str(N), str(updates)]
    if checkout is not None:
        # The old checkout's own code and templates, without this environment's editable install
        # (-S skips its import hook; the dependencies come from site-packages directly).
        paths = sysconfig.get_paths()
        env["PYTHONPATH"] = os.pathsep.join([str(checkout), paths["purelib"], paths["platlib"]])
        cmd.insert(1, "-S")
    # `python -c` puts the working directory first on sys.path: run the old worker inside its checkout,
    # or a run started from this worktree would import this worktree's quadmpc for "old" too.
    cwd = str(checkout) if checkout is not None else None
    out = subprocess.run(cmd, check=True, capture_output=True, text=True, env=env, timeout=3600, cwd=cwd)
    return json.loads(out.stdout.strip().splitlines()[-1])


def _engine_compile_seconds() -> dict:
    """Generating and compiling each engine into an empty cache: wall time and the compilers' CPU time (s).

    The point-mass quadrotor (``quadmpc.quadrotor.description``, N_max = 200) and the 12-state quadrotor
    example (``quadmpc.examples.quadrotor``); the C does not depend on N, so one build serves every N ≤ N_max.
    """
    from quadmpc.engine import native
    from quadmpc.engine.generate import engine_spec
    from quadmpc.quadrotor.description import quadrotor_description
    from quadmpc.examples import quadrotor as twelve
    from quadmpc.quadrotor.ocp import Ocp

    out = {}
    for name, make in (("point mass", lambda: quadrotor_description(Ocp(horizon=200))),
                       ("12-state", lambda: twelve.description())):
        with tempfile.TemporaryDirectory() as tmp:
            r0 = resource.getrusage(resource.RUSAGE_CHILDREN)
            t0 = time.perf_counter()
            native.build(engine_spec(make()), build_dir=tmp)
            wall = time.perf_counter() - t0
            r1 = resource.getrusage(resource.RUSAGE_CHILDREN)
        out[name] = {"wall_s": wall, "compiler_cpu_s": (r1.ru_utime - r0.ru_utime) + (r1.ru_stime - r0.ru_stime)}
    return out


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--old-checkout", type=Path, required=True, help="checkout of the pre-engine commit")
    ap.add_argument("--N", type=int, nargs="+", default=[5, 10, 15])
    ap.add_argument("--engine-only", type=int, nargs="*", default=[100])
    ap.add_argument("--updates", type=int, default=3000, help="updates per worker (multiples of 300)")
    ap.add_argument("--rounds", type=int, default=3)
    ap.add_argument("--json", type=Path, default=None)
    args = ap.parse_args(argv)
    args.old_checkout = args.old_checkout.resolve()
    link = args.old_checkout / "quadmpc" / "templates"
    if not link.exists():
        link.symlink_to(Path("..") / "codegen" / "templates")
    rows: dict = {}
    with tempfile.TemporaryDirectory() as tmp:
        old_build, new_build = Path(tmp) / "old", Path(tmp) / "new"
        for N in args.N:  # warm the caches (compile outside the timed runs)
            _worker(args.old_checkout, old_build, N, 300)
            _worker(None, new_build, N, 300)
        for r in range(args.rounds):
            for N in args.N:
                for name, co, bd in (("old", args.old_checkout, old_build), ("engine", None, new_build)):
                    rows.setdefault((name, N), []).append(_worker(co, bd, N, args.updates))
        for N in args.engine_only:
            _worker(None, new_build, N, 300)
            rows[("engine", N)] = [_worker(None, new_build, N, args.updates) for _ in range(args.rounds)]
    compile_s = _engine_compile_seconds()

    def med(name, N, key):
        vals = sorted(x[key] for x in rows[(name, N)])
        return vals[len(vals) // 2]

    print("| N | former kernel µs | engine kernel µs | ratio | former step() µs | engine step() µs |")
    print("|---|---|---|---|---|---|")
    result = {"compile_s": compile_s, "rows": []}
    for N in args.N:
        ko, ke = med("old", N, "kernel_us"), med("engine", N, "kernel_us")
        so, se = med("old", N, "step_us"), med("engine", N, "step_us")
        print(f"| {N} | {ko:.2f} | {ke:.2f} | {ke / ko:.2f} | {so:.2f} | {se:.2f} |")
        result["rows"].append({"N": N, "old_kernel_us": ko, "engine_kernel_us": ke, "old_step_us": so,
                               "engine_step_us": se})
    for N in args.engine_only:
        ke, se = med("engine", N, "kernel_us"), med("engine", N, "step_us")
        print(f"| {N} | – | {ke:.2f} | – | – | {se:.2f} |")
        result["rows"].append({"N": N, "engine_kernel_us": ke, "engine_step_us": se})
    print("\nengine compile time, fresh cache (one library for every N <= N_max):")
    for name, c in compile_s.items():
        print(f"  {name}: {c['wall_s']:.2f} s wall, {c['compiler_cpu_s']:.2f} s compiler CPU")
    print(f"  (load average at the end: {' / '.join(f'{v:.2f}' for v in os.getloadavg())})")
    if args.json:
        args.json.write_text(json.dumps(result, indent=1))
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
