"""Ctrl-C at random moments of every command (a script, not a test).

Starts ``quadmpc COMMAND`` in a session of its own, sends SIGINT to its whole
process group (as a terminal's Ctrl-C does, Dask's local workers included)
at a moment drawn uniformly from ``[0.05 s, --window]`` after the start
(start-up, settings, pre-flight check, compilation, flight) and checks the
promise of the README: exit status 130, no traceback on stdout or stderr,
nothing written (the command's folder and ``--json`` file absent). A try
whose command had already ended when the signal was due is drawn again
(it measures nothing). ``sweep`` keeps the records of finished runs by
design (a rerun resumes them): for it "nothing written" means no
``sweep.json`` and no ``--json`` file.

Target: every try of every command passes (the issue's 20 of 20).

Usage::

    .venv/bin/python benchmarks/bench_ctrl_c.py [--tries 20] [--window 8]
        [--only track-ipopt bench ...] [--scheduler] [--json ctrl_c.json]

``--scheduler`` adds ``sweep-scheduler``: the sweep on a Dask cluster that
this script starts (its workers outside the command's process group).
"""

from __future__ import annotations

import argparse
import json
import os
import random
import shutil
import signal
import subprocess
import sys
import tempfile
import time
from pathlib import Path
from typing import Any, Optional

#: Command name -> quadmpc arguments (OUT: the output folder, JSON: the --json file).
COMMANDS: dict[str, list[str]] = {
    **{f"track-{c}": ["track", "--controller", c, "--plant", "pointmass", "--duration", "3000",
                      "--out", "OUT", "--json", "JSON"]
       for c in ("improved", "improved-python", "cgmres", "mcgmres", "ipopt", "smc")},
    # se3 (rotorpy's controller) flies on the rotorpy plant only.
    "track-se3": ["track", "--controller", "se3", "--plant", "rotorpy", "--duration", "3000",
                  "--out", "OUT", "--json", "JSON"],
    "track-preflight": ["track", "--controller", "smc", "--plant", "pointmass", "--duration", "30000",
                        "--out", "OUT", "--json", "JSON"],
    "bench": ["bench", "--N", "5", "--duration", "600", "--out", "OUT"],
    "compare": ["compare", "--duration", "600", "--out", "OUT", "--json", "JSON"],
    "sweep": ["sweep", "--runs", "4", "--workers", "2", "--duration", "600", "--out", "OUT", "--json", "JSON"],
    "example": ["example", "cartpole", "--duration", "10000", "--out", "OUT", "--json", "JSON"],
}


def one_try(args: list[str], delay: float, folder: Path) -> Optional[dict[str, Any]]:
    """One interrupted run; None if the command ended before ``delay``."""
    out, js = folder / "out", folder / "summary.json"
    cmd = [sys.executable, "-m", "quadmpc", *[str(out) if a == "OUT" else str(js) if a == "JSON" else a
                                             for a in args]]
    proc = subprocess.Popen(cmd, stdout=subprocess.PIPE, stderr=subprocess.PIPE, cwd=folder,
                            start_new_session=True)
    time.sleep(delay)
    if proc.poll() is not None:
        proc.communicate()
        return None
    os.killpg(proc.pid, signal.SIGINT)
    t_signal = time.perf_counter()
    try:
        stdout, stderr = proc.communicate(timeout=120)
    except subprocess.TimeoutExpired:
        os.killpg(proc.pid, signal.SIGKILL)
        stdout, stderr = proc.communicate()
    exit_s = time.perf_counter() - t_signal
    text = (stdout + stderr).decode(errors="replace")
    sweep_written = out.exists() and (out / "sweep.json").exists()
    written = js.exists() or (out.exists() if args[0] != "sweep" else sweep_written)
    ok = proc.returncode == 130 and "Traceback" not in text and not written
    return {"delay_s": round(delay, 3), "code": proc.returncode, "traceback": "Traceback" in text,
            "written": written, "exit_after_signal_s": round(exit_s, 3), "ok": ok,
            "tail": "" if ok else text[-1500:]}


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--tries", type=int, default=20)
    parser.add_argument("--window", type=float, default=8.0, help="Latest moment of the signal, s.")
    parser.add_argument("--only", nargs="+", choices=[*COMMANDS, "sweep-scheduler"])
    parser.add_argument("--scheduler", action="store_true", help="Also the sweep on a scheduler started here.")
    parser.add_argument("--seed", type=int, default=0)
    parser.add_argument("--json", dest="json_path", help="Write the tries as JSON here.")
    args = parser.parse_args()

    commands = dict(COMMANDS)
    cluster = None
    if args.scheduler or (args.only and "sweep-scheduler" in args.only):
        from distributed import LocalCluster

        cluster = LocalCluster(n_workers=2, threads_per_worker=1, processes=True, host="127.0.0.1",
                               dashboard_address=None)
        commands["sweep-scheduler"] = ["sweep", "--runs", "4", "--duration", "600", "--scheduler",
                                       cluster.scheduler_address, "--out", "OUT", "--json", "JSON"]
    names = args.only or list(commands)
    rng = random.Random(args.seed)
    report: dict[str, Any] = {}
    try:
        for name in names:
            tries: list[dict[str, Any]] = []
            while len(tries) < args.tries:
                folder = Path(tempfile.mkdtemp(prefix=f"ctrl-c-{name}-"))
                try:
                    result = one_try(commands[name], rng.uniform(0.05, args.window), folder)
                finally:
                    shutil.rmtree(folder, ignore_errors=True)
                if result is not None:
                    tries.append(result)
                    if not result["ok"]:
                        print(f"  {name} FAILED at {result['delay_s']} s: {result}", file=sys.stderr)
            passed = sum(t["ok"] for t in tries)
            worst = max(t["exit_after_signal_s"] for t in tries)
            print(f"{name:>22}: {passed} of {len(tries)} tries exit 130, no traceback, nothing written "
                  f"(slowest exit {worst:.2f} s after the signal)")
            report[name] = {"passed": passed, "tries": tries}
    finally:
        if cluster is not None:
            cluster.close()
    if args.json_path:
        Path(args.json_path).write_text(json.dumps(report, indent=1) + "\n")
    sys.exit(0 if all(r["passed"] == len(r["tries"]) for r in report.values()) else 1)


if __name__ == "__main__":
    main()
