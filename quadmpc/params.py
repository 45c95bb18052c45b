"""Physical parameters of the quadrotor (paper §4.1, SPEC §1)."""

from __future__ import annotations

import math
from dataclasses import dataclass, field

__all__ = ["VehicleParams"]


def _positive_finite(name: str, value: object, upper: float = math.inf, unit: str = "") -> float:
    """Return ``value`` as a float, raising ValueError unless it is in (0, upper]."""
    rng = f"in (0, {upper:g}]{unit}" if math.isfinite(upper) else "> 0"
    try:
        number = float(value)  # type: ignore[arg-type]
    except (TypeError, ValueError):
        raise ValueError(f"{name} must be a finite number {rng}, got {value!r}") from None
    # bool is an int subclass; True would silently become a 1 kg vehicle.
    if isinstance(value, bool) or not math.isfinite(number) or number <= 0.0 or number > upper:
        raise ValueError(f"{name} must be a finite number {rng}, got {value!r}")
    return number


# Physical ceilings: far above any multirotor, low enough that m·g and the
# dynamics stay finite in double precision.
MAX_MASS = 1e4
MAX_GRAVITY = 100.0
MAX_INERTIA = 1e4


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

    def __post_init__(self) -> None:
        # Frozen dataclass: coercion has to bypass __setattr__.
        object.__setattr__(self, "mass", _positive_finite("mass", self.mass, MAX_MASS, " kg"))
        object.__setattr__(self, "gravity", _positive_finite("gravity", self.gravity, MAX_GRAVITY, " m/s²"))
        try:
            components = tuple(self.inertia)
        except TypeError:
            raise ValueError(
                "inertia must be a sequence of 3 finite numbers > 0 (kg·m²), "
                f"got {self.inertia!r}"
            ) from None
        if len(components) != 3:
            raise ValueError(
                "inertia must be a sequence of 3 finite numbers > 0 (kg·m²), "
                f"got {len(components)} values: {self.inertia!r}"
            )
        inertia = tuple(
            _positive_finite(f"inertia[{i}]", value, MAX_INERTIA, " kg·m²") for i, value in enumerate(components)
        )
        object.__setattr__(self, "inertia", inertia)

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
        mass_scale = _positive_finite("mass_scale", mass_scale)
        inertia_scale = _positive_finite("inertia_scale", inertia_scale)
        return VehicleParams(
            mass=self.mass * mass_scale,
            gravity=self.gravity,
            inertia=tuple(i * inertia_scale for i in self.inertia),
        )
