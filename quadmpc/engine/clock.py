"""The update grid of a controller: ``step(t, x)`` at a time off it, or before the last update, is refused.

A controller moves its prediction on by one update period Δt per update (the
warm start, the continuation, ζ_aux's integrator): it is right only at the
times ``t0 + k·Δt`` of its grid, in order. :class:`UpdateClock` holds that
grid and the last update's time; the quadrotor controllers
(:class:`quadmpc.quadrotor.controller.Controller`) and the examples' engine
controller (:class:`quadmpc.engine.closed_loop.EngineController`) check every
update against it. A grid time may repeat (another update at the same
instant) or be skipped (a late update): the controller then solves at the
measured state and the given time, which it can. A non-finite time is left to
the controller: it is a bad measurement, answered by its fallback.
"""

from __future__ import annotations

import math
import numbers

__all__ = ["GRID_TOLERANCE", "UpdateClock"]

#: Largest distance from a grid time, in update periods, still taken as that grid time (the
#: simulators' times k·Δt carry rounding of ~1e-12 periods).
GRID_TOLERANCE = 1e-6


class UpdateClock:
    """The grid ``t0 + k·Δt`` (s) of one controller's updates and the time of its last update.

    Parameters
    ----------
    owner : str
        How messages name the controller's update (``"CgmresController.step"``).

    Notes
    -----
    :meth:`start` at every reset, then :meth:`check` at every update.
    Without a period (``dt`` None) only the order of the times is checked.
    """

    __slots__ = ("owner", "t0", "dt", "last")

    def __init__(self, owner: str) -> None:
        self.owner = owner
        self.t0: float | None = None
        self.dt: float | None = None
        self.last: float | None = None

    def start(self, t0: float, dt: float | None) -> None:
        """A new run at ``t0`` (s, finite) with update period ``dt`` (s, > 0, or None)."""
        self.t0 = float(t0)
        self.dt = None if dt is None else float(dt)
        self.last = None

    def check(self, t) -> None:
        """Refuse an update at ``t`` (s) before the last one or off the grid; note it otherwise.

        Raises
        ------
        ValueError
            Naming ``t``, the last update's time (or the reset time ``t0``)
            and the grid ``t0 + k·Δt``.
        """
        t0 = self.t0
        if t0 is None:
            return  # not reset: the controller says so
        if type(t) is not float:  # this runs at every update: a float skips the ABC check, numpy's is converted
            if not isinstance(t, float) and (isinstance(t, bool) or not isinstance(t, numbers.Real)):
                return  # not a time: the controller's own checks
            t = float(t)
        if not math.isfinite(t):
            return
        last = self.last
        if t < (t0 if last is None else last):
            last, what = (t0, "its reset at t0") if last is None else (last, "its last update at t")
            raise ValueError(f"{self.owner} at t = {t:.10g} s is before {what} = {last:.10g} s: time must not "
                             "run backwards (reset(t0, x0) starts a new run)")
        dt = self.dt
        if dt is not None:
            k = (t - t0) / dt
            if abs(k - round(k)) > GRID_TOLERANCE:
                raise ValueError(
                    f"{self.owner} at t = {t:.10g} s is off its update grid t0 + k·Δt = {self.t0:.10g} + "
                    f"k·{self.dt:.10g} s (k = {k:.6g}): the controller moves its prediction on by Δt per update, "
                    "so update at the grid's times (or reset at t to start a new grid)")
        self.last = t
