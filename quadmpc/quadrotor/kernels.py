"""The native kernels the documented commands use, so that they can be built ahead of time.

``quadmpc codegen`` (and ``make build``) calls :func:`default_kernels` and
builds each entry; every build goes through :func:`quadmpc.engine.native.build`
(the compiled step entry through :func:`quadmpc.engine.pystep.load`), so an
unchanged kernel is reused from the content-hash cache. The list covers every
``quadmpc track`` command of the command-line block of README.md and of
docs/experiments.md (tests/test_first_use.py flies them after a build into a
fresh cache and requires every kernel to be reused): the paper's controllers
and plants at 10 Hz, the ``offset-free`` preset (100 Hz, its own engine on the
own plants and, with the rotorpy vehicle's drag, on rotorpy) and rotorpy's plant
kernel at both rates.
"""

from __future__ import annotations

import dataclasses
import time
from pathlib import Path
from typing import Callable, Optional, Sequence

__all__ = ["KernelBuild", "default_kernels"]

#: Update period of the ``offset-free`` preset's plants, s (its 100 Hz rate).
_OFFSET_FREE_PERIOD = 0.01
#: Horizon of the ``offset-free`` preset's documented commands (the paper's N = 10).
_OFFSET_FREE_HORIZON = 10


@dataclasses.dataclass(frozen=True)
class KernelBuild:
    """What building one kernel did.

    Attributes
    ----------
    action : str
        ``"built"``, ``"reused"``, or ``"unavailable"`` (the compiled step entry without Python's
        headers: the engine then uses its ctypes path, nothing to build).
    seconds : float
        Time the build (or the cache check) took, s.
    path : Path or None
        The library (None when unavailable).
    note : str
        Why it is unavailable (empty otherwise).
    """

    action: str
    seconds: float
    path: Optional[Path]
    note: str = ""


def default_kernels(horizons: Sequence[int], build_dir=None) -> list[tuple[str, Callable[[], KernelBuild]]]:
    """(label, build) of every kernel the documented commands use, for the horizons ``horizons``.

    Parameters
    ----------
    horizons : sequence of int
        Prediction horizons N of the C/GMRES kernels (duplicates are built once).
    build_dir : path, optional
        Kernel cache folder (default :func:`quadmpc.engine.native.default_build_dir`).

    Returns
    -------
    list of (str, callable)
        ``build()`` compiles (or reuses) the kernel and returns its :class:`KernelBuild`.
        Nothing is built by this call.
    """
    from quadmpc.engine import native, pystep
    from quadmpc.quadrotor.controllers import ControllerConfig
    from quadmpc.quadrotor.params import VehicleParams
    from quadmpc.quadrotor.plant_factory import make_plant
    from quadmpc.quadrotor.plants import PointMassPlant, RigidBodyPlant
    from quadmpc.quadrotor.presets import preset_config
    from quadmpc.quadrotor.solvers.cgmres import build_kernels
    from quadmpc.quadrotor.solvers.smc import smc_kernel_spec

    def of(lib: native.NativeLibrary) -> KernelBuild:
        return KernelBuild(lib.report.action, lib.report.seconds, lib.path)

    def engine(config: Callable[[], ControllerConfig]) -> Callable[[], KernelBuild]:
        return lambda: of(build_kernels(config().settings(), build_dir=build_dir)["engine"])

    def cgmres_family(name: str, n: int) -> Callable[[], KernelBuild]:
        # One engine library per configuration serves every N and k_max;
        # only keep the default k_max = 5 valid for N < 2.
        return engine(lambda: ControllerConfig(name=name, horizon=n, kmax=min(5, 3 * n)))

    def offset_free(plant: str) -> Callable[[], KernelBuild]:
        # The preset's model drag comes from the nominal plant: the own plants have none, rotorpy's vehicle has
        # its rotor drag, so the two are different engines (improved and cgmres share each).
        return engine(lambda: preset_config("offset-free", make_plant(plant, VehicleParams(), _OFFSET_FREE_PERIOD),
                                            name="improved", horizon=_OFFSET_FREE_HORIZON))

    def plant(make: Callable[[], object]) -> Callable[[], KernelBuild]:
        return lambda: of(native.build(make().kernel_spec(), build_dir=build_dir))

    def step_entry() -> KernelBuild:
        t0 = time.perf_counter()
        entry = pystep.load(build_dir if build_dir is not None else native.default_build_dir())
        seconds = time.perf_counter() - t0
        if entry.module is None:
            return KernelBuild("unavailable", seconds, None, entry.reason)
        return KernelBuild(entry.reason, seconds, Path(entry.module.__file__))

    unique = tuple(dict.fromkeys(int(n) for n in horizons))
    jobs: list[tuple[str, Callable[[], KernelBuild]]] = []
    for n in unique:
        jobs.append((f"improved/cgmres N={n}", cgmres_family("improved", n)))
    for n in unique:
        jobs.append((f"mcgmres N={n}", cgmres_family("mcgmres", n)))
    jobs.append(("smc", lambda: of(native.build(smc_kernel_spec(ControllerConfig(name="smc").settings()),
                                                build_dir=build_dir))))
    jobs.append(("plant rigid body", plant(lambda: RigidBodyPlant(params=VehicleParams()))))
    jobs.append(("plant point mass", plant(lambda: PointMassPlant(params=VehicleParams()))))
    jobs.append(("offset-free N=10", offset_free("rigid")))
    jobs.append(("offset-free rotorpy", offset_free("rotorpy")))
    jobs.append(("plant rigid body 100Hz",
                 plant(lambda: make_plant("rigid", VehicleParams(), _OFFSET_FREE_PERIOD))))
    jobs.append(("plant point mass 100Hz",
                 plant(lambda: make_plant("pointmass", VehicleParams(), _OFFSET_FREE_PERIOD))))
    jobs.append(("plant rotorpy", plant(lambda: make_plant("rotorpy", VehicleParams(), 0.1))))
    jobs.append(("plant rotorpy 100Hz",
                 plant(lambda: make_plant("rotorpy", VehicleParams(), _OFFSET_FREE_PERIOD))))
    jobs.append(("compiled step entry", step_entry))
    return jobs
