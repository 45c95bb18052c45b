"""Settings errors in the words of the command line: the option, the configuration key, the file.

The library's settings name their own fields (``BenchSettings.horizons``,
``Scenario.rate``, ``offset_free``, "must be None or ..."); the user of a
command typed options (``--N``, ``--rate``, ``--offset-free``) or keys of a
``--config`` file. :func:`settings_error` turns a settings error into the
:class:`click.BadParameter` that names what was typed:

* the option of the field at fault, found among the command's own parameters
  (``horizons`` -> ``--N``), or ``'kmax' in config FILE`` when the value came
  from a configuration file;
* the message with the owner prefixes dropped (``BenchSettings.flight.``),
  every field of the command spelled as its option (``offset_free`` ->
  ``--offset-free``, ``plant = rotorpy`` -> ``--plant rotorpy``), and
  ``None`` (an option left out) not offered as a value.

:func:`track_error` adds what only ``track`` knows: which options were typed,
which values came from its ``--config`` file, and so which of them a
pre-flight refusal (a far start, a force outside the input box) should blame.

Nothing here imports the numerical library, so ``--help`` stays fast.
"""

from __future__ import annotations

import re
from types import MappingProxyType
from typing import Any, Mapping

import click

__all__ = [
    "FIELD_OPTIONS",
    "command_options",
    "config_words",
    "error_field",
    "kmax_default_error",
    "option_words",
    "settings_error",
    "track_error",
]

#: Settings fields whose option is not ``--<field>`` (on every command that has it); a qualified
#: name (``EstimatorSettings.bandwidth``) is a field of a settings class held by another one.
FIELD_OPTIONS: Mapping[str, str] = MappingProxyType({
    "N": "--N", "horizon": "--N", "horizons": "--N", "json": "--json", "experiments": "--only",
    "EstimatorSettings.bandwidth": "--estimator-bandwidth",
})

# "BenchSettings.flight.kmax", "CgmresSettings.engine.kmax", "Scenario.rotorpy_gust_sigma[0]": the owner
# (a settings class, a spec or the scenario), the settings it holds (".flight", ".engine"), the field, an index.
_QUALIFIED = re.compile(
    r"\b(?P<owner>[A-Z][A-Za-z]*(?:Settings|Spec)|Scenario)(?:\.[a-z_][a-z0-9_]*)*?\.(?P<field>[a-z_][a-z0-9_]*)"
    r"(?!\w|\.\w)(?:\[(?P<index>\d+)\])?")
# A bare settings word with an underscore (offset_free, rotorpy_inner): a field, never prose.
_SNAKE = re.compile(r"(?<![\w.'-])([a-z][a-z0-9]*(?:_[a-z0-9]+)+)\b(?!')")
# "plant = 'rotorpy'" / "--plant = rotorpy": a setting and its value as the command line writes them.
_ASSIGNED = re.compile(r"(--[A-Za-z][\w-]*) = '?([\w.-]+)'?")
# "plant rotorpy" in prose ("applies to plant rotorpy only"): the --plant option and its value.
_PLANT_VALUE = re.compile(r"(?<![\w-])plant (?:= )?'?(rigid|pointmass|rotorpy)\b'?")
# The plant's inner step against the update period (quadmpc.quadrotor.plants.base.inner_steps), said of
# the period the user set (--dt, or dt in a file) rather than of the plant's fields.
_PHRASES: tuple[tuple[re.Pattern, Any], ...] = (
    (re.compile(r"\b\w+Plant\.inner_dt \((?P<inner>\S+) s\) must divide outer_dt \((?P<outer>\S+) s\) into an "
                r"integer number of steps, got outer_dt/inner_dt = (?P<ratio>\S+)"),
     lambda m: (f"must be a whole number of the plant's inner steps of {float(m['inner']):g} s, got "
                f"{float(m['outer']):g} s = {float(m['ratio']):.6g} steps")),
    (re.compile(r"\b\w+Plant\.inner_dt must be in \(0, outer_dt\] = \(0, (?P<outer>\S+)\] s, got (?P<inner>\S+)"),
     lambda m: f"must be at least the plant's inner step {float(m['inner']):g} s, got {float(m['outer']):g} s"),
    (re.compile(r"\b\w+Plant\.inner_dt gives (?P<n>\d+) inner steps per outer period; at most (?P<max>\d+) "
                r"are allowed"),
     lambda m: f"gives {m['n']} inner steps of the plant per update; at most {m['max']} are allowed"),
)
# Verbs after which a message's subject is the option click names already ("Invalid value for '--kmax':").
_SUBJECT_VERBS = ("must ", "applies ")


def command_options(ctx: click.Context, extra: Mapping[str, str] | None = None) -> dict[str, str]:
    """Field or parameter name -> option (``"horizon" -> "--N"``) of the command of ``ctx``.

    Every parameter of the command by its name (its first flag: ``"offset_free" ->
    "--offset-free"``), then :data:`FIELD_OPTIONS`, then ``extra`` (fields of the
    command's settings that name a parameter of another name).
    """
    out = {p.name: p.opts[0] for p in ctx.command.params
           if isinstance(p, click.Option) and p.name is not None and p.opts}
    out.update(FIELD_OPTIONS)
    out.update(extra or {})
    return out


def error_field(exc: BaseException) -> str:
    """The field at fault in a settings error, without owner and index (``"kmax"``, ``"rotorpy_wind"``).

    A :class:`~quadmpc.experiments.config.SettingError`'s ``key``, a
    :class:`~quadmpc.engine.validation.FieldError`'s ``field``, else the
    message's first word (``"SweepSpec.flight.kmax must ..."``).
    """
    field = getattr(exc, "key", None) or getattr(exc, "field", None) or str(exc).split(" ", 1)[0].rstrip(":")
    qualified = _QUALIFIED.match(field)
    if qualified is not None:
        return qualified.group("field")
    return field.split("[", 1)[0]


def _option(owner: str | None, field: str, options: Mapping[str, str]) -> str:
    if owner is not None and f"{owner}.{field}" in options:
        return options[f"{owner}.{field}"]
    return options.get(field, "--" + field.replace("_", "-"))


def _index_words(index: str | None) -> str:
    return "" if index is None else f" (value {int(index) + 1})"


def _plain_words(text: str) -> str:
    """Internal phrasings in plain words: ``None`` and a default to keep are an option left out, not a
    value to type; the plant's inner step is said of the update period (:data:`_PHRASES`)."""
    text = text.replace("must be None or ", "must be ")
    text = re.sub(r"\(leave it at [^()]*\)", "(leave it out)", text)
    for pattern, words in _PHRASES:
        text = pattern.sub(words, text)
    return text


def _drop_subject(text: str, subject: str) -> str:
    """``"--kmax: must ..."``, ``"--kmax must ..."`` -> ``"must ..."``: click names ``subject`` already."""
    if text.startswith(f"{subject}: "):
        text = text[len(subject) + 2:]
    head = f"{subject} "
    if text.startswith(head) and text[len(head):].startswith(_SUBJECT_VERBS):
        text = text[len(head):]
    return text


def option_words(text: str, options: Mapping[str, str], hint: str | None = None) -> str:
    """A settings message spelled with the command's options.

    Parameters
    ----------
    text : str
        One line of a settings error.
    options : mapping
        Field -> option (:func:`command_options`).
    hint : str, optional
        The option the message is about (``"--kmax"``); a leading subject
        naming it is dropped (click names it already).
    """
    text = _plain_words(text)
    text = _QUALIFIED.sub(lambda m: _option(m.group("owner"), m.group("field"), options)
                          + _index_words(m.group("index")), text)
    text = _SNAKE.sub(lambda m: options.get(m.group(1), m.group(1)), text)
    first, _, rest = text.partition(" ")
    if hint is not None and first.endswith(":") and options.get(first[:-1], first[:-1]) == hint:
        text = rest  # "rate: the preset sets it" about --rate: click names the option already
    # A leading field without an underscore (kmax, rate, estimator) is a subject only before a verb.
    first, _, rest = text.partition(" ")
    indexed = re.fullmatch(r"([a-z_][a-z0-9_]*)\[(\d+)\]", first)
    if indexed is not None and indexed.group(1) in options:
        text = f"{options[indexed.group(1)]}{_index_words(indexed.group(2))} {rest}"
    elif first in options and rest.startswith(_SUBJECT_VERBS + ("and ", "is ")):
        text = f"{options[first]} {rest}"
    text = _PLANT_VALUE.sub(lambda m: f"{options.get('plant', '--plant')} {m.group(1)}", text)
    text = _ASSIGNED.sub(r"\1 \2", text)
    return text if hint is None else _drop_subject(text, hint)


def config_words(text: str, key: str) -> str:
    """A settings message about configuration key ``key``: owner prefixes dropped, the keys kept."""
    text = _plain_words(text)
    text = _QUALIFIED.sub(lambda m: m.group("field") + (f"[{m.group('index')}]" if m.group("index") else ""), text)
    text = re.sub(r"\bhorizon\b", "N", text) if key == "N" else text
    # "'x0'[1] must be ..." (a list of the file): its value by position.
    text = re.sub(rf"^(?:{re.escape(key)}|{re.escape(repr(key))})\[(\d+)\] ",
                  lambda m: f"value {int(m.group(1)) + 1} ", text)
    return _drop_subject(_drop_subject(text, key), repr(key))


def settings_error(exc: BaseException, options: Mapping[str, str], *, config: str | None = None,
                   field: str | None = None) -> click.BadParameter:
    """The usage error (exit status 2, one line) of a settings error, in the user's words.

    Parameters
    ----------
    exc : Exception
        The settings error (a FieldError, SettingError or ValueError whose message starts with the field).
    options : mapping
        Field -> option of the command (:func:`command_options`).
    config : str, optional
        The configuration file the value at fault came from: the hint is then
        ``'<key>' in config <file>`` and the message keeps the file's keys.
    field : str, optional
        The field (configuration key) at fault, default :func:`error_field`.

    Returns
    -------
    click.BadParameter
        To be raised ``from None``.
    """
    from quadmpc.cli.options import one_line

    field = field if field is not None else error_field(exc)
    text = one_line(exc)
    if config is not None:
        return click.BadParameter(config_words(text, field), param_hint=f"'{field}' in config {config}")
    option = options.get(field, "--" + field.replace("_", "-"))
    return click.BadParameter(option_words(text, options, option), param_hint=f"'{option}'")


def kmax_default_error(kmax: Any, horizon: int, option: str = "--N") -> click.BadParameter:
    """``--kmax 5 (the default) exceeds 3·N = 3 for --N 1; pass --kmax 3 or less``."""
    bound = 3 * int(horizon)
    return click.BadParameter(f"--kmax {kmax} (the default) exceeds 3·N = {bound} for {option} {horizon}; "
                              f"pass --kmax {bound} or less", param_hint="'--kmax'")


# ------------------------------------------------------------------------------ track
def _vector(values: Any) -> str:
    return " ".join(f"{float(v):g}" for v in values)


def _far_start(settings: Any, reference: Any, hint: str, start: Any = None) -> click.BadParameter:
    """The reference starts beyond the divergence limit from a start ``--x0`` the user did not give.

    ``hint`` names what set the reference (``"'--reference-csv'"``, ``"'trajectory_params' in config c.toml"``);
    ``start`` (3,), m, is a CSV's first waypoint when the reference is not built yet.
    """
    import numpy as np

    from quadmpc.quadrotor.params import DIVERGENCE_LIMIT

    if start is None:
        start = np.asarray(reference.evaluate(np.zeros(1)).p, dtype=float).reshape(-1, 3)[0]
    start = np.asarray(start, dtype=float)
    distance = float(np.linalg.norm(np.asarray(settings.x0, dtype=float) - start))
    if settings.reference_csv is not None:
        times = getattr(reference, "times", (0.0,))
        what = (f"{settings.reference_csv}: its first waypoint (data row 1)" if times[0] >= 0.0
                else f"{settings.reference_csv}: its position at t = 0")
    else:
        what = f"the start of the {settings.trajectory} reference"
    return click.BadParameter(
        f"{what} at ({_vector(start).replace(' ', ', ')}) m is {distance:.4g} m from the start position, "
        f"the default --x0 {_vector(settings.x0)}; a run whose position error exceeds {DIVERGENCE_LIMIT:g} m "
        f"is stopped as diverged: pass --x0 {_vector(start)} (or any start within {DIVERGENCE_LIMIT:g} m of it)",
        param_hint=hint)


def _mass_blamed(settings: Any, reference: Any) -> bool:
    """Whether the nominal mass (``mass_scale`` 1) would fly the reference that the scaled mass cannot."""
    import dataclasses

    from quadmpc.experiments.config import SettingError
    from quadmpc.experiments.track import preflight

    try:
        preflight(dataclasses.replace(settings, mass_scale=1.0), reference)
    except SettingError:
        return False
    return True


def track_error(ctx: click.Context, exc: Any, keys: Mapping[str, str], *, settings: Any = None,
                reference: Any = None, start: Any = None, config: str | None = None,
                from_file: frozenset = frozenset()) -> click.BadParameter:
    """The usage error of a ``track`` :class:`~quadmpc.experiments.config.SettingError`, naming what was typed.

    Parameters
    ----------
    ctx : click.Context
        The ``track`` command's context (which options were given).
    exc : SettingError
        The error; its ``key`` is a configuration key of ``track`` (``"N"``, ``"kmax"``).
    keys : mapping
        Configuration key -> parameter name (:data:`quadmpc.cli.configfile.TRACK_PARAMS`).
    settings, reference : optional
        The settings and reference, once built (the pre-flight checks).
    start : array_like, shape (3,), optional
        A CSV reference's first waypoint, m, read before the reference is built.
    config : str, optional
        The ``--config`` file.
    from_file : frozenset of str
        The parameters whose value came from ``config``.

    Notes
    -----
    A value from the file is named by its key and the file. A start too far
    from the reference blames the reference when ``--x0`` was left at its
    default; a force outside the input box blames ``--mass-scale`` when the
    nominal mass would fly it.
    """
    from click.core import ParameterSource

    options = command_options(ctx, {"trajectory_params": "trajectory_params", "config": "--config"})
    key = exc.key

    def given(name: str) -> bool:
        return name in from_file or ctx.get_parameter_source(name) != ParameterSource.DEFAULT

    def hint_of(name: str) -> str:  # the option, or the key in the file, of parameter ``name``
        return f"'{name}' in config {config}" if name in from_file else f"'{options[name]}'"

    if settings is not None and start is not None and reference is None and key == "x0" and not given("x0"):
        return _far_start(settings, None, hint_of("reference_csv"), start=start)
    if settings is not None and reference is not None:
        if key == "x0" and not given("x0"):
            if settings.reference_csv is not None:
                return _far_start(settings, reference, hint_of("reference_csv"))
            if settings.trajectory_params and config is not None:
                return _far_start(settings, reference, f"'trajectory_params' in config {config}")
            return _far_start(settings, reference, hint_of("trajectory"))
        if (key in ("trajectory", "reference_csv") and "needs a force" in str(exc) and settings.mass_scale != 1.0
                and given("mass_scale") and _mass_blamed(settings, reference)):
            text = str(exc).split(": slow it down", 1)[0]
            name = "mass_scale" if "mass_scale" in from_file else "--mass-scale"
            return click.BadParameter(f"at {name} {settings.mass_scale:g}, {text}; choose a smaller {name}",
                                      param_hint=hint_of("mass_scale"))
    param = keys.get(key, key)
    if config is not None and (key == "trajectory_params" or param in from_file):
        file_key = key if key in keys else {p: k for k, p in keys.items()}.get(key, key)
        return settings_error(exc, options, config=config, field=file_key)
    return settings_error(exc, options, field=param if param in options else key)
