"""What both plant builders share: step-size checks, RK4 with force quadrature, compilation."""

from __future__ import annotations

from pathlib import Path
from typing import Any, Union

import casadi as ca

from quadmpc.engine import native
from quadmpc.engine.codegen import KernelSpec
from quadmpc.quadrotor.plants.stepper import PlantStepper
from quadmpc.engine.validation import Real, check_fields

__all__ = ["MAX_INNER_STEPS"]

#: Largest number of inner steps per outer period (the kernel loops over
#: them; the bound only keeps buffers and compile inputs reasonable).
MAX_INNER_STEPS = 100_000


# ----------------------------------------------------------------------------- helpers
#: Valid outer (controller) period, s.
OUTER_DT = Real(lo=0.0, hi=10.0, lo_open=True, unit="s")
#: Valid inner step before the check that it divides the outer period, s.
INNER_DT = Real(lo=0.0, hi=10.0, lo_open=True, unit="s")


def _inner_steps(outer_dt: float, inner_dt: float, owner: str) -> int:
    """Number of inner steps per outer period; ValueError unless it is an integer."""
    ratio = outer_dt / inner_dt
    n = int(round(ratio))
    if inner_dt > outer_dt:
        raise ValueError(f"{owner}.inner_dt must be in (0, outer_dt] = (0, {outer_dt:g}] s, got {inner_dt!r}")
    if n < 1 or abs(ratio - n) > 1e-9 * max(1.0, ratio):
        raise ValueError(
            f"{owner}.inner_dt ({inner_dt!r} s) must divide outer_dt ({outer_dt!r} s) into an "
            f"integer number of steps, got outer_dt/inner_dt = {ratio!r}"
        )
    if n > MAX_INNER_STEPS:
        raise ValueError(
            f"{owner}.inner_dt gives {n} inner steps per outer period; at most {MAX_INNER_STEPS} are allowed"
        )
    return n


def _rk4_pair(rhs: Any, force: Any, x: ca.SX, h: float) -> tuple[ca.SX, ca.SX]:
    """Classical RK4 (same stages as :func:`quadmpc.quadrotor.model.rk4_step`) plus the force quadrature."""
    k1 = rhs(x)
    x2 = x + (h / 2) * k1
    k2 = rhs(x2)
    x3 = x + (h / 2) * k2
    k3 = rhs(x3)
    x4 = x + h * k3
    k4 = rhs(x4)
    x_next = x + (h / 6) * (k1 + 2 * k2 + 2 * k3 + k4)
    f_mean = (force(x) + 2 * force(x2) + 2 * force(x3) + force(x4)) / 6
    return x_next, f_mean


class _CompiledPlant:
    """What both plants share: the kernel's name, description and compilation.

    Subclasses are frozen dataclasses with ``outer_dt``/``inner_dt`` fields
    and a ``FIELD_SPECS`` mapping; they set the class attribute ``name`` and
    define ``advance_function()``.
    """

    def __post_init__(self) -> None:
        check_fields(self, **self.FIELD_SPECS)
        _inner_steps(self.outer_dt, self.inner_dt, type(self).__name__)

    @property
    def n_inner(self) -> int:
        """Inner (integration) steps per outer period, ``outer_dt / inner_dt``."""
        return _inner_steps(self.outer_dt, self.inner_dt, type(self).__name__)

    def _kernel_name(self) -> str:
        # Exported C symbols must not collide with libc's: glibc exports an
        # ``advance`` (regexp.h) that would interpose on a plain "advance".
        return f"qm_plant_{self.name}_n{self.n_inner}"

    @property
    def advance_function_name(self) -> str:
        """Name of the compiled function, ``qm_plant_<kind>_n<n>_advance``."""
        return f"{self._kernel_name()}_advance"

    def kernel_spec(self) -> KernelSpec:
        """The :class:`~quadmpc.engine.codegen.KernelSpec` of the plant kernel."""
        return KernelSpec(name=self._kernel_name(), functions=(self.advance_function(),))

    def compile(self, build_dir: Union[str, Path, None] = None) -> "PlantStepper":
        """Build (or load from the cache) the kernel and return a stepper.

        Parameters
        ----------
        build_dir : path, optional
            Kernel cache directory, default :func:`quadmpc.engine.native.default_build_dir`.

        Returns
        -------
        PlantStepper
        """
        return PlantStepper(self, native.build(self.kernel_spec(), build_dir=build_dir))
