"""Merging a TOML configuration file (``--config``) into a command's options.

Options given on the command line win over the file, which wins over the
defaults. Each value of the file goes through the option's own click type, so
it gets the same checks (ranges, choices) as on the command line, and a
boolean is accepted only for a flag. A relative ``reference_csv`` is resolved
against the folder of the configuration file, so a scenario folder holding
``scenario.toml`` and ``waypoints.csv`` works from anywhere.
"""

from __future__ import annotations

from pathlib import Path
from types import MappingProxyType
from typing import Any, Mapping

import click
from click.core import ParameterSource

__all__ = ["TRACK_PARAMS", "merge_config"]

#: Configuration key of ``track`` -> click parameter name (the option of the same meaning).
TRACK_PARAMS: Mapping[str, str] = MappingProxyType({
    "trajectory": "trajectory", "reference_csv": "reference_csv", "controller": "controller",
    "plant": "plant", "N": "horizon", "kmax": "kmax", "duration": "duration", "dt": "dt",
    "rate": "rate", "discretization": "discretization", "jvp": "jvp", "lyapunov": "lyapunov", "adaptive": "adaptive",
    "offset_free": "offset_free", "estimator": "estimator", "estimator_bandwidth": "estimator_bandwidth",
    "first_interval": "first_interval",
    "wind": "wind", "wind_model": "wind_model", "mass_scale": "mass_scale",
    "inertia_scale": "inertia_scale", "x0": "x0", "compare": "compare", "out": "out",
    "json": "json_path", "animate": "animate", "progress": "progress",
    "rotorpy_wind": "rotorpy_wind", "rotorpy_wind_mean": "rotorpy_wind_mean",
    "rotorpy_gust_sigma": "rotorpy_gust_sigma", "vehicle": "vehicle", "rotorpy_seed": "rotorpy_seed",
    "rotorpy_inner": "rotorpy_inner", "preset": "preset", "mocap_noise": "mocap_noise", "latency": "latency",
    "compensate_latency": "compensate_latency", "seed": "measurement_seed",
})  # fmt: skip

#: Keys holding a path to read, resolved against the configuration file's folder when relative (a ``vehicle``
#: file is resolved by :func:`quadmpc.experiments.config_file.load_config`, which reads it to check it).
_RELATIVE_TO_FILE: tuple[str, ...] = ("reference_csv",)

_GIVEN = (ParameterSource.COMMANDLINE, ParameterSource.ENVIRONMENT, ParameterSource.PROMPT)


def _from_config(ctx: click.Context, param: click.Parameter, key: str, value: Any, where: str) -> Any:
    """Convert a configuration value with the option's own type (and its checks)."""
    hint = f"'{key}' in config {where}"
    if isinstance(value, dict):
        raise click.BadParameter("expected a value, got a table", param_hint=hint)
    if param.multiple and not isinstance(value, list):
        value = [value]
    items = value if param.multiple else [value]
    is_flag = isinstance(param, click.Option) and param.is_flag
    for item in items:
        if isinstance(item, (list, dict)):
            raise click.BadParameter(f"expected a single value, got {item!r}", param_hint=hint)
        if isinstance(item, bool) != is_flag:
            want = "true or false" if is_flag else "a value that is not a boolean"
            raise click.BadParameter(f"expected {want}, got {item!r}", param_hint=hint)
        if isinstance(item, float) and isinstance(param.type, click.types.IntParamType) and not item.is_integer():
            raise click.BadParameter(f"{item!r} is not an integer", param_hint=hint)
    try:
        return param.type_cast_value(ctx, value)
    except click.BadParameter as exc:
        raise click.BadParameter(exc.message, param_hint=hint) from None


def merge_config(ctx: click.Context, options: dict[str, Any], config_path: str | None) -> tuple[dict[str, Any], set]:
    """Fill ``options`` (in place) from the file ``config_path`` where not given on the command line.

    Parameters
    ----------
    ctx : click.Context
        The ``track`` command's context.
    options : dict
        Its parameters by name (modified).
    config_path : str or None
        The ``--config`` file.

    Returns
    -------
    extras : dict
        Keys without an option (``trajectory_params``).
    from_file : set of str
        Parameter names set by the file (for conflicts between explicit options, and for
        naming the key and the file in an error of its value).

    Raises
    ------
    click.BadParameter
        Naming ``--config`` (the file itself) or the key in the file (``'kmax' in config c.toml``).
    """
    extras: dict[str, Any] = {}
    from_file: set = set()
    if config_path is None:
        return extras, from_file
    # Reading the file needs the settings' specs (and so the numerical library): not without --config.
    from quadmpc.cli.messages import config_words
    from quadmpc.experiments.config import SettingError
    from quadmpc.experiments.config_file import load_config

    try:
        data = load_config(config_path)
    except SettingError as exc:
        if exc.key == "config":  # the file itself: unreadable, not TOML, an unknown key
            raise click.BadParameter(str(exc), param_hint="'--config'") from None
        # A value of the file: named by its key and the file, as the checks of _from_config do.
        text = str(exc).removeprefix(f"config {config_path}: ")
        raise click.BadParameter(config_words(text, exc.written),
                                 param_hint=f"'{exc.written}' in config {config_path}") from None
    params = {p.name: p for p in ctx.command.params}
    folder = Path(config_path).parent
    for key, value in data.items():
        if key == "trajectory_params":
            if not isinstance(value, dict):
                raise click.BadParameter("expected a table of keyword arguments",
                                         param_hint=f"'trajectory_params' in config {config_path}")
            extras["trajectory_params"] = value
            continue
        name = TRACK_PARAMS[key]
        if ctx.get_parameter_source(name) in _GIVEN:
            continue
        if key in _RELATIVE_TO_FILE and isinstance(value, str):
            path = Path(value).expanduser()
            value = str(path if path.is_absolute() else folder / path)
        options[name] = _from_config(ctx, params[name], key, value, config_path)
        from_file.add(name)
    return extras, from_file
