"""``quadmpc sweep``: a Monte-Carlo campaign of seeded closed-loop runs of a fault scenario, on Dask."""

from __future__ import annotations

import os
import re
from typing import Any

import click

from quadmpc.cli import options as opts
from quadmpc.cli.messages import command_options, settings_error
from quadmpc.experiments.names import FAULT_NAMES, RANDOM_FAULT_NAMES

__all__ = ["sweep"]


@click.command(cls=opts.MultiValueCommand)
@click.option("--runs", type=click.IntRange(1, 10**6), default=10, show_default=True,
              help="Runs per controller.")
@click.option("--scenario", type=click.Choice(FAULT_NAMES), default="strong-gust-random", show_default=True,
              help="Fault scenario (nominal included); the randomised ones (" + ", ".join(RANDOM_FAULT_NAMES)
                   + ") draw each run from its seed, the others fly identical runs (a warning says so).")
@opts.controllers_option(("improved", "mcgmres", "ipopt"), "Controllers to compare, each flown on the same seeded scenarios.")
@click.option("--duration", type=click.FloatRange(min=0, max=1e6, min_open=True), default=None,
              help="Simulated seconds per run [default: the scenario's own, 30 s].")
@opts.horizon_option("Prediction horizon of the NMPC controllers.")
@opts.kmax_option("GMRES iterations per update (d_max), at most 3N.", per_horizon=True)
@opts.plant_option()
@opts.estimator_options
@opts.preset_option
@opts.rotorpy_options(seed=False)
@opts.measurement_options(seed=False)
@click.option("--seed", type=click.IntRange(min=0), default=0, show_default=True,
              help="Master seed: run i gets a seed derived from it (reproducible).")
@click.option("--workers", type=click.IntRange(min=1), default=None,
              help="Local Dask worker processes [default: all cores]; not with --serial or --scheduler.")
@click.option("--scheduler", default=None, metavar="tcp://HOST:PORT",
              help="Address of a running Dask scheduler instead of a local cluster; not with --serial.")
@click.option("--serial", is_flag=True, help="Run in this process without Dask.")
@opts.out_option("Output folder (per-run records, sweep.json, sweep.md, plot); an existing one "
                 "is resumed [default: a new results/sweep-YYYYmmdd-HHMMSS].")
@opts.json_option("Also write the aggregate (per controller: runs, success_rate, RMSE median and worst, "
                  "failures; wall_s) to this file ('-': standard output).")
@opts.progress_option("Progress bar")
@click.pass_context
def sweep(ctx: click.Context, runs: int, scenario: str, controllers: tuple, duration: float | None, horizon: int,
          kmax: int | None, plant: str, rate: float | None, discretization: str, offset_free: bool, estimator: bool,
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
    if serial and workers is not None:
        raise click.UsageError("--serial and --workers are mutually exclusive (--serial runs in this process)")
    if serial and scheduler is not None:
        raise click.UsageError("--serial and --scheduler are mutually exclusive (--serial runs in this process)")
    if scheduler is not None and workers is not None:
        raise click.UsageError("--scheduler and --workers are mutually exclusive (the scheduler has its own workers)")
    if scheduler is not None and not re.match(r"^(tcp|tls|inproc|ws|wss)://", scheduler):
        raise click.BadParameter(f"{scheduler!r} is not a scheduler address like tcp://HOST:PORT",
                                 param_hint="'--scheduler'")
    sensor = {key: rotorpy.pop(key) for key in opts.MEASUREMENT_KEYS if key in rotorpy}
    opts.check_rotorpy_options(rotorpy)
    opts.check_measurement_options(sensor, horizon, 0.1)  # the sweep flies at δ = 0.1 s
    out_path = opts.out_dir(out, "sweep")
    json_file = opts.out_file(json_path, "--json", stdout_ok=True)
    # The settings check light (numpy at most); CasADi, scipy and Dask load where the runs start.
    from quadmpc.experiments.scenario import Scenario
    from quadmpc.experiments.footprint import check_sweep
    from quadmpc.experiments.sweep_spec import SweepSpec
    from quadmpc.experiments.track import summary_json

    try:
        kmax = opts.default_kmax(horizon) if kmax is None else kmax
        flight = Scenario(plant=plant, horizon=horizon, kmax=kmax, duration=duration, rate=rate,
                          discretization=discretization, first_interval=first_interval, offset_free=offset_free,
                          estimator=estimator, estimator_bandwidth=estimator_bandwidth, preset=preset,
                          rotorpy=opts.rotorpy_settings(rotorpy), **opts.measurement_settings(sensor))
        spec = SweepSpec(controllers=controllers, scenario=scenario, runs=runs, seed=seed, flight=flight)
        # The runs flying here at once fit in memory (a MemoryLimitError names --duration).
        check_sweep(spec, 1 if serial else None if scheduler is not None else workers or os.cpu_count() or 1)
        spec.check_controllers()  # last: it loads CasADi and scipy
    except ValueError as exc:
        raise settings_error(exc, command_options(ctx)) from None
    from quadmpc.engine.codegen import CompilerError
    from quadmpc.experiments.sweep import run_sweep

    if runs > 1 and scenario not in RANDOM_FAULT_NAMES:
        click.echo(f"Warning: scenario {scenario} is deterministic: its {runs} runs per controller are identical "
                   f"(randomised scenarios: {', '.join(RANDOM_FAULT_NAMES)})", err=True)
    to_stdout = json_file == opts.STDOUT
    bar = opts.ProgressBar(opts.default_progress(progress), unit="run")
    ctx.call_on_close(bar.close)
    total = runs * len(controllers)
    bar.description = "runs"

    def on_done(done: int, n: int, record: dict) -> None:
        if bar.enabled:
            bar(done, n)

    try:
        # Without the bar (stderr not a terminal), the sweep logs its own progress lines.
        result = run_sweep(spec, out_path, scheduler=scheduler, workers=workers,
                           progress=on_done if bar.enabled else None, serial=serial)
    except CompilerError as exc:
        raise click.ClickException(opts.one_line(exc)) from None
    except (OSError, ValueError, TimeoutError) as exc:
        raise click.ClickException(opts.one_line(exc)) from None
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
