"""The one controller interface every controller of quadmpc implements.

Controllers are built from frozen settings, ``reset(t0, x0)`` before a run,
then ``step(t, x)`` once per control period returns the world force to apply.
Every update leaves a record (‖F‖, iterations, fallback code, horizon,
update time) that the simulator collects through ``records()``. A controller
never returns a non-finite input or one outside its box; when it cannot
compute one it falls back to a safe law and says so in the record's
``fallback`` code (see :mod:`quadmpc.quadrotor.results`). An update at a time
before the last one, or off the grid ``t0 + k·Δt`` of the reset time and
the control period, is refused with a ValueError (:mod:`quadmpc.engine.clock`).
"""

from __future__ import annotations

import abc
import functools

import numpy as np

from quadmpc.engine.clock import UpdateClock
from quadmpc.engine.recording import RecordBuffer
from quadmpc.engine.validation import check_start_time
from quadmpc.quadrotor.results import UpdateRecords
from quadmpc.engine.records import FALLBACK_DIVERGED, FALLBACK_LYAPUNOV, FALLBACK_NONE, FALLBACK_NONFINITE


def validate_state(x0, name: str = "x0") -> np.ndarray:
    """Check a (6,) state [p; v] (m, m/s) and return it as a float array.

    Raises
    ------
    ValueError
        Wrong shape or non-finite entries.
    """
    arr = np.asarray(x0, dtype=float)
    if arr.shape != (6,):
        raise ValueError(f"{name} must be the (6,) state [p; v] in m and m/s, got shape {arr.shape}")
    if not np.all(np.isfinite(arr)):
        raise ValueError(f"{name} must be finite, got {arr.tolist()}")
    return arr


def validate_reset(t0, x0) -> tuple[float, np.ndarray]:
    """Check the arguments of ``reset(t0, x0)``: the start time (s) first, then the (6,) state.

    The time is checked first so that a call in the other order,
    ``reset(x0, t0)``, is refused naming ``t0`` rather than the state.

    Returns
    -------
    t0 : float
        Start time, s.
    x0 : (6,) array
        State [p; v], m and m/s.

    Raises
    ------
    ValueError
        ``t0`` not a finite real scalar, or ``x0`` not a finite (6,) state.
    """
    return check_start_time(t0), validate_state(x0)


class Controller(abc.ABC):
    """Abstract controller.

    Attributes
    ----------
    name : str
        Registry name (e.g. ``"improved"``).
    dt : float
        Control period in s.
    u_min, u_max : (3,) arrays
        Box of the applied world force in N.
    model_vehicle : quadmpc.quadrotor.vehicle.Vehicle or None
        The vehicle the controller was built for (set by
        :func:`quadmpc.quadrotor.controllers.make_controller`; recorded in
        results as ``model_vehicle``); None when not known.

    Notes
    -----
    ``reset(t0, x0)`` takes the time first, as ``step(t, x)`` and the
    engine's ``reset(t0, x0, ...)`` / ``update(t, x, ...)`` do, and ``t0`` is
    required (no default) in every reset of quadmpc: a default would have to
    follow ``x0``, and a call in the old order ``reset(x0, t0)`` is refused
    with a ValueError naming ``t0`` (see :func:`validate_reset`).
    """

    name: str = "controller"
    model_vehicle = None

    def __init_subclass__(cls, **kwargs) -> None:
        # Every controller's reset and step check the update grid here, once, outside the timed update.
        super().__init_subclass__(**kwargs)
        if "reset" in cls.__dict__ and not getattr(cls.__dict__["reset"], "__isabstractmethod__", False):
            cls.reset = _starts_clock(cls.__dict__["reset"])
        if "step" in cls.__dict__ and not getattr(cls.__dict__["step"], "__isabstractmethod__", False):
            cls.step = _checks_clock(cls.__dict__["step"])

    def __init__(self) -> None:
        self._records = RecordBuffer()

    def _configure(self, dt: float, u_min, u_max, hover_force: float) -> None:
        """Record the control period (s), the force box (N) and the safe hover input.

        Every controller calls this once at construction; the box arrays are
        read-only so that no caller can widen a controller's bounds.
        """
        self._dt = float(dt)
        self._u_min = np.array(u_min, dtype=float)
        self._u_max = np.array(u_max, dtype=float)
        self._hover = np.clip(np.array([0.0, 0.0, hover_force]), self._u_min, self._u_max)
        for a in (self._u_min, self._u_max, self._hover):
            a.setflags(write=False)

    @property
    def dt(self) -> float:
        """Control period in s."""
        return self._dt

    @property
    def u_min(self) -> np.ndarray:
        """(3,) lower bound of the applied force, N."""
        return self._u_min

    @property
    def u_max(self) -> np.ndarray:
        """(3,) upper bound of the applied force, N."""
        return self._u_max

    @property
    def hover_input(self) -> np.ndarray:
        """(3,) the bounded hover force m g e3 (N): the safe law without a usable state."""
        return self._hover

    @abc.abstractmethod
    def reset(self, t0: float, x0) -> None:
        """Prepare a run at time ``t0`` (s, finite) from state ``x0`` (6,) [p; v]; clears the records.

        Implementations check both with :func:`validate_reset` first
        (ValueError naming ``t0`` or ``x0``).
        """

    @abc.abstractmethod
    def step(self, t: float, x) -> np.ndarray:
        """One control update at time ``t`` (s) and measured state ``x`` (6,).

        ``t`` is a time of the grid ``t0 + k·Δt`` (``t0`` of the last reset,
        Δt = :attr:`dt`), not before the last update's; it may repeat or skip
        grid times. Otherwise a ValueError names ``t``, the last time and the
        grid, before anything is computed. A non-finite ``t`` is a bad
        measurement: the fallback answers it.

        Returns
        -------
        u : (3,) array
            World force to apply over the next period, N; finite and inside the box.
        """

    def records(self) -> UpdateRecords:
        """Per-update records since the last ``reset``."""
        return self._records.freeze()

    def describe(self) -> dict:
        """JSON-serialisable description (name, settings) for result files."""
        return {"controller": self.name}


class WrappingController(Controller):
    """A controller around another one, :attr:`inner`: its name, model vehicle, period, box and hover input
    are the inner controller's unless a subclass narrows them (the fault wrappers, the latency compensation).

    Parameters
    ----------
    inner : Controller
        The controller that computes the input.

    Raises
    ------
    ValueError
        ``inner`` is not a :class:`Controller`.
    """

    def __init__(self, inner: Controller) -> None:
        super().__init__()
        if not isinstance(inner, Controller):
            raise ValueError(f"inner must be a quadmpc Controller, got {type(inner).__name__}")
        self.inner = inner
        self.name = inner.name
        self.model_vehicle = getattr(inner, "model_vehicle", None)

    @property
    def dt(self) -> float:
        """Control period of the inner controller, s."""
        return self.inner.dt

    @property
    def u_min(self) -> np.ndarray:
        """(3,) lower force bound of the inner controller, N."""
        return self.inner.u_min

    @property
    def u_max(self) -> np.ndarray:
        """(3,) upper force bound of the inner controller, N."""
        return self.inner.u_max

    @property
    def hover_input(self) -> np.ndarray:
        """(3,) the inner controller's safe hover force, N."""
        return self.inner.hover_input


def _clock(controller: Controller) -> UpdateClock:
    clock = controller.__dict__.get("_clock")
    if clock is None:
        clock = controller.__dict__["_clock"] = UpdateClock(f"{type(controller).__name__}.step")
    return clock


def _starts_clock(reset):
    """``reset(t0, x0, ...)`` that starts the controller's update grid at ``t0`` once the reset succeeded."""

    @functools.wraps(reset)
    def wrapped(self, t0, x0, *args, **kwargs):
        out = reset(self, t0, x0, *args, **kwargs)
        _clock(self).start(check_start_time(t0), getattr(self, "dt", None))
        return out

    return wrapped


def _checks_clock(step):
    """``step(t, x)`` refused before the last update or off the grid (:class:`~quadmpc.engine.clock.UpdateClock`)."""

    @functools.wraps(step)
    def wrapped(self, t, x, *args, **kwargs):
        _clock(self).check(t)
        return step(self, t, x, *args, **kwargs)

    return wrapped
