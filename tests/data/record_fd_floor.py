"""Record how closely the former kernel reproduces itself: the floor of the engine regression test.

Run on the former checkout (main f1246d4, the fused whole-horizon kernel), from
this directory's copy of the script:

    git worktree add /tmp/oldmain f1246d4
    ln -s ../codegen/templates /tmp/oldmain/quadmpc/templates
    PYTHONPATH=/tmp/oldmain python tests/data/record_fd_floor.py tests/data/regression_fd_floor.json

For every case of ``record_regression.py`` it flies the same 30 s twice more,
from the initial state moved by one ulp up and down (``numpy.nextafter``), and
stores the largest relative change of the applied inputs against the
unperturbed flight (the measure of ``tests/test_engine_regression.py``):
how far the former kernel's own inputs move under a change of its input in
the last bit. Forward-difference products divide last-bit differences of F
by h = 1e-6, so for them this floor is 4e-10..9e-6; with exact products it is
at rounding level.
"""

from __future__ import annotations

import json
import subprocess
import sys
from pathlib import Path

import numpy as np

from quadmpc.quadrotor.controllers import ControllerConfig, make_controller
from quadmpc.quadrotor.references import Lissajous
from quadmpc.quadrotor.sim import DEFAULT_X0, simulate

from record_regression import CASES, DURATION, PLANTS


def relative_change(u, u_ref) -> float:
    """max over updates of max_j |u_j − u_ref,j| / max_j |u_ref,j|."""
    return float(np.max(np.max(np.abs(u - u_ref), axis=1) / np.max(np.abs(u_ref), axis=1)))


def record() -> dict:
    x0 = np.asarray(DEFAULT_X0, dtype=float)
    starts = {"base": x0, "up": np.nextafter(x0, np.inf), "down": np.nextafter(x0, -np.inf)}
    floors = {}
    for plant_name, plant_cls in PLANTS:
        plant = plant_cls().compile()
        for case, name, extra in CASES:
            u = {}
            for tag, start in starts.items():
                cfg = ControllerConfig(name=name, horizon=10, kmax=5, reference=Lissajous(), **extra)
                res = simulate(make_controller(cfg), Lissajous(), plant, duration=DURATION, x0=start)
                u[tag] = np.asarray(res.u, dtype=float)
            key = f"{plant_name}/{case}"
            floors[key] = max(relative_change(u["up"], u["base"]), relative_change(u["down"], u["base"]))
            print(f"{key}: {floors[key]:.2e}", flush=True)
    commit = subprocess.run(["git", "rev-parse", "HEAD"], check=True, capture_output=True, text=True,
                            cwd=Path(sys.modules["quadmpc"].__file__).resolve().parent).stdout.strip()
    return {"commit": commit, "perturbation": "x0 one ulp up and down (numpy.nextafter)",
            "duration_s": DURATION, "floor": floors}


if __name__ == "__main__":
    out = Path(sys.argv[1] if len(sys.argv) > 1 else Path(__file__).with_name("regression_fd_floor.json"))
    tmp = out.with_name(out.name + ".tmp")
    tmp.write_text(json.dumps(record(), indent=2, sort_keys=True) + "\n")
    tmp.replace(out)
    print(f"wrote {out}")
