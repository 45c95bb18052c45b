"""Ctrl-C at random moments of every command (a script, not a test).

Starts ``python -m quadmpc COMMAND`` in a session of its own, sends SIGINT to
its whole process group (as a terminal's Ctrl-C does, a local sweep's
workers included if they were in it) at a moment drawn uniformly from
``[0.05 s, --window]`` after the start (start-up and imports, settings, the
pre-flight check, compilation, the flight) for half the tries and from
``[0.05 s, --early]`` for the other half and checks the promise of the
README: exit status 130, nothing written (the command's ``--out`` folder
and ``--json`` file absent), and neither "Traceback" nor "KeyboardInterrupt"
on stdout or stderr. The one line CasADi prints when the signal lands inside
IPOPT (``WARNING("KeyboardInterruptException")``) is not a traceback: it is
counted as the proof that the try signalled IPOPT, and left out of the
"KeyboardInterrupt" check. A try whose command had already ended when the
signal was due is drawn again (it measures nothing). ``sweep`` keeps the
records of runs that finished before the Ctrl-C by design (a rerun resumes
them): for it "nothing written" means no ``sweep.json``, no ``--json`` file
and no folder unless a run finished; the records kept are counted apart.

For each try the phase the signal hit is read from the output: before the
flight (``track`` had not printed its "flying ..." line: start-up, imports,
settings, pre-flight check), in IPOPT (CasADi's line), or later.

Target: every try of every command passes (the issue's 20 of 20).

Usage::

    .venv/bin/python benchmarks/bench_ctrl_c.py [--tries 20] [--window 8]
        [--early 2] [--only track-ipopt bench ...] [--json ctrl_c.json]

``sweep-scheduler`` is the sweep on a Dask scheduler and worker processes
that this script starts (``distributed.cli.dask_scheduler`` and
``dask_worker``, outside the command's process group) and stops at the end.
"""

from __future__ import annotations

import argparse
import collections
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

#: Command name -> quadmpc arguments (OUT: the output folder, JSON: the --json file, SCHEDULER: its address).
COMMANDS: dict[str, list[str]] = {
    **{f"track-{c}": ["track", "--controller", c, "--plant", "pointmass", "--duration", "3000",
                      "--out", "OUT", "--json", "JSON"]
       for c in ("improved", "cgmres", "mcgmres", "ipopt", "smc")},
    "bench": ["bench", "--N", "5", "--duration", "600", "--out", "OUT"],
    "compare": ["compare", "--duration", "600", "--out", "OUT", "--json", "JSON"],
    "sweep": ["sweep", "--runs", "4", "--workers", "2", "--duration", "600", "--out", "OUT", "--json", "JSON"],
    "sweep-scheduler": ["sweep", "--runs", "4", "--duration", "600", "--scheduler", "SCHEDULER",
                        "--out", "OUT", "--json", "JSON"],
    "example": ["example", "cartpole", "--duration", "10000", "--out", "OUT", "--json", "JSON"],
}

#: Further commands, run with --only: the Python twin, rotorpy's SE3 controller (rotorpy plant only)
#: and a pre-flight check that samples a long reference.
EXTRA: dict[str, list[str]] = {
    "track-improved-python": ["track", "--controller", "improved-python", "--plant", "pointmass",
                              "--duration", "3000", "--out", "OUT", "--json", "JSON"],
    "track-se3": ["track", "--controller", "se3", "--plant", "rotorpy", "--duration", "3000",
                  "--out", "OUT", "--json", "JSON"],
    "track-preflight": ["track", "--controller", "smc", "--plant", "pointmass", "--duration", "30000",
                        "--out", "OUT", "--json", "JSON"],
}

#: CasADi's one line when a SIGINT lands inside IPOPT.
IPOPT_HIT = 'WARNING("KeyboardInterruptException")'


def one_try(args: list[str], delay: float, folder: Path, scheduler: Optional[str]) -> Optional[dict[str, Any]]:
    """One interrupted run; None if the command ended before ``delay``."""
    out, js = folder / "out", folder / "summary.json"
    names = {"OUT": str(out), "JSON": str(js), "SCHEDULER": scheduler or ""}
    cmd = [sys.executable, "-m", "quadmpc", *[names.get(a, a) for a in args]]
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
    records = len(list((out / "runs").glob("*.json"))) if (out / "runs").is_dir() else 0
    if args[0] == "sweep":
        written = js.exists() or (out / "sweep.json").exists() or (out.exists() and records == 0)
    else:
        written = js.exists() or out.exists()
    traceback = "Traceback" in text
    keyboard = "KeyboardInterrupt" in text.replace(IPOPT_HIT, "")
    phase = ("in IPOPT" if IPOPT_HIT in text
             else "before the flight" if args[0] == "track" and "flying" not in text else "later")
    ok = proc.returncode == 130 and not traceback and not keyboard and not written
    return {"delay_s": round(delay, 3), "code": proc.returncode, "traceback": traceback,
            "keyboard_interrupt": keyboard, "written": written, "records_kept": records, "phase": phase,
            "exit_after_signal_s": round(exit_s, 3), "ok": ok, "tail": "" if ok else text[-1500:]}


def start_scheduler(folder: Path, workers: int = 2) -> tuple[str, list[subprocess.Popen]]:
    """A Dask scheduler and ``workers`` single-threaded workers on this machine; (address, processes)."""
    info = folder / "scheduler.json"
    quiet = {**os.environ, "DASK_LOGGING__DISTRIBUTED": "error"}
    procs = [subprocess.Popen([sys.executable, "-m", "distributed.cli.dask_scheduler", "--host", "127.0.0.1",
                               "--port", "0", "--no-dashboard", "--scheduler-file", str(info)],
                              env=quiet, stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL,
                              start_new_session=True)]
    deadline = time.monotonic() + 60
    while not info.exists() and time.monotonic() < deadline:
        time.sleep(0.1)
    time.sleep(0.2)  # the file is written whole, but give the scheduler its first loop
    address = json.loads(info.read_text())["address"]
    procs.append(subprocess.Popen([sys.executable, "-m", "distributed.cli.dask_worker", address, "--nthreads", "1",
                                   "--nworkers", str(workers), "--no-dashboard"],
                                  env=quiet, stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL,
                                  start_new_session=True))
    from distributed import Client

    with Client(address, timeout=60) as client:
        client.wait_for_workers(workers, timeout=120)
    return address, procs


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--tries", type=int, default=20)
    parser.add_argument("--window", type=float, default=8.0, help="Latest moment of the signal, s.")
    parser.add_argument("--early", type=float, default=2.0,
                        help="Half the tries signal within this many s of the start, s.")
    parser.add_argument("--only", nargs="+", choices=[*COMMANDS, *EXTRA])
    parser.add_argument("--seed", type=int, default=0)
    parser.add_argument("--json", dest="json_path", help="Write the tries as JSON here.")
    args = parser.parse_args()
    # Started in the background without job control (nohup, `&` in a script), this process and every
    # command it starts would inherit SIGINT ignored, and Python keeps it so: the tries would measure that.
    signal.signal(signal.SIGINT, signal.default_int_handler)

    commands = {**COMMANDS, **EXTRA}
    names = args.only or list(COMMANDS)
    rng = random.Random(args.seed)
    report: dict[str, Any] = {}
    scheduler, helpers = None, []
    home = Path(tempfile.mkdtemp(prefix="ctrl-c-"))
    try:
        if "sweep-scheduler" in names:
            scheduler, helpers = start_scheduler(home)
        for name in names:
            tries: list[dict[str, Any]] = []
            while len(tries) < args.tries:
                folder = Path(tempfile.mkdtemp(prefix=f"{name}-", dir=home))
                try:
                    # Half the tries early (start-up, imports, settings, pre-flight: the first
                    # --early s), so that uniform draws do not leave those moments to chance.
                    late = len(tries) % 2 == 1
                    delay = rng.uniform(0.05, args.window if late else min(args.early, args.window))
                    result = one_try(commands[name], delay, folder, scheduler)
                finally:
                    shutil.rmtree(folder, ignore_errors=True)
                if result is not None:
                    tries.append(result)
                    if not result["ok"]:
                        print(f"  {name} FAILED at {result['delay_s']} s: {result}", file=sys.stderr)
            passed = sum(t["ok"] for t in tries)
            codes = dict(collections.Counter(t["code"] for t in tries))
            phases = dict(collections.Counter(t["phase"] for t in tries))
            row = {"passed": passed, "tries": len(tries), "exit_codes": codes,
                   "written": sum(t["written"] for t in tries),
                   "tracebacks": sum(t["traceback"] for t in tries),
                   "keyboard_interrupt": sum(t["keyboard_interrupt"] for t in tries),
                   "records_kept": sum(t["records_kept"] > 0 for t in tries), "phases": phases,
                   "delay_s": [min(t["delay_s"] for t in tries), max(t["delay_s"] for t in tries)],
                   "slowest_exit_s": max(t["exit_after_signal_s"] for t in tries)}
            print(f"{name:>16}: {passed}/{len(tries)} ok; exit codes {codes}; written {row['written']}; "
                  f"tracebacks {row['tracebacks']}; KeyboardInterrupt {row['keyboard_interrupt']}; "
                  f"phases {phases}; slowest exit {row['slowest_exit_s']:.2f} s", flush=True)
            report[name] = {**row, "all": tries}
    finally:
        for proc in reversed(helpers):
            proc.terminate()
            try:
                proc.wait(20)
            except subprocess.TimeoutExpired:
                proc.kill()
        shutil.rmtree(home, ignore_errors=True)
    if args.json_path:
        Path(args.json_path).write_text(json.dumps(report, indent=1) + "\n")
    sys.exit(0 if all(r["passed"] == r["tries"] for r in report.values()) else 1)


if __name__ == "__main__":
    main()
