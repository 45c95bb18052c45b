"""Session-wide fixtures: each native kernel is built (or reused from the
content-hash cache) once per test session and shared by every test."""

from __future__ import annotations

import matplotlib

matplotlib.use("Agg")

import pytest  # noqa: E402

from quadmpc.quadrotor.ocp import Ocp  # noqa: E402
from quadmpc.quadrotor.solvers.cgmres import CgmresSettings, build_kernels  # noqa: E402
from quadmpc.quadrotor.solvers.smc import SmcControllerSettings, smc_kernel_spec  # noqa: E402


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
