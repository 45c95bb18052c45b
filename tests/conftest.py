"""Fixtures shared by the test modules.

Each native kernel is built (or reused from the content-hash cache) once per test session and shared by
every test. The set-ups more than one module needs live here too, once: the compiler counter, the reference
gradient of the biased OCP, the track command line, and the rotorpy checks (a NaN-commanding controller, a
stepper's refusal of a non-finite command, rotorpy's Environment around RotorpyController).
"""

from __future__ import annotations

import os
import re

import matplotlib

matplotlib.use("Agg")

import numpy as np  # noqa: E402
import pytest  # noqa: E402

from quadmpc.quadrotor.ocp import Ocp  # noqa: E402
from quadmpc.quadrotor.solvers.cgmres import CgmresSettings, build_kernels  # noqa: E402
from quadmpc.quadrotor.solvers.smc import SmcControllerSettings, smc_kernel_spec  # noqa: E402


#: Set to 1 by .ci/run: a test that needs a missing toolchain then fails instead of skipping, so that a CI run
#: cannot report the export and cross tests as passed when none of them ran.
REQUIRE_TOOLCHAINS = "QUADMPC_REQUIRE_TOOLCHAINS"


def _toolchain_missing(reason: str, *, optional: bool = False) -> None:
    """The one guard of every "toolchain missing" outcome: fail when :data:`REQUIRE_TOOLCHAINS` is 1, else skip.

    ``optional=True`` is for a test that only leaves out the part needing the tool: it returns instead of
    skipping (and still fails when the toolchains are required).
    """
    if os.environ.get(REQUIRE_TOOLCHAINS) == "1":
        pytest.fail(f"{REQUIRE_TOOLCHAINS}=1 but a required toolchain is missing: {reason}", pytrace=False)
    if not optional:
        pytest.skip(reason)


@pytest.fixture(scope="session")
def toolchain_missing():
    """The guard :func:`_toolchain_missing` (``toolchain_missing(reason, optional=False)``)."""
    return _toolchain_missing


@pytest.fixture(scope="session")
def need_target():
    """``need_target(name)``: skip (or, when required, fail) unless the cross target ``name`` can be used here;
    with ``optional=True`` it returns whether the target can be used instead of skipping."""
    from quadmpc.engine import crossbuild

    def need(name: str, *, optional: bool = False) -> bool:
        reason = crossbuild.missing_reason(name)
        if reason is not None:
            _toolchain_missing(f"target {name}: {reason}", optional=optional)
            return False
        return True

    return need


@pytest.fixture(scope="session")
def kernels_n10():
    """Kernels of the default OCP (paper weights, lissajous, N = 10)."""
    return build_kernels(CgmresSettings(ocp=Ocp(horizon=10)))


@pytest.fixture(scope="session")
def adaptive_kernels():
    """Kernels for N = 5, 10, 15 of the default OCP."""
    libs = {}
    for N in (5, 10, 15):
        libs.update(build_kernels(CgmresSettings(ocp=Ocp(horizon=N))))
    return libs


@pytest.fixture(scope="session")
def smc_library():
    from quadmpc.engine import native

    return native.build(smc_kernel_spec(SmcControllerSettings()))


@pytest.fixture
def counting_compiler(monkeypatch):
    """The sources passed to the compiler step inside native.build (a list, appended to on every call)."""
    from quadmpc.engine import native

    calls = []
    real = native.compile_library

    def counting(source, output, toolchain):
        calls.append(source)
        return real(source, output, toolchain)

    monkeypatch.setattr(native, "compile_library", counting)
    return calls


def _biased_cost_gradient(ocp, discretization, drag=False):
    """∇_U J of ``ocp`` with an acceleration bias d (and, with ``drag``, a linear drag D), written out here.

    The model is ``v̇ = u/m − g e3 + d [− D∘v/m]`` discretised by ``discretization`` on ``ocp.steps``, the
    feed-forward ``u_r = m(a_r + g e3 − d) [+ D∘v_r]``: the OCP the engine's residual answers with d (and D)
    as global parameters. Returns ``g(U, x0, t0, u_prev, eps, d[, D]) -> ∇_U J`` (casadi.Function).
    """
    import casadi as ca

    from quadmpc.quadrotor.model import discretize, point_mass_rhs

    m = ocp.params.mass
    U, x0, t0, up, eps = ocp.symbols()
    d = ca.SX.sym("d", 3)
    D = ca.SX.sym("D", 3)
    R, _ = ocp.reference_samples_expr(t0)
    xr, ur = ocp._split_reference(R)
    x, prev, J = x0, up, 0
    for i, h in enumerate(ocp.steps):
        u = U[3 * i: 3 * i + 3]
        if drag:
            J += h * ocp.stage_cost(x, u, prev, xr[i], ur[i] - m * d + D * xr[i][3:6], eps)
            x = discretize(lambda xx, uu: point_mass_rhs(xx, uu, ocp.params) + ca.vertcat(0, 0, 0, d - D * xx[3:6] / m),
                           x, u, h, discretization)
        else:
            J += h * ocp.stage_cost(x, u, prev, xr[i], ur[i] - m * d, eps)
            x = discretize(lambda xx, uu: point_mass_rhs(xx, uu, ocp.params) + ca.vertcat(0, 0, 0, d),
                           x, u, h, discretization)
        prev = u
    J += ocp.terminal_cost(x, xr[ocp.horizon])
    inputs = [U, x0, t0, up, eps, d] + ([D] if drag else [])
    return ca.Function("g", inputs, [ca.gradient(J, U)])


@pytest.fixture(scope="session")
def biased_cost_gradient():
    """The reference gradient of the offset-free (and drag) residual tests: see :func:`_biased_cost_gradient`."""
    return _biased_cost_gradient


class TrackCli:
    """``quadmpc track`` through click's CliRunner, writing below ``tmp_path``.

    :meth:`run` is a run that must succeed (its summary is returned, its outputs are in ``out``);
    :meth:`usage_error` a command line that must be refused as a usage error before any work.
    """

    def __init__(self, tmp_path):
        from click.testing import CliRunner

        self.runner = CliRunner()
        self.tmp_path = tmp_path
        self.out = tmp_path / "t"

    def run(self, *args) -> dict:
        """Run ``track *args`` (output to ``out``, summary JSON beside it, no progress); the summary."""
        import json

        from quadmpc.cli import cli

        summary = self.tmp_path / "t.json"
        res = self.runner.invoke(cli, ["track", *args, "--out", str(self.out), "--json", str(summary), "--no-progress"])
        assert res.exit_code == 0, res.output
        return json.loads(summary.read_text())

    def usage_error(self, *args, needle: str) -> str:
        """Run ``track *args``: exit code 2 with ``needle`` in the message and no summary written; the output."""
        from quadmpc.cli import cli

        never = self.tmp_path / "never"
        res = self.runner.invoke(cli, ["track", *args, "--out", str(never)])
        assert res.exit_code == 2 and needle in res.output, res.output
        assert not (never / "summary.json").exists()
        return res.output


@pytest.fixture
def track_cli(tmp_path):
    """A :class:`TrackCli` writing below this test's ``tmp_path``."""
    return TrackCli(tmp_path)


class NanCommandController:
    """A controller whose command is ``[nan, 0, 11]`` N until ``nan_until`` (s), hover-like ``[0, 0, 11]`` after.

    Period 0.1 s; what the rotorpy adapter must catch before anything reaches the motors.
    """

    dt = 0.1

    def __init__(self, nan_until: float = float("inf")):
        self.nan_until = nan_until

    def reset(self, t0, x0):
        pass

    def step(self, t, x):
        return np.array([np.nan, 0.0, 11.0]) if t < self.nan_until else np.array([0.0, 0.0, 11.0])


@pytest.fixture(scope="session")
def nan_command_controller():
    """The class :class:`NanCommandController` (call it with ``nan_until`` in s)."""
    return NanCommandController


def _rejects_nonfinite_command(plant, stepper, u):
    """``stepper.advance_into`` refuses the non-finite command ``u`` (ValueError naming "finite") at rest,
    leaving the inner state untouched; returns the plant state and inner state it was tried from."""
    x = plant.initial_state([0, 0, 0, 0, 0, 0])
    inner = stepper.initial_inner_state(x)
    before = inner.copy()
    with pytest.raises(ValueError, match="finite"):
        stepper.advance_into(x, inner, u, 0.0, None, np.zeros(10))
    np.testing.assert_array_equal(inner, before)
    return x, inner


@pytest.fixture(scope="session")
def rejects_nonfinite_command():
    """The check :func:`_rejects_nonfinite_command`."""
    return _rejects_nonfinite_command


def _rotorpy_environment(config, plant, x0, *, inner="rotorpy"):
    """rotorpy's own Environment (its Multirotor at 1 kHz) flying ``config``'s controller through RotorpyController.

    The Multirotor starts from ``plant``'s rotorpy state at ``x0`` (6,) and takes ``cmd_ctatt`` (rotorpy's inner
    loop, ``inner="rotorpy"``) or ``cmd_motor_speeds`` (quadmpc's, ``inner="quadmpc"``). Returns
    ``(environment, adapter)``; nothing is flown yet.
    """
    from rotorpy.environments import Environment
    from rotorpy.vehicles.multirotor import Multirotor

    from quadmpc.quadrotor.controllers import make_controller
    from quadmpc.quadrotor.rotorpy.adapter import ReferenceTrajectory, RotorpyController
    from quadmpc.quadrotor.rotorpy.vehicle import quad_params

    s0 = plant.initial_rotorpy_state(plant.initial_state(x0))
    initial = {"x": s0[0:3], "v": s0[3:6], "q": s0[6:10], "w": s0[10:13], "wind": np.zeros(3), "rotor_speeds": s0[13:17]}
    abstraction = "cmd_motor_speeds" if inner == "quadmpc" else "cmd_ctatt"
    vehicle = Multirotor(quad_params(plant.params, plant.vehicle), initial_state=initial, control_abstraction=abstraction)
    adapter = RotorpyController(make_controller(config), inner=inner)
    env = Environment(vehicle=vehicle, controller=adapter, trajectory=ReferenceTrajectory(config.reference),
                      sim_rate=1000)
    return env, adapter


@pytest.fixture(scope="session")
def rotorpy_environment():
    """The builder :func:`_rotorpy_environment`."""
    return _rotorpy_environment


#: What a reader of the repository cannot follow, with why: the private spec, the issue tracker, commit hashes,
#: dated re-run diaries (the docs pages and the code's text are held to these by test_docs_tables.py and
#: test_no_private_refs.py).
HISTORY_RULES = (
    (re.compile(r"\bissues?\s+\d+", re.I), "an issue number"),
    (re.compile(r"(?<![\w&])#\d{1,4}\b"), "an issue reference"),
    (re.compile(r"\bSPEC\b"), "the private spec"),
    (re.compile(r"\b(?=[0-9a-f]*\d)(?=[0-9a-f]*[a-f])[0-9a-f]{7,40}\b"), "a commit hash"),
    (re.compile(r"\bre-?run\s+(?:at|on)\b|\b\d{1,2}:\d{2}\b(?!\])"), "a dated re-run"),
)
#: An export's own README.md is a file a user has; "the README" of the repository is an overview, not a reference.
README_SECTION_RULE = (re.compile(r"\bREADME\b(?!\.md)"), "a README section")
#: Slices such as ``x[9:12]`` look like clock times; they are code, not diaries.
_SLICE = re.compile(r"\[[^\]\n]*\d{1,2}:\d{2}[^\]\n]*\]")


def _find_history(text: str, readme_sections: bool = False) -> list:
    """(why, what) of every match of :data:`HISTORY_RULES` in ``text`` (and of the README rule if asked)."""
    text = _SLICE.sub("[]", text)
    rules = HISTORY_RULES + ((README_SECTION_RULE,) if readme_sections else ())
    return [(why, m.group()) for pattern, why in rules for m in pattern.finditer(text)]


@pytest.fixture(scope="session")
def find_history():
    """The finder of lab-notebook references: ``find_history(text, readme_sections=False) -> [(why, match)]``."""
    return _find_history


@pytest.fixture
def runner():
    """A click test runner (the CLI tests invoke the commands in-process)."""
    from click.testing import CliRunner

    return CliRunner()


def _one_line_error(result) -> str:
    text = result.stderr.strip()
    assert len(text.splitlines()) == 1, text
    assert text.startswith("Error: ")
    return text


@pytest.fixture(scope="session")
def one_line_error():
    """``one_line_error(result) -> str``: the refusal of a CLI run is one line starting "Error: " (returned)."""
    return _one_line_error
