"""External disturbances acting on the plant: wind gusts (paper §4.4).

A :class:`GustEvent` is a vector ``d`` that acts during the half-open time
interval ``[start, start + duration)``. A :class:`Disturbance` is a set of
gusts and the way they act on the vehicle:

``mode="acceleration"`` (default)
    ``d`` is an acceleration (m/s²) and the external force is
    ``F_ext = m d``. This is the interpretation in force for the paper's
    ambiguous "m/s" unit (docs/interpretations.md, "Gusts").
``mode="drag"``
    ``d`` is a wind velocity (m/s) and ``F_ext = k_d (v_wind − v)`` with the
    linear drag coefficient ``k_d`` (N·s/m), while a gust is active. Outside
    gusts ``F_ext = 0`` (not ``−k_d v``): the prediction model has no drag, so
    a gust-free run stays identical to the nominal one.

Overlapping gusts superpose (their vectors add). Because the intervals are
half-open, a fixed-step RK4 integrator whose grid contains the gust start and
end integrates the piecewise-constant schedule exactly (the stage weight lost
at the end of the gust is gained at its start).

The plants do not evaluate gusts themselves: per controller period,
:func:`quadmpc.quadrotor.plants.forcing.disturbance_inputs` resamples the schedule onto
the inner steps with :meth:`Disturbance.integrate` (acceleration mode: the
exact impulse of each step), :meth:`Disturbance.vector_at` and
:meth:`Disturbance.active_at` (drag mode: the wind at each step's midpoint).

This module is data only (numpy); it imports no solver.
"""

from __future__ import annotations

from dataclasses import dataclass, field
from types import MappingProxyType
from typing import Any, ClassVar, Mapping, Sequence

import numpy as np

from quadmpc.engine.validation import FieldError, Int, OneOf, Real, Spec, Vector, check_fields
from quadmpc.quadrotor.names import DISTURBANCE_MODES, GUST_PRESET_NAMES

__all__ = [
    "GUST_PRESET_VECTORS",
    "Disturbance",
    "GustEvent",
    "gust_preset",
    "random_gust_storm",
]

#: Gust vectors of the paper's presets (§4.4), m/s² (or m/s in drag mode).
#: A tuple of pairs rather than a dict so that the module holds no mutable state.
#: The names are :data:`~quadmpc.quadrotor.names.GUST_PRESET_NAMES` (those :func:`gust_preset` accepts), in order.
GUST_PRESET_VECTORS: tuple[tuple[str, tuple[float, float, float]], ...] = tuple(zip(GUST_PRESET_NAMES, (
    (0.0, 0.0, 0.0),
    (0.2, 0.1, 0.3),
    (2.0, 0.1, 1.0),
), strict=True))


# Field specs (see :mod:`quadmpc.engine.validation`).
_START = Real(lo=0.0, unit="s")
_DURATION = Real(lo=0.0, lo_open=True, unit="s")
_VECTOR = Vector(Real(unit="m/s² (or m/s)"), 3)
_DRAG = Real(lo=0.0, lo_open=True, unit="N·s/m")


@dataclass(frozen=True)
class GustEvent:
    """One gust: a constant vector acting during ``[start, start + duration)``.

    Parameters
    ----------
    start : float
        Onset time, s. Valid range: finite, ``>= 0``.
    duration : float
        Length of the gust, s. Valid range: finite, ``> 0``.
    vector : sequence of 3 floats
        Gust vector ``d`` in the world frame (z up): an acceleration in m/s²
        (acceleration mode) or a wind velocity in m/s (drag mode). Valid
        range: 3 finite components. Stored as a tuple of floats.

    Raises
    ------
    ValueError
        Naming the offending parameter and its valid range.
    """

    start: float
    duration: float
    vector: tuple[float, float, float]

    #: Valid values of each field (see :mod:`quadmpc.engine.validation`).
    FIELD_SPECS: ClassVar[Mapping[str, Spec]] = MappingProxyType(
        {"start": _START, "duration": _DURATION, "vector": _VECTOR}
    )

    def __post_init__(self) -> None:
        # Normalised, hashable storage (the dataclass is frozen).
        check_fields(self, **self.FIELD_SPECS)

    @property
    def end(self) -> float:
        """End of the gust, s (exclusive)."""
        return self.start + self.duration

    def active(self, t: float) -> bool:
        """Whether the gust acts at time ``t`` (s): ``start <= t < end``."""
        return self.start <= t < self.end

    def to_dict(self) -> dict[str, Any]:
        """JSON-serialisable description ``{"start", "duration", "vector"}``."""
        return {"start": self.start, "duration": self.duration, "vector": list(self.vector)}

    @classmethod
    def from_dict(cls, data: Mapping[str, Any]) -> "GustEvent":
        """Inverse of :meth:`to_dict`."""
        return cls(start=data["start"], duration=data["duration"], vector=tuple(data["vector"]))


@dataclass(frozen=True)
class Disturbance:
    """External-force settings: a set of gusts and how they act.

    Parameters
    ----------
    gusts : tuple of GustEvent, default ()
        The gusts (any order; overlapping gusts add). A list is accepted and
        stored as a tuple.
    mode : {"acceleration", "drag"}, default "acceleration"
        ``"acceleration"``: ``F_ext = m d(t)``. ``"drag"``: ``d(t)`` is a wind
        velocity and ``F_ext = k_d (d(t) − v)`` while a gust is active, 0
        otherwise.
    drag_coefficient : float, default 0.5
        Linear drag coefficient ``k_d``, N·s/m, used in drag mode only. Valid
        range: finite, ``> 0``.

    Raises
    ------
    ValueError
        Naming the offending parameter and its valid range.
    """

    gusts: tuple[GustEvent, ...] = ()
    mode: str = "acceleration"
    drag_coefficient: float = 0.5
    #: Valid values of the scalar fields (see :mod:`quadmpc.engine.validation`).
    FIELD_SPECS: ClassVar[Mapping[str, Spec]] = MappingProxyType(
        {"mode": OneOf(DISTURBANCE_MODES), "drag_coefficient": _DRAG}
    )
    # Packed copies of the gust data for fast evaluation (derived, not compared).
    _starts: np.ndarray = field(init=False, repr=False, compare=False)
    _ends: np.ndarray = field(init=False, repr=False, compare=False)
    _vectors: np.ndarray = field(init=False, repr=False, compare=False)

    def __post_init__(self) -> None:
        if isinstance(self.gusts, GustEvent):
            raise ValueError("Disturbance.gusts must be a sequence of GustEvent, got one GustEvent")
        try:
            gusts = tuple(self.gusts)
        except TypeError:
            raise ValueError(
                f"Disturbance.gusts must be a sequence of GustEvent, got {self.gusts!r}"
            ) from None
        for i, gust in enumerate(gusts):
            if not isinstance(gust, GustEvent):
                raise ValueError(
                    f"Disturbance.gusts[{i}] must be a GustEvent, got {type(gust).__name__}"
                )
        check_fields(self, **self.FIELD_SPECS)
        object.__setattr__(self, "gusts", gusts)
        starts = np.array([g.start for g in gusts], dtype=float)
        ends = np.array([g.end for g in gusts], dtype=float)
        vectors = np.array([g.vector for g in gusts], dtype=float).reshape(len(gusts), 3)
        for arr in (starts, ends, vectors):
            arr.setflags(write=False)
        object.__setattr__(self, "_starts", starts)
        object.__setattr__(self, "_ends", ends)
        object.__setattr__(self, "_vectors", vectors)

    # ------------------------------------------------------------------ queries
    # The plant's forcing (quadmpc.quadrotor.plants.forcing.disturbance_inputs) is built
    # from these three queries only: they are the one implementation of the
    # gust schedule.
    def _activity(self, t: Any) -> tuple[np.ndarray, np.ndarray]:
        """``t`` as a float array and the (n, G) mask of ``start <= t < end`` for each of its n times and G gusts."""
        tt = np.asarray(t, dtype=float)
        flat = tt.reshape(-1)
        return tt, (flat[:, None] >= self._starts[None, :]) & (flat[:, None] < self._ends[None, :])

    def active_at(self, t: Any) -> Any:
        """Whether some gust acts at ``t``: ``start <= t < end`` for at least one gust.

        Parameters
        ----------
        t : float or array_like, shape (n,)
            Times, s.

        Returns
        -------
        bool or numpy.ndarray of bool, shape (n,)
        """
        tt, active = self._activity(t)
        out = active.any(axis=1)
        return bool(out[0]) if tt.ndim == 0 else out.reshape(tt.shape)

    def vector_at(self, t: Any) -> np.ndarray:
        """Gust schedule ``d(t)``: the sum of the vectors of the gusts active at ``t``.

        Parameters
        ----------
        t : float or array_like, shape (n,)
            Times, s.

        Returns
        -------
        numpy.ndarray, shape (3,) for scalar ``t`` or (n, 3)
            An acceleration in m/s² in acceleration mode (``F_ext/m``), the
            wind velocity in m/s in drag mode.
        """
        # The (n, G) activity mask, then a matrix product sums the active vectors.
        tt, active = self._activity(t)
        out = active.astype(float) @ self._vectors
        return out.reshape(3) if tt.ndim == 0 else out.reshape(tt.shape + (3,))

    def integrate(self, t0: Any, t1: Any) -> np.ndarray:
        """Exact integral ``∫_{t0}^{t1} d(t) dt`` of the schedule.

        In acceleration mode this is the velocity change the gusts impart,
        m/s (``∫ F_ext/m dt``); in drag mode it is in m (wind displacement).

        Parameters
        ----------
        t0, t1 : float or array_like, shape (n,)
            Integration limits, s, ``t0 <= t1`` (elementwise).

        Returns
        -------
        numpy.ndarray, shape (3,) for scalar limits or (n, 3)
        """
        lo = np.asarray(t0, dtype=float)
        hi = np.asarray(t1, dtype=float)
        if lo.shape != hi.shape:
            raise ValueError(f"integrate requires t0 and t1 of one shape, got {lo.shape} and {hi.shape}")
        if np.any(hi < lo):
            raise ValueError(f"integrate requires t0 <= t1, got t0={t0!r}, t1={t1!r}")
        a, b = lo.reshape(-1, 1), hi.reshape(-1, 1)
        overlap = np.clip(np.minimum(self._ends[None, :], b) - np.maximum(self._starts[None, :], a), 0.0, None)
        out = overlap @ self._vectors
        return out.reshape(3) if lo.ndim == 0 else out.reshape(lo.shape + (3,))

    def overlaps(self, t0: float, t1: float) -> bool:
        """Whether some gust acts during ``[t0, t1)`` (s): the cheap test before resampling."""
        return bool(np.any((self._starts < t1) & (self._ends > t0)))

    # ------------------------------------------------------------ serialisation
    def to_dict(self) -> dict[str, Any]:
        """JSON-serialisable description (stored in ``SimResult.info``)."""
        return {
            "mode": self.mode,
            "drag_coefficient": self.drag_coefficient,
            "gusts": [g.to_dict() for g in self.gusts],
        }

    @classmethod
    def from_dict(cls, data: Mapping[str, Any]) -> "Disturbance":
        """Inverse of :meth:`to_dict`."""
        return cls(
            gusts=tuple(GustEvent.from_dict(g) for g in data.get("gusts", ())),
            mode=data.get("mode", "acceleration"),
            drag_coefficient=data.get("drag_coefficient", 0.5),
        )


def gust_preset(
    name: str,
    times: Sequence[float] = (10.0, 15.0, 20.0),
    duration: float = 0.2,
    *,
    mode: str = "acceleration",
    drag_coefficient: float = 0.5,
) -> Disturbance:
    """The paper's gust scenarios (paper §4.4).

    Parameters
    ----------
    name : {"none", "small", "strong"}
        ``"small"``: ``d = [0.2, 0.1, 0.3]``; ``"strong"``: ``d = [2, 0.1, 1]``
        (m/s² in acceleration mode, m/s in drag mode); ``"none"``: no gusts.
    times : sequence of float, default (10, 15, 20)
        Gust onsets, s, each ``>= 0``.
    duration : float, default 0.2
        Length of each gust, s, ``> 0``.
    mode : {"acceleration", "drag"}, default "acceleration"
        See :class:`Disturbance`.
    drag_coefficient : float, default 0.5
        ``k_d`` in N·s/m (drag mode), ``> 0``.

    Returns
    -------
    Disturbance

    Raises
    ------
    ValueError
        Unknown ``name`` or invalid times/duration.
    """
    vectors = dict(GUST_PRESET_VECTORS)
    name = OneOf(GUST_PRESET_NAMES).check("gust preset name", name)
    if name == "none":
        return Disturbance(gusts=(), mode=mode, drag_coefficient=drag_coefficient)
    gusts = tuple(GustEvent(start=t, duration=duration, vector=vectors[name]) for t in times)
    return Disturbance(gusts=gusts, mode=mode, drag_coefficient=drag_coefficient)


def random_gust_storm(
    seed: int,
    duration: float,
    rate: float,
    max_magnitude: float,
    *,
    start: float = 0.0,
    gust_duration: tuple[float, float] = (0.1, 0.5),
    mode: str = "acceleration",
    drag_coefficient: float = 0.5,
) -> Disturbance:
    """Many random gusts, reproducible from ``seed``.

    Onsets follow a Poisson process of intensity ``rate`` on
    ``[start, start + duration)``; each gust lasts a time drawn uniformly in
    ``gust_duration``, points in a direction uniform on the sphere and has a
    magnitude uniform in ``[0, max_magnitude]``. Gusts may overlap (they add).

    Parameters
    ----------
    seed : int
        Seed of :func:`numpy.random.default_rng`; same seed, same storm.
    duration : float
        Length of the window in which gusts start, s, ``> 0``.
    rate : float
        Mean number of gusts per second, 1/s, ``>= 0``.
    max_magnitude : float
        Largest gust magnitude, m/s² (or m/s in drag mode), ``>= 0``.
    start : float, default 0.0
        Beginning of the window, s, ``>= 0``.
    gust_duration : (float, float), default (0.1, 0.5)
        Range of each gust's length, s, ``0 < low <= high``.
    mode, drag_coefficient
        See :class:`Disturbance`.

    Returns
    -------
    Disturbance
        Gusts sorted by onset.
    """
    where = "random_gust_storm"
    seed = Int(lo=0).check(f"{where} seed", seed)
    duration = _DURATION.check(f"{where} duration", duration)
    rate = Real(lo=0.0, unit="1/s").check(f"{where} rate", rate)
    max_magnitude = Real(lo=0.0, unit="m/s² (or m/s)").check(f"{where} max_magnitude", max_magnitude)
    start = _START.check(f"{where} start", start)
    low, high = Vector(_DURATION, 2).check(f"{where} gust_duration", gust_duration)
    if low > high:
        raise FieldError(
            f"{where} gust_duration",
            f"{where} gust_duration must satisfy 0 < low <= high s, got {gust_duration!r}",
        )
    rng = np.random.default_rng(int(seed))
    count = int(rng.poisson(rate * duration))
    # Given the count, Poisson onsets are i.i.d. uniform on the window.
    onsets = np.sort(start + duration * rng.random(count))
    lengths = rng.uniform(low, high, size=count)
    directions = rng.normal(size=(count, 3))
    norms = np.linalg.norm(directions, axis=1, keepdims=True)
    # A zero normal draw has probability 0; guard the division anyway.
    directions = np.divide(directions, norms, out=np.zeros_like(directions), where=norms > 0)
    magnitudes = max_magnitude * rng.random(count)
    gusts = tuple(
        GustEvent(start=float(t0), duration=float(dt), vector=tuple(mag * d))
        for t0, dt, mag, d in zip(onsets, lengths, magnitudes, directions)
    )
    return Disturbance(gusts=gusts, mode=mode, drag_coefficient=drag_coefficient)
