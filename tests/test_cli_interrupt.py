"""Ctrl-C stops a command with exit status 130 and writes nothing, IPOPT runs included.

CasADi catches a SIGINT that arrives while IPOPT solves and returns normally
(status ``NonIpopt_Exception_Thrown``); :func:`quadmpc.engine.interrupt.sigint_guard`
re-raises it. The flight is long (3000 updates of ~1-2 ms, almost all inside
IPOPT), the signal is sent once the progress bar shows the flight running.
"""

from __future__ import annotations

import os
import signal
import subprocess
import sys
import threading
import time

import pytest

from quadmpc.engine.interrupt import sigint_guard


@pytest.fixture(autouse=True)
def _python_sigint_handler():
    """Python's own SIGINT handler for each test, whatever the runner inherited.

    A process started in the background without job control (``make test &``
    from a script, some CI runners) inherits SIGINT *ignored*, and Python then
    keeps it ignored: these tests would measure that instead of the code.
    """
    previous = signal.signal(signal.SIGINT, signal.default_int_handler)
    yield
    signal.signal(signal.SIGINT, previous)


def _default_sigint() -> None:
    """In the child before exec: SIGINT back to its default, so that Python installs its handler."""
    signal.signal(signal.SIGINT, signal.SIG_DFL)


def _interrupt_when_flying(args, tmp_path):
    out = tmp_path / "out"
    cmd = [sys.executable, "-m", "quadmpc", "track", *args, "--out", str(out), "--json", str(tmp_path / "s.json"),
           "--progress"]
    proc = subprocess.Popen(cmd, stdout=subprocess.PIPE, stderr=subprocess.PIPE, cwd=tmp_path,
                            preexec_fn=_default_sigint)
    seen = threading.Event()
    chunks = []

    def read() -> None:
        while True:
            data = proc.stderr.read1(4096)
            if not data:
                return
            chunks.append(data)
            if b"upd" in data:
                seen.set()

    reader = threading.Thread(target=read, daemon=True)
    reader.start()
    assert seen.wait(120), b"".join(chunks).decode(errors="replace")
    time.sleep(0.5)
    # The flight must still be running when the signal is sent; otherwise the
    # test would measure nothing (an exit 0 of a finished flight).
    assert proc.poll() is None, "the flight ended before Ctrl-C was sent: lengthen it"
    proc.send_signal(signal.SIGINT)
    try:
        proc.wait(60)
    finally:
        if proc.poll() is None:
            proc.kill()
    reader.join(5)
    return proc.returncode, out, b"".join(chunks).decode(errors="replace")


def test_ctrl_c_during_ipopt_exits_130_and_writes_nothing(tmp_path):
    code, out, err = _interrupt_when_flying(
        ["--controller", "ipopt", "--plant", "pointmass", "--N", "40", "--duration", "2000"], tmp_path)
    assert code == 130, err[-2000:]
    assert "interrupted" in err
    assert not out.exists() and not (tmp_path / "s.json").exists()
    assert [p.name for p in tmp_path.iterdir()] == []


def test_sigint_guard_reraises_a_swallowed_interrupt():
    swallowed = []
    with pytest.raises(KeyboardInterrupt):
        with sigint_guard():
            try:
                os.kill(os.getpid(), signal.SIGINT)
                time.sleep(1)  # the handler runs here
            except KeyboardInterrupt:
                swallowed.append(True)  # as CasADi does
    assert swallowed == [True]
    # The handler is restored afterwards.
    assert signal.getsignal(signal.SIGINT) is signal.default_int_handler


def test_sigint_guard_is_silent_without_a_signal():
    with sigint_guard():
        value = 1 + 1
    assert value == 2
    assert signal.getsignal(signal.SIGINT) is signal.default_int_handler


class _SwallowingSolver:
    """Stands in for a CasADi nlpsol: gets a SIGINT mid-solve and swallows it, as CasADi does with IPOPT."""

    def __call__(self, **kwargs):
        try:
            os.kill(os.getpid(), signal.SIGINT)
            time.sleep(1)
        except KeyboardInterrupt:
            pass
        return {}

    def stats(self):
        return {"return_status": "NonIpopt_Exception_Thrown", "iter_count": 0}


def test_ipopt_controller_raises_the_interrupt_its_solver_swallowed():
    import numpy as np

    from quadmpc.quadrotor.ocp import Ocp
    from quadmpc.quadrotor.solvers.ipopt import IpoptController, IpoptSettings

    ctrl = IpoptController(IpoptSettings(ocp=Ocp(horizon=2)))
    ctrl.reset(0.0, np.array([0.1, 0.01, 0.01, 0.0, 0.0, 0.0]))
    ctrl._cold = ctrl._warm = _SwallowingSolver()
    with pytest.raises(KeyboardInterrupt):
        ctrl.step(0.0, np.array([0.1, 0.01, 0.01, 0.0, 0.0, 0.0]))


def test_engine_ipopt_solver_raises_the_interrupt_its_solver_swallowed():
    import numpy as np

    from quadmpc.engine.ipopt import IpoptOcpSolver
    from quadmpc.examples import unicycle

    s = unicycle.UnicycleSettings(horizon=4, x0=(-0.9, -0.05, 0.1), start_x=-0.6)
    solver = IpoptOcpSolver(unicycle.description(s))
    solver._cold = solver._warm = _SwallowingSolver()
    P = unicycle.reference(s, s.step * np.arange(5))
    with pytest.raises(KeyboardInterrupt):
        solver.solve(s.x0, P, s.obstacle, np.array([s.speed, 0.0]), s.step)
