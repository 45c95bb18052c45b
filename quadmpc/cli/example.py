"""``quadmpc example NAME``: fly one of the shipped examples of the general engine, write its figure."""

from __future__ import annotations

import click

from quadmpc.cli.messages import settings_error
from quadmpc.cli.options import STDOUT, MultiValueCommand, MultiValueOption, one_line, out_dir, out_file
from quadmpc.examples import EXAMPLE_NAMES

__all__ = ["example"]


@click.command(cls=MultiValueCommand)
@click.argument("name", type=click.Choice(EXAMPLE_NAMES))
@click.option("--solver", "solvers", cls=MultiValueOption, type=click.Choice(("cgmres", "cgmres-python", "ipopt")),
              default=None, metavar="SOLVER...",
              help="Solvers to fly, each on the same OCP and run: the engine's fused update, its numpy twin, IPOPT "
                   "[default: cgmres ipopt].")
@click.option("--duration", type=click.FloatRange(min=0, max=1e4, min_open=True), default=None,
              help="Run length, s [default: the example's].")
@click.option("--N", "horizon", type=click.IntRange(1, 500), default=None,
              help="Horizon N [default: the example's]; with a C/GMRES solver N·nu (nu inputs) must be at least "
                   "the example's GMRES iterations per update k_max (a shorter N is refused, naming the least).")
@click.option("--out", type=click.Path(file_okay=False), default=None,
              help="Output folder for NAME.png and NAME.json [default: a new results/example-NAME-YYYYmmdd-HHMMSS].")
@click.option("--json", "json_path", type=click.Path(dir_okay=False, allow_dash=True), default=None,
              help="Write the summary (per solver: cost, status, metrics, update times) as JSON ('-': stdout).")
def example(name: str, solvers: tuple, duration: float | None, horizon: int | None, out: str | None,
            json_path: str | None) -> None:
    """Fly example NAME in closed loop and write its figure.

    \b
    cartpole   swing-up with a bounded force
    quadrotor  12-state quadrotor, the four rotor thrusts as bounded inputs (paper's vehicle)
    unicycle   path tracking past a circular obstacle (state constraint h <= 0)
    double_integrator  a speed limit h = v - v_max <= 0 on the way to a far target

    A run that exceeds a constraint (input bound or h) by more than 1e-3 (its unit) has the status
    constraint_violated, and its cost ratio to IPOPT is marked as not comparable.
    """
    out_path = out_dir(out, f"example-{name}")
    json_file = out_file(json_path, "--json", stdout_ok=True)
    # The numerical library (CasADi, scipy) loads only now, after the checks that need none of it.
    from quadmpc.engine.codegen import CompilerError
    from quadmpc.examples.report import run_example, write_example
    from quadmpc.experiments.footprint import check_example
    from quadmpc.engine.io import atomic_write_text
    from quadmpc.experiments.track import summary_json

    settings = _settings(name, duration, horizon, solvers)  # --duration and --N checked before anything is built
    changes = {k: v for k, v in (("duration", duration), ("horizon", horizon)) if v is not None}
    try:
        check_example(name, solvers or None, **changes)  # the runs fit in memory (names --duration)
        report = run_example(name, solvers=solvers or None, settings=settings)
    except CompilerError as exc:
        raise click.ClickException(one_line(exc)) from None
    except ValueError as exc:  # the memory check: a MemoryLimitError names the duration
        raise click.BadParameter(one_line(exc), param_hint="'--duration'") from None
    paths = write_example(report, out_path)
    to_stdout = json_file == STDOUT
    click.echo(_table(report), err=to_stdout)
    notes = report.cost_ratio_notes()
    for solver, ratio in report.cost_ratios().items():
        note = f" ({notes[solver]})" if solver in notes else ""
        click.echo(f"{name} {solver} cost / ipopt cost = {ratio:.5f}{note}", err=to_stdout)
    click.echo(f"wrote {paths[0]} and {paths[1]}", err=to_stdout)
    text = summary_json(report.summary())
    if to_stdout:
        click.echo(text, nl=False)
    elif json_file is not None:
        atomic_write_text(json_file, text)
    for solver, r in report.results.items():
        if not r.ok:
            click.echo(f"{name} {solver}: {r.status.value}: {r.message}", err=True)
    if any(r.status.value not in ("ok", "constraint_violated") for r in report.results.values()):
        raise SystemExit(1)  # a run that stopped early; one that reached its end past a constraint is reported only


def _cell(value) -> str:
    """A metric as a table cell: yes/no, 4 significant digits, or – for none."""
    if isinstance(value, bool):
        return "yes" if value else "no"
    if isinstance(value, (int, float)):
        return f"{value:.4g}"
    return "–" if value is None else str(value)


def _table(report) -> str:
    """One row per solver: status, closed-loop cost, median update time and the example's own metrics."""
    metric_names = list(dict.fromkeys(k for m in report.metrics.values() for k in m))
    header = ["solver", "status", "cost", "median[us]", "max_violation", *metric_names]
    rows = []
    for solver, r in report.results.items():
        summary = r.summary()
        median, worst = summary["median_update_us"], summary["worst_constraint"]
        violation = "–" if worst is None else f"{r.max_violation:.3g} ({worst})"
        rows.append([solver, r.status.value, f"{r.cost:.6g}", "–" if median is None else f"{median:.1f}", violation,
                     *(_cell(report.metrics[solver].get(k)) for k in metric_names)])
    widths = [max(len(row[i]) for row in [header, *rows]) for i in range(len(header))]
    lines = [header, ["-" * w for w in widths], *rows]
    return "\n".join("  ".join(cell.ljust(w) for cell, w in zip(line, widths)).rstrip() for line in lines)


def _settings(name: str, duration: float | None, horizon: int | None, solvers: tuple) -> object:
    """The example's settings with ``--duration`` and ``--N``, checked before anything is built.

    Raises
    ------
    click.BadParameter
        Naming ``--duration`` or ``--N``: a value the example's settings refuse, or
        an N too short for the engine's k_max GMRES iterations (at most N·nu).
    """
    import math

    from quadmpc.examples import load

    module = load(name)
    settings = module.default_settings()
    for field, option, value in (("duration", "--duration", duration), ("horizon", "--N", horizon)):
        if value is None:
            continue
        try:
            settings = settings.replace(**{field: value})
        except ValueError as exc:
            raise settings_error(exc, {field: option}, field=field) from None
    engine = set(solvers or ("cgmres",)) & {"cgmres", "cgmres-python"}
    if engine and hasattr(module, "engine_settings"):
        kmax, nu = module.engine_settings(settings).kmax, module.description(settings).nu
        if kmax > settings.horizon * nu:
            # GMRES on the N·nu unknowns takes at most N·nu iterations; the example's k_max is fixed.
            need = math.ceil(kmax / nu)
            raise click.BadParameter(
                f"--N {settings.horizon} is too short for example {name}'s C/GMRES solver: its k_max = {kmax} "
                f"GMRES iterations per update need N·nu >= {kmax} (nu = {nu} input{'s' if nu > 1 else ''}); "
                f"pass --N {need} or more (or --solver ipopt)", param_hint="'--N'")
    return settings
