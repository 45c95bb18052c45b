"""Physical parameters of the quadrotor (Ma et al., Drones 2024, §4.1)."""

from __future__ import annotations

from dataclasses import dataclass, field
from types import MappingProxyType
from typing import ClassVar, Mapping

from quadmpc.engine.validation import Real, Spec, Vector, check_fields

__all__ = ["DEFAULT_X0", "DIVERGENCE_LIMIT", "PAPER_Q", "PAPER_R", "PAPER_U_MAX", "PAPER_U_MIN", "VehicleParams"]

#: The paper's initial state ``[p; v]`` (paper §4.1): position (0.1, 0.01, 0.01) m, at rest
#: (m, m/s). The one default of the simulator, the scenarios and the command line.
DEFAULT_X0: tuple[float, ...] = (0.1, 0.01, 0.01, 0.0, 0.0, 0.0)

#: Position error, m, beyond which a run stops as diverged (the simulator's default ``divergence_limit``);
#: here, with no solver import, so that a start too far from the reference is refused fast.
DIVERGENCE_LIMIT = 5.0

#: Diagonal of the paper's state weight Q on the ``[p; v]`` error (paper §4.1): the OCP's
#: default and the closed-loop cost of the metrics.
PAPER_Q: tuple[float, ...] = (100.0, 100.0, 320.0, 300.0, 340.0, 160.0)
#: Diagonal of the paper's input weight R (paper §4.1).
PAPER_R: tuple[float, ...] = (1.0, 1.0, 1.0)
#: The paper's input box on the world-frame force (paper §4.1), N: the ``paper`` vehicle's force box
#: (:func:`quadmpc.quadrotor.vehicle.force_box`).
PAPER_U_MIN: tuple[float, float, float] = (-8.0, -8.0, 2.0)
PAPER_U_MAX: tuple[float, float, float] = (8.0, 8.0, 22.0)


# Physical ceilings: far above any multirotor, low enough that m·g and the
# dynamics stay finite in double precision.
MAX_MASS = 1e4
MAX_GRAVITY = 100.0
MAX_INERTIA = 1e4

# A dimensionless factor of scaled().
_SCALE = Real(lo=0.0, lo_open=True)


@dataclass(frozen=True)
class VehicleParams:
    """Rigid-body parameters of the quadrotor.

    Parameters
    ----------
    mass : float
        Vehicle mass ``m`` in kg. Default 1.12 (paper §4.1). Valid range:
        (0, 1e4].
    gravity : float
        Gravitational acceleration ``g`` in m/s², acting along ``-e3`` (world
        frame z-up). Default 9.81. Valid range: (0, 100].
    inertia : tuple of 3 float
        Principal moments of inertia ``(I11, I22, I33)`` about the body axes
        in kg·m². Default ``(0.01, 0.0082, 0.0148)`` (paper §4.1). Valid
        range: each in (0, 1e4]. Any length-3 sequence is accepted and stored
        as a tuple of floats so the instance stays hashable.

    Raises
    ------
    ValueError
        If a field is outside its valid range; the message names the field.

    Examples
    --------
    >>> round(VehicleParams().hover_force, 6)
    10.9872
    """

    mass: float = 1.12
    gravity: float = 9.81
    inertia: tuple[float, float, float] = field(default=(0.01, 0.0082, 0.0148))

    #: Valid values of each field (see :mod:`quadmpc.engine.validation`).
    FIELD_SPECS: ClassVar[Mapping[str, Spec]] = MappingProxyType({
        "mass": Real(lo=0.0, hi=MAX_MASS, lo_open=True, unit="kg"),
        "gravity": Real(lo=0.0, hi=MAX_GRAVITY, lo_open=True, unit="m/s²"),
        "inertia": Vector(Real(lo=0.0, hi=MAX_INERTIA, lo_open=True, unit="kg·m²"), 3),
    })

    def __post_init__(self) -> None:
        check_fields(self, **self.FIELD_SPECS)

    @property
    def hover_force(self) -> float:
        """Thrust that balances gravity, ``m g``, in N."""
        return self.mass * self.gravity

    def scaled(self, mass_scale: float = 1.0, inertia_scale: float = 1.0) -> "VehicleParams":
        """Return a copy with mass and inertia multiplied by the given factors.

        Used for model-mismatch studies (plant heavier or lighter than the
        prediction model).

        Parameters
        ----------
        mass_scale : float
            Factor on ``mass`` (dimensionless). Valid range: finite, > 0.
        inertia_scale : float
            Factor on every component of ``inertia`` (dimensionless). Valid
            range: finite, > 0.

        Returns
        -------
        VehicleParams
            New instance; ``gravity`` is unchanged.

        Raises
        ------
        ValueError
            If a scale is outside its valid range.
        """
        mass_scale = _SCALE.check("mass_scale", mass_scale)
        inertia_scale = _SCALE.check("inertia_scale", inertia_scale)
        return VehicleParams(
            mass=self.mass * mass_scale,
            gravity=self.gravity,
            inertia=tuple(i * inertia_scale for i in self.inertia),
        )
