"""How often ``improved`` applies ζ_aux, by reference and by phase of the flight (a script, not a test).

Flies ``improved`` (N = 10, k_max = 5, the rigid plant, 30 s from the paper's
start) on the lissajous, hover and step references, exactly as
``quadmpc track --trajectory NAME`` does, and reports for each the share of
updates at which the strict Lyapunov check chose ζ_aux (fallback code 1):
over the whole flight, in the approach (t < 2 s), settling (2 s ≤ t < 5 s)
and after 5 s, with the median position error of each phase and whether
the reference still moves after 5 s (its largest speed there).

Usage::

    .venv/bin/python benchmarks/bench_zeta_share.py [--json docs/data/zeta_share.json]
"""

from __future__ import annotations

import argparse
import json

import numpy as np

from quadmpc.engine.records import FALLBACK_LYAPUNOV
from quadmpc.experiments.config import TrackSettings
from quadmpc.experiments.track import fly

TRAJECTORIES = ("lissajous", "hover", "step")
PHASES = (("approach", 0.0, 2.0), ("settling", 2.0, 5.0), ("after_5s", 5.0, float("inf")))


def share_by_phase(name: str) -> dict:
    """The ζ_aux share of one ``quadmpc track --trajectory NAME`` flight, in total and by phase."""
    settings = TrackSettings.from_keys(trajectory=name)
    result = fly(settings, "improved")
    rec = result.records
    t_up = np.asarray(rec.t, dtype=float)
    aux = np.asarray(rec.fallback) == FALLBACK_LYAPUNOV
    error = np.linalg.norm(result.x[:, :3] - result.ref_p, axis=1)
    error_up = np.interp(t_up, result.t, error)
    speed = np.linalg.norm(result.ref_v, axis=1)
    row = {"trajectory": name, "status": result.status.value, "updates": int(t_up.size),
           "share": float(aux.mean()), "ref_speed_after_5s_max_m_s": float(speed[result.t >= 5.0].max())}
    for label, lo, hi in PHASES:
        m = (t_up >= lo) & (t_up < hi)
        row[f"share_{label}"] = float(aux[m].mean())
        row[f"median_error_{label}_m"] = float(np.median(error_up[m]))
    return row


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--json", default=None, help="write the rows here")
    args = parser.parse_args(argv)
    rows = [share_by_phase(name) for name in TRAJECTORIES]
    for r in rows:
        print(f"{r['trajectory']:>10}: ζ_aux {100 * r['share']:.1f} % (approach {100 * r['share_approach']:.0f} %, "
              f"settling {100 * r['share_settling']:.0f} %, after 5 s {100 * r['share_after_5s']:.0f} %)")
    doc = {"command": "benchmarks/bench_zeta_share.py", "controller": "improved", "N": 10, "kmax": 5,
           "plant": "rigid", "duration_s": 30.0, "rows": rows}
    if args.json is not None:
        with open(args.json, "w", encoding="utf-8") as f:
            json.dump(doc, f, indent=2)
            f.write("\n")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
