"""``quadmpc bench``: time per control update for each controller and N (the paper's Table 1)."""

from __future__ import annotations

from typing import Any

import click
from click.core import ParameterSource

from quadmpc.cli import options as opts
from quadmpc.cli.messages import command_options, error_field, kmax_default_error, settings_error

__all__ = ["bench"]


def _fmt(value: float | None) -> str:
    return "-" if value is None else f"{value:.1f}"


@click.command(cls=opts.MultiValueCommand)
@opts.horizon_option("Horizons to time.", multiple=True, default=(5, 10, 15))
@opts.kmax_option("GMRES iterations per update of the C/GMRES controllers, at most 3N for the smallest --N "
                  "(with --N 1: pass --kmax 3 or less).")
@opts.controllers_option(("improved", "improved-python", "mcgmres", "ipopt"), "Controllers to time (ratios need ipopt).")
@click.option("--duration", type=click.FloatRange(min=0, max=1e6, min_open=True), default=30.0, show_default=True,
              help="Flight time of one run, s.")
@click.option("--repeat", type=click.IntRange(1, 1000), default=3, show_default=True,
              help="Runs per controller and N; their update times are pooled.")
@opts.plant_option("pointmass")
@click.option("--dt", type=click.FloatRange(min=0, max=10, min_open=True), default=0.1, show_default=True,
              help="Control period = shooting interval, s.")
@click.option("--updates", type=click.IntRange(1, 10**8), default=None,
              help="Updates per run (long deadline statistics) [default: from --duration].")
@click.option("--deadline-us", type=click.FloatRange(min=0, min_open=True), default=None,
              help="Deadline per update, µs: report the share of updates over it.")
@opts.json_option("Write machine info and rows as JSON ('-': standard output, the table then goes to stderr).")
@click.option("--markdown", "markdown_path", type=click.Path(dir_okay=False), default=None,
              help="Write the table as Markdown.")
@opts.out_option("Folder (created) for bench.json and bench.md, unless --json / --markdown name other files "
                 "[default: none, the table is only printed].", name="out_path")
@opts.rotorpy_options
@opts.progress_option("Progress bar per run")
@click.pass_context
def bench(ctx: click.Context, horizons: tuple, kmax: int, controllers: tuple, duration: float, repeat: int,
          plant: str, dt: float, updates: int | None, deadline_us: float | None, json_path: str | None,
          markdown_path: str | None, out_path: str | None, progress: bool | None, **rotorpy: Any) -> None:
    """Time per control update for each controller and N (the paper's Table 1).

    Flies the paper's lissajous in closed loop --repeat times per controller
    and N, and reports median/p95/p99/p99.9/max µs per update, the native
    kernel's median, RMSE after 5 s and the ratio to ipopt's median at the
    same N, with the paper's Table 1 beside them and, apart from what this
    run measured, peer timings quoted from quadmpc's design reference (not measured here).
    """
    opts.check_rotorpy_options(rotorpy)
    if out_path is not None:
        folder = opts.out_dir(out_path, "bench")
        json_path = json_path if json_path is not None else str(folder / "bench.json")
        markdown_path = markdown_path if markdown_path is not None else str(folder / "bench.md")
    json_file = opts.out_file(json_path, "--json", stdout_ok=True)
    md_file = opts.out_file(markdown_path, "--markdown")
    # The settings check light (numpy at most); CasADi and scipy load where the runs start.
    from quadmpc.experiments.bench import BenchSettings, render_markdown, report_json, run_bench, write_json, write_markdown
    from quadmpc.experiments.footprint import check_bench
    from quadmpc.experiments.scenario import Scenario

    try:
        flight = Scenario(plant=plant, kmax=kmax, duration=duration, dt=dt, rotorpy=opts.rotorpy_settings(rotorpy))
        settings = BenchSettings(horizons=horizons, controllers=controllers, repeat=repeat, updates=updates,
                                 deadline_us=deadline_us, flight=flight)
        check_bench(settings)  # the runs fit in memory (a MemoryLimitError names --duration or --updates)
    except ValueError as exc:
        # FieldError names the field ("BenchSettings.horizons[1]", "Scenario.plant"); other messages start with it.
        if error_field(exc) == "kmax" and ctx.get_parameter_source("kmax") == ParameterSource.DEFAULT:
            # One k_max for every N (the paper's table): the default cannot shrink for the smallest N alone.
            raise kmax_default_error(kmax, min(horizons)) from None
        raise settings_error(exc, command_options(ctx)) from None
    from quadmpc.engine.codegen import CompilerError

    to_stdout = json_file == opts.STDOUT

    def on_row(row: dict) -> None:
        bar.close()
        click.echo(f"{row['controller']:>16} N={row['N']:<3} median {_fmt(row['median_us'])} µs, "
                   f"p99 {_fmt(row['p99_us'])} µs, {row['n_updates']} updates, {row['status']}", err=True)

    bar = opts.ProgressBar(opts.default_progress(progress))
    ctx.call_on_close(bar.close)
    try:
        report = run_bench(settings, on_row=on_row, progress=bar.callback)
    except CompilerError as exc:
        raise click.ClickException(opts.one_line(exc)) from None
    if md_file is not None:
        write_markdown(report, md_file)
    if to_stdout:
        click.echo(report_json(report), nl=False)
    elif json_file is not None:
        write_json(report, json_file)
    click.echo(render_markdown(report), err=to_stdout)
    for warning in report.warnings:
        click.echo(f"warning: {warning}", err=True)
    bad = [r for r in report.rows if r["status"] != "ok"]
    for r in bad:
        click.echo(f"{r['controller']} N={r['N']}: {r['status']}: {r['message']}", err=True)
    if bad:
        ctx.exit(1)
