"""Record IPOPT's closed-loop run of the 12-state quadrotor example for tests/test_examples.py.

IPOPT on this OCP takes ~50 ms per update (1500 updates), too long for the
suite; the test flies the C/GMRES engine live and compares its closed-loop
cost with the cost recorded here. Run from a checkout with

    .venv/bin/python tests/data/record_quadrotor12_ipopt.py tests/data/quadrotor12_ipopt.json

The case: :data:`SETTINGS` of ``quadmpc.examples.quadrotor`` (N = 50, the
growing horizon T(t) = 0.5 s (1 − e^{−20 t}), Δt = 1 ms, 1.5 s from the
paper's X0), IPOPT with ``IpoptOcpSettings()`` defaults (hard bounds, tol 1e-10).
"""

from __future__ import annotations

import json
import subprocess
import sys

from quadmpc.examples import quadrotor
from quadmpc.engine.closed_loop import settings_dict
from quadmpc.engine.io import atomic_write_text, strict_json

#: The recorded case (the test builds the same settings and checks they match the file).
SETTINGS = dict(horizon=50, step=0.01, horizon_growth=20.0, dt=0.001, duration=1.5)


def main(path: str) -> None:
    s = quadrotor.QuadrotorSettings(**SETTINGS)
    r = quadrotor.simulate(s, solver="ipopt")
    if not r.ok or r.fallback_count:
        raise SystemExit(f"IPOPT run not clean: {r.status.value}, {r.fallback_count} fallbacks")
    commit = subprocess.run(["git", "rev-parse", "--short", "HEAD"], check=True, capture_output=True,
                            text=True).stdout.strip()
    doc = {"about": "IPOPT closed-loop run of the 12-state quadrotor example (tests/data/record_quadrotor12_ipopt.py)",
           "commit": commit, "case": SETTINGS, "settings": settings_dict(s), "closed_loop_cost": r.cost, "updates": len(r.records),
           "final_state": r.x[-1].tolist()}
    atomic_write_text(path, json.dumps(strict_json(doc), indent=1, allow_nan=False) + "\n")


if __name__ == "__main__":
    main(sys.argv[1])
