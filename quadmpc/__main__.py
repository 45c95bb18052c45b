"""The ``quadmpc`` command (the console script and ``python -m quadmpc``), Ctrl-C noted from its first statement.

The command's SIGINT handler (:class:`quadmpc.engine.interrupt.CommandSigint`)
is installed before click and the command line are imported, so that a
Ctrl-C while they load is the command's interrupt (exit status 130, one
line on stderr) rather than a traceback, and it stays until the
interpreter has closed, so that no Ctrl-C can raise inside an exit handler.
Only what runs before this function (the interpreter's start-up, ``site``
and the import of this package) is out of its reach.
"""

from __future__ import annotations

import sys

# Not typing's TYPE_CHECKING: importing typing (tens of ms) would come before the handler.
TYPE_CHECKING = False
if TYPE_CHECKING:
    from typing import NoReturn, Sequence

__all__ = ["main"]


def main(argv: Sequence[str] | None = None) -> NoReturn:
    """Run the command line on ``argv`` (default ``sys.argv[1:]``) and exit with its status."""
    sigint = None
    try:
        from quadmpc.engine.interrupt import CommandSigint

        sigint = CommandSigint.install()
        from quadmpc.cli import main as run_command_line

        run_command_line(argv)
    except KeyboardInterrupt:
        # A Ctrl-C before click's group took over (while the command line was imported).
        sys.stderr.write("\nAborted!\n")
        from quadmpc.engine.interrupt import exit_interrupted

        exit_interrupted()
    finally:
        if sigint is not None:
            sigint.disarm()
    sys.exit(0)


if __name__ == "__main__":
    main()
