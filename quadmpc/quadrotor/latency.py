"""Delay compensation: the measured (late) state predicted forward with the model and the inputs already sent.

A measurement that arrives at ``t`` describes the vehicle at ``t − L``
(:mod:`quadmpc.quadrotor.measurement`). Since ``t − L`` the controller has
already sent inputs whose effect the measurement cannot show yet; a
controller that acts on the late state corrects errors that its own inputs
are already correcting, which costs phase margin (at 10 ms on rotorpy the
NMPCs fall behind rotorpy's SE3). Compensation keeps a buffer of the commanded
forces with their times and integrates the prediction model over
``[t − L, t)`` with them, exactly (matrix exponential, inputs piecewise
constant, each held from its update instant to the next)::

    ṗ = v,   v̇ = u/m − g e3 − D∘v/m (+ the filter's d̂ and force lag, see below)

:class:`LatencyCompensator` wraps any controller (``smc``, ``se3``, a C/GMRES
controller without the filter) with the point-mass model and known drag;
the offset-free wrapper :class:`quadmpc.quadrotor.estimation.OffsetFreeController`
does the same inside its Kalman filter (the filter runs at ``t − L``, then its
whole state, disturbance and force lag included, is predicted to ``t``).
"""

from __future__ import annotations

import math
from collections import deque
from typing import Any, Optional

import numpy as np

from quadmpc.engine.validation import Real, Vector
from quadmpc.quadrotor.controller import Controller, WrappingController, validate_reset
from quadmpc.quadrotor.names import latency_problem
from quadmpc.quadrotor.params import VehicleParams

__all__ = ["LAG", "LATENCY", "InputBuffer", "LatencyCompensator", "LinearAxisModel", "check_latency"]

#: A compensated latency, s (a scenario bounds it by the horizon N·δ, :func:`check_latency`).
LATENCY = Real(lo=0.0, hi=10.0, unit="s")
#: The force lag of the compensation's model, s.
LAG = Real(lo=0.0, hi=1.0, unit="s")
# Intervals shorter than this (s) carry no input: floating-point rests of k·Δt − L.
_TINY = 1e-12


def check_latency(name: str, latency: Any, horizon: int, step: float) -> float:
    """A latency in [0, N·δ) s, else a ValueError naming ``name`` and the range.

    Parameters
    ----------
    name : str
        How the message names the value (``"latency"``, ``"Scenario.latency"``).
    latency : float
        The latency, s.
    horizon : int
        N of the prediction.
    step : float
        Shooting interval δ, s.
    """
    value = LATENCY.check(name, latency)
    problem = latency_problem(value, horizon, step)
    if problem is not None:
        raise ValueError(f"{name} {problem}")
    return value


class InputBuffer:
    """The forces sent, with their update instants: what acted on the vehicle over a past interval.

    The force sent at ``t_j`` acts from ``t_j`` until the next one is sent;
    before the first one, ``before`` (the hover force) acts.

    Parameters
    ----------
    horizon : float
        How far back intervals are asked for, s (older inputs are dropped).
    before : (3,) array
        The force before the first input sent, N.
    """

    def __init__(self, horizon: float, before: Any) -> None:
        self.horizon = float(horizon)
        self.before = np.asarray(before, dtype=float).copy()
        self._items: deque = deque()

    def clear(self) -> None:
        """Forget every input sent."""
        self._items.clear()

    def push(self, t: float, u: Any) -> None:
        """The force ``u`` (3,), N, sent at ``t`` (s; non-decreasing over calls)."""
        self._items.append((float(t), np.asarray(u, dtype=float).copy()))
        # Keep the newest input older than the horizon: it acts at the start of the oldest interval asked for.
        while len(self._items) > 1 and self._items[1][0] <= t - self.horizon - _TINY:
            self._items.popleft()

    def pieces(self, t_from: float, t_to: float) -> list[tuple[float, np.ndarray]]:
        """The piecewise-constant force over ``[t_from, t_to)``: (duration s, force (3,) N) in time order."""
        out: list[tuple[float, np.ndarray]] = []
        start, force = t_from, self.before
        for t_j, u_j in self._items:
            if t_j <= t_from + _TINY:
                force = u_j
                continue
            if t_j >= t_to - _TINY:
                break
            if t_j - start > _TINY:
                out.append((t_j - start, force))
            start, force = t_j, u_j
        if t_to - start > _TINY:
            out.append((t_to - start, force))
        return out

    def mean(self, t_from: float, t_to: float) -> np.ndarray:
        """The time average of the force over ``[t_from, t_to)``, (3,) N (the one force when it was one)."""
        pieces = self.pieces(t_from, t_to)
        if len(pieces) == 1:
            return pieces[0][1].copy()
        total = sum(d for d, _ in pieces)
        return sum(d * u for d, u in pieces) / total if total > 0.0 else self.before.copy()


class LinearAxisModel:
    """``ξ̇ = A ξ + B a`` per world axis, propagated exactly over input pieces (discretisations cached).

    Parameters
    ----------
    A : (3, n, n) array
        Continuous-time dynamics per axis (x, y, z).
    B : (3, n) array
        Input column per axis; the input is the commanded acceleration
        ``a = u/m − g e3`` (m/s²).
    """

    def __init__(self, A: Any, B: Any) -> None:
        self.A = np.asarray(A, dtype=float)
        self.B = np.asarray(B, dtype=float)
        self._cache: dict[float, tuple[np.ndarray, np.ndarray]] = {}

    def discrete(self, duration: float) -> tuple[np.ndarray, np.ndarray]:
        """Zero-order-hold (Φ (3, n, n), Γ (3, n)) over ``duration`` s."""
        key = round(duration, 12)
        if key not in self._cache:
            n = self.A.shape[1]
            phi, gam = np.zeros_like(self.A), np.zeros_like(self.B)
            for j in range(3):
                M = np.zeros((n + 1, n + 1))
                M[:n, :n] = self.A[j]
                M[:n, n] = self.B[j]
                import scipy.linalg  # loaded where a compensator runs, not where a latency is checked

                E = scipy.linalg.expm(M * duration)
                phi[j], gam[j] = E[:n, :n], E[:n, n]
            if len(self._cache) > 64:  # a fractional latency gives a few durations only; never grow unbounded
                self._cache.clear()
            self._cache[key] = (phi, gam)
        return self._cache[key]

    def propagate(self, xi: Any, pieces: list[tuple[float, np.ndarray]], accel) -> np.ndarray:
        """ξ (3, n) after the input pieces; ``accel(u)`` maps a force (3,) N to the model's input (3,) m/s²."""
        xi = np.array(xi, dtype=float)
        for duration, u in pieces:
            phi, gam = self.discrete(duration)
            xi = np.einsum("jab,jb->ja", phi, xi) + gam * accel(u)[:, None]
        return xi


class LatencyCompensator(WrappingController):
    """A controller that sees its late measurement predicted forward over the latency (module docstring).

    With a force lag τ the model's applied acceleration ``f`` follows the
    commanded one through ``ḟ = (a − f)/τ``; ``f`` at ``t − L`` is itself
    predicted from the forces sent before (open loop, no measurement of it),
    so that the compensation does not credit the vehicle with the effect of
    a command its attitude loop has not delivered yet.

    Parameters
    ----------
    inner : Controller
        The controller that computes the input from the compensated state.
    latency : float
        The latency L compensated, s, in [0, 10] (a scenario bounds it by
        N·δ); 0 = the measurement is passed on unchanged.
    params : VehicleParams, optional
        Mass (kg) and gravity (m/s²) of the prediction; default the paper's.
    drag : sequence of 3 float
        Linear drag D (world x, y, z), N·s/m, in [0, 100]; default 0.
    lag : float
        Time constant τ of the applied force's response to the command, s,
        in [0, 1]; default 0 (the force applies at once).
    """

    def __init__(self, inner: Controller, latency: float, params: Optional[VehicleParams] = None,
                 drag: Any = (0.0, 0.0, 0.0), lag: float = 0.0) -> None:
        super().__init__(inner)
        self.latency = LATENCY.check("latency", latency)
        self.lag = LAG.check("lag", lag)
        self.params = params if params is not None else VehicleParams()
        self.drag = np.array(Vector(Real(lo=0.0, hi=100.0, unit="N·s/m"), 3).check("drag", drag))
        c = self.drag / self.params.mass
        if self.lag > 0.0:
            k = 1.0 / self.lag
            self.model = LinearAxisModel([[[0.0, 1.0, 0.0], [0.0, -c_j, 1.0], [0.0, 0.0, -k]] for c_j in c],
                                         [[0.0, 0.0, k]] * 3)
            self._lag_model = LinearAxisModel([[[-k]]] * 3, [[k]] * 3)
        else:
            self.model = LinearAxisModel([[[0.0, 1.0], [0.0, -c_j]] for c_j in c], [[0.0, 1.0]] * 3)
            self._lag_model = None
        self._g = np.array([0.0, 0.0, self.params.gravity])
        # Older inputs still matter through the lag: keep ~5 τ of them beyond the latency.
        self.buffer = InputBuffer(self.latency + inner.dt + 5.0 * self.lag, inner.hover_input)
        self._f_then = np.zeros((3, 1))
        self._t_then = -math.inf

    def _accel(self, u: np.ndarray) -> np.ndarray:
        return u / self.params.mass - self._g

    def compensate(self, t: float, y: Any) -> np.ndarray:
        """The state at ``t`` predicted from the measurement ``y`` (6,) of ``t − L``, (6,) m and m/s.

        A non-finite measurement is returned unchanged (the inner controller's safe law answers it).
        """
        y = np.asarray(y, dtype=float)
        if self.latency == 0.0 or y.shape != (6,) or not np.all(np.isfinite(y)):
            return y
        then = t - self.latency
        xi = np.stack([y[0:3], y[3:6]], axis=1)  # (3, 2): per axis [p, v]
        if self._lag_model is not None:
            if self._t_then == -math.inf:
                self._t_then = then
            self._f_then = self._lag_model.propagate(self._f_then, self.buffer.pieces(self._t_then, then), self._accel)
            self._t_then = then
            xi = np.concatenate([xi, self._f_then], axis=1)  # (3, 3): [p, v, f]
        xi = self.model.propagate(xi, self.buffer.pieces(then, t), self._accel)
        return np.concatenate([xi[:, 0], xi[:, 1]])

    def reset(self, t0: float, x0) -> None:
        """Reset the inner controller at ``(t0, x0)`` and forget the inputs sent."""
        t0, x0 = validate_reset(t0, x0)
        self.buffer.clear()
        self._f_then = np.zeros((3, 1))  # at hover: the applied acceleration a = u/m − g e3 is zero
        self._t_then = -math.inf
        self.inner.reset(t0, x0)

    def step(self, t: float, x) -> np.ndarray:
        """The inner update at the compensated state; the force (3,) N is remembered with its time."""
        u = self.inner.step(t, self.compensate(t, x))
        if math.isfinite(float(np.sum(u))):
            self.buffer.push(t, u)
        return u

    def records(self):
        """The inner controller's per-update records."""
        return self.inner.records()

    def describe(self) -> dict:
        out = dict(self.inner.describe())
        out["latency_compensation"] = {"latency_s": self.latency, "lag_s": self.lag, "drag": self.drag.tolist(),
                                       "mass": self.params.mass}
        return out
