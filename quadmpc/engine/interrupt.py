"""Ctrl-C inside native solvers that swallow it (IPOPT through CasADi).

CasADi checks for a pending SIGINT while IPOPT runs; when it finds one it
runs Python's handler (which raises ``KeyboardInterrupt``), catches that
exception itself, prints a ``KeyboardInterruptException`` warning and returns
from the solve with the status ``NonIpopt_Exception_Thrown``, so Python never
sees the interrupt and a closed loop would fly on. :func:`sigint_guard` notes
a SIGINT that arrives while its block runs and raises ``KeyboardInterrupt``
when the block ends, so the interrupt reaches the caller (e.g. the simulator,
which then returns an ``INTERRUPTED`` result).
"""

from __future__ import annotations

import contextlib
import signal
import threading
from typing import Any, Iterator

__all__ = ["sigint_guard"]


@contextlib.contextmanager
def sigint_guard() -> Iterator[None]:
    """Re-raise, after the block, a SIGINT that the block swallowed.

    The previous handler still runs when the signal arrives (so a solver
    that checks for interrupts aborts as it would). Outside the main thread
    (where signal handlers cannot be set) and when SIGINT is ignored or has
    its default action, the block runs unguarded.

    Raises
    ------
    KeyboardInterrupt
        After the block, if SIGINT arrived during it.
    """
    if threading.current_thread() is not threading.main_thread():
        yield
        return
    previous = signal.getsignal(signal.SIGINT)
    if not callable(previous):
        yield
        return
    hit = False

    def handler(signum: int, frame: Any) -> None:
        nonlocal hit
        hit = True
        previous(signum, frame)

    signal.signal(signal.SIGINT, handler)
    try:
        yield
    finally:
        signal.signal(signal.SIGINT, previous)
    if hit:
        raise KeyboardInterrupt("interrupted during a native solve")
