"""``quadmpc export``: write a controller as dependency-free C (quadmpc.quadrotor.export)."""

from __future__ import annotations

import click

from quadmpc.cli.messages import command_options, settings_error
from quadmpc.cli.options import MAX_HORIZON, STDOUT, default_kmax, one_line, out_file, vehicle_option
from quadmpc.quadrotor.names import EXPORTABLE

__all__ = ["export"]


@click.command()
@click.option("--controller", type=click.Choice(EXPORTABLE), default="improved", show_default=True,
              help="Configuration of the registry to export.")
@click.option("--N", "horizon", type=click.IntRange(1, MAX_HORIZON), default=10, show_default=True, help="Horizon N.")
@click.option("--kmax", type=click.IntRange(1, 300), default=None,
              help="GMRES iterations per update, at most 3N [default: min(5, 3N), so that a small N just works].")
@click.option("--float32", "float32", is_flag=True, default=False,
              help="Single precision (qmpc_real is float; products by exact forward-mode AD).")
@click.option("--prefix", default="qmpc", show_default=True, help="Prefix of the C names and files.")
@click.option("--force", is_flag=True, default=False, help="Replace a previous export in --out (never other files).")
@click.option("--out", required=True, type=click.Path(file_okay=False),
              help="Folder to write: must not exist, be empty, or (with --force) hold a previous export.")
@click.option("--json", "json_path", type=click.Path(dir_okay=False, allow_dash=True), default=None,
              help="Write the manifest (sizes, configuration, file digests) as JSON ('-': stdout).")
@vehicle_option
def export(controller: str, horizon: int, kmax: int | None, float32: bool, prefix: str, force: bool, out: str,
           json_path: str | None, vehicle: str) -> None:
    """Write the controller as one .c, one .h, an example main.c and a README.md.

    \b
    The C is the general engine's (the same the Python fused controller
    runs): C99, only <math.h>, no allocation, no clock, no global state.
    """
    import json

    json_file = out_file(json_path, "--json", stdout_ok=True)
    options = command_options(click.get_current_context())
    kmax = default_kmax(horizon) if kmax is None else kmax
    from quadmpc.engine.validation import FieldError, check_kmax

    try:
        check_kmax("kmax", kmax, 3 * horizon)  # the C/GMRES rule, before the registry loads the solvers
    except FieldError as exc:
        raise settings_error(exc, options) from None
    # The export's own settings and the target folder check light (CasADi loads only with the generator).
    from quadmpc.engine.export import ExportError, ExportSettings, check_target_folder

    try:
        settings = ExportSettings(precision="float32" if float32 else "double", prefix=prefix, overwrite=force)
    except ValueError as exc:
        # "ExportSettings.prefix ...": the option of the field.
        raise settings_error(exc, options) from None
    try:
        check_target_folder(out, overwrite=force)
    except ExportError as exc:
        raise click.BadParameter(one_line(exc), param_hint="'--out'") from None
    # The numerical library (CasADi, scipy) loads only now, after the checks that need none of it.
    from quadmpc.quadrotor.controllers import ControllerConfig
    from quadmpc.quadrotor.export import export_controller
    from quadmpc.engine.io import atomic_write_text
    from quadmpc.quadrotor.vehicle import vehicle_from_name_or_file

    try:
        config = ControllerConfig(name=controller, horizon=horizon, kmax=kmax, vehicle=vehicle_from_name_or_file(vehicle))
    except ValueError as exc:
        # "CgmresSettings.engine.kmax ...": the option of the field.
        raise settings_error(exc, options) from None
    try:
        result = export_controller(config, out, settings)
    except ExportError as exc:
        raise click.ClickException(one_line(exc)) from None
    to_stdout = json_file == STDOUT
    click.echo(f"wrote {result.path}: {', '.join(result.files)}; state {result.state_bytes} bytes "
               f"({settings.precision})", err=to_stdout)
    text = json.dumps(result.manifest, indent=2, sort_keys=True) + "\n"
    if to_stdout:
        click.echo(text, nl=False)
    elif json_file is not None:
        atomic_write_text(json_file, text)
