"""Controller wrappers that inject sensor and actuator faults (used by :mod:`quadmpc.experiments.faults`).

:class:`SensorFault` alters what the inner controller sees, :class:`ActuatorSaturation`
what it commands; neither changes the simulator.

Every wrapper is a last line of defence against NaN: if the inner output is
non-finite (the inner controllers already guarantee it never is) the wrapper
applies the hover force clipped to its box and records fallback code 2 for
that update, so no NaN ever reaches the plant.
"""

from __future__ import annotations

from typing import Optional

import numpy as np

from quadmpc.engine.validation import OneOf, Real, Vector
from quadmpc.quadrotor.controller import FALLBACK_NONFINITE, Controller, WrappingController, validate_reset
from quadmpc.quadrotor.params import VehicleParams
from quadmpc.quadrotor.results import UpdateRecords

__all__ = ["FAULT_DURATION", "FAULT_START", "FORCE_BOUND", "SENSOR_FAULT_KINDS", "SENSOR_FAULT_KIND",
           "ActuatorSaturation", "SensorFault"]

#: Kinds of :class:`SensorFault`.
SENSOR_FAULT_KINDS: tuple[str, ...] = ("nan", "frozen")

# Slack on the fault window bounds, s: control instants are k·Δt computed in
# floating point, so t = 10 may arrive as 9.999999999999998 (same slack as
# the metrics' after-5-s window in quadmpc.quadrotor.results).
_TIME_SLACK = 1e-9

# Field specs (see :mod:`quadmpc.engine.validation`), shared with the fault specs of quadmpc.experiments.faults.
#: Start of a fault window, s.
FAULT_START = Real(lo=0.0, unit="s")
#: Length of a fault window (or of a scenario), s.
FAULT_DURATION = Real(lo=0.0, lo_open=True, unit="s")
#: One side of a saturation box, N per axis (±inf: that side stays at the inner bound).
FORCE_BOUND = Vector(Real(unit="N (±inf: no extra limit)", finite=False), 3)
#: A :class:`SensorFault` kind.
SENSOR_FAULT_KIND = OneOf(SENSOR_FAULT_KINDS)
_HOVER = Real(lo=0.0, lo_open=True, unit="N")


class _FaultWrapper(WrappingController):
    """Common part of the fault wrappers: delegation and the NaN guard.

    Parameters
    ----------
    inner : Controller
        The controller that computes the input.
    hover_force : float
        ``m g`` of the controller's model, N, used by the NaN guard.
    """

    def __init__(self, inner: Controller, hover_force: float) -> None:
        super().__init__(inner)
        self._hover_force = _HOVER.check("hover_force", hover_force)
        # Update indices at which the guard replaced a non-finite inner output
        # (per-instance state, cleared by reset).
        self._guarded: list[int] = []
        self._n_updates = 0

    # The box is the inner one (WrappingController) unless a subclass narrows it; the hover force is clipped to it.
    @property
    def hover_input(self) -> np.ndarray:
        """(3,) the hover force clipped to this wrapper's box, N (the last-resort input)."""
        return np.clip(np.array([0.0, 0.0, self._hover_force]), self.u_min, self.u_max)

    def reset(self, t0: float, x0) -> None:
        """Reset the inner controller at ``(t0, x0)`` and the wrapper's own state."""
        t0, x0 = validate_reset(t0, x0)
        self.inner.reset(t0, x0)
        self._guarded = []
        self._n_updates = 0

    def _measure(self, t: float, x: np.ndarray) -> np.ndarray:
        """Measurement handed to the inner controller (identity by default)."""
        return x

    def _actuate(self, u: np.ndarray) -> np.ndarray:
        """Force actually applied: the inner output clipped to the wrapper's box."""
        return np.clip(u, self.u_min, self.u_max)

    def step(self, t: float, x) -> np.ndarray:
        """Inner update on the (possibly faulty) measurement, then the actuator model.

        Parameters
        ----------
        t : float
            Time, s.
        x : array_like, shape (6,)
            True measured state [p; v], m and m/s.

        Returns
        -------
        numpy.ndarray, shape (3,)
            Applied world force, N, finite and inside :attr:`u_min`/:attr:`u_max`.
        """
        x = np.asarray(x, dtype=float)
        u = np.asarray(self.inner.step(t, self._measure(t, x)), dtype=float).reshape(-1)
        if u.shape != (3,) or not np.all(np.isfinite(u)):
            # Last line of defence: never let a NaN reach the plant.
            u = self.hover_input.copy()
            self._guarded.append(self._n_updates)
        else:
            u = self._actuate(u)
        self._n_updates += 1
        return u

    def records(self) -> UpdateRecords:
        """The inner records, with fallback code 2 where the guard acted."""
        rec = self.inner.records()
        if not self._guarded:
            return rec
        fields = rec.as_dict()
        fallback = np.array(fields["fallback"], copy=True)
        idx = np.array([i for i in self._guarded if i < fallback.shape[0]], dtype=int)
        fallback[idx] = FALLBACK_NONFINITE
        fields["fallback"] = fallback
        return UpdateRecords(**fields)

    @property
    def guard_count(self) -> int:
        """Updates since ``reset`` at which the NaN guard replaced the inner output."""
        return len(self._guarded)

    def fault_description(self) -> dict:
        """JSON description of this fault (overridden by subclasses)."""
        return {}

    def describe(self) -> dict:
        """The inner description with this fault appended to ``"faults"``."""
        desc = dict(self.inner.describe())
        desc["faults"] = list(desc.get("faults", [])) + [self.fault_description()]
        return desc


class SensorFault(_FaultWrapper):
    """A faulty state measurement during a time window.

    For updates with ``start <= t < start + duration`` (1e-9 s slack for the
    floating-point control instants) the inner controller receives

    * ``kind="nan"``: a measurement of NaN (a dropped sensor), which the
      inner controllers answer with their safe law (fallback code 2);
    * ``kind="frozen"``: the last measurement received before the window (a
      stuck sensor); if the window opens at the first update, the first
      measurement of the window is frozen.

    Parameters
    ----------
    inner : Controller
    kind : {"nan", "frozen"}
    start : float
        Window start, s, finite, ``>= 0``.
    duration : float
        Window length, s, finite, ``> 0``.
    hover_force : float, default VehicleParams().hover_force
        ``m g`` in N for the NaN guard.

    Raises
    ------
    ValueError
        Naming the invalid parameter.
    """

    def __init__(self, inner: Controller, kind: str = "nan", start: float = 10.0, duration: float = 0.5,
                 hover_force: Optional[float] = None) -> None:
        super().__init__(inner, VehicleParams().hover_force if hover_force is None else hover_force)
        self.kind = SENSOR_FAULT_KIND.check("kind", kind)
        self.start = FAULT_START.check("start", start)
        self.duration = FAULT_DURATION.check("duration", duration)
        self._last: Optional[np.ndarray] = None
        self._frozen: Optional[np.ndarray] = None

    def reset(self, t0: float, x0) -> None:
        super().reset(t0, x0)
        self._last = None
        self._frozen = None

    def active(self, t: float) -> bool:
        """Whether the fault acts at time ``t`` (s)."""
        return self.start - _TIME_SLACK <= t < self.start + self.duration - _TIME_SLACK

    def _measure(self, t: float, x: np.ndarray) -> np.ndarray:
        if not self.active(t):
            self._last = x.copy()
            self._frozen = None
            return x
        if self.kind == "nan":
            return np.full(6, np.nan)
        if self._frozen is None:
            self._frozen = (self._last if self._last is not None else x).copy()
        # A copy, so that the inner controller cannot alter the held value.
        return self._frozen.copy()

    def fault_description(self) -> dict:
        return {"fault": "sensor", "kind": self.kind, "start_s": self.start, "duration_s": self.duration}


class ActuatorSaturation(_FaultWrapper):
    """Actuators that saturate inside the controller's box.

    The inner controller computes its input as usual (unaware of the fault);
    the applied force is clipped to ``[u_min, u_max] ∩`` the inner box, which
    :attr:`u_min` / :attr:`u_max` report.

    Parameters
    ----------
    inner : Controller
    u_min, u_max : sequence of 3 float
        Saturation box, N; ``±inf`` leaves that side at the inner bound.
    hover_force : float, default VehicleParams().hover_force
        ``m g`` in N for the NaN guard.

    Raises
    ------
    ValueError
        Wrong shapes, NaN, or an empty intersection with the inner box.
    """

    def __init__(self, inner: Controller, u_min, u_max, hover_force: Optional[float] = None) -> None:
        super().__init__(inner, VehicleParams().hover_force if hover_force is None else hover_force)
        lo = np.maximum(np.array(FORCE_BOUND.check("u_min", u_min)), np.asarray(inner.u_min, dtype=float))
        hi = np.minimum(np.array(FORCE_BOUND.check("u_max", u_max)), np.asarray(inner.u_max, dtype=float))
        if not (np.all(np.isfinite(lo)) and np.all(np.isfinite(hi))):
            raise ValueError(f"u_min/u_max: the saturated box must be finite, got {lo} and {hi}")
        if np.any(lo > hi):
            raise ValueError(
                f"u_min/u_max: the saturation box {lo.tolist()}..{hi.tolist()} N does not intersect "
                f"the inner box {np.asarray(inner.u_min).tolist()}..{np.asarray(inner.u_max).tolist()} N"
            )
        lo.setflags(write=False)
        hi.setflags(write=False)
        self._lo = lo
        self._hi = hi

    @property
    def u_min(self) -> np.ndarray:
        """(3,) lower bound of the saturated box, N."""
        return self._lo

    @property
    def u_max(self) -> np.ndarray:
        """(3,) upper bound of the saturated box, N."""
        return self._hi

    def fault_description(self) -> dict:
        return {"fault": "actuator_saturation", "u_min_N": self._lo.tolist(), "u_max_N": self._hi.tolist()}
