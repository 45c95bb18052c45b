"""The rotorpy plant's options (wind, gusts, vehicle, seed, inner loop), one definition for every command.

:data:`ROTORPY_DEFAULTS` are the options and their defaults, :data:`ROTORPY_SPECS`
their valid values (the ``rotorpy_*`` keys of ``quadmpc track`` and of its
configuration files); :func:`rotorpy_fields` validates a set of them for a
settings class, :func:`rotorpy_plant_kwargs` turns them into the keyword
arguments of :func:`~quadmpc.quadrotor.plant_factory.make_plant` and
:func:`describe_rotorpy` into words for reports.
"""

from __future__ import annotations

from types import MappingProxyType
from typing import Any, Mapping, Sequence

from quadmpc.engine.validation import FieldError, Int, OneOf, Real, Spec, Vector
from quadmpc.quadrotor.names import ROTORPY_INNER_LOOPS, ROTORPY_VEHICLES, ROTORPY_WIND_KINDS

__all__ = ["ROTORPY_DEFAULTS", "ROTORPY_SPECS", "describe_rotorpy", "rotorpy_fields", "rotorpy_plant_kwargs"]

#: Defaults of the rotorpy plant's options (no wind, the ``paper-hummingbird`` vehicle, rotorpy's attitude loop); any other
#: value needs ``plant = "rotorpy"``.
ROTORPY_DEFAULTS: Mapping[str, Any] = MappingProxyType({
    "rotorpy_wind": "none", "rotorpy_wind_mean": (2.0, 0.0, 0.0), "rotorpy_gust_sigma": (1.0, 1.0, 0.5),
    "rotorpy_vehicle": "paper-hummingbird", "rotorpy_seed": 0, "rotorpy_inner": "rotorpy",
})

#: Valid values of each option (see :mod:`quadmpc.engine.validation`).
ROTORPY_SPECS: Mapping[str, Spec] = MappingProxyType({
    "rotorpy_wind": OneOf(ROTORPY_WIND_KINDS),
    "rotorpy_wind_mean": Vector(Real(lo=-100.0, hi=100.0, unit="m/s"), 3),
    "rotorpy_gust_sigma": Vector(Real(lo=0.0, hi=100.0, unit="m/s"), 3),
    "rotorpy_vehicle": OneOf(ROTORPY_VEHICLES),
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
        if value != default and plant != "rotorpy":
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
        other options (``rotorpy_vehicle``, ...) as given.
    """
    from quadmpc.quadrotor.rotorpy.wind import WindSpec  # numpy: loaded where a plant is built, not to validate

    values = dict(ROTORPY_DEFAULTS)
    values.update(fields.items() if isinstance(fields, Mapping) else fields)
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
