"""``quadmpc codegen``: generate and compile every native kernel of the documented commands ahead of time."""

from __future__ import annotations

import time

import click

from quadmpc.cli.options import MAX_HORIZON, STDOUT, MultiValueCommand, MultiValueOption, one_line, out_dir, out_file

__all__ = ["codegen"]


@click.command(cls=MultiValueCommand)
@click.option("--N", "horizons", cls=MultiValueOption, type=click.IntRange(1, MAX_HORIZON),
              default=(5, 10, 15), show_default=True, metavar="N...", help="Horizons of the C/GMRES kernels.")
@click.option("--json", "json_path", type=click.Path(dir_okay=False, allow_dash=True), default=None,
              help="Write one record per kernel (label, action, seconds, library) as JSON ('-': standard output).")
@click.option("--out", "out_path", type=click.Path(file_okay=False), default=None,
              help="Kernel cache folder to build into (created; the other commands read it through "
                   "QUADMPC_BUILD_DIR) [default: $QUADMPC_BUILD_DIR, else build/ of a source checkout, else "
                   "~/.cache/quadmpc/build].")
def codegen(horizons: tuple, json_path: str | None, out_path: str | None) -> None:
    """Generate and compile every native kernel of the default commands ahead of time.

    Kernels are cached by content hash: an unchanged kernel is reused. One
    line per kernel: built or reused, and the seconds it took.
    """
    json_file = out_file(json_path, "--json", stdout_ok=True)
    build_dir = None if out_path is None else out_dir(out_path, "build")
    # The numerical library (CasADi) loads only now, after the checks that need none of it.
    from quadmpc.engine.codegen import CompilerError
    from quadmpc.engine.io import atomic_write_text
    from quadmpc.quadrotor.kernels import default_kernels
    from quadmpc.experiments.track import summary_json

    to_stdout = json_file == STDOUT
    records = []
    t0 = time.perf_counter()
    for label, build in default_kernels(horizons, build_dir=build_dir):
        try:
            done = build()
        except CompilerError as exc:
            raise click.ClickException(f"{label}: {one_line(exc)}") from None
        # Only the compiled step entry can be unavailable (no Python headers): the engine then uses ctypes.
        what = done.path.name if done.path is not None else done.note
        click.echo(f"{done.action:<7} {label:<22} {done.seconds:7.2f} s  {what}", err=to_stdout)
        records.append({"kernel": label, "action": done.action, "seconds": done.seconds,
                        "library": None if done.path is None else str(done.path)})
    ready = sum(r["action"] != "unavailable" for r in records)
    click.echo(f"{ready} kernels ready in {time.perf_counter() - t0:.1f} s", err=to_stdout)
    text = summary_json({"kernels": records})
    if to_stdout:
        click.echo(text, nl=False)
    elif json_file is not None:
        atomic_write_text(json_file, text)
