"""A long phase's progress in one short line at a time, so that no command is silent for seconds.

A flight shows its progress bar; what comes before and after it (sampling
the reference at every instant, writing the results, drawing the figures)
takes seconds only for long runs. :class:`Heartbeat` logs such a phase on the
``quadmpc`` logger (the command line shows it on stderr at INFO): nothing in
its first :data:`QUIET_S` seconds, so that a short run stays quiet, then a
line at most every :data:`EVERY_S` seconds, each saying what is being done
and how far it is. A phase made of pieces calls it between them; one opaque
call (a compressed write, a figure) runs inside :func:`during`, whose
heartbeat ticks from a thread of its own.
"""

from __future__ import annotations

import contextlib
import logging
import threading
import time
from typing import Callable, Iterator

__all__ = ["EVERY_S", "Heartbeat", "QUIET_S", "chunks", "during"]

#: A phase shorter than this says nothing, s.
QUIET_S = 1.0
#: Shortest time between two lines of a phase, s.
EVERY_S = 1.0

_LOG = logging.getLogger("quadmpc.progress")


class Heartbeat:
    """Progress of one phase on the ``quadmpc`` logger, rate-limited.

    Parameters
    ----------
    what : str
        The phase in words (``"sampling the reference at 1,000,001 instants"``).
    log : callable, optional
        Where lines go, default the ``quadmpc.progress`` logger at INFO.
    clock : callable, optional
        Monotonic seconds, default :func:`time.monotonic` (a test's fake clock).

    Notes
    -----
    Call it as ``beat(done, total)`` between pieces of the work; a line is
    logged when :data:`QUIET_S` seconds have passed since the phase began and
    :data:`EVERY_S` since the last line.
    """

    __slots__ = ("what", "_log", "_clock", "_next", "_t0", "lines")

    def __init__(self, what: str, log: Callable[[str], None] | None = None,
                 clock: Callable[[], float] = time.monotonic) -> None:
        self.what = what
        self._log = _LOG.info if log is None else log
        self._clock = clock
        self._t0 = clock()
        self._next = self._t0 + QUIET_S
        self.lines = 0

    def __call__(self, done: int | None = None, total: int | None = None) -> None:
        now = self._clock()
        if now < self._next:
            return
        self._next = now + EVERY_S
        self.lines += 1
        share = f" ({100.0 * done / total:.0f} %)" if done is not None and total else ""
        self._log(f"{self.what}{share}, {now - self._t0:.0f} s ...")


def chunks(n: int, size: int) -> list[tuple[int, int]]:
    """``[(0, size), (size, 2 size), ..., (., n)]``: the pieces of a long phase of ``n`` items."""
    return [(lo, min(lo + size, n)) for lo in range(0, n, size)] or [(0, 0)]


@contextlib.contextmanager
def during(what: str, log: Callable[[str], None] | None = None) -> Iterator[Heartbeat]:
    """A :class:`Heartbeat` of ``what`` that ticks every :data:`EVERY_S` s from a daemon thread while the block runs.

    For one long call that cannot report itself (``np.savez_compressed``, a
    matplotlib figure, a CasADi evaluation); the block may call the beat too.
    Nothing is logged if the block ends within :data:`QUIET_S` s.
    """
    beat = Heartbeat(what, log=log)
    done = threading.Event()

    def tick() -> None:
        while not done.wait(EVERY_S / 4):
            beat()

    thread = threading.Thread(target=tick, name="quadmpc-heartbeat", daemon=True)
    thread.start()
    try:
        yield beat
    finally:
        done.set()
        thread.join()
