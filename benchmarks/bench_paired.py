"""Two checkouts of quadmpc timed side by side: ``quadmpc bench`` medians, alternating pinned processes.

    python benchmarks/bench_paired.py --base /tmp/base --lead . --N 5 10 15 --rounds 10

``--base`` and ``--lead`` are checkouts that each have their own ``.venv`` (``make build`` in each: an editable
install maps ``quadmpc.templates`` onto its own checkout, so one venv cannot time two). For every N, each round
runs ``quadmpc bench`` once per side (base first on even rounds, lead first on odd ones, so that the machine's
drift hits both alike), pinned to one CPU with ``taskset`` where it exists, and reads from its JSON the median
update time seen from Python (``median_us``) and inside the native library (``kernel_median_us``) of every
controller. Prints, per controller and N, the median and the minimum over the rounds of each side and the
lead/base ratios; ``--json`` writes every round's numbers. Slow spells of a shared machine hit whole processes:
compare the ratios of medians and of minima, not single rounds.
"""

from __future__ import annotations

import argparse
import json
import shutil
import statistics
import subprocess
import sys
import tempfile
from pathlib import Path

from quadmpc.engine.io import atomic_write_text


def _bench(root: Path, N: int, controllers: list, duration: float, cpu: str | None) -> dict:
    """One ``quadmpc bench`` process of checkout ``root``: {controller: (median_us, kernel_median_us)}."""
    with tempfile.TemporaryDirectory() as tmp:
        out = Path(tmp) / "bench.json"
        cmd = [str(root / ".venv" / "bin" / "quadmpc"), "bench", "--N", str(N), "--controllers", *controllers,
               "--repeat", "1", "--duration", str(duration), "--json", str(out)]
        if cpu is not None:
            cmd = ["taskset", "-c", cpu, *cmd]
        subprocess.run(cmd, check=True, cwd=root, stdout=subprocess.DEVNULL, stderr=subprocess.PIPE)
        rows = json.loads(out.read_text())["rows"]
    return {r["controller"]: (r["median_us"], r["kernel_median_us"]) for r in rows}


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--base", type=Path, required=True, help="checkout timed as the reference (with its .venv)")
    ap.add_argument("--lead", type=Path, default=Path("."), help="checkout timed against it (default: this one)")
    ap.add_argument("--N", type=int, nargs="+", default=[10], help="horizons (default 10)")
    ap.add_argument("--controllers", nargs="+", default=["improved", "mcgmres"],
                    help="C/GMRES controllers of the registry to time (default improved mcgmres)")
    ap.add_argument("--rounds", type=int, default=10, help="processes per side and N (default 10, at least 2)")
    ap.add_argument("--duration", type=float, default=60.0, help="flight time of one process, s (default 60)")
    ap.add_argument("--cpu", default="1", help="CPU to pin to with taskset (default 1; 'none': no pinning)")
    ap.add_argument("--json", type=Path, help="write every round's numbers here")
    args = ap.parse_args(argv)
    if args.rounds < 2:
        ap.error(f"--rounds must be at least 2, got {args.rounds}")
    for side in (args.base, args.lead):
        if not (side / ".venv" / "bin" / "quadmpc").is_file():
            ap.error(f"{side} has no .venv/bin/quadmpc: run `make build` there first")
    cpu = None if args.cpu == "none" or shutil.which("taskset") is None else args.cpu
    sides = {"base": args.base.resolve(), "lead": args.lead.resolve()}
    data = {}
    for N in args.N:
        runs = {"base": [], "lead": []}
        for r in range(args.rounds):
            for side in (("base", "lead") if r % 2 == 0 else ("lead", "base")):
                runs[side].append(_bench(sides[side], N, args.controllers, args.duration, cpu))
            print(f"N = {N}: round {r + 1}/{args.rounds}", file=sys.stderr)
        data[N] = runs
        for c in args.controllers:
            step = {s: [run[c][0] for run in runs[s]] for s in runs}
            kern = {s: [run[c][1] for run in runs[s]] for s in runs}
            ratio = statistics.median(step["lead"]) / statistics.median(step["base"])
            kratio = statistics.median(kern["lead"]) / statistics.median(kern["base"])
            print(f"{c:10s} N = {N:3d}: step() median {statistics.median(step['base']):.3f} -> "
                  f"{statistics.median(step['lead']):.3f} us ({ratio:.3f}x, min {min(step['lead']) / min(step['base']):.3f}x); "
                  f"kernel median {statistics.median(kern['base']):.3f} -> {statistics.median(kern['lead']):.3f} us "
                  f"({kratio:.3f}x, min {min(kern['lead']) / min(kern['base']):.3f}x)")
    if args.json is not None:
        atomic_write_text(args.json, json.dumps({"base": str(sides["base"]), "lead": str(sides["lead"]),
                                                 "pinned_cpu": cpu, "rounds": data}, indent=1) + "\n")
    return 0


if __name__ == "__main__":
    sys.exit(main())
