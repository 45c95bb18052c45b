"""The ``quadmpc`` command line: ``track``, ``bench``, ``compare``, ``sweep``, ``codegen``, ``example``, ``export``.

The command line is thin: each command (one module of this package) parses
and checks its options, calls the library (:mod:`quadmpc.experiments.track`,
:mod:`quadmpc.experiments.bench`, :mod:`quadmpc.experiments.compare`, :mod:`quadmpc.experiments.sweep`,
:mod:`quadmpc.quadrotor.kernels`) and prints a short summary. A command's module is
imported only when that command runs (or shows its help), and takes its
choices from the light ``names`` modules, so ``quadmpc --help``, every
command's ``--help`` and every option refused before the settings are built
import neither CasADi nor scipy, matplotlib or Dask (tests/test_cli_speed.py);
a command loads them where its work starts.

* Bad input exits with status 2 and a one-line ``Error: ...`` naming the
  option (or the configuration key), before anything is built or written;
  output paths are checked first (:mod:`quadmpc.cli.options`).
* Ctrl-C stops any command with status 130, one line on stderr and no file
  written, wherever it lands: the command runs under a SIGINT handler that
  notes the signal (so native code that swallows it cannot lose it, see
  :mod:`quadmpc.engine.interrupt`), and whatever error follows a Ctrl-C is
  taken for the interrupt.
* Messages of the ``quadmpc`` logger (e.g. "building native kernel ...") are
  shown on stderr at INFO (``--verbose``: DEBUG, ``--quiet``: warnings only).
"""

from __future__ import annotations

import importlib
import logging
import sys
from types import MappingProxyType
from typing import Any, Mapping, NoReturn, Sequence

import click

from quadmpc.engine.interrupt import CommandSigint, exit_interrupted

from quadmpc.cli.options import MultiValueCommand, MultiValueOption, configure_logging, one_line
from quadmpc.cli.options import _expand_multi_values  # noqa: F401 - importable from quadmpc.cli (tests)

__all__ = ["COMMANDS", "MultiValueCommand", "MultiValueOption", "QuadmpcGroup", "cli", "main"]

#: Command name -> (module defining it, one-line help shown by ``quadmpc --help``).
COMMANDS: Mapping[str, tuple[str, str]] = MappingProxyType({
    "track": ("quadmpc.cli.track", "Fly one closed-loop scenario, write results and the paper's figures."),
    "bench": ("quadmpc.cli.bench", "Time per control update for several N (the paper's Table 1)."),
    "compare": ("quadmpc.cli.compare", "Every experiment of the paper, with a Markdown report."),
    "sweep": ("quadmpc.cli.sweep", "Monte-Carlo campaign of a fault scenario, on Dask."),
    "codegen": ("quadmpc.cli.codegen", "Build every native kernel of the default commands ahead of time."),
    "example": ("quadmpc.cli.example", "Fly a shipped example of the general engine (cartpole, quadrotor, unicycle)."),
    "export": ("quadmpc.cli.export", "Write a controller as dependency-free C for a flight computer."),
})


class QuadmpcGroup(click.Group):
    """The command group: commands load lazily; every usage error is one line on stderr."""

    def list_commands(self, ctx: click.Context) -> list[str]:
        return list(COMMANDS) + sorted(n for n in self.commands if n not in COMMANDS)

    def get_command(self, ctx: click.Context, cmd_name: str) -> click.Command | None:
        if cmd_name in self.commands:
            return self.commands[cmd_name]
        if cmd_name not in COMMANDS:
            return None
        module = importlib.import_module(COMMANDS[cmd_name][0])
        command = getattr(module, cmd_name)
        self.commands[cmd_name] = command
        return command

    def format_commands(self, ctx: click.Context, formatter: click.HelpFormatter) -> None:
        # The one-line helps come from COMMANDS: listing them imports no command module.
        rows = [(name, COMMANDS[name][1]) for name in COMMANDS]
        rows += [(name, cmd.get_short_help_str()) for name, cmd in sorted(self.commands.items())
                 if name not in COMMANDS]
        with formatter.section("Commands"):
            formatter.write_dl(rows)

    def main(self, args: Any = None, prog_name: str | None = None, complete_var: str | None = None,
             standalone_mode: bool = True, **extra: Any) -> Any:
        if not standalone_mode:
            return super().main(args, prog_name, complete_var, standalone_mode=False, **extra)
        # The entry point (quadmpc.__main__) installs the handler before click is imported; a caller
        # of this method in a process that goes on gets one for the command, removed at its end.
        sigint = CommandSigint.current()
        owned = sigint is None
        if owned:
            sigint = CommandSigint.install()
        try:
            code = super().main(args, prog_name, complete_var, standalone_mode=False, **extra)
        except click.ClickException as exc:
            if sigint is not None and sigint.hit:
                _exit_interrupted()  # e.g. a CasADi error that the swallowed Ctrl-C caused
            message = one_line(exc.format_message())
            ctx = getattr(exc, "ctx", None)
            if isinstance(exc, click.UsageError) and ctx is not None:
                message += f" (see '{ctx.command_path} --help')"
            click.echo(f"Error: {message}", err=True)
            if owned:
                CommandSigint.uninstall(sigint)
            sys.exit(exc.exit_code)
        except (click.Abort, KeyboardInterrupt):
            if owned and sigint is not None and not sigint.hit:
                CommandSigint.uninstall(sigint)  # no signal (an end of input at a prompt): nothing to hold
            _exit_interrupted()
        except Exception:
            if sigint is not None and sigint.hit:
                # CasADi may turn a Ctrl-C into a SystemError or RuntimeError: not a failure to show.
                _exit_interrupted()
            if owned:
                CommandSigint.uninstall(sigint)
            raise
        if sigint is not None and sigint.hit:
            # A Ctrl-C that native code swallowed, noticed only now, or a flight that stopped on one
            # (exit code 130, already reported): the exit status says so.
            _exit_interrupted(announce=code != 130)
        if owned:
            CommandSigint.uninstall(sigint)
        sys.exit(code if isinstance(code, int) else 0)


def _exit_interrupted(announce: bool = True) -> NoReturn:
    """Exit with status 130 after a Ctrl-C: the one way out of a command after one.

    The handler stays, so that a second Ctrl-C cannot interrupt the exit
    (and print a traceback from an exit handler).
    """
    if announce:
        click.echo("Aborted!", err=True)
    exit_interrupted()


@click.group(cls=QuadmpcGroup, context_settings={"help_option_names": ["-h", "--help"]})
@click.option("-v", "--verbose", is_flag=True, help="Show debug messages of the quadmpc logger.")
@click.option("-q", "--quiet", is_flag=True, help="Show only warnings and errors of the quadmpc logger.")
@click.version_option(package_name="quadmpc")
@click.pass_context
def cli(ctx: click.Context, verbose: bool, quiet: bool) -> None:
    """Fast nonlinear MPC (improved C/GMRES, Ma et al., Drones 2024) for quadrotor tracking.

    Every command has --help and --json; those that write a folder have --out.
    """
    level = logging.DEBUG if verbose else logging.WARNING if quiet else logging.INFO
    configure_logging(ctx, level)


def main(argv: Sequence[str] | None = None) -> Any:
    """Console entry point ``quadmpc``."""
    return cli.main(args=argv, prog_name="quadmpc")

