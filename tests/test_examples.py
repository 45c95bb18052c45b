"""The shipped examples (quadmpc.examples): descriptions, closed-loop runs, figures, the command.

Short runs (seconds of simulated time, small N) keep the suite fast; the
default-length runs are what ``quadmpc example NAME`` flies.
"""

from __future__ import annotations

import json
import math
from pathlib import Path

import numpy as np
import pytest
from click.testing import CliRunner
from matplotlib.figure import Figure

from quadmpc.cli import cli
from quadmpc.engine.records import ExitStatus
from quadmpc.examples import EXAMPLE_NAMES, cartpole, load, quadrotor, unicycle
from quadmpc.examples.report import run_example


#: Closed-loop cost of the C/GMRES engine relative to IPOPT on the same OCP and run.
COST_TOLERANCE = 0.01
DATA = Path(__file__).parent / "data"


def _engine_vs_ipopt(module, settings):
    """The example flown by the engine (library compiled once here) and by IPOPT: both results."""
    from quadmpc.engine.solver import build_engine

    lib = build_engine(module.description(settings))
    return module.simulate(settings, solver="cgmres", library=lib), module.simulate(settings, solver="ipopt")


@pytest.fixture(scope="module")
def unicycle_pair():
    s = unicycle.UnicycleSettings(duration=6.0)
    return (s, *_engine_vs_ipopt(unicycle, s))


@pytest.fixture(scope="module")
def cartpole_pair():
    s = cartpole.CartPoleSettings(duration=4.0)
    return (s, *_engine_vs_ipopt(cartpole, s))


def test_unicycle_engine_within_1pct_of_ipopt_and_clear_of_the_obstacle(unicycle_pair):
    """C/GMRES (fused, k_max = 5, ζ = 0.2/Δt) vs IPOPT (hard constraints, tol 1e-10) on the same OCP and run:
    closed-loop cost within COST_TOLERANCE = 1 %; the engine's vehicle never touches the real obstacle (distance
    > r at every plant substep) and gets past it. The engine's soft barrier lets the vehicle more than the
    example's tolerance (1 mm, unicycle.closed_loop_settings) into the OCP's 5 cm margin: its status says so
    (constraint_violated, naming h[0]), and its largest h stays below that of the real obstacle's boundary,
    1 − r²/(r + margin)². IPOPT (h hard at the stages) stays within the tolerance between them and is ok."""
    s, eng, ip = unicycle_pair
    tol = unicycle.closed_loop_settings(s).violation_tolerance
    assert ip.ok and eng.fallback_count == 0 and ip.fallback_count == 0
    assert eng.status is ExitStatus.CONSTRAINT_VIOLATED and "h[0]" in eng.message and eng.violation_tolerance == tol
    assert tol < eng.violations["h[0]"] < 1.0 - (s.radius / (s.radius + s.margin)) ** 2
    assert ip.violations["h[0]"] <= tol
    assert abs(eng.cost / ip.cost - 1.0) <= COST_TOLERANCE
    for r in (eng, ip):
        assert unicycle.metrics(r, s)["clearance_substeps_m"] > 0.0
        assert r.x[-1, 0] > s.obstacle_x + s.radius
    # With hard constraints IPOPT rides the OCP's margin (r + 5 cm) to 1e-3 m.
    assert unicycle.metrics(ip, s)["clearance_substeps_m"] == pytest.approx(s.margin, abs=1e-3)


def test_figures_are_figures(unicycle_pair, cartpole_pair):
    s, eng, ip = unicycle_pair
    assert isinstance(unicycle.figure([eng, ip], s), Figure)
    s, eng, ip = cartpole_pair
    assert isinstance(cartpole.figure(eng, s), Figure)


def test_cartpole_engine_swings_up_within_1pct_of_ipopt(cartpole_pair):
    """C/GMRES (fused, k_max = 5) swings the pole up from hanging at rest (|θ − π| ≤ 0.1 rad over the last
    0.5 s of 4 s) with the force bound active (|F| > 0.99 F_max at some update, never above F_max + 1e-9),
    at a closed-loop cost within COST_TOLERANCE = 1 % of IPOPT's on the same OCP and run."""
    s, eng, ip = cartpole_pair
    assert eng.ok and ip.ok and eng.fallback_count == 0 and ip.fallback_count == 0
    for r in (eng, ip):
        assert cartpole.swung_up(r, s)
        assert 0.99 * s.force_max < np.max(np.abs(r.u)) <= s.force_max + 1e-9
    assert abs(eng.cost / ip.cost - 1.0) <= COST_TOLERANCE


def test_quadrotor_engine_within_1pct_of_ipopt():
    """12 states, rotor thrusts in [0, f_max], N = 20, δ = 0.02 s, Δt = 5 ms, 1.5 s from the paper's X0 (the climb saturates
    the rotors): C/GMRES (fused, k_max = 15) closed-loop cost within COST_TOLERANCE = 1 % of IPOPT's, every
    thrust inside the box, the position error halved."""
    s = quadrotor.QuadrotorSettings(horizon=20, step=0.02, duration=1.5)
    eng, ip = _engine_vs_ipopt(quadrotor, s)
    assert eng.ok and ip.ok and eng.fallback_count == 0
    assert np.all(eng.u >= 0.0) and np.all(eng.u <= s.thrust_max)
    assert abs(eng.cost / ip.cost - 1.0) <= COST_TOLERANCE
    ref = quadrotor.stage_parameters(s, [0.0, eng.t[-1]])
    assert np.linalg.norm(eng.x[-1, 0:3] - ref[1, 0:3]) < 0.5 * np.linalg.norm(eng.x[0, 0:3] - ref[0, 0:3])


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
    with pytest.raises(ValueError, match=r"QuadrotorSettings.horizon_growth must be .*\(0, 1000\]"):
        quadrotor.QuadrotorSettings(horizon_growth=0.0)
    with pytest.raises(ValueError, match="solver must be one of"):
        run_example("unicycle", solvers=("acados",))


def test_example_command_writes_figure_and_json(tmp_path):
    out = tmp_path / "uni"
    js = tmp_path / "summary.json"
    res = CliRunner().invoke(cli, ["example", "unicycle", "--duration", "0.1", "--out", str(out), "--json", str(js)])
    assert res.exit_code == 0, res.output
    assert (out / "unicycle.png").stat().st_size > 0
    # A table, one row per solver with the example's metrics as columns, not a Python dict.
    header, rule, *rows = res.output.splitlines()[:4]
    assert header.split()[:4] == ["solver", "status", "cost", "median[us]"] and "clearance_m" in header
    assert set(rule) <= {"-", " "} and [row.split()[:2] for row in rows] == [["cgmres", "ok"], ["ipopt", "ok"]]
    assert "{" not in res.output
    data = json.loads(js.read_text())
    for solver in ("cgmres", "ipopt"):
        run = data["runs"][solver]
        assert run["status"] == "ok" and run["updates"] == 10 and math.isfinite(run["closed_loop_cost"])
    assert set(data["cost_ratio_to_ipopt"]) == {"cgmres"}
    full = json.loads((out / "unicycle.json").read_text())
    assert len(full["runs_full"]["ipopt"]["u"]) == 10
    res = CliRunner().invoke(cli, ["example", "unicycle", "--duration", "-1"])
    assert res.exit_code == 2 and "--duration" in res.output


def test_quadrotor_n50_kmax6_with_the_growing_horizon_within_1pct_of_ipopt():
    """Issue 11's target case: 12 states, rotor thrusts in [0, f_max], N = 50, k_max = 6, the growing horizon
    T(t) = 0.5 s (1 − e^{−20 t}) (δ = T(t)/N), Δt = 1 ms, 1.5 s from the paper's X0 (the climb saturates the
    rotors). C/GMRES (fused, predictor) flown here; reference: IPOPT's closed-loop cost on the same OCP and run,
    recorded in tests/data/quadrotor12_ipopt.json by tests/data/record_quadrotor12_ipopt.py (IPOPT takes
    ~50 ms per update, 1500 updates: too long for the suite). Tolerance COST_TOLERANCE = 1 %; no fallback,
    every thrust inside the box."""
    from quadmpc.engine.closed_loop import settings_dict

    rec = json.loads((DATA / "quadrotor12_ipopt.json").read_text())
    s = quadrotor.QuadrotorSettings(**rec["case"])
    # The recorded run is this one: same example settings (weights, vehicle, reference, x0, ...).
    assert json.loads(json.dumps(settings_dict(s))) == rec["settings"]
    eng = quadrotor.simulate(s, solver="cgmres", engine=quadrotor.engine_settings(s).replace(kmax=6))
    assert eng.ok and eng.fallback_count == 0 and len(eng.records) == rec["updates"]
    assert np.all(eng.u >= 0.0) and np.all(eng.u <= s.thrust_max)
    assert abs(eng.cost / rec["closed_loop_cost"] - 1.0) <= COST_TOLERANCE
