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
