"""``quadmpc sweep``: a Monte-Carlo campaign of seeded closed-loop runs of a fault scenario, on Dask."""

from __future__ import annotations

import re
from typing import Any

import click

from quadmpc.cli.options import (
    MAX_HORIZON,
    STDOUT,
    check_rotorpy_options,
    estimator_options,
    preset_option,
    rotorpy_options,
    rotorpy_param_hint,
    rotorpy_settings,
    MultiValueCommand,
    MultiValueOption,
    ProgressBar,
    default_progress,
    one_line,
    out_dir,
    out_file,
)
from quadmpc.engine.codegen import CompilerError
from quadmpc.experiments.config import PLANT_NAMES
from quadmpc.quadrotor.controllers import CONTROLLER_NAMES
from quadmpc.experiments.faults import FAULT_NAMES, RANDOM_FAULT_NAMES

__all__ = ["sweep"]


@click.command(cls=MultiValueCommand)
@click.option("--runs", type=click.IntRange(1, 10**6), default=10, show_default=True,
              help="Runs per controller.")
@click.option("--scenario", type=click.Choice(FAULT_NAMES), default="strong-gust-random", show_default=True,
              help="Fault scenario (nominal included); the randomised ones (" + ", ".join(RANDOM_FAULT_NAMES)
                   + ") draw each run from its seed, the others fly identical runs (a warning says so).")
@click.option("--controllers", cls=MultiValueOption, type=click.Choice(CONTROLLER_NAMES),
              default=("improved", "mcgmres", "ipopt"), show_default=True, metavar="NAME...",
              help="Controllers to compare, each flown on the same seeded scenarios.")
@click.option("--duration", type=click.FloatRange(min=0, max=1e6, min_open=True), default=None,
              help="Simulated seconds per run [default: the scenario's own, 30 s].")
@click.option("--N", "horizon", type=click.IntRange(1, MAX_HORIZON), default=10, show_default=True,
              help="Prediction horizon of the NMPC controllers.")
@click.option("--kmax", type=click.IntRange(min=1), default=5, show_default=True,
              help="GMRES iterations per update (d_max).")
@click.option("--plant", type=click.Choice(PLANT_NAMES), default="rigid", show_default=True,
              help="Simulation plant.")
@estimator_options
@preset_option
@rotorpy_options(seed=False)
@click.option("--seed", type=click.IntRange(min=0), default=0, show_default=True,
              help="Master seed: run i gets a seed derived from it (reproducible).")
@click.option("--workers", type=click.IntRange(min=1), default=None,
              help="Local Dask worker processes [default: all cores]; not with --serial or --scheduler.")
@click.option("--scheduler", default=None, metavar="tcp://HOST:PORT",
              help="Address of a running Dask scheduler instead of a local cluster; not with --serial.")
@click.option("--serial", is_flag=True, help="Run in this process without Dask.")
@click.option("--out", type=click.Path(file_okay=False), default=None,
              help="Output folder (per-run records, sweep.json, sweep.md, plot); an existing one "
                   "is resumed [default: a new results/sweep-YYYYmmdd-HHMMSS].")
@click.option("--json", "json_path", type=click.Path(dir_okay=False, allow_dash=True), default=None,
              help="Also write the aggregate (per controller: runs, success_rate, RMSE median and worst, "
                   "failures; wall_s) to this file ('-': standard output).")
@click.option("--progress/--no-progress", default=None,
              help="Progress bar [default: on when stderr is a terminal].")
@click.pass_context
def sweep(ctx: click.Context, runs: int, scenario: str, controllers: tuple, duration: float | None, horizon: int,
          kmax: int, plant: str, rate: float | None, discretization: str, offset_free: bool, estimator: bool,
          estimator_bandwidth: float, first_interval: str, preset: str | None, seed: int, workers: int | None, scheduler: str | None,
          serial: bool, out: str | None, json_path: str | None, progress: bool | None, **rotorpy: Any) -> None:
    """Monte-Carlo campaign: many seeded closed-loop runs of a fault scenario, on Dask.

    Each finished run is written to OUT/runs/ at once, so an interrupted
    sweep keeps its results and a rerun with the same --out resumes it. A
    failed run is reported with its status, never dropped. The offset-free
    options (--offset-free, --estimator) apply to the C/GMRES controllers;
    ipopt and smc fly without them, at the same --rate. With --plant rotorpy
    and --rotorpy-wind dryden, each run's gust is seeded from the run's seed.
    """
    from quadmpc.experiments.sweep import SweepSpec, run_sweep
    from quadmpc.experiments.track import summary_json

    if serial and workers is not None:
        raise click.UsageError("--serial and --workers are mutually exclusive (--serial runs in this process)")
    if serial and scheduler is not None:
        raise click.UsageError("--serial and --scheduler are mutually exclusive (--serial runs in this process)")
    if scheduler is not None and workers is not None:
        raise click.UsageError("--scheduler and --workers are mutually exclusive (the scheduler has its own workers)")
    if scheduler is not None and not re.match(r"^(tcp|tls|inproc|ws|wss)://", scheduler):
        raise click.BadParameter(f"{scheduler!r} is not a scheduler address like tcp://HOST:PORT",
                                 param_hint="'--scheduler'")
    check_rotorpy_options(rotorpy)
    out_path = out_dir(out, "sweep")
    json_file = out_file(json_path, "--json", stdout_ok=True)
    options = rotorpy_settings(rotorpy)
    try:
        spec = SweepSpec(controllers=controllers, scenario=scenario, runs=runs, seed=seed, duration=duration,
                         horizon=horizon, kmax=kmax, plant=plant, offset_free=offset_free,
                         rotorpy_wind=options.pop("rotorpy_wind"), rate=rate, discretization=discretization,
                         first_interval=first_interval, estimator=estimator, estimator_bandwidth=estimator_bandwidth,
                         rotorpy=options, preset=preset)
    except ValueError as exc:
        field = str(exc).split(" ", 1)[0].removeprefix("SweepSpec.").rstrip(":").split("[", 1)[0]
        hint = rotorpy_param_hint(str(exc)) or f"'--{field.replace('_', '-')}'"
        raise click.BadParameter(one_line(exc), param_hint=hint) from None
    if runs > 1 and scenario not in RANDOM_FAULT_NAMES:
        click.echo(f"Warning: scenario {scenario} is deterministic: its {runs} runs per controller are identical "
                   f"(randomised scenarios: {', '.join(RANDOM_FAULT_NAMES)})", err=True)
    to_stdout = json_file == STDOUT
    bar = ProgressBar(default_progress(progress), unit="run")
    ctx.call_on_close(bar.close)
    total = runs * len(controllers)
    bar.description = "runs"

    def on_done(done: int, n: int, record: dict) -> None:
        if bar.enabled:
            bar(done, n)

    try:
        result = run_sweep(spec, out_path, scheduler=scheduler, workers=workers, progress=on_done, serial=serial)
    except CompilerError as exc:
        raise click.ClickException(one_line(exc)) from None
    except (OSError, ValueError, TimeoutError) as exc:
        raise click.ClickException(one_line(exc)) from None
    bar.close()
    doc = {"spec": spec.to_dict(), "wall_s": result.wall_s, "controllers": result.aggregate["controllers"]}
    if to_stdout:
        click.echo(summary_json(doc), nl=False)
    elif json_file is not None:
        from quadmpc.engine.io import atomic_write_text

        atomic_write_text(json_file, summary_json(doc))
    click.echo(result.markdown(), err=to_stdout)
    click.echo(f"{total} runs ({result.resumed} resumed) in {result.wall_s:.1f} s; wrote {out_path / 'sweep.json'}",
               err=to_stdout)
