"""The plant contract (:class:`Plant`) and what the plant builders share.

:class:`Plant` is what :func:`quadmpc.quadrotor.sim.simulate` needs of a
plant: frozen settings that validate their fields (``FIELD_SPECS``, the
outer period and the inner step), describe themselves (:meth:`Plant.to_dict`),
give the initial state and inner state of a run, and compile one CasADi
kernel (:meth:`Plant.advance_function`, laid out as :meth:`Plant.kernel_layout`
says) into the one stepper, :class:`~quadmpc.quadrotor.plants.stepper.PlantStepper`.
Every plant (point mass, rigid body, rotorpy) is a :class:`Plant`.

Also here: RK4 under the gust force with its quadrature (:func:`rk4_gust`), the inner-step rule
(:func:`inner_steps`, from :mod:`quadmpc.quadrotor.timing`) and the initial-state check of the 12-state plants.
"""

from __future__ import annotations

import dataclasses
import math
from abc import ABC, abstractmethod
from pathlib import Path
from typing import Any, Callable, ClassVar, Mapping, Optional, Union

import casadi as ca
import numpy as np

from quadmpc.engine import native
from quadmpc.engine.codegen import KernelSpec
from quadmpc.engine.validation import FieldError, Real, Spec, check_fields
from quadmpc.quadrotor.params import VehicleParams
from quadmpc.quadrotor.plants.stepper import KernelLayout, PlantStepper, WindSource
from quadmpc.quadrotor.timing import MAX_INNER_STEPS, inner_steps

__all__ = ["INNER_DT", "MAX_INNER_STEPS", "OUTER_DT", "Plant", "check_initial_state", "gust_force", "gust_inputs",
           "gust_symbols", "initial_state_12", "inner_steps", "params_dict", "rk4_gust", "rk4_pair"]

#: Valid outer (controller) period, s.
OUTER_DT = Real(lo=0.0, hi=10.0, lo_open=True, unit="s")
#: Valid inner step before the check that it divides the outer period, s.
INNER_DT = Real(lo=0.0, hi=10.0, lo_open=True, unit="s")


def rk4_pair(rhs: Callable[[Any], Any], force: Callable[[Any], Any], x: Any, h: float) -> tuple[Any, Any]:
    """Classical RK4 (same stages as :func:`quadmpc.quadrotor.model.rk4_step`) plus the force quadrature.

    Parameters
    ----------
    rhs : callable
        ``ẋ = rhs(x)``.
    force : callable
        The external force (3,) N at a state; its RK4 mean over the step is returned.
    x : casadi.SX
        State at the start of the step.
    h : float
        Step, s.

    Returns
    -------
    x_next, f_mean : casadi.SX
    """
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


def gust_force(f_const: Any, drag: Any, wind: Any, v: Any) -> Any:
    """quadmpc's gust force ``F_ext = f_const + k_d (w − v)`` (3,) N at velocity ``v`` (m/s) (:mod:`.forcing`)."""
    return f_const + drag * (wind - v)


def rk4_gust(rhs: Callable[[Any, Any], Any], x: Any, h: float, f_const: Any, wind: Any, drag: Any) -> tuple[Any, Any]:
    """One RK4 step (:func:`rk4_pair`) of ``ẋ = rhs(x, F_ext(x))`` under the gust force of :func:`gust_force`.

    The one inner step of the CasADi plants: the force depends on the stage's velocity ``x[3:6]``, so it is
    evaluated at every RK4 stage, and its RK4 mean over the step is what the plant reports.

    Parameters
    ----------
    rhs : callable
        ``ẋ = rhs(x, f_ext)`` with ``f_ext`` (3,) the external world force, N.
    x : casadi.SX
        State at the start of the step, velocity in entries 3–5 (m/s).
    h : float
        Step, s.
    f_const, wind, drag : casadi.SX
        The step's gust inputs (:func:`gust_symbols`): (3,) N, (3,) m/s, N·s/m.

    Returns
    -------
    x_next, f_mean : casadi.SX
    """
    def force(xx: Any) -> Any:
        return gust_force(f_const, drag, wind, xx[3:6])

    return rk4_pair(lambda xx: rhs(xx, force(xx)), force, x, h)


def gust_symbols() -> tuple[ca.SX, ca.SX, ca.SX]:
    """One inner step's gust inputs: ``f_const`` (3,) N, ``wind`` (3,) m/s, ``drag`` N·s/m (SX symbols)."""
    return ca.SX.sym("f_const", 3), ca.SX.sym("wind", 3), ca.SX.sym("drag")


def gust_inputs(n: int) -> tuple[ca.MX, ca.MX, ca.MX]:
    """The kernel's gust inputs over a period of ``n`` inner steps: ``f_const`` (3, n) N, ``wind`` (3, n) m/s,
    ``drag`` (1, n) N·s/m (:class:`~quadmpc.quadrotor.plants.forcing.DisturbanceInputs`, one column per step)."""
    return ca.MX.sym("f_const", 3, n), ca.MX.sym("wind", 3, n), ca.MX.sym("drag", 1, n)


def check_initial_state(x0: Any) -> np.ndarray:
    """``x0`` as a float array of shape (6,) or (12,), finite; ValueError naming ``x0`` otherwise."""
    x = np.asarray(x0, dtype=float)
    if x.shape not in ((6,), (12,)) or not np.all(np.isfinite(x)):
        raise ValueError(f"x0 must be a finite array of shape (6,) or (12,), got shape {x.shape}")
    return x


def initial_state_12(x0: Any) -> np.ndarray:
    """The 12-state ``[p, v, Θ, Θ̇]`` of ``x0``: ``[p, v]`` (6,) gets level attitude and zero rates.

    Parameters
    ----------
    x0 : array_like, shape (6,) or (12,)
        m, m/s, rad, rad/s; finite.

    Returns
    -------
    numpy.ndarray, shape (12,)
    """
    x = check_initial_state(x0)
    return np.concatenate([x, np.zeros(6)]) if x.shape == (6,) else x.copy()


def params_dict(params: VehicleParams) -> dict[str, Any]:
    """The vehicle part of a plant's :meth:`Plant.to_dict`: mass (kg), gravity (m/s²), inertia (kg·m²)."""
    return {"mass": params.mass, "gravity": params.gravity, "inertia": list(params.inertia)}


class Plant(ABC):
    """What the simulator needs of a plant: the contract every plant implements.

    Subclasses are frozen dataclasses with ``params`` (the true
    :class:`~quadmpc.quadrotor.params.VehicleParams`), ``outer_dt`` and
    ``inner_dt`` (s) fields and a ``FIELD_SPECS`` mapping of their fields'
    specs (checked, in order, by ``__post_init__``, then the inner-step rule
    :func:`inner_steps`); they set ``name`` and ``state_size`` and define the
    abstract methods.

    Attributes
    ----------
    name : str
        Plant name used in results (``SimResult.info["plant_name"]``).
    state_size : int
        Size of the state the simulator sees: 12 ``[p, v, Θ, Θ̇]`` or 6 ``[p, v]``.
    inner_size : int
        Size of the inner state the plant carries between periods (opaque to the simulator).
    hold_pitch : float
        ``|θ|`` (rad) at which the plant stops integrating; the simulator
        stops the run there (inf: never).
    requires_finite_command : bool
        True when the stepper must reject a non-finite command itself
        (rotorpy's motor clipping would otherwise turn NaN into a finite speed).
    """

    name: ClassVar[str]
    state_size: ClassVar[int]
    FIELD_SPECS: ClassVar[Mapping[str, Spec]]
    inner_size: int = 0
    hold_pitch: float = math.inf
    requires_finite_command: ClassVar[bool] = False

    # The dataclass fields of every plant.
    params: VehicleParams
    outer_dt: float
    inner_dt: float

    def __post_init__(self) -> None:
        check_fields(self, **self.FIELD_SPECS)
        inner_steps(self.outer_dt, self.inner_dt, type(self).__name__)
        airframe = getattr(self, "airframe", None)
        if airframe is not None and airframe.params != self.params:
            raise FieldError(f"{type(self).__name__}.airframe",
                             f"{type(self).__name__}.airframe ({airframe.name}) and params must describe the same "
                             f"vehicle: airframe.params is {airframe.params}, params {self.params}")

    @property
    def flown_vehicle(self) -> Any:
        """The :class:`~quadmpc.quadrotor.vehicle.Vehicle` this plant flies.

        Its ``airframe`` when the plant was built from one (:func:`quadmpc.quadrotor.plant_factory.make_plant`);
        otherwise the ``paper`` vehicle when ``params`` are the paper's, else a vehicle named ``custom`` of
        ``params`` on the paper vehicle's rotors (what such a plant flies; its force box derived).
        """
        from quadmpc.quadrotor.vehicle import vehicle_of

        airframe = getattr(self, "airframe", None)
        if airframe is not None:
            return airframe
        return vehicle_of(self.params, getattr(self, "vehicle", None))

    def with_vehicle(self, vehicle: Any) -> "Plant":
        """The same plant flying another :class:`~quadmpc.quadrotor.vehicle.Vehicle` (``params`` and ``airframe``
        replaced; on rotorpy also its rotors, and quadmpc's attitude PID re-placed on the new inertia when it was the
        default one)."""
        return dataclasses.replace(self, params=vehicle.params, airframe=vehicle)

    # ------------------------------------------------------------- the contract
    @abstractmethod
    def initial_state(self, x0: Any) -> np.ndarray:
        """The plant state (``state_size``,) of an initial condition ``x0`` of shape (6,) or (12,)."""

    @abstractmethod
    def initial_inner_state(self, x: Any) -> np.ndarray:
        """The inner state (``inner_size``,) at the start of a run from plant state ``x``."""

    @abstractmethod
    def to_dict(self) -> dict[str, Any]:
        """JSON-serialisable description (stored in ``SimResult.info["plant"]``)."""

    @abstractmethod
    def advance_function(self) -> ca.Function:
        """The CasADi function of one outer period, named :attr:`advance_function_name`."""

    @abstractmethod
    def kernel_layout(self) -> KernelLayout:
        """Where :meth:`advance_function` keeps each input and output."""

    def wind_source(self) -> Optional[WindSource]:
        """The wind of a kernel with a ``wind`` input (a fresh one per stepper); None by default."""
        return None

    # --------------------------------------------------------------- shared
    def _description(self, before_params: Mapping[str, Any], after_params: Mapping[str, Any]) -> dict[str, Any]:
        """What every :meth:`to_dict` starts with (name, steps), the plant's own entries around ``params``."""
        return {"name": self.name, "inner_dt": self.inner_dt, "outer_dt": self.outer_dt, "n_inner": self.n_inner,
                **before_params, "params": params_dict(self.params), **after_params,
                **({} if getattr(self, "airframe", None) is None else {"vehicle_description": self.airframe.to_dict()})}

    @property
    def n_inner(self) -> int:
        """Inner (integration) steps per outer period, ``outer_dt / inner_dt``."""
        return inner_steps(self.outer_dt, self.inner_dt, type(self).__name__)

    @property
    def kernel_tag(self) -> str:
        """What tells this plant's kernels apart in their names, default :attr:`name`."""
        return self.name

    def _kernel_name(self) -> str:
        # Exported C symbols must not collide with libc's: glibc exports an
        # ``advance`` (regexp.h) that would interpose on a plain "advance".
        return f"qm_plant_{self.kernel_tag}_n{self.n_inner}"

    @property
    def advance_function_name(self) -> str:
        """Name of the compiled function, ``qm_plant_<kind>_n<n>_advance``."""
        return f"{self._kernel_name()}_advance"

    def kernel_spec(self) -> KernelSpec:
        """The :class:`~quadmpc.engine.codegen.KernelSpec` of the plant kernel."""
        return KernelSpec(name=self._kernel_name(), functions=(self.advance_function(),))

    def compile(self, build_dir: Union[str, Path, None] = None) -> PlantStepper:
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
