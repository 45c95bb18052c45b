"""The plant's options (the vehicle; rotorpy's wind, gusts, seed, inner loop), one definition for every command.

:data:`ROTORPY_DEFAULTS` are the options and their defaults, :data:`ROTORPY_SPECS`
their valid values (the ``rotorpy_*`` keys of ``quadmpc track`` and of its
configuration files); :func:`rotorpy_fields` validates a set of them for a
settings class, :func:`rotorpy_plant_kwargs` turns them into the keyword
arguments of :func:`~quadmpc.quadrotor.plant_factory.make_plant` and
:func:`describe_rotorpy` into words for reports.
"""

from __future__ import annotations

from dataclasses import dataclass
from pathlib import Path
from types import MappingProxyType
from typing import Any, Mapping, Sequence

from quadmpc.engine.validation import FieldError, Int, OneOf, Real, Spec, Vector
from quadmpc.quadrotor.names import ROTORPY_INNER_LOOPS, ROTORPY_WIND_KINDS, VEHICLE_ALIASES, VEHICLE_NAMES
from quadmpc.quadrotor.vehicle import vehicle_from_name_or_file

__all__ = ["ROTORPY_DEFAULTS", "ROTORPY_SPECS", "VehicleRef", "describe_rotorpy", "rotorpy_fields",
           "rotorpy_plant_kwargs"]


@dataclass(frozen=True)
class VehicleRef(OneOf):
    """A vehicle by name (:data:`~quadmpc.quadrotor.names.VEHICLE_NAMES` and the old names) or a TOML vehicle file.

    The value is kept as given (a string); a file (a name ending in ``.toml``, or an existing file) is read and
    validated at the check, so that a bad vehicle is refused before any build or flight (the message names the
    file and the key).
    """

    options: tuple = VEHICLE_NAMES + VEHICLE_ALIASES
    bare: bool = True

    def describe(self) -> str:
        return super().describe() + " or a TOML vehicle file (*.toml)"

    def check(self, name: str, value: Any) -> str:
        if isinstance(value, str) and value in self.options:
            if value in ("hummingbird", "crazyflie"):
                self._load(name, value)  # rotorpy's own: rotorpy must be installed
            return value
        if not isinstance(value, str) or not (value.endswith(".toml") or Path(value).is_file()):
            raise self.fail(name, value)
        self._load(name, value)
        return value

    @staticmethod
    def _load(name: str, value: str) -> None:
        try:
            vehicle_from_name_or_file(value)
        except FieldError as exc:
            raise FieldError(name, f"{name}: {exc}") from None


#: Defaults of the plant's options: the ``paper`` vehicle (any plant), and rotorpy's (no wind, rotorpy's attitude
#: loop), whose other values need ``plant = "rotorpy"``.
ROTORPY_DEFAULTS: Mapping[str, Any] = MappingProxyType({
    "rotorpy_wind": "none", "rotorpy_wind_mean": (2.0, 0.0, 0.0), "rotorpy_gust_sigma": (1.0, 1.0, 0.5),
    "vehicle": "paper", "rotorpy_seed": 0, "rotorpy_inner": "rotorpy",
})
#: Options that apply to every plant.
_ANY_PLANT: tuple[str, ...] = ("vehicle",)

#: Valid values of each option (see :mod:`quadmpc.engine.validation`).
ROTORPY_SPECS: Mapping[str, Spec] = MappingProxyType({
    "rotorpy_wind": OneOf(ROTORPY_WIND_KINDS),
    "rotorpy_wind_mean": Vector(Real(lo=-100.0, hi=100.0, unit="m/s"), 3),
    "rotorpy_gust_sigma": Vector(Real(lo=0.0, hi=100.0, unit="m/s"), 3),
    "vehicle": VehicleRef(),
    "rotorpy_seed": Int(lo=0, hi=2**63 - 1),
    "rotorpy_inner": OneOf(ROTORPY_INNER_LOOPS),
})

#: ROTORPY_DEFAULTS keys that make up the rotorpy wind (:class:`~quadmpc.quadrotor.rotorpy.wind.WindSpec` field of
#: each); every other key is passed to :func:`~quadmpc.quadrotor.plant_factory.make_plant` as a keyword argument.
_ROTORPY_WIND_FIELDS: Mapping[str, str] = MappingProxyType({
    "rotorpy_wind": "kind", "rotorpy_wind_mean": "mean", "rotorpy_gust_sigma": "sigma", "rotorpy_seed": "seed",
})


def rotorpy_fields(owner: str, plant: str, values: Any = None, *, fixed: Sequence[str] = ()) -> tuple:
    """The rotorpy plant's options of a settings class (Scenario, bench, compare), validated by :data:`ROTORPY_SPECS`.

    One definition of these options for every command: the keys and
    defaults are :data:`ROTORPY_DEFAULTS`, the valid values
    :data:`ROTORPY_SPECS` (the ``rotorpy_*`` keys of ``quadmpc track``).

    Parameters
    ----------
    owner : str
        Class name used in messages (``"SweepSpec"``).
    plant : str
        The settings' plant: a value other than the default needs ``"rotorpy"``.
    values : mapping or sequence of (key, value) pairs, optional
        Options given; missing keys take their defaults.
    fixed : sequence of str
        Keys the owner sets itself (e.g. the sweep seeds each run's gust):
        they must keep their defaults.

    Returns
    -------
    tuple of (str, value) pairs
        Every key of :data:`ROTORPY_DEFAULTS`, in its order, with its
        normalised value (hashable and picklable).

    Raises
    ------
    ValueError
        Naming ``owner.<key>``: an unknown key, an invalid value, a fixed key
        set, or a non-default value with another plant.
    """
    given = dict(values.items() if isinstance(values, Mapping) else (values or ()))
    unknown = sorted(set(given) - set(ROTORPY_DEFAULTS), key=str)
    if unknown:
        raise FieldError(f"{owner}.rotorpy", f"{owner}.rotorpy: unknown option {unknown[0]!r}; valid: "
                         + ", ".join(ROTORPY_DEFAULTS))
    out = []
    for key, default in ROTORPY_DEFAULTS.items():
        value = ROTORPY_SPECS[key].check(f"{owner}.{key}", given.get(key, default))
        if key in fixed and value != default:
            raise FieldError(f"{owner}.{key}", f"{owner}.{key} is set by {owner} itself (default {default!r}), "
                             f"got {value!r}")
        if value != default and plant != "rotorpy" and key not in _ANY_PLANT:
            raise FieldError(f"{owner}.{key}", f"{owner}.{key} applies to plant rotorpy only, not {plant!r}")
        out.append((key, value))
    return tuple(out)


def rotorpy_plant_kwargs(fields: Any, seed: int | None = None) -> dict[str, Any]:
    """Keyword arguments of :func:`~quadmpc.quadrotor.plant_factory.make_plant` for rotorpy options.

    Parameters
    ----------
    fields : mapping or sequence of (key, value) pairs
        Validated options (:func:`rotorpy_fields`, or a settings object's
        ``rotorpy_*`` values).
    seed : int, optional
        Seed of the Dryden gust instead of ``rotorpy_seed`` (a sweep's run seed).

    Returns
    -------
    dict
        ``rotorpy_wind`` (a :class:`~quadmpc.quadrotor.rotorpy.wind.WindSpec`) and the
        other rotorpy options (``rotorpy_inner``) as given; not the vehicle.
    """
    from quadmpc.quadrotor.rotorpy.wind import WindSpec  # numpy: loaded where a plant is built, not to validate

    values = dict(ROTORPY_DEFAULTS)
    values.update(fields.items() if isinstance(fields, Mapping) else fields)
    values.pop("vehicle")  # the scenario's vehicle, passed on its own
    wind = {name: values.pop(key) for key, name in _ROTORPY_WIND_FIELDS.items()}
    if seed is not None:
        wind["seed"] = int(seed)
    return {"rotorpy_wind": WindSpec(**wind), **values}


def describe_rotorpy(fields: Any, seed: str | None = None) -> str:
    """The rotorpy options in words for reports (``"rotorpy wind dryden (mean 2, 0, 0 m/s, ...), vehicle ..."``).

    ``seed`` replaces the gust seed's value in the text (e.g. ``"per run"``).
    """
    values = dict(ROTORPY_DEFAULTS)
    values.update(fields.items() if isinstance(fields, Mapping) else fields)
    vec = lambda v: ", ".join(f"{x:g}" for x in v)  # noqa: E731
    wind = values["rotorpy_wind"]
    text = f"rotorpy wind {wind}"
    if wind == "constant":
        text += f" ({vec(values['rotorpy_wind_mean'])} m/s)"
    elif wind == "dryden":
        text += (f" (mean {vec(values['rotorpy_wind_mean'])} m/s, gust σ {vec(values['rotorpy_gust_sigma'])} m/s "
                 f"stationary, seed {values['rotorpy_seed'] if seed is None else seed})")
    others = [f"{key.removeprefix('rotorpy_')} {value}" for key, value in values.items()
              if key not in _ROTORPY_WIND_FIELDS]
    return ", ".join([text, *others])
