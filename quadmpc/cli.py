"""The ``quadmpc`` command line: ``track``, ``bench``, ``compare``, ``codegen``, ``sweep``.

The command line is thin: it parses and validates options, calls the library
(:mod:`quadmpc.config`, :mod:`quadmpc.compare`, :mod:`quadmpc.bench`), writes
the files and prints a short summary.

Conventions
-----------
* List options take several values after one flag: ``--N 5 10 15``,
  ``--controllers improved ipopt``, ``--compare mcgmres ipopt``
  (:class:`MultiValueOption`; repeating the flag works too).
* Bad input exits with status 2 and a one-line ``Error: ...`` naming the
  option (or the configuration key), before anything is written.
* Outputs are written into a hidden staging directory beside ``--out`` that
  replaces it only once complete; single files (``--json``, ``--markdown``)
  are written atomically after the run.
* Messages of the ``quadmpc`` logger (e.g. "building native kernel ...") are
  shown on stderr at INFO (``--verbose``: DEBUG, ``--quiet``: warnings only).
"""

from __future__ import annotations

import datetime
import json
import logging
import math
import re
import sys
import time
from pathlib import Path
from types import MappingProxyType
from typing import Any, Iterable, Mapping, Sequence

import click
from click.core import ParameterSource

from quadmpc.codegen import CompilerError
from quadmpc.compare import EXPERIMENT_KEYS
from quadmpc.config import PLANT_NAMES, SettingError, TrackSettings, load_config
from quadmpc.controllers import CONTROLLER_NAMES
from quadmpc.disturbances import DISTURBANCE_MODES, GUST_PRESET_NAMES
from quadmpc.faults import FAULT_NAMES
from quadmpc.references import REFERENCE_NAMES

__all__ = ["MultiValueCommand", "MultiValueOption", "cli", "main"]

# A token that looks like a negative number is a value, not an option
# ("--x0 -0.5 0 1"; "--N -5" must reach the range check and be reported).
_NEGATIVE_NUMBER = re.compile(r"^-(\d|\.\d|inf|nan)", re.IGNORECASE)

#: Figures written by ``track`` (paper figure numbers in the docs).
TRACK_FIGURES: tuple[str, ...] = (
    "trajectory_3d", "position_errors", "inputs", "velocities", "attitude", "update_times",
)  # fmt: skip


# ------------------------------------------------------------------ click plumbing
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


class MultiValueCommand(click.Command):
    """A command whose :class:`MultiValueOption` s take several values after one flag."""

    def parse_args(self, ctx: click.Context, args: list[str]) -> list[str]:
        flags = [opt for p in self.params if isinstance(p, MultiValueOption) for opt in p.opts]
        return super().parse_args(ctx, _expand_multi_values(args, flags))


def _one_line(text: str) -> str:
    """Collapse a (possibly multi-line) message to one line."""
    parts = [p.strip() for p in str(text).strip().splitlines() if p.strip()]
    return "; ".join(parts) if parts else "error"


class QuadmpcGroup(click.Group):
    """The command group; reports every usage error as a single line on stderr."""

    def main(self, args: Any = None, prog_name: str | None = None, complete_var: str | None = None,
             standalone_mode: bool = True, **extra: Any) -> Any:
        if not standalone_mode:
            return super().main(args, prog_name, complete_var, standalone_mode=False, **extra)
        try:
            code = super().main(args, prog_name, complete_var, standalone_mode=False, **extra)
        except click.ClickException as exc:
            message = _one_line(exc.format_message())
            ctx = getattr(exc, "ctx", None)
            if isinstance(exc, click.UsageError) and ctx is not None:
                message += f" (see '{ctx.command_path} --help')"
            click.echo(f"Error: {message}", err=True)
            sys.exit(exc.exit_code)
        except click.Abort:
            click.echo("Aborted!", err=True)
            sys.exit(130)
        sys.exit(code if isinstance(code, int) else 0)


class _StderrHandler(logging.Handler):
    """Writes records to the *current* ``sys.stderr`` (which test runners swap)."""

    def emit(self, record: logging.LogRecord) -> None:
        try:
            click.echo(self.format(record), err=True)
        except Exception:  # noqa: BLE001 - logging must never raise
            self.handleError(record)


def _configure_logging(ctx: click.Context, level: int) -> None:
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


def _default_progress(value: bool | None) -> bool:
    if value is not None:
        return value
    try:
        return sys.stderr.isatty()
    except (AttributeError, ValueError):
        return False


class _ProgressBar:
    """A tqdm bar on stderr driven by ``simulate``'s ``progress(k, K)`` calls.

    A call with ``k == 1`` starts a new run, so one instance serves a
    sequence of runs (bench, compare). ``callback`` is None when disabled,
    which lets the simulator skip the call altogether.
    """

    def __init__(self, enabled: bool) -> None:
        self.enabled = enabled
        self.description = ""
        self._bar: Any = None

    @property
    def callback(self) -> Any:
        return self if self.enabled else None

    def __call__(self, k: int, total: int) -> None:
        if self._bar is None or k == 1 or self._bar.total != total:
            self.close()
            from tqdm import tqdm

            self._bar = tqdm(total=total, desc=self.description, unit="upd", file=sys.stderr,
                             leave=False, dynamic_ncols=True, mininterval=0.2)
        self._bar.update(k - self._bar.n)

    def close(self) -> None:
        if self._bar is not None:
            self._bar.close()
            self._bar = None


def _timestamped(prefix: str) -> Path:
    """``results/<prefix>-YYYYmmdd-HHMMSS`` that does not exist yet."""
    stamp = datetime.datetime.now().strftime("%Y%m%d-%H%M%S")
    base = Path("results") / f"{prefix}-{stamp}"
    path, k = base, 2
    while path.exists():
        path = base.with_name(f"{base.name}-{k}")
        k += 1
    return path


def _check_out_dir(path: Path, option: str = "--out") -> None:
    if path.exists() and not path.is_dir():
        raise click.BadParameter(f"{path} exists and is not a directory", param_hint=f"'{option}'")


def _check_out_file(path: Path | None, option: str) -> None:
    if path is None:
        return
    if path.is_dir():
        raise click.BadParameter(f"{path} is a directory", param_hint=f"'{option}'")
    parent = next((p for p in path.parents if p.exists()), None)
    if parent is not None and not parent.is_dir():
        raise click.BadParameter(f"{parent} is not a directory", param_hint=f"'{option}'")


def _fmt(value: Any, scale: float = 1.0, digits: int = 2) -> str:
    if value is None or (isinstance(value, float) and not math.isfinite(value)):
        return "-"
    return f"{value * scale:.{digits}f}"


def _table(rows: Sequence[Sequence[str]], header: Sequence[str]) -> str:
    """A plain aligned text table."""
    widths = [max(len(str(c)) for c in col) for col in zip(header, *rows)]
    lines = ["  ".join(str(c).ljust(w) for c, w in zip(header, widths)).rstrip()]
    lines.append("  ".join("-" * w for w in widths))
    lines += ["  ".join(str(c).ljust(w) for c, w in zip(r, widths)).rstrip() for r in rows]
    return "\n".join(lines)


def _write_json(path: Path, data: Any) -> None:
    from quadmpc.io import atomic_write_text, strict_json

    atomic_write_text(path, json.dumps(strict_json(data), indent=2, allow_nan=False) + "\n")


# ----------------------------------------------------------------------- the group
@click.group(cls=QuadmpcGroup, context_settings={"help_option_names": ["-h", "--help"]})
@click.option("-v", "--verbose", is_flag=True, help="Show debug messages of the quadmpc logger.")
@click.option("-q", "--quiet", is_flag=True, help="Show only warnings and errors of the quadmpc logger.")
@click.version_option(package_name="quadmpc")
@click.pass_context
def cli(ctx: click.Context, verbose: bool, quiet: bool) -> None:
    """Fast nonlinear MPC (improved C/GMRES, Ma et al., Drones 2024) for quadrotor tracking.

    \b
    quadmpc track     fly one closed-loop scenario, write results and the paper's figures
    quadmpc bench     time per control update for several N (the paper's Table 1)
    quadmpc compare   every experiment of the paper, with a Markdown report
    quadmpc codegen   build every native kernel of the default commands ahead of time
    """
    level = logging.DEBUG if verbose else logging.WARNING if quiet else logging.INFO
    _configure_logging(ctx, level)


# ---------------------------------------------------------------------------- track
# Configuration key -> click parameter name (the option of the same meaning).
_TRACK_PARAMS: Mapping[str, str] = MappingProxyType({
    "trajectory": "trajectory", "reference_csv": "reference_csv", "controller": "controller",
    "plant": "plant", "N": "horizon", "kmax": "kmax", "duration": "duration", "dt": "dt",
    "rate": "rate", "discretization": "discretization", "jvp": "jvp", "lyapunov": "lyapunov", "adaptive": "adaptive",
    "offset_free": "offset_free",
    "wind": "wind", "wind_model": "wind_model", "mass_scale": "mass_scale",
    "inertia_scale": "inertia_scale", "x0": "x0", "compare": "compare", "out": "out",
    "json": "json_path", "animate": "animate", "progress": "progress",
})  # fmt: skip
# Setting (TrackSettings field) -> the option named in error messages.
_SETTING_OPTIONS: Mapping[str, str] = MappingProxyType({
    "horizon": "--N", "trajectory_params": "trajectory_params (config)", "controller": "--controller",
    "config": "--config",
})


def _option_of(key: str) -> str:
    return _SETTING_OPTIONS.get(key, "--" + key.replace("_", "-"))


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


def _merge_config(ctx: click.Context, options: dict[str, Any], config_path: str | None) -> dict[str, Any]:
    """Options given on the command line win over the file, which wins over defaults."""
    extras: dict[str, Any] = {}
    if config_path is None:
        return extras
    try:
        data = load_config(config_path)
    except SettingError as exc:
        raise click.BadParameter(str(exc), param_hint="'--config'") from None
    params = {p.name: p for p in ctx.command.params}
    for key, value in data.items():
        if key == "trajectory_params":
            if not isinstance(value, dict):
                raise click.BadParameter("expected a table of keyword arguments",
                                         param_hint=f"'trajectory_params' in config {config_path}")
            extras["trajectory_params"] = value
            continue
        name = _TRACK_PARAMS[key]
        source = ctx.get_parameter_source(name)
        if source in (ParameterSource.COMMANDLINE, ParameterSource.ENVIRONMENT, ParameterSource.PROMPT):
            continue
        options[name] = _from_config(ctx, params[name], key, value, config_path)
        # Remember that this value is explicit (for the --trajectory/--reference-csv conflict).
        extras.setdefault("_explicit", set()).add(name)
    return extras


@cli.command(cls=MultiValueCommand)
@click.option("--trajectory", type=click.Choice(REFERENCE_NAMES), default="lissajous", show_default=True,
              help="Reference trajectory (lissajous is the paper's).")
@click.option("--reference-csv", type=click.Path(exists=True, dir_okay=False, readable=True), default=None,
              help="Track a CSV of timed waypoints instead (columns t, x, y, z[, yaw]).")
@click.option("--controller", type=click.Choice(CONTROLLER_NAMES), default="improved", show_default=True,
              help="Controller to fly.")
@click.option("--plant", type=click.Choice(PLANT_NAMES), default="rigid", show_default=True,
              help="Rigid body under the attitude PID, or the point mass.")
@click.option("--N", "horizon", type=click.IntRange(1, 100), default=10, show_default=True,
              help="Prediction horizon N (shooting intervals).")
@click.option("--kmax", type=click.IntRange(min=1), default=5, show_default=True,
              help="GMRES iterations per update (the paper's d_max), at most 3N.")
@click.option("--duration", type=click.FloatRange(min=0, max=1e6, min_open=True), default=30.0,
              show_default=True, help="Flight time, s.")
@click.option("--dt", type=click.FloatRange(min=0, max=10, min_open=True), default=0.1, show_default=True,
              help="Shooting interval δ of the prediction (and the update period without --rate), s.")
@click.option("--rate", type=float, default=None,
              help="Update rate in Hz, apart from δ (e.g. 100): at least 1/δ and dividing the 1 kHz inner "
                   "loop into whole steps [default: 1/δ].")
@click.option("--discretization", type=click.Choice(("euler", "rk4")), default="euler", show_default=True,
              help="Prediction model of the NMPC.")
@click.option("--jvp", type=click.Choice(("fd", "ad")), default=None,
              help="F_U·v products: forward difference or exact AD [default: the controller's own, fd].")
@click.option("--lyapunov", type=click.Choice(("strict", "ball", "off")), default=None,
              help="Lyapunov contraction check [default: the controller's own].")
@click.option("--adaptive/--no-adaptive", default=False, show_default=True,
              help="Adaptive horizon N in {5, 10, 15} (improved, improved-python, cgmres).")
@click.option("--offset-free/--no-offset-free", default=False, show_default=True,
              help="Estimate a constant acceleration bias and predict with it (C/GMRES controllers; "
                   "removes the offset of a wrong mass or steady wind).")
@click.option("--wind", type=click.Choice(GUST_PRESET_NAMES), default="none", show_default=True,
              help="Gusts at 10, 15 and 20 s for 0.2 s (paper §4.4).")
@click.option("--wind-model", type=click.Choice(DISTURBANCE_MODES), default="acceleration", show_default=True,
              help="Gust as an acceleration m·d, or as a wind velocity through linear drag.")
@click.option("--mass-scale", type=click.FloatRange(min=0, max=100, min_open=True), default=1.0,
              show_default=True, help="Plant mass / model mass (parameter mismatch).")
@click.option("--inertia-scale", type=click.FloatRange(min=0, max=100, min_open=True), default=1.0,
              show_default=True, help="Plant inertia / model inertia (parameter mismatch).")
@click.option("--x0", cls=MultiValueOption, type=float, default=(0.1, 0.01, 0.01), show_default=True,
              metavar="X Y Z", help="Initial position, m (at rest, level).")
@click.option("--compare", cls=MultiValueOption, type=click.Choice(CONTROLLER_NAMES), default=(),
              metavar="NAME...", help="Further controllers flown on the same scenario, drawn in the same figures.")
@click.option("--config", "config_path", type=click.Path(exists=True, dir_okay=False, readable=True),
              default=None, help="TOML file with any of these settings; command-line options override it.")
@click.option("--out", type=click.Path(file_okay=False), default=None,
              help="Output folder [default: a new results/track-YYYYmmdd-HHMMSS].")
@click.option("--json", "json_path", type=click.Path(dir_okay=False), default=None,
              help="Also write the summary (SPEC §9 metrics) to this JSON file.")
@click.option("--animate/--no-animate", default=False, show_default=True,
              help="Write trajectory.gif, an animation of the 3-D flight.")
@click.option("--progress/--no-progress", default=None,
              help="Progress bar while flying [default: on when stderr is a terminal].")
@click.pass_context
def track(ctx: click.Context, **options: Any) -> None:
    """Fly one closed-loop scenario and write its results and figures.

    \b
    Files in --out: <controller>.npz, <controller>.csv, <controller>.summary.json
    per controller; summary.json; trajectory_3d.png (paper Fig. 3),
    position_errors.png (Figs. 5, 8), inputs.png (Figs. 4, 7), velocities.png
    (Fig. 9), attitude.png (Figs. 10-12), update_times.png; trajectory.gif
    with --animate. The exit status is 1 if a run did not reach its end.
    """
    extras = _merge_config(ctx, options, options.pop("config_path"))
    explicit = extras.pop("_explicit", set()) | {
        name for name in ("trajectory", "reference_csv")
        if ctx.get_parameter_source(name) == ParameterSource.COMMANDLINE
    }
    if options["reference_csv"] is not None and "trajectory" in explicit:
        raise click.UsageError("--trajectory and --reference-csv are mutually exclusive")
    if len(options["x0"]) != 3:
        raise click.BadParameter(f"expected 3 values (X Y Z), got {len(options['x0'])}", param_hint="'--x0'")
    out = Path(options["out"]) if options["out"] is not None else _timestamped("track")
    json_path = Path(options["json_path"]) if options["json_path"] is not None else None
    _check_out_dir(out)
    _check_out_file(json_path, "--json")
    try:
        settings = TrackSettings(
            trajectory=options["trajectory"], trajectory_params=extras.get("trajectory_params", {}),
            reference_csv=options["reference_csv"], controller=options["controller"],
            compare=tuple(options["compare"]), plant=options["plant"], horizon=options["horizon"],
            kmax=options["kmax"], duration=options["duration"], dt=options["dt"], rate=options["rate"],
            discretization=options["discretization"], jvp=options["jvp"], lyapunov=options["lyapunov"],
            adaptive=options["adaptive"], offset_free=options["offset_free"], wind=options["wind"],
            wind_model=options["wind_model"],
            mass_scale=options["mass_scale"], inertia_scale=options["inertia_scale"], x0=tuple(options["x0"]),
        )
        reference = settings.validate()
    except SettingError as exc:
        raise click.BadParameter(str(exc), param_hint=f"'{_option_of(exc.key)}'") from None
    from quadmpc.compare import fly, staged_directory, write_figures

    bar = _ProgressBar(_default_progress(options["progress"]))
    ctx.call_on_close(bar.close)
    # Fly everything first: nothing is written unless every run could be flown.
    results = {}
    for name in settings.controllers:
        click.echo(f"flying {_run_label(settings, name)} on the {settings.plant} plant, "
                   f"{settings.duration:g} s ...", err=True)
        bar.description = name
        try:
            results[name] = fly(settings, name, reference=reference, progress=bar.callback)
        except CompilerError as exc:
            raise click.ClickException(_one_line(str(exc))) from None
        except SettingError as exc:
            raise click.BadParameter(str(exc), param_hint=f"'{_option_of(exc.key)}'") from None
        bar.close()

    interrupted = [name for name, r in results.items() if r.status.value == "interrupted"]
    if interrupted:
        # Ctrl-C during a flight: the run is partial, so nothing is written.
        click.echo(f"{interrupted[0]}: interrupted; nothing written", err=True)
        ctx.exit(130)

    summary = _track_summary(settings, results, out)
    _write_track(out, results, summary, animate=options["animate"], main=settings.controller,
                 staged_directory=staged_directory, write_figures=write_figures)
    if json_path is not None:
        _write_json(json_path, summary)

    click.echo(_track_table(summary))
    click.echo(f"wrote {out}" + (f" and {json_path}" if json_path is not None else ""))
    bad = [(name, r) for name, r in results.items() if r.status.value != "ok"]
    click.echo(f"status: {summary['status']}")
    for name, r in bad:
        click.echo(f"{name}: {r.status.value}: {r.message}", err=True)
    if bad:
        ctx.exit(1)


def _run_label(settings: TrackSettings, name: str) -> str:
    """``improved (N=10, kmax=5)``: only the settings that apply to the controller."""
    from quadmpc.config import CGMRES_CONTROLLERS

    if name in CGMRES_CONTROLLERS:
        horizon = "adaptive N from " if settings.adaptive and name != "mcgmres" else "N="
        return f"{name} ({horizon}{settings.horizon}, kmax={settings.kmax})"
    return name if name == "smc" else f"{name} (N={settings.horizon})"


def _track_summary(settings: TrackSettings, results: Mapping[str, Any], out: Path) -> dict[str, Any]:
    """The ``--json`` document: the main controller's metrics at the top level, every run below."""
    from quadmpc.results import compute_metrics

    runs = {}
    for name, r in results.items():
        runs[name] = {"controller": name, "status": r.status.value, "message": r.message, **{
            k: v for k, v in compute_metrics(r).items() if k != "status"}}
    main = runs[settings.controller]
    bad = [r for r in runs.values() if r["status"] != "ok"]
    return {
        **main,
        "status": bad[0]["status"] if bad else "ok",
        "main_status": main["status"],
        "settings": settings.to_dict(),
        "out": str(out),
        "runs": runs,
    }


def _track_table(summary: Mapping[str, Any]) -> str:
    rows = []
    for name, m in summary["runs"].items():
        rows.append([
            name, m["status"], _fmt(m["rmse_m"], 1e3), _fmt(m["rmse_after_5s_m"], 1e3),
            _fmt(m["closed_loop_cost"], 1.0, 3), _fmt(m["fallback_rate"], 100.0, 1),
            _fmt(m["median_update_us"], 1.0, 1), _fmt(m["p99_update_us"], 1.0, 1),
            _fmt(m["max_update_us"], 1.0, 1), str(m["bound_violations"]),
        ])
    header = ["controller", "status", "RMSE[mm]", "RMSE>5s[mm]", "cost", "fallback[%]",
              "median[us]", "p99[us]", "max[us]", "violations"]
    return _table(rows, header)


def _write_track(out: Path, results: Mapping[str, Any], summary: Mapping[str, Any], *, animate: bool, main: str,
                 staged_directory: Any, write_figures: Any) -> None:
    from quadmpc.plotting import animate_trajectory
    from quadmpc.results import save_csv, save_npz, save_summary_json

    with staged_directory(out) as stage:
        for name, result in results.items():
            save_npz(result, stage / f"{name}.npz")
            save_csv(result, stage / f"{name}.csv")
            save_summary_json(result, stage / f"{name}.summary.json")
        write_figures(results, stage, TRACK_FIGURES)
        if animate:
            animate_trajectory(results[main], stage / "trajectory.gif", title=main)
        _write_json(stage / "summary.json", summary)


# ---------------------------------------------------------------------------- bench
# BenchSettings field -> option.
_BENCH_OPTIONS: Mapping[str, str] = MappingProxyType({"horizons": "--N", "N": "--N"})

@cli.command(cls=MultiValueCommand)
@click.option("--N", "horizons", cls=MultiValueOption, type=click.IntRange(1, 100),
              default=(5, 10, 15), show_default=True, metavar="N...", help="Horizons to time.")
@click.option("--kmax", type=click.IntRange(min=1), default=5, show_default=True,
              help="GMRES iterations per update of the C/GMRES controllers, at most 3N.")
@click.option("--controllers", cls=MultiValueOption, type=click.Choice(CONTROLLER_NAMES),
              default=("improved", "improved-python", "mcgmres", "ipopt"), show_default=True,
              metavar="NAME...", help="Controllers to time (ratios need ipopt).")
@click.option("--duration", type=click.FloatRange(min=0, max=1e7, min_open=True), default=30.0, show_default=True,
              help="Flight time of one run, s.")
@click.option("--repeat", type=click.IntRange(1, 1000), default=3, show_default=True,
              help="Runs per controller and N; their update times are pooled.")
@click.option("--plant", type=click.Choice(PLANT_NAMES), default="pointmass", show_default=True,
              help="Simulation plant.")
@click.option("--dt", type=click.FloatRange(min=0, max=10, min_open=True), default=0.1, show_default=True,
              help="Control period = shooting interval, s.")
@click.option("--updates", type=click.IntRange(1, 10**8), default=None,
              help="Updates per run (long deadline statistics) [default: from --duration].")
@click.option("--deadline-us", type=click.FloatRange(min=0, min_open=True), default=None,
              help="Deadline per update, µs: report the share of updates over it.")
@click.option("--json", "json_path", type=click.Path(dir_okay=False), default=None,
              help="Write machine info and rows as JSON.")
@click.option("--markdown", "markdown_path", type=click.Path(dir_okay=False), default=None,
              help="Write the table as Markdown.")
@click.option("--progress/--no-progress", default=None,
              help="Progress bar per run [default: on when stderr is a terminal].")
@click.pass_context
def bench(ctx: click.Context, horizons: tuple, kmax: int, controllers: tuple, duration: float, repeat: int,
          plant: str, dt: float, updates: int | None, deadline_us: float | None, json_path: str | None,
          markdown_path: str | None, progress: bool | None) -> None:
    """Time per control update for each controller and N (the paper's Table 1).

    Flies the paper's lissajous in closed loop --repeat times per controller
    and N, and reports median/p95/p99/p99.9/max µs per update, the native
    kernel's median, RMSE after 5 s and the ratio to ipopt's median at the
    same N, with the paper's Table 1 and the peers of SPEC §8 beside them.
    """
    from quadmpc.bench import BenchSettings, render_markdown, run_bench, write_json, write_markdown

    json_file = Path(json_path) if json_path else None
    md_file = Path(markdown_path) if markdown_path else None
    _check_out_file(json_file, "--json")
    _check_out_file(md_file, "--markdown")
    try:
        settings = BenchSettings(horizons=horizons, kmax=kmax, controllers=controllers, duration=duration,
                                 repeat=repeat, plant=plant, dt=dt, updates=updates, deadline_us=deadline_us)
    except ValueError as exc:
        # BenchSettings messages start with the field name.
        field = str(exc).split(" ", 1)[0]
        hint = _BENCH_OPTIONS.get(field, "--" + field.replace("_", "-"))
        raise click.BadParameter(_one_line(str(exc)), param_hint=f"'{hint}'") from None

    def on_row(row: dict) -> None:
        bar.close()
        click.echo(f"{row['controller']:>16} N={row['N']:<3} median {_fmt(row['median_us'], 1.0, 1)} µs, "
                   f"p99 {_fmt(row['p99_us'], 1.0, 1)} µs, {row['n_updates']} updates, {row['status']}", err=True)

    bar = _ProgressBar(_default_progress(progress))
    ctx.call_on_close(bar.close)
    try:
        report = run_bench(settings, on_row=on_row, progress=bar.callback)
    except CompilerError as exc:
        raise click.ClickException(_one_line(str(exc))) from None
    if json_file is not None:
        write_json(report, json_file)
    if md_file is not None:
        write_markdown(report, md_file)
    click.echo(render_markdown(report))
    bad = [r for r in report.rows if r["status"] != "ok"]
    for r in bad:
        click.echo(f"{r['controller']} N={r['N']}: {r['status']}: {r['message']}", err=True)
    if bad:
        ctx.exit(1)


# -------------------------------------------------------------------------- compare
@cli.command(cls=MultiValueCommand)
@click.option("--out", type=click.Path(file_okay=False), default=None,
              help="Output folder [default: a new results/compare-YYYYmmdd-HHMMSS].")
@click.option("--duration", type=click.FloatRange(min=1, max=1e5), default=30.0, show_default=True,
              help="Flight time of every run, s.")
@click.option("--plant", type=click.Choice(PLANT_NAMES), default="rigid", show_default=True,
              help="Simulation plant.")
@click.option("--wind-model", type=click.Choice(DISTURBANCE_MODES), default="acceleration", show_default=True,
              help="How the gusts act on the plant.")
@click.option("--quick", is_flag=True, help="Short flights (4 s, one gust) for CI and tests.")
@click.option("--only", cls=MultiValueOption, type=click.Choice(EXPERIMENT_KEYS), default=EXPERIMENT_KEYS,
              show_default=True, metavar="EXPERIMENT...", help="Fly only these experiments.")
@click.option("--json", "json_path", type=click.Path(dir_okay=False), default=None,
              help="Also write compare.json to this file.")
@click.option("--progress/--no-progress", default=None,
              help="Progress bar per run [default: on when stderr is a terminal].")
@click.pass_context
def compare(ctx: click.Context, out: str | None, duration: float, plant: str, wind_model: str, quick: bool,
            only: tuple, json_path: str | None, progress: bool | None) -> None:
    """Every experiment of the paper (SPEC §8), figures and a Markdown report.

    \b
    nominal      improved vs mcgmres vs ipopt on the lissajous (Fig. 3, 10-12)
    grid         improved N in {5,10} x kmax in {1,5,10}, mcgmres N=5 d_max 1, 10 (Figs. 4-5)
    gust_strong  improved vs mcgmres d_max 1 and 10 under strong gusts (Figs. 6-9)
    gust_small   the same under small gusts (Figs. 6-9)
    Writes <experiment>_<figure>.png, report.md and compare.json into --out.
    """
    from quadmpc.compare import CompareSettings, metrics_table, run_compare, write_compare

    out_dir = Path(out) if out is not None else _timestamped("compare")
    json_file = Path(json_path) if json_path else None
    _check_out_dir(out_dir)
    _check_out_file(json_file, "--json")
    try:
        settings = CompareSettings(duration=duration, plant=plant, quick=quick, wind_model=wind_model,
                                   experiments=only)
    except ValueError as exc:
        raise click.BadParameter(_one_line(str(exc)), param_hint="'--duration'") from None

    bar = _ProgressBar(_default_progress(progress))
    ctx.call_on_close(bar.close)

    def on_run(exp: Any, run: Any, result: Any) -> None:
        bar.close()
        click.echo(f"{exp.key:>12}: {run.label:<26} {result.status.value}", err=True)

    try:
        report = run_compare(settings, on_run=on_run, progress=bar.callback)
    except CompilerError as exc:
        raise click.ClickException(_one_line(str(exc))) from None
    write_compare(report, out_dir)
    if json_file is not None:
        import shutil

        from quadmpc.io import atomic_path

        with atomic_path(json_file) as tmp:
            shutil.copyfile(out_dir / "compare.json", tmp)
    for exp in report.experiments:
        click.echo(f"\n{exp.title} ({exp.paper})")
        click.echo(metrics_table(report.results[exp.key], gusts=exp.wind != "none"))
    click.echo(f"\nwrote {out_dir / 'report.md'}")
    if not report.ok:
        for exp in report.experiments:
            for label, r in report.results[exp.key].items():
                if r.status.value != "ok":
                    click.echo(f"{exp.key} {label}: {r.status.value}: {r.message}", err=True)
        ctx.exit(1)


# -------------------------------------------------------------------------- codegen
def _default_kernels(horizons: Sequence[int]) -> list[tuple[str, Any]]:
    """(label, build callable) of every kernel the default commands use."""
    from quadmpc import native
    from quadmpc.controllers import ControllerConfig
    from quadmpc.params import VehicleParams
    from quadmpc.plants import PointMassPlant, RigidBodyPlant
    from quadmpc.solvers.cgmres import build_kernels
    from quadmpc.solvers.smc import smc_kernel_spec

    def cgmres_family(name: str, n: int) -> Any:
        # The kernel does not depend on k_max (cgmres.c sizes its work for k_max = 3N);
        # only keep the default k_max = 5 valid for N < 2.
        return lambda: build_kernels(ControllerConfig(name=name, horizon=n, kmax=min(5, 3 * n)).settings())[n]

    jobs: list[tuple[str, Any]] = []
    for n in horizons:
        jobs.append((f"improved/cgmres N={n}", cgmres_family("improved", n)))
    for n in horizons:
        jobs.append((f"mcgmres N={n}", cgmres_family("mcgmres", n)))
    jobs.append(("smc", lambda: native.build(smc_kernel_spec(ControllerConfig(name="smc").settings()))))
    jobs.append(("plant rigid body", lambda: native.build(RigidBodyPlant(params=VehicleParams()).kernel_spec())))
    jobs.append(("plant point mass", lambda: native.build(PointMassPlant(params=VehicleParams()).kernel_spec())))
    return jobs


@cli.command(cls=MultiValueCommand)
@click.option("--N", "horizons", cls=MultiValueOption, type=click.IntRange(1, 100),
              default=(5, 10, 15), show_default=True, metavar="N...", help="Horizons of the C/GMRES kernels.")
@click.option("--json", "json_path", type=click.Path(dir_okay=False), default=None,
              help="Write one record per kernel (label, action, seconds, library) as JSON.")
def codegen(horizons: tuple, json_path: str | None) -> None:
    """Generate and compile every native kernel of the default commands ahead of time.

    Kernels are cached by content hash: an unchanged kernel is reused. One
    line per kernel: built or reused, and the seconds it took.
    """
    json_file = Path(json_path) if json_path else None
    _check_out_file(json_file, "--json")
    records = []
    t0 = time.perf_counter()
    for label, build in _default_kernels(tuple(dict.fromkeys(horizons))):
        try:
            lib = build()
        except CompilerError as exc:
            raise click.ClickException(f"{label}: {_one_line(str(exc))}") from None
        report = lib.report
        click.echo(f"{report.action:<7} {label:<22} {report.seconds:7.2f} s  {lib.path.name}")
        records.append({"kernel": label, "action": report.action, "seconds": report.seconds,
                        "library": str(lib.path)})
    click.echo(f"{len(records)} kernels ready in {time.perf_counter() - t0:.1f} s")
    if json_file is not None:
        _write_json(json_file, {"kernels": records})


# ---------------------------------------------------------------------------- sweep
@cli.command(cls=MultiValueCommand)
@click.option("--runs", type=click.IntRange(1, 10**6), default=10, show_default=True,
              help="Runs per controller.")
@click.option("--scenario", type=click.Choice(FAULT_NAMES), default="strong-gust", show_default=True,
              help="Fault scenario (nominal included); randomised ones draw from the seed.")
@click.option("--controllers", cls=MultiValueOption, type=click.Choice(CONTROLLER_NAMES),
              default=("improved", "mcgmres", "ipopt"), show_default=True, metavar="NAME...",
              help="Controllers to compare, each flown on the same seeded scenarios.")
@click.option("--duration", type=click.FloatRange(min=0, max=1e6, min_open=True), default=None,
              help="Simulated seconds per run [default: the scenario's own, 30 s].")
@click.option("--N", "horizon", type=click.IntRange(1, 100), default=10, show_default=True,
              help="Prediction horizon of the NMPC controllers.")
@click.option("--kmax", type=click.IntRange(min=1), default=5, show_default=True,
              help="GMRES iterations per update (d_max).")
@click.option("--plant", type=click.Choice(PLANT_NAMES), default="rigid", show_default=True,
              help="Simulation plant.")
@click.option("--offset-free/--no-offset-free", default=False, show_default=True,
              help="Offset-free prediction for the C/GMRES controllers (ipopt and smc fly without it).")
@click.option("--seed", type=click.IntRange(min=0), default=0, show_default=True,
              help="Master seed: run i gets a seed derived from it (reproducible).")
@click.option("--workers", type=click.IntRange(min=1), default=None,
              help="Local Dask worker processes [default: all cores].")
@click.option("--scheduler", default=None, metavar="tcp://HOST:PORT",
              help="Address of a running Dask scheduler instead of a local cluster.")
@click.option("--serial", is_flag=True, help="Run in this process without Dask.")
@click.option("--out", type=click.Path(file_okay=False), default=None,
              help="Output folder (per-run records, sweep.json, sweep.md, plot); an existing one "
                   "is resumed [default: a new results/sweep-YYYYmmdd-HHMMSS].")
@click.option("--json", "json_path", type=click.Path(dir_okay=False), default=None,
              help="Also write the aggregate (per controller: runs, success_rate, RMSE median and worst, "
                   "failures; wall_s) to this file.")
@click.option("--progress/--no-progress", default=None,
              help="Progress bar [default: on when stderr is a terminal].")
@click.pass_context
def sweep(ctx: click.Context, runs: int, scenario: str, controllers: tuple, duration: float | None, horizon: int,
          kmax: int, plant: str, offset_free: bool, seed: int, workers: int | None, scheduler: str | None, serial: bool,
          out: str | None, json_path: str | None, progress: bool | None) -> None:
    """Monte-Carlo campaign: many seeded closed-loop runs of a fault scenario, on Dask.

    Each finished run is written to OUT/runs/ at once, so an interrupted
    sweep keeps its results and a rerun with the same --out resumes it. A
    failed run is reported with its status, never dropped.
    """
    from quadmpc.sweep import SweepSpec, run_sweep

    out_dir = Path(out) if out is not None else _timestamped("sweep")
    json_file = Path(json_path) if json_path else None
    _check_out_file(json_file, "--json")
    if scheduler is not None and not re.match(r"^(tcp|tls|inproc|ws|wss)://", scheduler):
        raise click.BadParameter(f"{scheduler!r} is not a scheduler address like tcp://HOST:PORT",
                                 param_hint="'--scheduler'")
    try:
        spec = SweepSpec(controllers=controllers, scenario=scenario, runs=runs, seed=seed, duration=duration,
                         horizon=horizon, kmax=kmax, plant=plant, offset_free=offset_free)
    except ValueError as exc:
        field = str(exc).split(" ", 1)[0].removeprefix("SweepSpec.").rstrip(":")
        raise click.BadParameter(_one_line(str(exc)), param_hint=f"'--{field.replace('_', '-')}'") from None
    bar = _ProgressBar(_default_progress(progress))
    ctx.call_on_close(bar.close)
    total = runs * len(controllers)

    bar.description = "runs"

    def on_done(done: int, n: int, record: dict) -> None:
        if bar.enabled:
            bar(done, n)

    try:
        result = run_sweep(spec, out_dir, scheduler=scheduler, workers=workers, progress=on_done, serial=serial)
    except CompilerError as exc:
        raise click.ClickException(_one_line(str(exc))) from None
    except (OSError, ValueError, TimeoutError) as exc:
        raise click.ClickException(_one_line(str(exc))) from None
    bar.close()
    if json_file is not None:
        _write_json(json_file, {"spec": spec.to_dict(), "wall_s": result.wall_s,
                                "controllers": result.aggregate["controllers"]})
    click.echo(result.markdown())
    click.echo(f"{total} runs ({result.resumed} resumed) in {result.wall_s:.1f} s; wrote {out_dir / 'sweep.json'}")


def main(argv: Sequence[str] | None = None) -> Any:
    """Console entry point ``quadmpc``."""
    return cli.main(args=argv, prog_name="quadmpc")


if __name__ == "__main__":  # pragma: no cover
    main()
