"""Ctrl-C at named moments of a ``python -m quadmpc`` child: exit 130, no traceback, nothing written.

Each test puts the child at one moment through tests/ctrl_c_hooks (a
``sitecustomize`` the child imports while it starts; ``$QUADMPC_TEST_CTRL_C``
names the moment), waits for the marker the child prints there, and only
then sends SIGINT to the child's process group, as a terminal does. The
child waits at the moment for the signal (or, for the pre-flight check,
reports whether the signal arrived before the check ended), so no test can
pass by the signal missing the moment it is about, and none depends on the
machine's speed. Reference for every test: the README's promise (exit
status 130, no file written, one line on stderr; neither "Traceback" nor
"KeyboardInterrupt" on either stream).
"""

from __future__ import annotations

import os
import signal
import subprocess
import sys
import threading
from pathlib import Path

import pytest

HOOKS = Path(__file__).resolve().parent / "ctrl_c_hooks"

#: CasADi's one line when a SIGINT lands inside IPOPT: the proof, not a traceback.
IPOPT_HIT = 'WARNING("KeyboardInterruptException")'

#: Seconds a child has to reach its moment, and to exit after the signal (generous: a loaded machine).
REACH_S, EXIT_S = 120, 60


def _default_sigint() -> None:
    """In the child before exec: SIGINT back to its default (a runner may have it ignored), so Python installs its handler."""
    signal.signal(signal.SIGINT, signal.SIG_DFL)


def _ctrl_c_at(moment: str, marker: str, args: list[str], tmp_path: Path, send: bool = True) -> tuple[int, str]:
    """Run ``python -m quadmpc ARGS`` at ``moment``; SIGINT once ``marker`` is on stderr; (status, stdout + stderr).

    With ``send=False`` the moment signals the child itself (``swallow:``): the marker is only waited for.
    """
    env = {**os.environ, "QUADMPC_TEST_CTRL_C": moment,
           "PYTHONPATH": os.pathsep.join(filter(None, [str(HOOKS), os.environ.get("PYTHONPATH")]))}
    proc = subprocess.Popen([sys.executable, "-m", "quadmpc", *args], cwd=tmp_path, env=env,
                            stdout=subprocess.PIPE, stderr=subprocess.PIPE, start_new_session=True,
                            preexec_fn=_default_sigint)
    seen = threading.Event()
    chunks: list[bytes] = []

    def read() -> None:
        while data := proc.stderr.read1(4096):
            chunks.append(data)
            if marker.encode() in b"".join(chunks):
                seen.set()

    reader = threading.Thread(target=read, daemon=True)
    reader.start()
    try:
        reached = seen.wait(REACH_S)
        assert reached, f"the child never reached {moment}: {b''.join(chunks).decode(errors='replace')[-2000:]}"
        assert proc.poll() is None, "the child ended at its moment"
        if send:
            os.killpg(proc.pid, signal.SIGINT)
        proc.wait(EXIT_S)
    finally:
        if proc.poll() is None:
            os.killpg(proc.pid, signal.SIGKILL)
            proc.wait()
    reader.join(10)
    text = proc.stdout.read().decode(errors="replace") + b"".join(chunks).decode(errors="replace")
    return proc.returncode, text


def _assert_clean(code: int, text: str, tmp_path: Path) -> None:
    assert code == 130, text[-2000:]
    shown = text.replace(IPOPT_HIT, "")
    assert "Traceback" not in shown and "KeyboardInterrupt" not in shown, text[-2000:]
    assert "Error" not in shown, text[-2000:]
    assert sorted(p.name for p in tmp_path.iterdir()) == [], "something was written"


def _track(*extra: str) -> list[str]:
    return ["track", "--plant", "pointmass", "--out", "out", "--json", "s.json", *extra]


@pytest.mark.parametrize("module", ["click", "casadi"])
def test_ctrl_c_while_importing(module, tmp_path):
    # click loads before the command group exists (only the entry's handler can catch it); CasADi inside
    # the command. The child waits inside a string exec, where CPython notes the KeyboardInterrupt that
    # once made python -m end killed by SIGINT (status -2) although the interrupt was caught.
    code, text = _ctrl_c_at(f"import:{module}", f"@@ctrl-c import {module}",
                            _track("--controller", "smc", "--duration", "5"), tmp_path)
    _assert_clean(code, text, tmp_path)


def test_ctrl_c_during_the_preflight_check(tmp_path):
    # A 30000 s reference, sampled inside CasADi by the check; the child reports whether the signal
    # had arrived when the check ended, so the test fails (never passes) if it came too late.
    code, text = _ctrl_c_at("call:quadmpc.experiments.track:preflight", "@@ctrl-c enter",
                            _track("--controller", "smc", "--duration", "30000"), tmp_path)
    assert "@@ctrl-c leave pending=True" in text, "the signal did not arrive during the pre-flight check"
    assert "flying" not in text
    _assert_clean(code, text, tmp_path)


def test_ctrl_c_inside_ipopt(tmp_path):
    # The child waits for the signal in IPOPT's iteration callback: the KeyboardInterrupt is raised inside
    # IPOPT, and CasADi swallows it (the solve returns, User_Requested_Stop); the run must stop all the same.
    code, text = _ctrl_c_at("ipopt", "@@ctrl-c inside IPOPT",
                            _track("--controller", "ipopt", "--duration", "60"), tmp_path)
    assert "flying ipopt" in text and "interrupted; nothing written" in text, text[-2000:]
    _assert_clean(code, text, tmp_path)


def test_ctrl_c_while_the_results_are_written(tmp_path):
    # The figures are drawn after the runs' npz, CSV and JSON files are in the staged folder.
    code, text = _ctrl_c_at("block:quadmpc.experiments.plotting:write_figures", "@@ctrl-c block",
                            _track("--controller", "smc", "--duration", "2"), tmp_path)
    _assert_clean(code, text, tmp_path)


def test_ctrl_c_while_a_sweeps_workers_start(tmp_path):
    # The workers are starting (not yet connected): they must not get the Ctrl-C, nor print anything.
    code, text = _ctrl_c_at("block:quadmpc.experiments.sweep_cluster:LocalWorkers._wait_for_workers",
                            "@@ctrl-c block",
                            ["sweep", "--runs", "2", "--workers", "2", "--duration", "2", "--controllers", "smc",
                             "--out", "out", "--json", "s.json"], tmp_path)
    _assert_clean(code, text, tmp_path)


def test_ctrl_c_during_an_example(tmp_path):
    code, text = _ctrl_c_at("ipopt", "@@ctrl-c inside IPOPT",
                            ["example", "unicycle", "--solver", "ipopt", "--out", "out", "--json", "s.json"], tmp_path)
    _assert_clean(code, text, tmp_path)


def test_ctrl_c_swallowed_before_a_sweep_on_a_scheduler(tmp_path):
    # The runs fly on the scheduler's worker, so no flight here can notice the swallowed signal: the
    # driver must ask the command's handler, and write no sweep.json (without it: a whole sweep, exit 0).
    distributed = pytest.importorskip("distributed")
    # The worker a thread of this process (a 2 s run), reached over TCP like any scheduler.
    with distributed.LocalCluster(n_workers=1, threads_per_worker=1, processes=False, protocol="tcp",
                                  host="127.0.0.1", dashboard_address=None,
                                  scheduler_kwargs={"dashboard_address": "127.0.0.1:0"}) as cluster:
        code, text = _ctrl_c_at("swallow:quadmpc.experiments.sweep:connect_scheduler", "@@ctrl-c swallowed",
                                ["sweep", "--runs", "1", "--controllers", "smc", "--duration", "2",
                                 "--scheduler", cluster.scheduler_address, "--out", "out", "--json", "s.json"],
                                tmp_path, send=False)
    _assert_clean(code, text, tmp_path)
