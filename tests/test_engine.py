"""The general C/GMRES engine: fused update vs its numpy twin, runtime N and parameters, bad input.

Tolerances are named per test. The generic problem is a small nonlinear
pendulum-on-a-cart with a bounded force, a state constraint h ≤ 0 and the
smoothing term (so every part of the engine runs), built here.
"""

import math

import casadi as ca
import numpy as np
import pytest

from quadmpc.engine import native
from quadmpc.engine import LyapunovCheck, OcpDescription
from quadmpc.engine.generate import engine_source, engine_spec
from quadmpc.quadrotor.description import global_parameters, quadrotor_description, stage_parameters
from quadmpc.engine.settings import EngineSettings
from quadmpc.engine.solver import Engine
from quadmpc.quadrotor.ocp import Ocp
from quadmpc.quadrotor.references import Circle, CsvReference, Lissajous


def _pendulum(**kw):
    x = ca.SX.sym("x", 4)  # cart position, angle, their rates
    u = ca.SX.sym("u", 1)
    ps = ca.SX.sym("ref", 1)  # cart position reference per stage
    pg = ca.SX.sym("pg", 2)  # gravity/length, weight on the angle
    f = ca.vertcat(x[2], x[3], u[0], pg[0] * ca.sin(x[1]) - ca.cos(x[1]) * u[0])
    L = (x[0] - ps[0]) ** 2 + pg[1] * x[1] ** 2 + 0.1 * ca.sumsqr(x[2:4]) + 0.01 * u[0] ** 2
    args = dict(name="pendulum_test", x=x, u=u, p_stage=ps, p_global=pg, f=f, stage_cost=L,
                terminal_cost=10 * ((x[0] - ps[0]) ** 2 + x[1] ** 2) + ca.sumsqr(x[2:4]),
                u_min=(-5.0,), u_max=(5.0,), h=ca.vertcat(x[0] - 1.0), rho=0.5, horizon=8, max_horizon=20,
                step=0.05, discretization="rk4",
                lyapunov=LyapunovCheck(V=0.5 * (x[1] ** 2 + x[3] ** 2) + 0.5 * (x[0] - ps[0]) ** 2,
                                       u_aux=ca.vertcat(-2.0 * (x[0] - ps[0]) - 2.0 * x[2] + 10 * x[1])),
                tracking_error=ca.fabs(x[0] - ps[0]))
    args.update(kw)
    return OcpDescription(**args)


@pytest.fixture(scope="module")
def pendulum_lib(tmp_path_factory):
    return native.build(engine_spec(_pendulum()), build_dir=tmp_path_factory.mktemp("eng"))


def _plant(x, u, dt, g=9.81):
    for _ in range(10):
        h = dt / 10
        a = np.array([x[2], x[3], u[0], g * math.sin(x[1]) - math.cos(x[1]) * u[0]])
        x = x + h * a
    return x


@pytest.mark.parametrize("jvp, lyapunov, predictor, shift", [("fd", "strict", False, 0), ("ad", "ball", False, 0),
                                                             ("fd", "off", True, 0), ("ad", "off", True, 0),
                                                             ("fd", "strict", False, 1)])
def test_fused_update_equals_numpy_twin(pendulum_lib, jvp, lyapunov, predictor, shift):
    """60 closed-loop updates of the fused C update and of the numpy twin from the same reset:
    inputs, U and U̇ agree to 1e-9 relative, fallback codes and iterations exactly (also with the
    plan shifted by one stage per update)."""
    desc = _pendulum()
    st = EngineSettings(kmax=4, jvp=jvp, lyapunov=lyapunov, predictor=predictor, dt=0.05, eps0=0.1, eps_min=1e-2,
                        shift_stages=shift)
    a, b = Engine(desc, st, library=pendulum_lib), Engine(desc, st, library=pendulum_lib)
    x = np.array([0.2, 0.1, 0.0, 0.0])
    pg = np.array([9.81, 5.0])
    for e in (a, b):
        e.reset(0.0, x, np.full((9, 1), 0.5), pg)
        e.p_stage_rate[:] = 0.1
    for k in range(60):
        t = 0.05 * k
        ps = np.full((9, 1), 0.5 + 0.1 * t)
        oa = a.update(t, x, ps, pg).copy()
        ob = b.update_python(t, x, ps, pg).copy()
        oi = a.oi
        for va, vb in ((oa[oi["u"]], ob[oi["u"]]), (a.U, b.U), (a.W, b.W)):
            assert np.linalg.norm(va - vb) <= 1e-9 * max(np.linalg.norm(va), 1e-12), k
        assert oa[oi["fallback"]] == ob[oi["fallback"]] and oa[oi["iterations"]] == ob[oi["iterations"]]
        x = _plant(x, oa[oi["u"]], 0.05)
    assert np.all(np.isfinite(x))


def test_runtime_horizon_and_reset_solves_F(pendulum_lib):
    """One library for every N ≤ N_max: reset at N = 3, 8 and 20 solves F to ‖F‖ < 1e-8 (newton_tol)."""
    desc = _pendulum()
    for N in (3, 8, 20):
        e = Engine(desc, EngineSettings(kmax=3, dt=0.05), library=pendulum_lib)
        e.set_horizon(N)
        info = e.reset(0.0, np.array([0.2, 0.1, 0.0, 0.0]), np.full((N + 1, 1), 0.5), np.array([9.81, 5.0]))
        assert info.converged and info.residual_norm < 1e-8
        F = e.residual(0.0, e.U, np.array([0.2, 0.1, 0.0, 0.0]), e.p_stage[: N + 1], e.u_prev, e.eps)
        assert np.linalg.norm(F) < 1e-8 and F.size == N
    with pytest.raises(ValueError, match=r"horizon N must be an integer in \[1, N_max\] = \[1, 20\]"):
        e.set_horizon(21)


def test_growing_horizon_runs(tmp_path):
    """T(t) = T_f(1 − e^{−αt}): reset at t = 0 (δ at its floor) and 40 updates stay finite, δ grows to ~T_f/N."""
    desc = _pendulum(step=None, horizon_length=0.5, alpha=2.0, h=None, name="pendulum_grow")
    e = Engine(desc, EngineSettings(kmax=3, dt=0.05, lyapunov="off"), build_dir=tmp_path)
    x = np.array([0.2, 0.1, 0.0, 0.0])
    pg = np.array([9.81, 5.0])
    info = e.reset(0.0, x, np.full((9, 1), 0.5), pg)
    assert info.converged
    for k in range(40):
        out = e.update(0.05 * k, x)
        x = _plant(x, out[e.oi["u"]], 0.05)
        assert np.all(np.isfinite(out[e.oi["u"]]))
    assert out[e.oi["delta"]] == pytest.approx(0.5 * (1 - math.exp(-2.0 * 1.95)) / 8, rel=1e-12)


def test_bad_runtime_input_names_the_parameter(pendulum_lib):
    e = Engine(_pendulum(), EngineSettings(kmax=3, dt=0.05), library=pendulum_lib)
    with pytest.raises(ValueError, match=r"p_stage must have shape \(N\+1, n_ps\) = \(9, 1\)"):
        e.update(0.0, np.zeros(4), np.zeros((8, 1)), None)
    with pytest.raises(ValueError, match="p_global must have n_pg = 2 entries"):
        e.set_parameters(p_global=np.zeros(3))
    with pytest.raises(ValueError, match="x0 must be 4 finite numbers"):
        e.reset(0.0, np.array([0.0, math.nan, 0.0, 0.0]))
    with pytest.raises(ValueError, match="EngineSettings.kmax must be in"):
        Engine(_pendulum(), EngineSettings(kmax=9, dt=0.05), library=pendulum_lib).set_horizon(1)
    with pytest.raises(ValueError, match="needs the description's lyapunov check"):
        Engine(_pendulum(lyapunov=None), EngineSettings(lyapunov="strict"), library=pendulum_lib)
    with pytest.raises(ValueError, match="EngineSettings.fd_step"):
        EngineSettings(fd_step=0.0)


def test_non_finite_state_gives_the_safe_input(pendulum_lib):
    e = Engine(_pendulum(), EngineSettings(kmax=3, dt=0.05), library=pendulum_lib)
    e.reset(0.0, np.array([0.2, 0.1, 0.0, 0.0]), np.full((9, 1), 0.5), np.array([9.81, 5.0]))
    for upd in (e.update, e.update_python):
        out = upd(0.1, np.array([math.nan, 0.0, 0.0, 0.0]))
        assert out[e.oi["fallback"]] == 2 and out[e.oi["u"]][0] == 0.0


def test_new_reference_weights_mass_N_compile_nothing(tmp_path, counting_compiler):
    """The quadrotor engine: a new trajectory, a CSV, new weights, a new mass or another N reuse the
    one library (the compiler is counted: 1 call for the first build, 0 afterwards)."""
    from quadmpc.quadrotor.params import VehicleParams
    from quadmpc.quadrotor.solvers.cgmres import CgmresController, CgmresSettings

    csv = tmp_path / "wp.csv"
    csv.write_text("t,x,y,z\n0,0,0,0.4\n2,0.5,0.2,0.5\n4,0.2,-0.3,0.6\n6,0,0,0.4\n")
    variants = [Ocp(), Ocp(reference=Circle()), Ocp(reference=CsvReference.from_file(csv)),
                Ocp(Q=(1.0,) * 6, R=(2.0, 2.0, 2.0)), Ocp(params=VehicleParams(mass=1.5)), Ocp(horizon=40),
                Ocp(step=0.05)]
    for ocp in variants:
        c = CgmresController(CgmresSettings(ocp=ocp), build_dir=tmp_path / "build")
        c.reset(0.0, np.array([0.1, 0.01, 0.01, 0.0, 0.0, 0.0]))
        assert np.all(np.isfinite(c.step(0.0, np.array([0.1, 0.01, 0.01, 0.0, 0.0, 0.0]))))
    assert len(counting_compiler) == 1


def test_quadrotor_parameters_enter_at_runtime(kernels_n10):
    """Weights and mass are runtime: the engine's F with the mass/weight vector of an Ocp equals that
    Ocp's own CasADi residual (1e-12 relative), with the library built for the default Ocp."""
    from quadmpc.quadrotor.params import VehicleParams
    from quadmpc.quadrotor.solvers.cgmres import CgmresController, CgmresSettings

    ocp = Ocp(Q=(50.0, 60.0, 70.0, 80.0, 90.0, 10.0), P=(1.0,) * 6, params=VehicleParams(mass=1.4))
    c = CgmresController(CgmresSettings(ocp=ocp), libraries=kernels_n10)
    e = c.engine
    e.p_global[:] = global_parameters(ocp)
    rng = np.random.default_rng(2)
    U = ocp.feedforward(1.0) + rng.normal(size=30) * 0.2
    x0, up = rng.normal(size=6) * 0.1, np.array([0.0, 0.0, 13.0])
    got = e.residual(1.0, U, x0, stage_parameters(ocp.reference, 1.0, 10, 0.1), up, 1e-3)
    want = np.array(ocp.residual_function()(U, x0, 1.0, up, 1e-3)).ravel()
    assert np.max(np.abs(got - want)) <= 1e-12 * np.max(np.abs(want))


def test_generated_code_does_not_grow_with_N():
    """The C source is the same text for N = 5 and N = 200 (N is a runtime input); only <math.h> in the loops."""
    a = engine_source(quadrotor_description(Ocp(horizon=5)))
    b = engine_source(quadrotor_description(Ocp(horizon=200)))
    assert a == b
    loops = a[a.index("quadmpc general C/GMRES engine"):]
    includes = [ln.split(" /*")[0] for ln in loops.splitlines() if ln.startswith("#include")]
    assert includes == ["#include <math.h>", "#include <time.h>", '#include "qe_layout.h"']  # the last: generated
    assert "QM_WITH_CLOCK" in loops and "malloc" not in loops
    assert Lissajous().key() not in a


def test_stage_program_equals_reference_evaluate(tmp_path, kernels_n10):
    """The engine's interpreter of a reference's CasADi instructions gives the samples of
    Reference.evaluate (CasADi's VM), for every reference kind and a CSV, at N = 10, 200 (with a first
    interval δ_0 ≠ δ) and 500: bit for bit where the program has no sine or cosine of an affine argument
    (hover, step, CSV) and at N = 10 (up to 16 stages they are evaluated directly); otherwise (the periodic
    references: a sincos every 16 stages, rotations in between) to 1e-14 relative up to t = 30 s, and to 1e-10 at t ≈ 1e5 s (where the direct evaluation's
    own argument ω t carries ~1e-11 of rounding) — no drift along the horizon or in time."""
    from quadmpc.engine.program import OP_SINCOS_AFFINE, stage_program
    from quadmpc.quadrotor.names import REFERENCE_NAMES
    from quadmpc.quadrotor.references import make_reference
    from quadmpc.quadrotor.solvers.cgmres import CgmresController, CgmresSettings

    csv = tmp_path / "wp.csv"
    csv.write_text("t,x,y,z\n0,0,0,0.4\n2,0.5,0.2,0.5\n4,0.2,-0.3,0.6\n6,0,0,0.4\n")
    refs = [make_reference(n) for n in REFERENCE_NAMES] + [CsvReference.from_file(csv)]
    n_affine = 0
    for ref in refs:
        code = stage_program(ref.function(), columns=(0, 3, 6, None)).code[4:].reshape(-1, 4)
        affine = bool(np.any(code[:, 0] == OP_SINCOS_AFFINE))
        n_affine += affine
        for N, step, first in ((10, 0.1, None), (200, 0.05, 0.01), (500, 0.02, None)):
            # One library serves every horizon: the buffers are sized at run time.
            ocp = Ocp(horizon=N, step=step, first_step=first, reference=ref)
            c = CgmresController(CgmresSettings(ocp=ocp), libraries=kernels_n10)
            assert not c._sample_in_python, type(ref).__name__
            e = c.engine
            for t, tol in ((0.0, 1e-14), (0.35, 1e-14), (1.9, 1e-14), (7.3, 1e-14), (30.0, 1e-14),
                           (98765.4321, 1e-10)):
                e.sample_stages(t)
                want = stage_parameters(ref, t, N, step, first_step=first)
                got = e.p_stage[: N + 1]
                msg = f"{type(ref).__name__} N={N} t={t}"
                if affine and N + 1 > 16:
                    err = np.max(np.abs(got - want) / np.maximum(1.0, np.abs(want)))
                    assert err <= tol, (msg, float(err))
                else:
                    np.testing.assert_array_equal(got, want, err_msg=msg)
    assert n_affine == 4  # lissajous, circle, figure8, helix


def test_stage_program_rejects_what_it_cannot_run():
    from quadmpc.engine.program import stage_program

    t = ca.SX.sym("t")
    with pytest.raises(ValueError, match="not supported"):
        stage_program(ca.Function("f", [t], [ca.erf(t)]))
    with pytest.raises(ValueError, match="one scalar"):
        stage_program(ca.Function("f", [ca.SX.sym("a", 2)], [t * 0]))


def test_update_input_types_and_size(pendulum_lib):
    """The fused update reads the same input from a float64 array (the memoryview path, also strided), a
    list, a float32 array, a (1, nx) array or an integer time (numpy's path): outputs bitwise equal (reference: the float64 run); a state of
    the wrong size is rejected naming x."""
    x0 = [0.25, 0.125, 0.0, 0.0]  # exact in float32 too
    outs = []
    for t, x in ((0.0, np.array(x0)), (0, x0), (0.0, np.array(x0, dtype=np.float32)),
                 (np.float32(0.0), np.array(x0).reshape(1, 4)), (0.0, np.repeat(np.array(x0), 2)[::2])):
        e = Engine(_pendulum(), EngineSettings(kmax=3, dt=0.05), library=pendulum_lib)
        e.reset(0.0, np.array([0.2, 0.1, 0.0, 0.0]), np.full((9, 1), 0.5), np.array([9.81, 5.0]))
        outs.append(e.update(t, x).copy())
        np.testing.assert_array_equal(e.inp, [0.0] + x0)
    for o in outs[1:]:
        np.testing.assert_array_equal(np.delete(o, e.oi["kernel_ns"]), np.delete(outs[0], e.oi["kernel_ns"]))
    with pytest.raises(ValueError, match="x must have nx = 4 entries, got 3"):
        e.update(0.1, np.zeros(3))


def test_derived_globals_are_recomputed_by_every_call(kernels_n10):
    """The quadrotor's 1/m is a derived global: whatever a caller writes there (a wrong value, NaN), the fused
    update, the numpy twin and the residual recompute it from the mass first. Reference: the same calls with
    p_global from global_parameters; outputs bitwise equal."""
    from quadmpc.quadrotor.description import GLOBAL_LAYOUT
    from quadmpc.quadrotor.params import VehicleParams
    from quadmpc.quadrotor.solvers.cgmres import CgmresController, CgmresSettings

    ocp = Ocp(params=VehicleParams(mass=1.4))
    inv = GLOBAL_LAYOUT["inv_mass"]
    x0 = np.array([0.1, 0.01, 0.01, 0.0, 0.0, 0.0])
    runs = {}
    for junk in (None, 123.0, math.nan):
        c = CgmresController(CgmresSettings(ocp=ocp), libraries=kernels_n10)
        e = c.engine
        c.reset(0.0, x0)
        outs = []
        for k, upd in enumerate((e.update, e.update, e.update_python)):
            if junk is not None:
                e.p_global[inv] = junk
            o = upd(0.1 * (k + 1), x0).copy()
            outs.append(np.delete(o, e.oi["kernel_ns"]))
            assert e.p_global[inv][0] == 1.0 / 1.4
        if junk is not None:
            e.p_global[inv] = junk
        outs.append(e.residual(0.5, c.U, x0, e.p_stage[:11], np.array([0.0, 0.0, 13.0]), 1e-3))
        runs[junk] = outs
    for junk in (123.0, math.nan):
        for a, b in zip(runs[junk], runs[None]):
            np.testing.assert_array_equal(a, b)


def test_jacobi_fraction_equals_the_direct_formula():
    """The preconditioner's one-division form a²b² / (D0 a²b² + de (a² + b²)) equals
    1 / (D0 + de (1/a² + 1/b²)) to 1e-15 relative (reference: the direct formula in numpy) for two-sided,
    one-sided and unbounded entries, and stays finite where a²b² overflows (bounds of ±1e200)."""
    from quadmpc.engine.twin import jacobi_fraction

    inf = math.inf
    lo = np.array([-8.0, 2.0, -inf, -inf, -1e200, -1e200])
    hi = np.array([8.0, 22.0, 5.0, inf, 1e200, 3.0])
    U = np.array([0.3, 21.5, -2.0, 7.0, 1.0, 2.9])
    D0 = np.array([1.1, 0.9, 1.3, 0.7, 1.2, 1.0])
    de = np.full(6, 1e-3)
    num, den = jacobi_fraction(D0, U, lo, hi, de)
    with np.errstate(divide="ignore", over="ignore"):
        a, b = U - lo, hi - U
        want = 1.0 / (D0 + de * (np.where(np.isfinite(lo), 1.0 / a**2, 0.0) + np.where(np.isfinite(hi), 1.0 / b**2, 0.0)))
    got = num / den
    assert np.all(np.isfinite(num)) and np.all(np.isfinite(den))
    np.testing.assert_allclose(got, want, rtol=1e-15, atol=0.0)


def test_far_bounds_fused_equals_twin(tmp_path):
    """Bounds of ±1e200 (a²b² overflows in the preconditioner's one-division form): the fused update stays
    finite and equals its numpy twin to 1e-9 relative over 30 updates (reference: the twin)."""
    desc = _pendulum(u_min=(-1e200,), u_max=(1e200,), name="pendulum_far")
    lib = native.build(engine_spec(desc), build_dir=tmp_path)
    st = EngineSettings(kmax=4, dt=0.05, eps0=0.1, eps_min=1e-2)
    a, b = Engine(desc, st, library=lib), Engine(desc, st, library=lib)
    x = np.array([0.2, 0.1, 0.0, 0.0])
    pg = np.array([9.81, 5.0])
    for e in (a, b):
        e.reset(0.0, x, np.full((9, 1), 0.5), pg)
    for k in range(30):
        oa = a.update(0.05 * k, x).copy()
        ob = b.update_python(0.05 * k, x).copy()
        oi = a.oi
        assert np.all(np.isfinite(oa[oi["u"]])) and oa[oi["fallback"]] == 0, k
        assert np.linalg.norm(oa[oi["u"]] - ob[oi["u"]]) <= 1e-9 * max(np.linalg.norm(oa[oi["u"]]), 1e-12), k
        x = _plant(x, oa[oi["u"]], 0.05)
