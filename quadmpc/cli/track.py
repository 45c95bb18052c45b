"""``quadmpc track``: fly one closed-loop scenario and write its results and figures.

The work is done by :mod:`quadmpc.experiments.track`; this module parses the options,
merges a ``--config`` file (:mod:`quadmpc.cli.configfile`), checks the output
paths and every setting before anything is built, and prints the table.
"""

from __future__ import annotations

from typing import Any

import click
from click.core import ParameterSource

from quadmpc.cli import options as opts
from quadmpc.cli.configfile import TRACK_PARAMS, merge_config
from quadmpc.cli.messages import track_error
from quadmpc.experiments.names import TRACK_CONTROLLER_NAMES
from quadmpc.quadrotor.names import DISTURBANCE_MODES, GUST_PRESET_NAMES, REFERENCE_NAMES

__all__ = ["track"]


def _measurement_keys(options: dict[str, Any]) -> dict[str, Any]:
    """The sensor's options as the keys of a track configuration (``measurement_seed`` is ``seed`` there)."""
    keys = opts.measurement_settings(options)
    keys["seed"] = keys.pop("measurement_seed")
    return keys

@click.command(cls=opts.MultiValueCommand)
@click.option("--trajectory", type=click.Choice(REFERENCE_NAMES), default="lissajous", show_default=True,
              help="Reference trajectory (lissajous is the paper's).")
@click.option("--reference-csv", type=click.Path(exists=True, dir_okay=False, readable=True), default=None,
              help="Track a CSV of timed waypoints instead (columns t, x, y, z[, yaw]).")
@click.option("--controller", type=click.Choice(TRACK_CONTROLLER_NAMES), default="improved", show_default=True,
              help="Controller to fly (se3: rotorpy's SE3 geometric controller at 1 kHz, --plant rotorpy only).")
@opts.plant_option(help="Rigid body under the attitude PID, the point mass, or rotorpy's multirotor "
                        "(needs pip install 'quadmpc[rotorpy]').")
@opts.horizon_option("Prediction horizon N (shooting intervals).")
@opts.kmax_option("GMRES iterations per update (the paper's d_max), at most 3N.", per_horizon=True)
@click.option("--duration", type=click.FloatRange(min=0, max=1e6, min_open=True), default=30.0,
              show_default=True, help="Flight time, s.")
@click.option("--dt", type=click.FloatRange(min=0, max=10, min_open=True), default=0.1, show_default=True,
              help="Shooting interval δ of the prediction (and the update period without --rate), s.")
@opts.estimator_options
@opts.preset_option
@click.option("--jvp", type=click.Choice(("fd", "ad")), default=None,
              help="F_U·v products: forward difference or exact AD [default: the controller's own, fd].")
@click.option("--lyapunov", type=click.Choice(("strict", "ball", "off")), default=None,
              help="Lyapunov contraction check [default: the controller's own].")
@click.option("--adaptive/--no-adaptive", default=False, show_default=True,
              help="Adaptive horizon N in {5, 10, 15} (improved, improved-python, cgmres).")
@click.option("--wind", type=click.Choice(GUST_PRESET_NAMES), default="none", show_default=True,
              help="Gusts at 10, 15 and 20 s for 0.2 s (paper §4.4).")
@click.option("--wind-model", type=click.Choice(DISTURBANCE_MODES), default="acceleration", show_default=True,
              help="Gust as an acceleration m·d, or as a wind velocity through linear drag.")
@click.option("--mass-scale", type=click.FloatRange(min=0, max=100, min_open=True), default=1.0,
              show_default=True, help="Plant mass / model mass (parameter mismatch).")
@click.option("--inertia-scale", type=click.FloatRange(min=0, max=100, min_open=True), default=1.0,
              show_default=True, help="Plant inertia / model inertia (parameter mismatch).")
@click.option("--x0", cls=opts.MultiValueOption, type=float, default=(0.1, 0.01, 0.01), show_default=True,
              metavar="X Y Z", help="Initial position, m (at rest, level).")
@opts.rotorpy_options
@opts.measurement_options
@click.option("--compare", cls=opts.MultiValueOption, type=click.Choice(TRACK_CONTROLLER_NAMES), default=(),
              metavar="NAME...", help="Further controllers flown on the same scenario, drawn in the same figures.")
@click.option("--config", "config_path", type=click.Path(exists=True, dir_okay=False, readable=True),
              default=None, help="TOML file with any of these settings; command-line options override it.")
@opts.out_option("Output folder [default: a new results/track-YYYYmmdd-HHMMSS].")
@opts.json_option("Also write the summary (the run metrics) to this JSON file ('-': standard output, "
                  "the table then goes to stderr).")
@click.option("--animate/--no-animate", default=False, show_default=True,
              help="Write trajectory.gif, an animation of the 3-D flight.")
@opts.progress_option("Progress bar while flying")
@click.pass_context
def track(ctx: click.Context, **options: Any) -> None:
    """Fly one closed-loop scenario and write its results and figures.

    \b
    Files in --out: <controller>.npz, <controller>.csv, <controller>.summary.json
    per controller; summary.json; trajectory_3d.png (paper Fig. 3),
    position_errors.png (Figs. 5, 8), inputs.png (Figs. 4, 7), velocities.png
    (Fig. 9), attitude.png (Figs. 10-12), update_times.png; trajectory.gif
    with --animate. Files of an earlier track into the same --out that this
    run does not write (e.g. of a --compare controller) are removed; other
    files are kept. The exit status is 1 if a run did not reach its end,
    130 on Ctrl-C (nothing written).
    """
    config_path = options.pop("config_path")
    extras, from_file = merge_config(ctx, options, config_path)
    explicit = from_file | {name for name in ("trajectory", "reference_csv")
                            if ctx.get_parameter_source(name) == ParameterSource.COMMANDLINE}
    if options["reference_csv"] is not None and "trajectory" in explicit:
        raise click.UsageError("--trajectory and --reference-csv are mutually exclusive")
    if len(options["x0"]) != 3:
        raise click.BadParameter(f"expected 3 values (X Y Z), got {len(options['x0'])}", param_hint="'--x0'")
    opts.check_rotorpy_options(options)
    opts.check_measurement_options(options, options["horizon"], options["dt"], from_file=from_file, config=config_path)
    out = opts.out_dir(options["out"], "track")
    json_path = opts.out_file(options["json_path"], "--json", stdout_ok=True)
    if options["kmax"] is None:
        options["kmax"] = opts.default_kmax(options["horizon"])
    # The settings check light (numpy at most); the numerical library (CasADi, scipy) loads only after
    # them, where the reference and the controllers are built, so that --help and a refusal stay fast.
    from quadmpc.experiments.config import SettingError, TrackSettings

    settings = reference = start = None
    try:
        settings = TrackSettings.from_keys(
            trajectory=options["trajectory"], trajectory_params=extras.get("trajectory_params", {}),
            reference_csv=options["reference_csv"], controller=options["controller"],
            compare=tuple(options["compare"]), plant=options["plant"], N=options["horizon"],
            kmax=options["kmax"], duration=options["duration"], dt=options["dt"], rate=options["rate"],
            discretization=options["discretization"], jvp=options["jvp"], lyapunov=options["lyapunov"],
            adaptive=options["adaptive"], offset_free=options["offset_free"], wind=options["wind"],
            estimator=options["estimator"], estimator_bandwidth=options["estimator_bandwidth"],
            first_interval=options["first_interval"], preset=options["preset"],
            wind_model=options["wind_model"],
            mass_scale=options["mass_scale"], inertia_scale=options["inertia_scale"], x0=tuple(options["x0"]),
            **opts.rotorpy_settings(options), **_measurement_keys(options),
        )
        from quadmpc.engine.progress import during
        from quadmpc.experiments.track import check_start, check_track_memory, csv_start, preflight

        check_track_memory(settings)  # before the reference is built: a refused --duration loads no CasADi
        start = csv_start(settings)  # the CSV's rows and its start, before scipy builds the spline
        if start is not None:
            check_start(settings, start)
        with during("checking the scenario (reference, controllers, pre-flight)"):
            reference = settings.validate()
            preflight(settings, reference)
    except SettingError as exc:
        raise track_error(ctx, exc, TRACK_PARAMS, settings=settings, reference=reference, start=start,
                          config=config_path, from_file=frozenset(from_file)) from None
    from quadmpc.engine.codegen import CompilerError
    from quadmpc.experiments.track import run_label, run_track, track_summary, track_table, write_track

    to_stdout = json_path == opts.STDOUT
    bar = opts.ProgressBar(opts.default_progress(options["progress"]))
    ctx.call_on_close(bar.close)

    def on_start(name: str) -> None:
        bar.description = name
        click.echo(f"flying {run_label(settings, name)} on the {settings.flight.plant} plant, "
                   f"{settings.flight.duration:g} s ...", err=True)

    try:
        run = run_track(settings, reference=reference, on_start=on_start, on_done=lambda *_: bar.close(),
                        progress=bar.callback)
    except CompilerError as exc:
        raise click.ClickException(opts.one_line(exc)) from None
    except SettingError as exc:
        raise track_error(ctx, exc, TRACK_PARAMS, config=config_path, from_file=frozenset(from_file)) from None
    if run.interrupted is not None:
        # Ctrl-C during a flight: the run is partial, so nothing is written.
        click.echo(f"{run.interrupted}: interrupted; nothing written", err=True)
        ctx.exit(130)

    summary = track_summary(run, out)
    anim_bar = opts.ProgressBar(opts.default_progress(options["progress"]), unit="frame")
    anim_bar.description = "animation"
    ctx.call_on_close(anim_bar.close)
    try:
        write_track(run, out, summary, animate=options["animate"],
                    json_path=None if to_stdout else json_path, animate_progress=anim_bar.callback)
    except OSError as exc:
        # Nothing of the run was written: the staged folder is discarded.
        raise click.ClickException(f"cannot write the results: {opts.one_line(exc)}; nothing written") from None
    anim_bar.close()
    if to_stdout:
        from quadmpc.experiments.track import summary_json

        click.echo(summary_json(summary), nl=False)
    click.echo(track_table(summary), err=to_stdout)
    wrote = f"wrote {out}" + (f" and {json_path}" if json_path is not None and not to_stdout else "")
    click.echo(wrote, err=to_stdout)
    click.echo(f"status: {summary['status']}", err=to_stdout)
    for name, r in run.failed.items():
        click.echo(f"{name}: {r.status.value}: {r.message}", err=True)
    if run.failed:
        ctx.exit(1)
