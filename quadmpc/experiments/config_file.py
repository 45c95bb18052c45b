"""TOML configuration files of ``quadmpc track``: :func:`load_config`.

Keys are the long option names of ``quadmpc track`` without the dashes;
``-`` and ``_`` are interchangeable and ``N`` may also be written ``n`` or
``horizon``. The keys may sit at the top level or in a ``[track]`` table::

    trajectory = "circle"
    N = 15
    kmax = 10
    wind = "strong"
    compare = ["mcgmres", "ipopt"]

    [trajectory_params]      # keyword arguments of make_reference
    radius = 0.8

Every value is checked by the same specs as
:class:`~quadmpc.experiments.config.TrackSettings` (:data:`~quadmpc.experiments.config.TRACK_SPECS`),
unknown keys are rejected; errors are
:class:`~quadmpc.experiments.config.SettingError` carrying the key.
"""

from __future__ import annotations

import os
import sys
from pathlib import Path
from typing import Any, Sequence, Union

from quadmpc.engine.validation import FieldError
from quadmpc.experiments.config import TRACK_KEYS, TRACK_SPECS, SettingError, one_line

if sys.version_info >= (3, 11):
    import tomllib
else:  # pragma: no cover - exercised on Python 3.10 only
    import tomli as tomllib

__all__ = ["load_config"]

PathLike = Union[str, "os.PathLike[str]"]

# Alternative spellings accepted in files, mapped to the canonical key.
_KEY_ALIASES: tuple[tuple[str, str], ...] = (("n", "N"), ("horizon", "N"), ("rotorpy_vehicle", "vehicle"))


def load_config(path: PathLike, allowed: Sequence[str] = TRACK_KEYS, section: str = "track") -> dict[str, Any]:
    """Read a TOML configuration file.

    Parameters
    ----------
    path : str or os.PathLike
        The file.
    allowed : sequence of str
        Canonical keys accepted (default :data:`TRACK_KEYS`).
    section : str
        Name of an optional table holding the keys (default ``"track"``).

    Returns
    -------
    dict
        Canonical key -> value, as written in the file.

    Raises
    ------
    SettingError
        Key ``config``: unreadable file, invalid TOML, or an unknown key (the
        message names it and lists the valid keys). Key of the setting: a
        value of the wrong type or outside its range (:data:`TRACK_SPECS`,
        the same checks as :class:`TrackSettings`; a string ``"20"`` is not a
        number, ``1`` is not ``true``).
    """
    where = str(path)
    try:
        data = tomllib.loads(Path(path).read_text(encoding="utf-8"))
    except OSError as exc:
        raise SettingError("config", f"cannot read config {where}: {exc.strerror or exc}") from None
    except UnicodeDecodeError:
        raise SettingError("config", f"config {where} is not UTF-8 text") from None
    except tomllib.TOMLDecodeError as exc:
        raise SettingError("config", f"config {where} is not valid TOML: {one_line(exc)}") from None
    if section in data and isinstance(data[section], dict):
        rest = sorted(k for k in data if k != section)
        if rest:
            raise SettingError("config", f"config {where}: unknown key {rest[0]!r} beside the [{section}] table")
        data = data[section]
    aliases = dict(_KEY_ALIASES)
    allowed_set = set(allowed)
    out: dict[str, Any] = {}
    for raw_key, value in data.items():
        key = raw_key.replace("-", "_")
        key = aliases.get(key, key) if key not in allowed_set else key
        if key not in allowed_set:
            raise SettingError(
                "config",
                f"config {where}: unknown key {raw_key!r}; valid keys are {', '.join(allowed)}",
            )
        if key in out:
            raise SettingError("config", f"config {where}: key {raw_key!r} given twice")
        if key == "compare" and isinstance(value, str):
            value = [value]
        if key == "vehicle" and isinstance(value, str) and value.endswith(".toml"):
            # A vehicle file named in a configuration file is read relative to that file's folder.
            file = Path(value).expanduser()
            value = str(file if file.is_absolute() else Path(path).parent / file)
        if key in TRACK_SPECS:
            # The same specs as TrackSettings: a file's "20" is not the number 20.
            try:
                TRACK_SPECS[key].check(repr(raw_key), value)
            except FieldError as exc:
                raise SettingError(key, f"config {where}: {exc}", written=raw_key) from None
        out[key] = value
    return out
