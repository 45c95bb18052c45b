"""Click plumbing shared by the commands: multi-value options, single-use options, output paths, progress.

Nothing here imports the numerical library (CasADi, numpy, scipy, matplotlib):
the choices come from the light name modules (:mod:`quadmpc.engine.names`,
:mod:`quadmpc.quadrotor.names`, :mod:`quadmpc.experiments.names`), so every
command's ``--help`` and every option that click refuses stay fast
(tests/test_cli_speed.py checks what they import).

Conventions
-----------
* List options take several values after one flag: ``--N 5 10 15``,
  ``--controllers improved ipopt``, ``--compare mcgmres ipopt``
  (:class:`MultiValueOption`; repeating the flag works too). Any other
  option given twice (``--N 5 --N 10`` on a single-value option, or
  ``--progress --no-progress``) is rejected instead of silently taking one.
* Output paths (``--out``, ``--json``, ``--markdown``) are checked before any
  work (:func:`out_dir`, :func:`out_file`); ``--json -`` means standard output
  (``-`` is refused elsewhere), ``/dev/null`` is written in place, and an empty
  path or a name too long for the file system is refused.
"""

from __future__ import annotations

import datetime
import logging
import re
import sys
from pathlib import Path
from typing import Any, Iterable, Sequence

import click

from quadmpc.engine.names import DISCRETIZATIONS, HORIZON_RANGE
from quadmpc.quadrotor.names import (
    CONTROLLER_NAMES,
    FIRST_INTERVALS,
    PLANT_NAMES,
    PRESET_NAMES,
    ROTORPY_INNER_LOOPS,
    VEHICLE_ALIASES,
    VEHICLE_NAMES,
    ROTORPY_WIND_KINDS,
    latency_problem,
)

__all__ = [
    "STDOUT",
    "MAX_HORIZON",
    "MultiValueCommand",
    "MultiValueOption",
    "ProgressBar",
    "DEFAULT_KMAX",
    "configure_logging",
    "default_kmax",
    "default_progress",
    "one_line",
    "out_dir",
    "out_file",
    "out_option",
    "MEASUREMENT_KEYS",
    "check_measurement_options",
    "check_rotorpy_options",
    "measurement_options",
    "measurement_settings",
    "controllers_option",
    "estimator_options",
    "horizon_option",
    "json_option",
    "kmax_option",
    "plant_option",
    "progress_option",
    "rotorpy_options",
    "vehicle_option",
    "rotorpy_settings",
    "timestamped",
]

#: The ``--json`` value that means standard output.
STDOUT = "-"
#: Largest horizon N any command accepts: the engine's range (``Ocp.horizon``, ``OcpDescription.N``).
MAX_HORIZON = HORIZON_RANGE[1]

# A token that looks like a negative number is a value, not an option
# ("--x0 -0.5 0 1"; "--N -5" must reach the range check and be reported).
_NEGATIVE_NUMBER = re.compile(r"^-(\d|\.\d|inf|nan)", re.IGNORECASE)


def one_line(text: Any) -> str:
    """Collapse a (possibly multi-line) message to one line."""
    parts = [p.strip() for p in str(text).strip().splitlines() if p.strip()]
    return "; ".join(parts) if parts else "error"


# ------------------------------------------------------------------ multi-value options
class MultiValueOption(click.Option):
    """An option taking one or more values after a single flag (``--N 5 10 15``).

    Click has no ``nargs=-1`` for options. :class:`MultiValueCommand`
    rewrites ``--N 5 10 15`` into ``--N 5 --N 10 --N 15`` before parsing, and
    this option is ``multiple=True``, so the values arrive as a tuple and
    each goes through the option's type (range and choice checks included).
    """

    def __init__(self, *args: Any, **kwargs: Any) -> None:
        kwargs["multiple"] = True
        super().__init__(*args, **kwargs)


def _expand_multi_values(args: Sequence[str], flags: Iterable[str]) -> list[str]:
    """``[--N, 5, 10]`` -> ``[--N, 5, --N, 10]`` for the flags of multi-value options.

    Values are taken up to the next token that starts with ``-`` (unless it
    looks like a negative number) or ``--``; ``--N=5`` is left alone.
    """
    flags = set(flags)
    out: list[str] = []
    i = 0
    while i < len(args):
        token = args[i]
        if token == "--":
            out.extend(args[i:])
            break
        i += 1
        if token not in flags:
            out.append(token)
            continue
        values = []
        while i < len(args) and (not args[i].startswith("-") or _NEGATIVE_NUMBER.match(args[i])):
            values.append(args[i])
            i += 1
        if not values:
            out.append(token)  # click reports the missing value, naming the option
        for value in values:
            out += [token, value]
    return out


def _repeated_option(params: Sequence[click.Parameter], args: Sequence[str]) -> tuple[str, str] | None:
    """The first single-value option given twice in ``args``, as (first spelling, second spelling)."""
    single: dict[str, click.Option] = {}
    takes_value: set[str] = set()
    for p in params:
        if not isinstance(p, click.Option):
            continue
        for opt in (*p.opts, *p.secondary_opts):
            if not p.multiple and not p.count:
                single[opt] = p
            if not p.is_flag and not p.count:
                takes_value.add(opt)
    seen: dict[str, str] = {}
    i = 0
    while i < len(args):
        token = args[i]
        i += 1
        if token == "--":
            break
        flag = token.split("=", 1)[0] if token.startswith("--") else token
        if flag in takes_value and "=" not in token:
            i += 1  # skip the value (it may look like an option)
        p = single.get(flag)
        if p is None:
            continue
        if p.name in seen:
            return seen[p.name], flag
        seen[p.name] = flag
    return None


class MultiValueCommand(click.Command):
    """A command whose :class:`MultiValueOption` s take several values after one flag.

    It also rejects a single-value option given more than once.
    """

    def parse_args(self, ctx: click.Context, args: list[str]) -> list[str]:
        flags = [opt for p in self.params if isinstance(p, MultiValueOption) for opt in p.opts]
        args = _expand_multi_values(args, flags)
        repeated = _repeated_option(self.params, args)
        if repeated is not None and not ctx.resilient_parsing and "--help" not in args and "-h" not in args:
            first, second = repeated
            same = "" if first == second else f" (as {first} and {second})"
            raise click.UsageError(f"option {first} given more than once{same}; give it once", ctx=ctx)
        return super().parse_args(ctx, args)


# ----------------------------------------------------------------------------- logging
class _StderrHandler(logging.Handler):
    """Writes records to the *current* ``sys.stderr`` (which test runners swap)."""

    def emit(self, record: logging.LogRecord) -> None:
        try:
            click.echo(self.format(record), err=True)
        except Exception:  # noqa: BLE001 - logging must never raise
            self.handleError(record)


def configure_logging(ctx: click.Context, level: int) -> None:
    """Show the ``quadmpc`` logger on stderr for the duration of the command."""
    logger = logging.getLogger("quadmpc")
    previous = logger.level
    handler = _StderrHandler()
    handler.setFormatter(logging.Formatter("%(message)s"))
    logger.addHandler(handler)
    logger.setLevel(level)

    def restore() -> None:
        logger.removeHandler(handler)
        logger.setLevel(previous)

    ctx.call_on_close(restore)


# ---------------------------------------------------------------------------- progress
def default_progress(value: bool | None) -> bool:
    """``--progress/--no-progress`` if given, else whether stderr is a terminal."""
    if value is not None:
        return value
    try:
        return sys.stderr.isatty()
    except (AttributeError, ValueError):
        return False


class ProgressBar:
    """A tqdm bar on stderr driven by ``progress(k, K)`` calls.

    A call with ``k == 1`` starts a new run, so one instance serves a
    sequence of runs (bench, compare). ``callback`` is None when disabled,
    which lets the simulator skip the call altogether.
    """

    def __init__(self, enabled: bool, unit: str = "upd") -> None:
        self.enabled = enabled
        self.description = ""
        self.unit = unit
        self._bar: Any = None

    @property
    def callback(self) -> Any:
        return self if self.enabled else None

    def __call__(self, k: int, total: int) -> None:
        if self._bar is None or k == 1 or self._bar.total != total:
            self.close()
            from tqdm import tqdm

            self._bar = tqdm(total=total, desc=self.description, unit=self.unit, file=sys.stderr,
                             leave=False, dynamic_ncols=True, mininterval=0.2)
        self._bar.update(k - self._bar.n)

    def close(self) -> None:
        if self._bar is not None:
            self._bar.close()
            self._bar = None


# ------------------------------------------------------------------------ output paths
def timestamped(prefix: str) -> Path:
    """``results/<prefix>-YYYYmmdd-HHMMSS`` that does not exist yet."""
    stamp = datetime.datetime.now().strftime("%Y%m%d-%H%M%S")
    base = Path("results") / f"{prefix}-{stamp}"
    path, k = base, 2
    while path.exists():
        path = base.with_name(f"{base.name}-{k}")
        k += 1
    return path


def out_dir(value: str | None, prefix: str, option: str = "--out") -> Path:
    """The output folder of ``option`` (default a new ``results/<prefix>-<stamp>``), checked writable.

    Raises
    ------
    click.BadParameter
        Naming the option, in one line, before any work.
    """
    from quadmpc.engine.io import OutputPathError, check_output_dir

    if value == STDOUT:
        raise click.BadParameter(f"'{STDOUT}' (standard output) is not a folder; for a folder named '{STDOUT}' "
                                 f"give ./{STDOUT}", param_hint=f"'{option}'")
    # The value as typed, not Path(value): Path("") is ".", the current folder.
    path = value if value is not None else timestamped(prefix)
    try:
        return check_output_dir(path)
    except OutputPathError as exc:
        raise click.BadParameter(str(exc), param_hint=f"'{option}'") from None


def out_file(value: str | None, option: str, *, stdout_ok: bool = False) -> Path | str | None:
    """The output file of ``option`` checked writable; ``-`` (:data:`STDOUT`) kept when ``stdout_ok``.

    Raises
    ------
    click.BadParameter
        Naming the option, in one line, before any work.
    """
    from quadmpc.engine.io import OutputPathError, check_output_file

    if value is None:
        return None
    if value == STDOUT and stdout_ok:
        return STDOUT
    if value == STDOUT:
        raise click.BadParameter(f"'{STDOUT}' (standard output) is not accepted here; for a file named '{STDOUT}' "
                                 f"give ./{STDOUT}", param_hint=f"'{option}'")
    try:
        return check_output_file(value)
    except OutputPathError as exc:
        raise click.BadParameter(str(exc), param_hint=f"'{option}'") from None


# ------------------------------------------------------------------ rotorpy plant options
#: Options of the sweep that it sets itself per run (the gust seed is the run's seed).
ROTORPY_PER_RUN = ("rotorpy_seed",)


def vehicle_option(command: Any) -> Any:
    """Decorator adding ``--vehicle NAME|FILE`` (old spelling ``--rotorpy-vehicle``), checked before any work."""
    return click.option(
        "--vehicle", "--rotorpy-vehicle", "vehicle", type=str, default="paper", show_default=True,
        callback=_check_vehicle, metavar="NAME|FILE",
        help=f"The vehicle flown and modelled: {', '.join(VEHICLE_NAMES)} (the paper's 1.12 kg on rotorpy's "
             "hummingbird rotors; rotorpy's stock hummingbird and crazyflie) or a TOML vehicle file "
             "(docs/vehicle.md). Old names: paper-hummingbird, paper-hummingbird-noaero (rotorpy's "
             "aerodynamics off).")(command)


def rotorpy_options(command: Any = None, *, seed: bool = True) -> Any:
    """Decorator adding the plant's options (the vehicle; rotorpy's wind, gusts, seed, inner loop) to a command.

    The one definition of these options for track, bench, compare and sweep:
    ``@rotorpy_options``, or ``@rotorpy_options(seed=False)`` for a command
    that seeds the gust itself (sweep: each run from its own seed).
    """
    if command is None:
        return lambda cmd: rotorpy_options(cmd, seed=seed)
    opts = [
        ("rotorpy_wind", click.option(
            "--rotorpy-wind", type=click.Choice(ROTORPY_WIND_KINDS), default="none", show_default=True,
            help="Wind of --plant rotorpy: none, constant (--rotorpy-wind-mean) or rotorpy's Dryden "
                 "turbulence about that mean, calibrated to --rotorpy-gust-sigma (stationary from t = 0).")),
        ("rotorpy_wind_mean", click.option(
            "--rotorpy-wind-mean", cls=MultiValueOption, type=float, default=(2.0, 0.0, 0.0),
            show_default=True, metavar="X Y Z", help="Constant / mean wind of --plant rotorpy, m/s.")),
        ("rotorpy_gust_sigma", click.option(
            "--rotorpy-gust-sigma", cls=MultiValueOption, type=float, default=(1.0, 1.0, 0.5),
            show_default=True, metavar="X Y Z",
            help="Standard deviation of the Dryden gust per axis, m/s (--rotorpy-wind dryden).")),
        ("vehicle", vehicle_option),
        ("rotorpy_seed", click.option(
            "--rotorpy-seed", type=click.IntRange(min=0), default=0, show_default=True,
            help="Seed of the Dryden gust of --plant rotorpy.")),
        ("rotorpy_inner", click.option(
            "--rotorpy-inner", type=click.Choice(ROTORPY_INNER_LOOPS), default="rotorpy", show_default=True,
            help="Attitude loop of --plant rotorpy: rotorpy's cmd_ctatt controller, or quadmpc's inner "
                 "loop (attitude PID) whose thrust and torque go through rotorpy's mixer to its motor-speed "
                 "commands.")),
    ]
    for name, opt in reversed(opts):
        if seed or name not in ROTORPY_PER_RUN:
            command = opt(command)
    return command


def _check_vehicle(ctx: click.Context, param: click.Parameter, value: Any) -> Any:
    """--vehicle: a vehicle name, or a TOML vehicle file read and validated now (before any build or flight)."""
    if value is None or value in VEHICLE_NAMES + VEHICLE_ALIASES:
        return value
    from pathlib import Path

    if not (value.endswith(".toml") or Path(value).is_file()):
        raise click.BadParameter(f"must be one of {', '.join(VEHICLE_NAMES + VEHICLE_ALIASES)} or a TOML vehicle "
                                 f"file (*.toml), got {value!r}", ctx=ctx, param=param)
    from quadmpc.quadrotor.vehicle import load_vehicle

    try:
        load_vehicle(value)
    except ValueError as exc:
        raise click.BadParameter(str(exc).splitlines()[0], ctx=ctx, param=param) from None
    return value


def check_rotorpy_options(options: dict[str, Any]) -> None:
    """click.BadParameter for a rotorpy vector option without exactly 3 values (before any work)."""
    for name in ("rotorpy_wind_mean", "rotorpy_gust_sigma"):
        if name in options and len(options[name]) != 3:
            flag = "--" + name.replace("_", "-")
            raise click.BadParameter(f"expected 3 values (X Y Z), got {len(options[name])}", param_hint=f"'{flag}'")


def rotorpy_settings(options: dict[str, Any]) -> dict[str, Any]:
    """The plant options among the parsed ``options`` (``vehicle`` and every ``rotorpy_*`` key; lists as tuples).

    The keys are those of :data:`quadmpc.experiments.rotorpy_options.ROTORPY_DEFAULTS`, the
    ``rotorpy`` mapping of :class:`quadmpc.experiments.scenario.Scenario` (and of the bench and
    compare settings).
    """
    return {key: tuple(value) if isinstance(value, (list, tuple)) else value
            for key, value in options.items() if key.startswith("rotorpy_") or key == "vehicle"}


# ------------------------------------------------------------- the measurement's options
def measurement_options(command: Any = None, *, seed: bool = True) -> Any:
    """Decorator adding the sensor's options (track, compare, sweep): mocap noise, latency, its compensation.

    ``--mocap-noise SIGMA_P SIGMA_V``, ``--latency``, ``--compensate-latency``
    and (unless ``seed=False``: sweep seeds each run itself) ``--seed``; the
    model is :mod:`quadmpc.quadrotor.measurement`.
    """
    if command is None:
        return lambda cmd: measurement_options(cmd, seed=seed)
    opts = [
        click.option("--mocap-noise", cls=MultiValueOption, type=click.FloatRange(min=0, max=1), default=(0.0, 0.0),
                     show_default=True, metavar="SIGMA_P SIGMA_V",
                     help="Gaussian noise on what every controller measures: σ of each position axis (m) and of "
                          "each velocity axis (m/s); with noise the Kalman filter of --estimator/--preset takes "
                          "them as its measurement noise and hands the NMPC its estimate."),
        click.option("--latency", type=click.FloatRange(min=0, max=10), default=0.0, show_default=True,
                     metavar="SECONDS",
                     help="Delay of the measurement, s, shorter than the horizon N·δ (a whole number of update "
                          "periods is exact, otherwise interpolated)."),
        click.option("--compensate-latency", type=click.FloatRange(min=0, max=10), default=None, metavar="SECONDS",
                     help="Latency the controllers predict the measured state forward over with the forces "
                          "already sent, s (0: none) [default: --latency]."),
    ]
    if seed:
        opts.append(click.option("--seed", "measurement_seed", type=click.IntRange(min=0, max=2 ** 32 - 1),
                                 default=0, show_default=True, help="Seed of the measurement noise."))
    for opt in reversed(opts):
        command = opt(command)
    return command


def check_measurement_options(options: dict[str, Any], horizon: int, step: float, *,
                              from_file: Iterable[str] = (), config: Any = None) -> None:
    """click.BadParameter before any work: ``--mocap-noise`` without 2 values, a latency not in [0, N·δ).

    A value read from the configuration file ``config`` (its parameter in
    ``from_file``) is named as the file's key.
    """
    def hint(name: str) -> str:
        return f"'{name}' in config {config}" if name in set(from_file) else f"'--{name.replace('_', '-')}'"

    if len(options["mocap_noise"]) != 2:
        raise click.BadParameter(f"expected 2 values (SIGMA_P SIGMA_V), got {len(options['mocap_noise'])}",
                                 param_hint=hint("mocap_noise"))
    for name in ("latency", "compensate_latency"):
        value = options.get(name)
        problem = None if value is None else latency_problem(value, horizon, step)
        if problem is not None:
            raise click.BadParameter(problem, param_hint=hint(name))


#: The parameters :func:`measurement_options` adds (the fields of the scenario of the same names).
MEASUREMENT_KEYS: tuple[str, ...] = ("mocap_noise", "latency", "compensate_latency", "measurement_seed")


def measurement_settings(options: dict[str, Any]) -> dict[str, Any]:
    """The sensor's options among the parsed ``options``, as the keys of the scenario (lists as tuples)."""
    return {key: tuple(options[key]) if key == "mocap_noise" else options[key]
            for key in MEASUREMENT_KEYS if key in options}


# ---------------------------------------------------- update rate and estimator options
def preset_option(command: Any) -> Any:
    """Decorator adding ``--preset`` (track and sweep): a named configuration of :mod:`quadmpc.quadrotor.presets`."""
    return click.option(
        "--preset", type=click.Choice(PRESET_NAMES), default=None,
        help="A named configuration of the C/GMRES controllers (quadmpc.quadrotor.presets; offset-free: 100 Hz, RK4, "
             "first interval Δt, retuned Q, Kalman filter at 4 rad/s, the plant's linear drag in the model), "
             "built from the nominal plant; ipopt and smc fly at its rate. Not with --rate, --discretization, "
             "--first-interval, --estimator, --estimator-bandwidth, --offset-free.")(command)


def estimator_options(command: Any) -> Any:
    """Decorator adding the update-rate, prediction and offset-free estimator options (track and sweep).

    ``--rate``, ``--discretization``, ``--offset-free``, ``--estimator``,
    ``--estimator-bandwidth`` and ``--first-interval``, defined once; their
    ranges are checked by the settings (Scenario, TrackSettings, SweepSpec) before any work.
    """
    opts = [
        click.option("--rate", type=float, default=None,
                     help="Update rate in Hz, apart from δ (e.g. 100): at least 1/δ and dividing the 1 kHz inner "
                          "loop into whole steps [default: 1/δ]."),
        click.option("--discretization", type=click.Choice(DISCRETIZATIONS), default="euler", show_default=True,
                     help="Prediction model of the NMPC."),
        click.option("--offset-free/--no-offset-free", default=False, show_default=True,
                     help="Estimate a constant acceleration bias and predict with it (C/GMRES controllers; "
                          "removes the offset of a wrong mass or steady wind)."),
        click.option("--estimator/--no-estimator", default=False, show_default=True,
                     help="Offset-free prediction through a Kalman filter on [p, v, d] that knows the plant's "
                          "inner-loop lag, drag and thrust limit (C/GMRES controllers; not with --offset-free)."),
        click.option("--estimator-bandwidth", type=float, default=1.5, show_default=True,
                     help="Bandwidth of the disturbance estimate, rad/s, at most 0.2 x the update rate."),
        click.option("--first-interval", type=click.Choice(FIRST_INTERVALS), default="step", show_default=True,
                     help="First prediction interval: the shooting interval δ, or the update period 1/rate."),
    ]
    for opt in reversed(opts):
        command = opt(command)
    return command


# ------------------------------------------------------------ options of several commands
# One definition of each option that several commands declare; the help text
# that differs between commands is an argument.

def plant_option(default: str = "rigid", help: str = "Simulation plant.") -> Any:
    """``--plant`` (track, bench, compare, sweep)."""
    return click.option("--plant", type=click.Choice(PLANT_NAMES), default=default, show_default=True, help=help)


def horizon_option(help: str, *, multiple: bool = False, default: Any = 10) -> Any:
    """``--N``: one horizon (``horizon``: track, sweep) or several (``horizons``: bench), in [1, MAX_HORIZON]."""
    if multiple:
        return click.option("--N", "horizons", cls=MultiValueOption, type=click.IntRange(1, MAX_HORIZON),
                            default=default, show_default=True, metavar="N...", help=help)
    return click.option("--N", "horizon", type=click.IntRange(1, MAX_HORIZON), default=default, show_default=True,
                        help=help)


#: The GMRES iterations per update when ``--kmax`` is not given (the paper's d_max = 5); track and sweep
#: take at most 3N of them (:func:`default_kmax`), so that a small horizon just works.
DEFAULT_KMAX = 5


def default_kmax(horizon: int) -> int:
    """``--kmax`` when not given: ``min(5, 3N)`` (GMRES on 3N unknowns takes at most 3N iterations)."""
    return min(DEFAULT_KMAX, 3 * int(horizon))


def kmax_option(help: str, *, per_horizon: bool = False) -> Any:
    """``--kmax``: GMRES iterations per update (track, bench, sweep).

    With ``per_horizon`` (track, sweep: one N) the option's default is None,
    resolved to :func:`default_kmax` of the command's N; else (bench, several
    N) it is :data:`DEFAULT_KMAX`.
    """
    if per_horizon:
        return click.option("--kmax", type=click.IntRange(min=1), default=None,
                            help=f"{help.rstrip('.')} [default: min({DEFAULT_KMAX}, 3N), so that a small N "
                                 "just works].")
    return click.option("--kmax", type=click.IntRange(min=1), default=DEFAULT_KMAX, show_default=True, help=help)


def controllers_option(default: Sequence[str], help: str) -> Any:
    """``--controllers NAME...`` (bench, sweep): registry controllers.

    The choices are :data:`quadmpc.quadrotor.names.CONTROLLER_NAMES`.
    """
    return click.option("--controllers", cls=MultiValueOption, type=click.Choice(CONTROLLER_NAMES),
                        default=tuple(default), show_default=True, metavar="NAME...", help=help)


def out_option(help: str, name: str = "out") -> Any:
    """``--out``: an output folder (track, bench, compare, sweep), checked by :func:`out_dir`."""
    return click.option("--out", name, type=click.Path(file_okay=False), default=None, help=help)


def json_option(help: str) -> Any:
    """``--json``: a JSON output file or ``-`` for standard output (track, bench, compare, sweep)."""
    return click.option("--json", "json_path", type=click.Path(dir_okay=False, allow_dash=True), default=None,
                        help=help)


def progress_option(what: str) -> Any:
    """``--progress/--no-progress`` (default: whether stderr is a terminal, :func:`default_progress`)."""
    return click.option("--progress/--no-progress", default=None,
                        help=f"{what} [default: on when stderr is a terminal].")
