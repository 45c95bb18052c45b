"""``quadmpc compare``: every experiment of the paper (Ma et al., Drones 2024, §4), figures and a Markdown report."""

from __future__ import annotations

from typing import Any

import click

from quadmpc.cli import options as opts
from quadmpc.cli.messages import command_options, settings_error
from quadmpc.experiments.names import EXPERIMENT_KEYS
from quadmpc.quadrotor.names import DISTURBANCE_MODES

__all__ = ["compare"]


@click.command(cls=opts.MultiValueCommand)
@opts.out_option("Output folder [default: a new results/compare-YYYYmmdd-HHMMSS].")
@click.option("--duration", type=click.FloatRange(min=1, max=1e5), default=30.0, show_default=True,
              help="Flight time of every run, s.")
@opts.plant_option()
@click.option("--wind-model", type=click.Choice(DISTURBANCE_MODES), default="acceleration", show_default=True,
              help="How the gusts act on the plant.")
@click.option("--quick", is_flag=True, help="Short flights (4 s, one gust) for CI and tests.")
@click.option("--only", cls=opts.MultiValueOption, type=click.Choice(EXPERIMENT_KEYS), default=EXPERIMENT_KEYS,
              show_default=True, metavar="EXPERIMENT...", help="Fly only these experiments.")
@opts.json_option("Also write compare.json to this file ('-': standard output, the tables then go to stderr).")
@opts.rotorpy_options
@opts.measurement_options
@opts.progress_option("Progress bar per run")
@click.pass_context
def compare(ctx: click.Context, out: str | None, duration: float, plant: str, wind_model: str, quick: bool,
            only: tuple, json_path: str | None, progress: bool | None, **rotorpy: Any) -> None:
    """Every experiment of the paper (Ma et al., Drones 2024, §4), figures and a Markdown report.

    \b
    nominal      improved vs mcgmres vs ipopt on the lissajous (Fig. 3, 10-12)
    grid         improved N in {5,10} x kmax in {1,5,10}, mcgmres N=5 d_max 1, 10 (Figs. 4-5)
    gust_strong  improved vs mcgmres d_max 1 and 10 under strong gusts (Figs. 6-9)
    gust_small   the same under small gusts (Figs. 6-9)
    Writes <experiment>_<figure>.png, report.md and compare.json into --out
    (files of an earlier compare there that this one does not write are
    removed). Exit status 0 when every run reached its end or diverged as its
    experiment expects (mcgmres with d_max = 1: reported as a result), 1 when
    another run failed, 130 on Ctrl-C (nothing written).
    """
    sensor = {key: rotorpy.pop(key) for key in opts.MEASUREMENT_KEYS}
    opts.check_rotorpy_options(rotorpy)
    # The horizon of compare's scenario is its default N = 10 at δ = 0.1 s (each run checks its own N later).
    opts.check_measurement_options(sensor, 10, 0.1)
    out_path = opts.out_dir(out, "compare")
    json_file = opts.out_file(json_path, "--json", stdout_ok=True)
    # The settings check light (numpy at most); CasADi, scipy and matplotlib load where the runs start.
    from quadmpc.experiments.compare import CompareSettings, compare_json, metrics_table, run_compare, write_compare
    from quadmpc.experiments.footprint import check_compare
    from quadmpc.experiments.scenario import Scenario

    try:
        flight = Scenario(plant=plant, duration=duration, rotorpy=opts.rotorpy_settings(rotorpy),
                          **opts.measurement_settings(sensor))
        settings = CompareSettings(quick=quick, wind_model=wind_model, experiments=only, flight=flight)
        check_compare(settings)  # every run fits in memory (a MemoryLimitError names --duration)
    except ValueError as exc:
        # FieldError names the field ("CompareSettings.flight.duration", "Scenario.plant").
        raise settings_error(exc, command_options(ctx)) from None
    from quadmpc.engine.codegen import CompilerError

    to_stdout = json_file == opts.STDOUT

    bar = opts.ProgressBar(opts.default_progress(progress))
    ctx.call_on_close(bar.close)

    def on_run(exp: Any, run: Any, result: Any) -> None:
        bar.close()
        click.echo(f"{exp.key:>12}: {run.label:<26} {result.status.value}", err=True)

    try:
        report = run_compare(settings, on_run=on_run, progress=bar.callback)
    except CompilerError as exc:
        raise click.ClickException(opts.one_line(exc)) from None
    try:
        write_compare(report, out_path, json_path=None if to_stdout else json_file)
    except OSError as exc:
        raise click.ClickException(f"cannot write the report: {opts.one_line(exc)}; nothing written") from None
    if to_stdout:
        click.echo(compare_json(report), nl=False)
    for exp in report.experiments:
        click.echo(f"\n{exp.title} ({exp.paper})", err=to_stdout)
        click.echo(metrics_table(report.results[exp.key], gusts=exp.wind != "none"), err=to_stdout)
    click.echo(f"\nwrote {out_path / 'report.md'}", err=to_stdout)
    for exp, run, r, kind in report.outcomes():
        if kind == "expected":
            click.echo(f"{exp.key} {run.label}: {r.status.value}, as the experiment expects (a result, not an error)",
                       err=True)
        elif kind == "failed":
            click.echo(f"{exp.key} {run.label}: {r.status.value}: {r.message}", err=True)
    if not report.ok:
        ctx.exit(1)
