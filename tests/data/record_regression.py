"""Record the closed-loop inputs of the C/GMRES controllers for the engine regression test.

Run once from a checkout (it was run on main at f1246d4, before the general
engine replaced the fused whole-horizon kernel) with

    .venv/bin/python tests/data/record_regression.py tests/data/regression_lissajous.npz

Every case flies the paper's lissajous for 30 s (300 updates, N = 10,
k_max = 5, Δt = δ = 0.1 s) from the paper's initial state (§4.1) and stores, per
update, the applied input u (N), the fallback code, ‖F‖ and the GMRES
iterations; and the iterate U and U̇ right after ``reset``.
"""

from __future__ import annotations

import subprocess
import sys
from pathlib import Path

import numpy as np

from quadmpc.quadrotor.controllers import ControllerConfig, make_controller
from quadmpc.quadrotor.plants import PointMassPlant, RigidBodyPlant
from quadmpc.quadrotor.references import Lissajous
from quadmpc.quadrotor.sim import DEFAULT_X0, simulate

#: (case name, controller name, extra ControllerConfig fields)
CASES = (
    ("improved", "improved", {}),
    ("cgmres", "cgmres", {}),
    ("mcgmres", "mcgmres", {}),
    ("improved_ad", "improved", {"jvp": "ad"}),
    ("cgmres_ad", "cgmres", {"jvp": "ad"}),
    ("improved_offset_free", "improved", {"offset_free": True}),
    ("cgmres_rk4", "cgmres", {"discretization": "rk4"}),
)
PLANTS = (("point_mass", PointMassPlant), ("rigid_body", RigidBodyPlant))
DURATION = 30.0


def record() -> dict:
    data = {}
    for plant_name, plant_cls in PLANTS:
        plant = plant_cls().compile()
        for case, name, extra in CASES:
            cfg = ControllerConfig(name=name, horizon=10, kmax=5, reference=Lissajous(), **extra)
            ctrl = make_controller(cfg)
            ctrl.reset(0.0, np.asarray(DEFAULT_X0))
            key = f"{plant_name}/{case}"
            data[f"{key}/U0"] = ctrl.U
            data[f"{key}/Udot0"] = ctrl.Udot
            res = simulate(ctrl, Lissajous(), plant, duration=DURATION)
            rec = res.records
            data[f"{key}/u"] = np.asarray(res.u, dtype=float)
            data[f"{key}/fallback"] = np.asarray(rec.fallback, dtype=np.int8)
            data[f"{key}/residual_norm"] = np.asarray(rec.residual_norm, dtype=float)
            data[f"{key}/iterations"] = np.asarray(rec.iterations, dtype=np.int8)
            print(f"{key}: {len(rec.t)} updates, status {res.status.name}, "
                  f"fallbacks {np.bincount(rec.fallback, minlength=4).tolist()}", flush=True)
    commit = subprocess.run(["git", "rev-parse", "HEAD"], check=True, capture_output=True, text=True,
                            cwd=Path(__file__).resolve().parent).stdout.strip()
    data["commit"] = np.array(commit)
    return data


if __name__ == "__main__":
    out = Path(sys.argv[1] if len(sys.argv) > 1 else Path(__file__).with_name("regression_lissajous.npz"))
    np.savez_compressed(out, **record())
    print(f"wrote {out} ({out.stat().st_size} bytes)")
