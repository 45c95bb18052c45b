"""The native kernels the default commands use, so that they can be built ahead of time.

``quadmpc codegen`` (and ``make build``) calls :func:`default_kernels` and
builds each entry; every build goes through :func:`quadmpc.engine.native.build`, so
an unchanged kernel is reused from the content-hash cache.
"""

from __future__ import annotations

from typing import Callable, Sequence

from quadmpc.engine.native import NativeLibrary

__all__ = ["default_kernels"]


def default_kernels(horizons: Sequence[int], build_dir=None) -> list[tuple[str, Callable[[], NativeLibrary]]]:
    """(label, build) of every kernel the default commands use, for the horizons ``horizons``.

    Parameters
    ----------
    horizons : sequence of int
        Prediction horizons N of the C/GMRES kernels (duplicates are built once).
    build_dir : path, optional
        Kernel cache folder (default :func:`quadmpc.engine.native.default_build_dir`).

    Returns
    -------
    list of (str, callable)
        ``build()`` compiles (or reuses) the kernel and returns its
        :class:`~quadmpc.engine.native.NativeLibrary`. Nothing is built by this call.
    """
    from quadmpc.engine import native
    from quadmpc.quadrotor.controllers import ControllerConfig
    from quadmpc.quadrotor.params import VehicleParams
    from quadmpc.quadrotor.plants import PointMassPlant, RigidBodyPlant
    from quadmpc.quadrotor.solvers.cgmres import build_kernels
    from quadmpc.quadrotor.solvers.smc import smc_kernel_spec

    def cgmres_family(name: str, n: int) -> Callable[[], NativeLibrary]:
        # One engine library per configuration serves every N and k_max;
        # only keep the default k_max = 5 valid for N < 2.
        return lambda: build_kernels(ControllerConfig(name=name, horizon=n, kmax=min(5, 3 * n)).settings(),
                                     build_dir=build_dir)["engine"]

    unique = tuple(dict.fromkeys(int(n) for n in horizons))
    jobs: list[tuple[str, Callable[[], NativeLibrary]]] = []
    for n in unique:
        jobs.append((f"improved/cgmres N={n}", cgmres_family("improved", n)))
    for n in unique:
        jobs.append((f"mcgmres N={n}", cgmres_family("mcgmres", n)))
    jobs.append(("smc", lambda: native.build(smc_kernel_spec(ControllerConfig(name="smc").settings()),
                                             build_dir=build_dir)))
    jobs.append(("plant rigid body", lambda: native.build(RigidBodyPlant(params=VehicleParams()).kernel_spec(),
                                                          build_dir=build_dir)))
    jobs.append(("plant point mass", lambda: native.build(PointMassPlant(params=VehicleParams()).kernel_spec(),
                                                          build_dir=build_dir)))
    return jobs
