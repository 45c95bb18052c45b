"""Constraints that are never silently broken, and the engine's calls around them.

The closed loop's largest violation of every constraint and its status past the
tolerance (the double integrator under a speed limit, against IPOPT on the same
OCP), the applied-input timing, the reset without Newton, ``p_global`` required
at reset, the description's time symbol, and the refusals of bad input.
"""

from __future__ import annotations

import math

import casadi as ca
import numpy as np
import pytest

import quadmpc.engine as engine_pkg
from quadmpc.engine import closed_loop, solver
from quadmpc.engine.closed_loop import ClosedLoopProblem, ClosedLoopSettings, EngineController, run_closed_loop
from quadmpc.engine.description import OcpDescription
from quadmpc.engine.records import ExitStatus, UpdateRecords
from quadmpc.engine.settings import EngineSettings
from quadmpc.engine.solver import Engine, build_engine
from quadmpc.examples import double_integrator as di
from quadmpc.examples.report import run_example

#: The double integrator's runs: 3 s cover the climb to the speed limit and the ride along it (peak at ~1 s).
DI = di.DoubleIntegratorSettings(duration=3.0)


@pytest.fixture(scope="module")
def di_library():
    return build_engine(di.description(DI))


@pytest.fixture(scope="module")
def di_runs(di_library):
    """The engine at the default ε_min = 1e-3 and at 1e-5, and IPOPT (h hard), on the same OCP and run."""
    eng = di.simulate(DI, solver="cgmres", library=di_library)
    eng5 = di.simulate(DI, solver="cgmres", library=di_library, engine=EngineSettings(dt=DI.dt, eps_min=1e-5))
    ip = di.simulate(DI, solver="ipopt")
    return eng, eng5, ip


def test_double_integrator_the_soft_barrier_exceeds_the_speed_limit_and_the_status_says_so(di_runs):
    """Reference: IPOPT on the same OCP holds v ≤ 0.6 m/s to 1e-6 m/s over every plant substep (measured 1e-8)
    and is ok. The engine (relaxed-log barrier, soft by design) exceeds it by more than the default tolerance
    1e-3 m/s, further at ε_min = 1e-5 (measured 0.149 and 0.345 m/s, 25 % and 58 % of v_max): status
    constraint_violated naming h[0], with every bound's largest violation in the result (the acceleration
    bounds, clipped, 0) and in its summary."""
    eng, eng5, ip = di_runs
    assert ip.ok and ip.violations["h[0]"] <= 1e-6
    for r in (eng, eng5):
        assert r.status is ExitStatus.CONSTRAINT_VIOLATED and not r.ok
        assert "h[0]" in r.message and "tolerance 0.001" in r.message
        assert set(r.violations) == {"u_min[0]", "u_max[0]", "h[0]"}
        assert r.violations["u_min[0]"] == 0.0 and r.violations["u_max[0]"] == 0.0
        summary = r.summary()
        assert summary["worst_constraint"] == "h[0]" and summary["max_violation"] == r.violations["h[0]"]
        assert summary["violations"] == dict(r.violations) and summary["violation_tolerance"] == 1e-3
        # The violation is the plant's: the largest speed over the controller instants is below it + v_max.
        assert np.max(r.x[:, 1]) - DI.v_max <= r.violations["h[0]"] + 1e-12
    assert 0.05 * DI.v_max < eng.violations["h[0]"] < eng5.violations["h[0]"]
    assert di.metrics(eng, DI)["speed_excess_m_s"] == eng.violations["h[0]"]


def test_a_violating_run_is_no_win_against_ipopt(di_library):
    """The engine's closed-loop cost is below IPOPT's only because it breaks the speed limit: the report keeps
    the ratio (a number) and marks it, naming the constraint; the command line prints the mark."""
    report = run_example("double_integrator", settings=DI)
    ratio = report.cost_ratios()["cgmres"]
    assert math.isfinite(ratio)
    note = report.cost_ratio_notes()["cgmres"]
    assert note.startswith("violates h[0] by") and note.endswith("not comparable")
    assert report.summary()["cost_ratio_notes"] == {"cgmres": note}


def test_the_tolerance_is_a_setting_and_judges_the_same_violations(di_library, di_runs):
    """With violation_tolerance = 1 m/s (above the measured excess) the same run is ok and reports the same
    violations (bitwise: the same flight); a tolerance outside [0, 1e6] is refused naming the field."""
    eng = di_runs[0]
    loose = di.simulate(DI, solver="cgmres", library=di_library, closed_loop=ClosedLoopSettings(violation_tolerance=1.0))
    assert loose.ok and dict(loose.violations) == dict(eng.violations) and np.array_equal(loose.u, eng.u)
    for bad in (-1e-3, 2e6, math.nan, "1e-3", True):
        with pytest.raises(ValueError, match="violation_tolerance"):
            ClosedLoopSettings(violation_tolerance=bad)
    with pytest.raises(ValueError, match="input_timing"):
        ClosedLoopSettings(input_timing="during")
    with pytest.raises(ValueError, match="settings must be a ClosedLoopSettings"):
        run_closed_loop(di.problem(DI), EngineController(di.description(DI), EngineSettings(dt=DI.dt)), "di",
                        "cgmres", settings={"violation_tolerance": 1.0})


def test_an_infeasible_initial_state_is_a_status_naming_the_constraint(di_library):
    """Started at v = 0.8 m/s > v_max = 0.6 m/s: the run is constraint_violated, its message naming h[0] as
    infeasible at the initial state (h[0] = 0.2 to 1e-12) whatever the controller does after."""
    d = di.description(DI)
    pr = ClosedLoopProblem(d, (0.0, 0.8), 0.2, DI.dt, lambda ts: np.zeros((len(ts), 0)), p_global=(DI.p_goal,))
    r = run_closed_loop(pr, EngineController(d, EngineSettings(dt=DI.dt), library=di_library), "di", "cgmres")
    assert r.status is ExitStatus.CONSTRAINT_VIOLATED
    assert "infeasible at the initial state: h[0] = 0.2 > 0" in r.message
    assert r.violations["h[0]"] >= 0.2 - 1e-12


# ------------------------------------------------------------------ applied-input timing
class _Counting:
    """A controller whose k-th update returns [k + 1] (k = 0, 1, …) and whose plan after reset starts at [−1]."""

    def __init__(self):
        self.calls = []

    def reset(self, t0, x0, p_stage, p_global, U0=None, u_prev=None, newton=True):
        self.calls.append(("reset", newton))
        self.k = 0

    def initial_input(self):
        return np.array([-0.5])

    def update(self, t, x, p_stage, p_global):
        self.k += 1
        return closed_loop.EngineStep(u=np.array([0.1 * self.k]), fallback=0, residual_norm=0.0, iterations=0,
                                      update_ns=0, solver_ns=0)

    def records(self):
        return UpdateRecords.empty()


def test_input_timing_before_update_applies_the_previous_updates_input():
    """after_update (default): the input of the update at t_k is applied over [t_k, t_{k+1}); before_update: the
    plan's first input over the first period, then the input of the update at t_{k−1} (exact values)."""
    pr = di.problem(DI.replace(duration=0.05))
    after = run_closed_loop(pr, _Counting(), "di", "count")
    np.testing.assert_array_equal(after.u[:, 0], [0.1, 0.2, 0.30000000000000004, 0.4, 0.5])
    ctl = _Counting()
    before = run_closed_loop(pr, ctl, "di", "count", settings=ClosedLoopSettings(input_timing="before_update",
                                                                                 reset_newton=False))
    np.testing.assert_array_equal(before.u[:, 0], [-0.5, 0.1, 0.2, 0.30000000000000004, 0.4])
    assert ctl.calls == [("reset", False)]
    # A controller without a plan (no initial_input) and without the reset option: the first update's input over
    # the first period, a plain reset.
    ctl = _NoPlan()
    late = run_closed_loop(pr, ctl, "di", "count", settings=ClosedLoopSettings(input_timing="before_update",
                                                                               reset_newton=False))
    np.testing.assert_array_equal(late.u[:, 0], [0.1, 0.1, 0.2, 0.30000000000000004, 0.4])
    assert ctl.calls == [("reset", None)] and late.ok


class _NoPlan(_Counting):
    initial_input = None

    def reset(self, t0, x0, p_stage, p_global, U0=None, u_prev=None):
        self.calls.append(("reset", None))
        self.k = 0


# ------------------------------------------------------------------ reset and p_global
def test_reset_without_newton_keeps_the_guess(di_library):
    """reset(newton=False): no Newton iteration (0 reported), the guess kept bitwise (inside the box already),
    ε at eps_min; the default reset iterates from the same guess to ‖F‖ < newton_tol = 1e-8."""
    d = di.description(DI)
    e = Engine(d, EngineSettings(dt=DI.dt), library=di_library)
    guess = np.linspace(0.5, -0.5, d.horizon)
    info = e.reset(0.0, (0.0, 0.0), p_global=(DI.p_goal,), U0=guess, newton=False)
    assert info.iterations == 0 and np.array_equal(e.U, guess) and e.eps == e.settings.eps_min
    assert info.residual_norm > 1e-3  # the guess is not a solution
    info = e.reset(0.0, (0.0, 0.0), p_global=(DI.p_goal,), U0=guess)
    assert info.iterations > 0 and info.converged and info.residual_norm < 1e-8
    with pytest.raises(ValueError, match="newton must be True or False"):
        e.reset(0.0, (0.0, 0.0), p_global=(DI.p_goal,), newton=0)


def test_p_global_is_required_at_reset(di_library):
    """The description has one global parameter (the goal): a reset that never got it is refused naming
    p_global; passing it, or writing Engine.p_global first, is accepted."""
    d = di.description(DI)
    e = Engine(d, EngineSettings(dt=DI.dt), library=di_library)
    with pytest.raises(ValueError, match=r"p_global is required: the description 'double_integrator' has n_pg = 1"):
        e.reset(0.0, (0.0, 0.0))
    e.p_global[:] = DI.p_goal
    assert e.reset(0.0, (0.0, 0.0)).converged
    e2 = Engine(d, EngineSettings(dt=DI.dt), library=di_library)
    assert e2.reset(0.0, (0.0, 0.0), p_global=(DI.p_goal,)).converged
    with pytest.raises(ValueError, match="p_global is required"):
        e2.reset(0.0, (0.0, 0.0), p_global=(math.nan,))


def test_engine_and_the_closed_loop_runner_are_exported():
    """``quadmpc.engine`` gives the Engine, the runner and its settings and result (the defining modules' objects)."""
    assert engine_pkg.Engine is solver.Engine and engine_pkg.run_closed_loop is closed_loop.run_closed_loop
    assert engine_pkg.ClosedLoopSettings is ClosedLoopSettings
    assert engine_pkg.ExampleResult is closed_loop.ExampleResult
    assert {"Engine", "run_closed_loop", "ClosedLoopProblem", "ClosedLoopSettings", "EngineController"} <= set(
        engine_pkg.__all__)


# ------------------------------------------------------------------ the time symbol
def _tracking(with_t: bool, **changes) -> OcpDescription:
    """x = [p, v], ẍ = u, |u| ≤ 2, tracking sin(t): through the time symbol, or through a stage parameter τ the
    caller fills with the stage time."""
    x, u = ca.SX.sym("x", 2), ca.SX.sym("u", 1)
    t = ca.SX.sym("t") if with_t else None
    ps = ca.SX(0, 1) if with_t else ca.SX.sym("tau", 1)
    ref = ca.sin(t if with_t else ps[0])
    kw = dict(name="track_t" if with_t else "track_tau", x=x, u=u, p_stage=ps, p_global=ca.SX(0, 1),
              f=ca.vertcat(x[1], u[0]), stage_cost=0.5 * (x[0] - ref) ** 2 + 0.05 * u[0] ** 2,
              terminal_cost=0.5 * (x[0] - ref) ** 2, u_min=(-2.0,), u_max=(2.0,), h=ca.vertcat(x[0] - 2.0 - 0.1 * ref),
              horizon=10, step=0.05, t=t)
    kw.update(changes)
    return OcpDescription(**kw)


class _ExactRate(EngineController):
    """The engine on the τ description with the exact rate ∂τ_i/∂t = 1 written by the caller, also at reset."""

    def reset(self, *args, **kwargs):
        self.engine.p_stage_rate[:] = 1.0
        return super().reset(*args, **kwargs)

    def update(self, t, x, p_stage, p_global, p_stage_rate=None):
        return super().update(t, x, p_stage, p_global, p_stage_rate=np.ones_like(p_stage))


@pytest.mark.parametrize("predictor", [False, True])
def test_the_time_symbol_equals_a_stage_parameter_filled_with_the_stage_time(predictor):
    """Reference: the same OCP with the time as a caller-filled stage parameter τ (and, with the predictor, its
    exact rate 1 written by the caller): the description's own time symbol, written by the engine with its
    rate, gives the same closed loop bit for bit (the same operations on the same values); so does IPOPT
    (closed-loop cost to 1e-12 relative)."""
    dt_, dp_ = _tracking(True), _tracking(False)
    assert (dt_.n_ps, dt_.time_index, dp_.n_ps, dp_.time_index) == (1, 0, 1, None)
    s = EngineSettings(dt=0.01, predictor=predictor)
    pt = ClosedLoopProblem(dt_, (0.0, 0.0), 0.5, 0.01, lambda ts: np.zeros((len(ts), 0)))
    pp = ClosedLoopProblem(dp_, (0.0, 0.0), 0.5, 0.01, lambda ts: np.asarray(ts, dtype=float).reshape(-1, 1))
    rt = run_closed_loop(pt, EngineController(dt_, s), "t", "cgmres")
    rp = run_closed_loop(pp, _ExactRate(dp_, s), "tau", "cgmres")
    assert rt.ok and rp.ok and np.array_equal(rt.u, rp.u) and rt.cost == rp.cost
    if not predictor:
        it = run_closed_loop(pt, closed_loop.make_controller(pt, "ipopt"), "t", "ipopt")
        ip = run_closed_loop(pp, closed_loop.make_controller(pp, "ipopt"), "tau", "ipopt")
        assert it.ok and it.cost == pytest.approx(ip.cost, rel=1e-12)


def test_the_engine_writes_the_stage_times_and_their_rates():
    """Fixed step: t_i = t + iδ and ∂t_i/∂t = 1 (exact). Growing horizon T(t) = T_f(1 − e^{−αt}): t_i = t + iT(t)/N
    and ∂t_i/∂t = 1 + i T'(t)/N, checked against a central difference of the stage times (step 1e-6 s,
    tolerance 1e-6). A caller's value in the time column is overwritten."""
    e = Engine(_tracking(True), EngineSettings(dt=0.01))
    e.p_stage[:] = 7.0
    e.write_time(0.3)
    np.testing.assert_array_equal(e.p_stage[:, 0], 0.3 + np.arange(11) * 0.05)
    np.testing.assert_array_equal(e.p_stage_rate[:, 0], np.ones(11))
    g = _tracking(True, name="track_grow", step=None, horizon_length=1.0, alpha=2.0)
    eg = Engine(g, EngineSettings(dt=0.01))
    t, h = 0.4, 1e-6
    eg.write_time(t)
    fd = ((t + h + g.stage_offsets(t + h)) - (t - h + g.stage_offsets(t - h))) / (2 * h)
    np.testing.assert_allclose(eg.p_stage_rate[:, 0], fd, atol=1e-6)
    np.testing.assert_allclose(eg.p_stage[:, 0], t + g.stage_offsets(t), rtol=0, atol=0)


# ------------------------------------------------------------------ bad input
def test_bad_constraints_and_formulations_are_refused_naming_the_field():
    """h of a symbol that is none of (x, u, p_stage, p_global, t); t that is not one scalar symbol, or shared with
    x; an unknown constraint formulation: each a ValueError naming the field."""
    stray = ca.SX.sym("w")
    with pytest.raises(ValueError, match=r"OcpDescription.h depends on the symbol w which is not one of x, u, "
                                         r"p_stage, p_global, t"):
        _tracking(True, h=ca.vertcat(stray - 1.0))
    with pytest.raises(ValueError, match=r"OcpDescription.h depends on the symbol w which is not one of x, u, "
                                         r"p_stage, p_global \("):
        _tracking(False, h=ca.vertcat(stray - 1.0))
    with pytest.raises(ValueError, match="OcpDescription.t must be one scalar symbol"):
        _tracking(True, t=ca.SX.sym("t", 2))
    with pytest.raises(ValueError, match="OcpDescription.t must consist of pure symbols"):
        _tracking(True, t=2 * ca.SX.sym("t"))
    x = ca.SX.sym("x", 2)
    with pytest.raises(ValueError, match="x, u, p_stage, p_global and t must be distinct symbols"):
        _tracking(True, x=x, t=x[0], f=ca.vertcat(x[1], 0), stage_cost=x[0] ** 2, terminal_cost=x[0] ** 2,
                  h=None)
    with pytest.raises(ValueError, match=r"OcpDescription.constraint_formulation must be one of \('barrier', 'fb'\)"):
        _tracking(True, constraint_formulation="fischer-burmeister-typo")
    assert _tracking(True).constraint_formulation == "barrier"
