"""Ctrl-C inside native code that swallows it (CasADi, IPOPT through CasADi).

CasADi checks for a pending SIGINT while it computes (IPOPT's iterations,
long Function evaluations); when it finds one it runs Python's handler (which
raises ``KeyboardInterrupt``) and then, depending on where it was, catches
that exception itself and returns normally (IPOPT: status
``NonIpopt_Exception_Thrown``), turns it into a ``RuntimeError`` or returns
with the exception set (a ``SystemError``). Python code around such a call
would then fly on, or fail with an unrelated error.

The cure is to note the signal when it arrives, in the handler itself, so
that it cannot be lost whatever the native code does with the exception:

* :class:`SigintLatch` is such a handler: it records the signal, then runs
  the handler it replaced.
* :func:`sigint_guard` installs one around a block that calls native code and
  raises ``KeyboardInterrupt`` when the block ends (normally or with an
  exception) if the signal arrived during it.
* :func:`interrupt_pending` tells whether any latch installed in this process
  (the guard's, or the command line's for the whole command) has seen a
  SIGINT; :func:`raise_if_interrupted` raises then. Long loops (the
  simulator's) and code about to write results call them, which closes the
  window of a signal swallowed by a native call outside any guard.

A latch is found through ``signal.getsignal(SIGINT)`` and the ``previous``
attribute of each latch: the process's handler table is the only state, so
this module keeps none of its own. A handler of another layer takes part by
having the two attributes ``hit`` (bool) and ``previous``.
"""

from __future__ import annotations

import contextlib
import signal
import threading
from typing import Any, Callable, Iterator

__all__ = ["SigintLatch", "interrupt_pending", "interrupt_probe", "raise_if_interrupted", "sigint_deferred", "sigint_guard"]

#: How many handlers deep :func:`interrupt_pending` looks (latches chain through ``previous``).
_MAX_CHAIN = 32


class SigintLatch:
    """A SIGINT handler that records the signal, then runs the handler it replaced.

    Parameters
    ----------
    previous : callable or int or None
        The handler replaced (``signal.getsignal(SIGINT)``); called with the
        signal when it is callable.

    Attributes
    ----------
    hit : bool
        True once a SIGINT arrived.
    """

    __slots__ = ("hit", "previous")

    def __init__(self, previous: Any) -> None:
        self.previous = previous
        self.hit = False

    def __call__(self, signum: int, frame: Any) -> None:
        # Recorded first: whatever the previous handler raises may be swallowed.
        self.hit = True
        if callable(self.previous):
            self.previous(signum, frame)


def interrupt_pending() -> bool:
    """Whether a SIGINT reached a latch that is installed now.

    Returns
    -------
    bool
        True if the current SIGINT handler, or a handler it chains to, is a
        latch (``hit`` and ``previous`` attributes) that has seen a SIGINT.
    """
    handler: Any = signal.getsignal(signal.SIGINT)
    for _ in range(_MAX_CHAIN):
        if not hasattr(handler, "previous"):
            return False
        if getattr(handler, "hit", False):
            return True
        handler = handler.previous
    return False


def interrupt_probe() -> Callable[[], bool]:
    """A cheap stand-in for :func:`interrupt_pending` in a hot loop (the simulator checks once per update).

    A latch installed when the loop starts (the command line's, for the whole
    command) sees every SIGINT of the loop: a guard installed inside it chains
    to it. So the probe reads that latch's ``hit``, one attribute, instead of
    walking the handler table at every update. With no latch installed there
    is nothing a native call could have swallowed unnoticed (Python's own
    handler raises where the signal lands, and :func:`sigint_guard` re-raises),
    and the probe is always False.

    Returns
    -------
    callable
        ``probe() -> bool``, True once that latch has seen a SIGINT.
    """
    handler: Any = signal.getsignal(signal.SIGINT)
    if hasattr(handler, "hit") and hasattr(handler, "previous"):
        return lambda: handler.hit
    return lambda: False


def raise_if_interrupted(message: str = "interrupted") -> None:
    """Raise ``KeyboardInterrupt(message)`` if :func:`interrupt_pending`.

    Raises
    ------
    KeyboardInterrupt
        If a latch has seen a SIGINT (e.g. one a native call swallowed).
    """
    if interrupt_pending():
        raise KeyboardInterrupt(message)


def _replaceable_handler() -> Any:
    """The SIGINT handler a latch may replace now, or None.

    None outside the main thread (where handlers cannot be set) and when SIGINT
    is ignored or has its default action: a block then runs unguarded.
    """
    if threading.current_thread() is not threading.main_thread():
        return None
    previous = signal.getsignal(signal.SIGINT)
    return previous if callable(previous) else None


@contextlib.contextmanager
def sigint_guard() -> Iterator[None]:
    """Raise, when the block ends, a SIGINT that arrived during it.

    The previous handler still runs when the signal arrives (so a solver
    that checks for interrupts aborts as it would). If the block raises an
    exception after the signal (CasADi may turn the interrupt into a
    ``RuntimeError`` or a ``SystemError``), ``KeyboardInterrupt`` replaces it,
    so that a caller's ``except RuntimeError`` cannot take the interrupt for
    a failed solve. Outside the main thread (where signal handlers cannot be
    set) and when SIGINT is ignored or has its default action, the block runs
    unguarded.

    Raises
    ------
    KeyboardInterrupt
        When the block ends, if SIGINT arrived during it.
    """
    previous = _replaceable_handler()
    if previous is None:
        yield
        return
    latch = SigintLatch(previous)
    signal.signal(signal.SIGINT, latch)
    try:
        yield
    except Exception as exc:
        if latch.hit:
            raise KeyboardInterrupt("interrupted during a native solve") from exc
        raise
    finally:
        signal.signal(signal.SIGINT, previous)
    if latch.hit:
        raise KeyboardInterrupt("interrupted during a native solve")


@contextlib.contextmanager
def sigint_deferred() -> Iterator[None]:
    """Hold a SIGINT that arrives during the block until the block ends, then handle it.

    For a block that must not stop half-way (starting a cluster that only a
    finished constructor can close again): the signal is noted, not acted
    on, and the previous handler runs with it when the block ends (Python's
    own handler then raises ``KeyboardInterrupt`` there). Outside the main
    thread and when SIGINT is ignored or default, the block runs as is.
    """
    previous = _replaceable_handler()
    if previous is None:
        yield
        return
    latch = SigintLatch(None)  # notes the signal, runs nothing
    signal.signal(signal.SIGINT, latch)
    try:
        yield
    finally:
        signal.signal(signal.SIGINT, previous)
    if latch.hit:
        previous(signal.SIGINT, None)
