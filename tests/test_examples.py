"""The shipped examples (quadmpc.examples): descriptions, closed-loop runs, figures, the command.

Short runs (seconds of simulated time, small N) keep the suite fast; the
default-length runs are what ``quadmpc example NAME`` flies.
"""

from __future__ import annotations

import json
import math

import numpy as np
import pytest
from click.testing import CliRunner
from matplotlib.figure import Figure

from quadmpc.cli import cli
from quadmpc.examples import EXAMPLE_NAMES, cartpole, load, quadrotor, unicycle
from quadmpc.examples.common import run_example


@pytest.fixture(scope="module")
def cartpole_ipopt():
    s = cartpole.CartPoleSettings(step=0.05, dt=0.05, duration=4.0)
    return s, cartpole.simulate(s, solver="ipopt")


@pytest.fixture(scope="module")
def unicycle_ipopt():
    s = unicycle.UnicycleSettings()
    return s, unicycle.simulate(s, solver="ipopt")


def test_cartpole_ipopt_swings_up_within_the_force_bound(cartpole_ipopt):
    """From hanging at rest, upright (|θ − π| ≤ 0.1 rad) over the last 0.5 s of 4 s; |F| ≤ F_max (1e-9)."""
    s, r = cartpole_ipopt
    assert r.ok and r.fallback_count == 0
    assert cartpole.metrics(r, s)["swung_up"]
    assert np.max(np.abs(r.u)) <= s.force_max + 1e-9
    assert np.max(np.abs(r.u)) > 0.99 * s.force_max  # the bound is active: a swing-up at full force


def test_unicycle_ipopt_never_touches_the_obstacle(unicycle_ipopt):
    """Over every plant RK4 substep the distance to the obstacle's centre stays above its radius (the OCP keeps
    r + 5 cm; with hard constraints IPOPT rides that margin to 1e-3 m) and the vehicle gets past it."""
    s, r = unicycle_ipopt
    assert r.ok and r.fallback_count == 0
    m = unicycle.metrics(r, s)
    assert m["clearance_substeps_m"] > 0.0
    assert m["clearance_substeps_m"] == pytest.approx(s.margin, abs=1e-3)
    assert r.x[-1, 0] > s.obstacle_x + s.radius  # past the obstacle
    assert m["final_position_error_m"] < 0.05


def test_quadrotor_ipopt_tracks_with_bounded_rotor_thrusts():
    """N = 10, 1 s: every rotor thrust in [0, f_max] (1e-9), the climb from X0 reduces the position error."""
    s = quadrotor.QuadrotorSettings(horizon=10, duration=1.0)
    r = quadrotor.simulate(s, solver="ipopt")
    assert r.ok and r.fallback_count == 0
    assert np.all(r.u >= -1e-9) and np.all(r.u <= s.thrust_max + 1e-9)
    ref0 = quadrotor.stage_parameters(s, [0.0, r.t[-1]])
    e0 = np.linalg.norm(r.x[0, 0:3] - ref0[0, 0:3])
    e1 = np.linalg.norm(r.x[-1, 0:3] - ref0[1, 0:3])
    assert e1 < 0.5 * e0


def test_quadrotor_rotor_map_and_hover():
    """Equal rotor thrusts m g / 4 hold the level vehicle still (ẋ = 0 to 1e-12); f_2 > f_4 rolls it positive."""
    import casadi as ca

    s = quadrotor.QuadrotorSettings()
    d = quadrotor.description(s)
    f = ca.Function("f", [d.x, d.u, d.p_stage, d.p_global], [d.f])
    hover = s.params.hover_force / 4
    xdot = np.array(f(np.zeros(12), [hover] * 4, np.zeros(9), [s.params.mass])).reshape(-1)
    np.testing.assert_allclose(xdot, 0.0, atol=1e-12)
    xdot = np.array(f(np.zeros(12), [hover, hover + 0.1, hover, hover - 0.1], np.zeros(9),
                      [s.params.mass])).reshape(-1)
    assert xdot[9] == pytest.approx(2 * 0.1 * s.arm_length / s.params.inertia[0], rel=1e-12)


def test_figures_are_figures(cartpole_ipopt, unicycle_ipopt):
    s, r = cartpole_ipopt
    assert isinstance(cartpole.figure([r], s), Figure)
    s, r = unicycle_ipopt
    assert isinstance(unicycle.figure(r, s), Figure)


def test_every_example_is_registered_and_describes_without_compiling():
    for name in EXAMPLE_NAMES:
        module = load(name)
        d = module.description(module.default_settings())
        assert d.name == name
    with pytest.raises(ValueError, match="example must be one of"):
        load("pendulum")


def test_bad_settings_name_the_field():
    with pytest.raises(ValueError, match="CartPoleSettings.force_max must be"):
        cartpole.CartPoleSettings(force_max=-1.0)
    with pytest.raises(ValueError, match="CartPoleSettings.dt must be in"):
        cartpole.CartPoleSettings(step=0.05, dt=0.1)
    with pytest.raises(ValueError, match="UnicycleSettings.x0 must lie outside"):
        unicycle.UnicycleSettings(x0=(0.0, 0.0, 0.0))
    with pytest.raises(ValueError, match="QuadrotorSettings.thrust_max must be"):
        quadrotor.QuadrotorSettings(thrust_max=2.0)  # below m g / 4: cannot hover
    with pytest.raises(ValueError, match="solver must be one of"):
        run_example("unicycle", solvers=("acados",))


def test_example_command_writes_figure_and_json(tmp_path):
    out = tmp_path / "uni"
    js = tmp_path / "summary.json"
    res = CliRunner().invoke(cli, ["example", "unicycle", "--duration", "0.5", "--out", str(out), "--json", str(js)])
    assert res.exit_code == 0, res.output
    assert (out / "unicycle.png").stat().st_size > 0
    data = json.loads(js.read_text())
    run = data["runs"]["ipopt"]
    assert run["status"] == "ok" and run["updates"] == 10 and math.isfinite(run["closed_loop_cost"])
    full = json.loads((out / "unicycle.json").read_text())
    assert len(full["runs_full"]["ipopt"]["u"]) == 10
    res = CliRunner().invoke(cli, ["example", "unicycle", "--duration", "-1"])
    assert res.exit_code == 2 and "--duration" in res.output
