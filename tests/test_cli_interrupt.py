"""Ctrl-C stops a command with exit status 130 and writes nothing, IPOPT runs included.

CasADi catches a SIGINT that arrives while IPOPT solves and returns normally
(status ``NonIpopt_Exception_Thrown``) or raises another error;
:mod:`quadmpc.engine.interrupt` notes the signal in its handler so that it is
never lost. The tests cannot pass by the signal missing what they test: a
flight is signalled only once its progress bar shows it running (and must
still be running), the IPOPT tests repeat at random moments until CasADi
reports that the signal landed inside IPOPT, and the pre-flight test checks
that the flight had not started.
"""

from __future__ import annotations

import os
import random
import signal
import subprocess
import sys
import threading
import time

import pytest

import click

from quadmpc.cli import QuadmpcGroup
from quadmpc.engine.interrupt import SigintLatch, interrupt_pending, raise_if_interrupted, sigint_guard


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


#: CasADi's warning when a SIGINT lands inside IPOPT (the swallowed interrupt).
IPOPT_HIT = "KeyboardInterruptException"


def _interrupt(cmd, tmp_path, *, marker=b"upd", delay=0.5, before=None):
    """Run ``quadmpc CMD``, send SIGINT ``delay`` s after ``marker`` appears on stderr; (code, stderr).

    With ``before``, the signal must come before that text appears (e.g. the
    flight's first line), else the test fails rather than measure the wrong
    moment.
    """
    proc = subprocess.Popen([sys.executable, "-m", "quadmpc", *cmd], stdout=subprocess.PIPE,
                            stderr=subprocess.PIPE, cwd=tmp_path, preexec_fn=_default_sigint)
    seen = threading.Event()
    chunks = []

    def read() -> None:
        while True:
            data = proc.stderr.read1(4096)
            if not data:
                return
            chunks.append(data)
            if marker is None or marker in b"".join(chunks):
                seen.set()

    reader = threading.Thread(target=read, daemon=True)
    reader.start()
    if marker is None:
        seen.set()
    assert seen.wait(120), b"".join(chunks).decode(errors="replace")
    time.sleep(delay)
    # The command must still be running when the signal is sent; otherwise the
    # test would measure nothing (an exit 0 of a finished run).
    assert proc.poll() is None, "the command ended before Ctrl-C was sent: lengthen it"
    if before is not None:
        assert before not in b"".join(chunks), "Ctrl-C came too late for the moment this test is about"
    proc.send_signal(signal.SIGINT)
    try:
        proc.wait(60)
    finally:
        if proc.poll() is None:
            proc.kill()
    reader.join(5)
    stdout = proc.stdout.read().decode(errors="replace")
    return proc.returncode, b"".join(chunks).decode(errors="replace") + stdout


def _assert_interrupted(code, err, tmp_path):
    assert code == 130, err[-2000:]
    assert "Traceback" not in err and "Error" not in err, err[-2000:]
    assert [p.name for p in tmp_path.iterdir()] == []


def test_ctrl_c_during_bench_exits_130_and_writes_nothing(tmp_path):
    code, err = _interrupt(["bench", "--N", "5", "--controllers", "improved", "--duration", "600",
                            "--out", str(tmp_path / "out"), "--progress"], tmp_path,
                           delay=random.uniform(0.1, 0.6))
    _assert_interrupted(code, err, tmp_path)


def _group_with(callback):
    """A ``quadmpc`` group with one extra command ``go`` running ``callback``."""
    group = QuadmpcGroup(name="quadmpc")
    group.add_command(click.Command("go", callback=callback))
    return group


def _swallowed_sigint():
    """Deliver a SIGINT to this process and swallow the KeyboardInterrupt, as CasADi does."""
    try:
        os.kill(os.getpid(), signal.SIGINT)
        time.sleep(1)
    except KeyboardInterrupt:
        pass


@pytest.mark.parametrize("then", ["return", "system_error", "usage_error", "write"])
def test_cli_exits_130_after_a_swallowed_ctrl_c(then, tmp_path, capsys):
    target = tmp_path / "written.txt"

    def go():
        _swallowed_sigint()
        if then == "system_error":
            raise SystemError("<built-in function Function_call> returned a result with an exception set")
        if then == "usage_error":
            raise click.BadParameter("not finite", param_hint="'--x0'")
        if then == "write":
            raise_if_interrupted()
            target.write_text("late")

    with pytest.raises(SystemExit) as exc:
        _group_with(go).main(["go"])
    assert exc.value.code == 130
    err = capsys.readouterr().err
    assert err.strip().endswith("Aborted!") and "Error" not in err and "Traceback" not in err
    assert not target.exists()


def test_cli_second_ctrl_c_does_not_break_the_clean_up(capsys):
    cleaned = []

    def go():
        try:
            os.kill(os.getpid(), signal.SIGINT)
            time.sleep(1)
        finally:
            os.kill(os.getpid(), signal.SIGINT)  # pressed again during the clean-up
            time.sleep(0.05)
            cleaned.append(True)

    with pytest.raises(SystemExit) as exc:
        _group_with(go).main(["go"])
    assert exc.value.code == 130 and cleaned == [True]
    assert "Traceback" not in capsys.readouterr().err


def test_cli_without_ctrl_c_restores_the_handler():
    with pytest.raises(SystemExit) as exc:
        _group_with(lambda: None).main(["go"])
    assert exc.value.code == 0
    assert signal.getsignal(signal.SIGINT) is signal.default_int_handler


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


def test_sigint_guard_raises_the_interrupt_instead_of_the_error_it_caused():
    with pytest.raises(KeyboardInterrupt) as exc:
        with sigint_guard():
            _swallowed_sigint()
            raise RuntimeError("Error in Function::call for 'solver'")  # CasADi's own error after the signal
    assert isinstance(exc.value.__cause__, RuntimeError)


def test_sigint_guard_keeps_an_error_without_a_signal():
    with pytest.raises(RuntimeError):
        with sigint_guard():
            raise RuntimeError("a real failure")


def test_interrupt_pending_sees_a_latch_down_the_chain():
    outer = SigintLatch(signal.default_int_handler)
    signal.signal(signal.SIGINT, outer)
    try:
        with sigint_guard():  # the guard's latch chains to the outer one
            assert not interrupt_pending()
            outer.hit = True
            assert interrupt_pending()
            with pytest.raises(KeyboardInterrupt):
                raise_if_interrupted()
            outer.hit = False
    finally:
        signal.signal(signal.SIGINT, signal.default_int_handler)
    assert not interrupt_pending()


def test_interrupt_probe_sees_a_signal_through_a_guard_installed_later():
    """Reference: interrupt_pending(). The probe taken before a guard sees a SIGINT that reaches the guard."""
    from quadmpc.engine.interrupt import interrupt_probe

    assert interrupt_probe()() is False  # no latch: nothing can be swallowed unnoticed
    outer = SigintLatch(signal.default_int_handler)
    signal.signal(signal.SIGINT, outer)
    try:
        probe = interrupt_probe()
        assert probe() is False
        with pytest.raises(KeyboardInterrupt):
            with sigint_guard():  # chains to the outer latch
                os.kill(os.getpid(), signal.SIGINT)
                time.sleep(0.05)  # the handler runs at the next bytecode boundary
        assert probe() is True and interrupt_pending() is True
    finally:
        signal.signal(signal.SIGINT, signal.default_int_handler)


def test_simulator_stops_on_a_ctrl_c_at_random_moments_of_ipopt_updates(capfd):
    """In-process: SIGINT at random moments of IPOPT updates; every flight ends INTERRUPTED at once.

    Repeated until CasADi reports a signal inside IPOPT (it is there most of
    the time), so the test cannot pass by always missing the solver.
    """
    from quadmpc.experiments.config import TrackSettings
    from quadmpc.quadrotor.results import ExitStatus
    from quadmpc.quadrotor.sim import simulate

    settings = TrackSettings.from_keys(controller="ipopt", plant="pointmass", N=40, duration=60.0)
    reference = settings.validate()
    controller = settings.make_controller("ipopt", reference)
    plant = settings.make_plant("ipopt")
    rng = random.Random(3)
    latch = SigintLatch(signal.default_int_handler)  # as the command line's handler
    signal.signal(signal.SIGINT, latch)
    landed = 0
    try:
        for _ in range(12):
            latch.hit = False
            start = rng.randint(2, 10)

            def progress(k, K, start=start):
                if k == start:
                    threading.Timer(rng.uniform(0.0, 0.01), os.kill, (os.getpid(), signal.SIGINT)).start()

            result = simulate(controller, reference, plant, settings.flight.duration,
                              x0=settings.initial_state(), progress=progress)
            assert result.status is ExitStatus.INTERRUPTED, (result.status, result.message)
            assert len(result.t) < start + 50, "the flight went on after Ctrl-C"
            landed += IPOPT_HIT in capfd.readouterr().err
            if landed >= 2:
                break
    finally:
        signal.signal(signal.SIGINT, signal.default_int_handler)
    assert landed, "no Ctrl-C landed inside IPOPT"


def test_sigint_deferred_holds_the_signal_until_the_block_ends():
    from quadmpc.engine.interrupt import sigint_deferred

    finished = []
    with pytest.raises(KeyboardInterrupt):
        with sigint_deferred():
            os.kill(os.getpid(), signal.SIGINT)
            time.sleep(0.2)  # the handler runs here, and raises nothing
            finished.append(True)
    assert finished == [True]
    assert signal.getsignal(signal.SIGINT) is signal.default_int_handler


def test_exit_interrupted_is_status_130_after_an_interrupt_caught_in_a_string_exec(tmp_path):
    """Reference: the exit status a caller asks for (130), under ``python -m``.

    CPython notes a KeyboardInterrupt that ends a string exec (as in a
    dataclass's creation) even when it is caught, and ``python -m`` then ends
    killed by SIGINT (status -2) instead of exiting as asked.
    """
    (tmp_path / "caught.py").write_text(
        "import sys\nfrom quadmpc.engine.interrupt import exit_interrupted\n"
        "try:\n    exec('raise KeyboardInterrupt')\nexcept KeyboardInterrupt:\n"
        "    exit_interrupted() if sys.argv[1] == 'ours' else sys.exit(130)\n")
    codes = {how: subprocess.run([sys.executable, "-m", "caught", how], cwd=tmp_path).returncode
             for how in ("plain", "ours")}
    assert codes["ours"] == 130, codes


def test_command_sigint_raises_once_and_never_once_disarmed():
    from quadmpc.engine.interrupt import CommandSigint

    handler = CommandSigint.install()
    try:
        assert CommandSigint.current() is handler and interrupt_pending() is False
        with pytest.raises(KeyboardInterrupt):
            os.kill(os.getpid(), signal.SIGINT)
            time.sleep(1)
        os.kill(os.getpid(), signal.SIGINT)  # a second one: noted only
        time.sleep(0.05)
        assert handler.hit and interrupt_pending()
        handler.hit = False
        handler.disarm()
        os.kill(os.getpid(), signal.SIGINT)  # the command has ended: noted only
        time.sleep(0.05)
        assert handler.hit
    finally:
        CommandSigint.uninstall(handler)
    assert signal.getsignal(signal.SIGINT) is signal.default_int_handler
