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

A command-line process runs under one :class:`CommandSigint` from its first
statement to its exit, and leaves through :func:`exit_interrupted` after a
Ctrl-C: that also clears CPython's record of a ``KeyboardInterrupt`` that
ended a string ``exec``/``eval`` (dataclasses and scipy's imports run such
code), which would otherwise make ``python -m`` kill itself with SIGINT at
exit even though the interrupt was caught.
"""

from __future__ import annotations

import contextlib
import signal
import threading
from typing import Any, Callable, Iterator, NoReturn

__all__ = ["CommandSigint", "SigintLatch", "exit_interrupted", "interrupt_pending", "interrupt_probe",
           "raise_if_interrupted", "sigint_deferred", "sigint_guard"]

#: The exit status of a process stopped by Ctrl-C (128 + SIGINT, the shells' convention).
EXIT_INTERRUPTED = 130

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


class CommandSigint:
    """The SIGINT handler of a command-line process, from its first statement to its exit.

    The first SIGINT raises ``KeyboardInterrupt`` (as Python's own handler
    does) and is noted in ``hit``, so that the interrupt is not lost when
    native code swallows that exception (:func:`interrupt_pending` finds it
    through ``hit`` and ``previous``). Later SIGINTs are only noted: the
    clean-up of the first (staged folders removed, Dask's cluster closed) then
    runs to its end without a traceback. Once :meth:`disarm` ed (the command
    has ended, the interpreter is closing), a SIGINT is only noted too, so
    that none can raise inside an exit handler.

    Parameters
    ----------
    previous : callable or int or None
        The handler replaced, put back by :meth:`uninstall`.

    Attributes
    ----------
    hit : bool
        True once a SIGINT arrived.
    armed : bool
        Whether the first SIGINT raises ``KeyboardInterrupt``.
    """

    __slots__ = ("armed", "hit", "previous")

    def __init__(self, previous: Any) -> None:
        self.previous = previous
        self.hit = False
        self.armed = True

    def __call__(self, signum: int, frame: Any) -> None:
        if self.hit or not self.armed:
            self.hit = True
            return
        self.hit = True
        raise KeyboardInterrupt

    def disarm(self) -> None:
        """From now on, note a SIGINT without raising."""
        self.armed = False

    @staticmethod
    def current() -> "CommandSigint | None":
        """The handler installed now, if it is a :class:`CommandSigint`."""
        handler = signal.getsignal(signal.SIGINT)
        return handler if isinstance(handler, CommandSigint) else None

    @classmethod
    def install(cls) -> "CommandSigint | None":
        """Install a new handler in place of Python's; None where SIGINT is ignored, default or not ours to set."""
        previous = _replaceable_handler()
        if previous is None:
            return None  # ignored (a background job), default, or not the main thread: keep it so
        handler = cls(previous)
        signal.signal(signal.SIGINT, handler)
        return handler

    @staticmethod
    def uninstall(handler: "CommandSigint | None") -> None:
        """Put back the handler that ``handler`` replaced (for a caller in a process that goes on)."""
        if handler is not None and signal.getsignal(signal.SIGINT) is handler:
            signal.signal(signal.SIGINT, handler.previous)


def exit_interrupted() -> NoReturn:
    """Leave the process with status 130 after a Ctrl-C (the caller has told the user).

    CPython notes a ``KeyboardInterrupt`` that ends code run by ``exec`` or
    ``eval`` of a string, even when a caller catches it, and ``python -m``
    then ends by killing itself with SIGINT instead of exiting with the
    status asked for. Such code runs wherever a dataclass or a named tuple
    is created (and in scipy's imports), so a Ctrl-C during an import lands
    in it now and then. Each string ``exec`` starts by clearing that note,
    so an empty one here, after the last ``KeyboardInterrupt`` (the command's
    handler raises only once), clears the note of any earlier one.

    Raises
    ------
    SystemExit
        Always, with code 130.
    """
    exec("", {})  # noqa: S102 - a constant empty string: clears the note, see above
    raise SystemExit(EXIT_INTERRUPTED)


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
    on, and the previous handler runs with it when the block ends, normally
    or not (Python's own handler, or the command's, then raises
    ``KeyboardInterrupt`` there, in place of any error the block raised:
    an error that follows a Ctrl-C is taken for it). Outside the main thread
    and when SIGINT is ignored or default, the block runs as is.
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
