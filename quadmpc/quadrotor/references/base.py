"""The base class of every reference: :class:`Reference` and :class:`ReferenceSample`.

A subclass only writes its position ``p(t)`` (and optionally its yaw) as a
CasADi expression; velocity and acceleration come from automatic
differentiation of that expression, so they are analytic and consistent with
``p`` by construction.
"""

from __future__ import annotations

import abc
import dataclasses
import functools
from dataclasses import dataclass
from types import MappingProxyType
from typing import Any, ClassVar, Mapping, Union

import casadi as ca
import numpy as np

from quadmpc.engine.validation import Spec, check_fields
from quadmpc.quadrotor.params import VehicleParams

__all__ = ["Reference", "ReferenceSample", "Symbolic"]

#: A CasADi symbolic type accepted by :meth:`Reference.position_casadi`.
Symbolic = Union[ca.SX, ca.MX]

# Name of the cached_property slot in the instance __dict__; dropped when
# pickling because a compiled casadi.Function is cache, not state.
_FUNCTION_ATTR = "_function"


def _format(value: object) -> str:
    """Deterministic text of a field value for :meth:`Reference.key`.

    ``repr`` of a Python float is the shortest string that round-trips, i.e.
    full precision; numpy scalars are converted first because their repr
    changed between numpy versions.
    """
    if isinstance(value, (bool, type(None), str)):
        return repr(value)
    if isinstance(value, (int, np.integer)):
        return repr(int(value))
    if isinstance(value, (float, np.floating)):
        return repr(float(value))
    if isinstance(value, (tuple, list)):
        return "(" + ",".join(_format(item) for item in value) + ")"
    return repr(value)


@dataclass(frozen=True, eq=False)
class ReferenceSample:
    """Reference evaluated at one or several times.

    Attributes
    ----------
    t : numpy.ndarray, shape () or (n,)
        Times, s.
    p : numpy.ndarray, shape (3,) or (n, 3)
        Position, m.
    v : numpy.ndarray, shape (3,) or (n, 3)
        Velocity, m/s.
    a : numpy.ndarray, shape (3,) or (n, 3)
        Acceleration, m/s².
    yaw : numpy.ndarray, shape () or (n,)
        Desired yaw ψ_d, rad.
    """

    t: np.ndarray
    p: np.ndarray
    v: np.ndarray
    a: np.ndarray
    yaw: np.ndarray

    @property
    def x(self) -> np.ndarray:
        """Outer-loop reference state ``[p; v]``, shape (6,) or (n, 6), m and m/s."""
        return np.concatenate([self.p, self.v], axis=-1)


class Reference(abc.ABC):
    """Abstract reference trajectory ``t ↦ (p, v, a, ψ)``.

    Subclasses are frozen dataclasses and implement :meth:`position_casadi`
    (and optionally :meth:`yaw_casadi`) with CasADi operations valid for both
    SX and MX. Everything else (derivatives, numeric evaluation, content key,
    feed-forward force) is provided here.
    """

    #: Valid values of each field (see :mod:`quadmpc.engine.validation`); each
    #: subclass states its own, checked at construction by :meth:`__post_init__`.
    FIELD_SPECS: ClassVar[Mapping[str, Spec]] = MappingProxyType({})

    def __post_init__(self) -> None:
        check_fields(self, **self.FIELD_SPECS)

    # ------------------------------------------------------------------ API
    @abc.abstractmethod
    def position_casadi(self, t: Symbolic) -> Symbolic:
        """Reference position as a CasADi expression.

        Parameters
        ----------
        t : SX or MX, shape (1, 1)
            Time, s.

        Returns
        -------
        SX or MX, shape (3, 1)
            Position, m, world frame.
        """

    def yaw_casadi(self, t: Symbolic) -> Symbolic:
        """Desired yaw as a CasADi expression (default 0).

        Parameters
        ----------
        t : SX or MX, shape (1, 1)
            Time, s.

        Returns
        -------
        SX or MX, shape (1, 1)
            Yaw ψ_d, rad.
        """
        return 0 * t

    @functools.cached_property
    def _function(self) -> ca.Function:
        # Built once per instance on a pure SX symbol: ca.jacobian needs a
        # symbol, and calling this Function accepts SX, MX, expressions of t
        # (e.g. t0 + i δ inside an OCP) and numbers alike.
        t = ca.SX.sym("t")
        p = ca.reshape(self.position_casadi(t), 3, 1)
        v = ca.jacobian(p, t)
        a = ca.jacobian(v, t)
        yaw = ca.reshape(self.yaw_casadi(t), 1, 1)
        return ca.Function(
            f"reference_{type(self).__name__.lower()}",
            [t],
            [p, v, a, yaw],
            ["t"],
            ["p", "v", "a", "yaw"],
        )

    def casadi(self, t: Any) -> tuple[Any, Any, Any, Any]:
        """Reference position, velocity, acceleration and yaw as CasADi expressions.

        ``v`` and ``a`` are obtained by automatic differentiation of
        :meth:`position_casadi` with respect to the scalar ``t``.

        Parameters
        ----------
        t : SX, MX or float, shape (1, 1)
            Time, s. Any scalar expression is allowed (not only a symbol).

        Returns
        -------
        p, v, a : SX, MX or DM, shape (3, 1)
            Position (m), velocity (m/s), acceleration (m/s²).
        yaw : SX, MX or DM, shape (1, 1)
            Desired yaw, rad.
        """
        p, v, a, yaw = self._function(t)
        return p, v, a, yaw

    def function(self) -> ca.Function:
        """The SX ``casadi.Function`` ``t -> (p, v, a, yaw)`` (cached per instance)."""
        return self._function

    def evaluate(self, t: Any) -> ReferenceSample:
        """Evaluate the reference numerically.

        Parameters
        ----------
        t : float or array_like, shape () or (n,)
            Time(s), s. Python floats, numpy scalars and 1-D arrays are
            accepted.

        Returns
        -------
        ReferenceSample
            For scalar ``t``: ``p, v, a`` of shape (3,) and 0-d ``t``, ``yaw``.
            For ``t`` of shape (n,): ``p, v, a`` of shape (n, 3), ``yaw`` (n,).

        Raises
        ------
        ValueError
            If ``t`` is not finite or has more than one dimension.
        """
        times = _times(t)
        if times.ndim == 0:
            p, v, a, yaw = (np.asarray(out, dtype=float) for out in self._function(float(times)))
            return ReferenceSample(
                t=times, p=p.reshape(3), v=v.reshape(3), a=a.reshape(3), yaw=yaw.reshape(())
            )
        n = times.shape[0]
        if n == 0:
            empty = np.zeros((0, 3))
            return ReferenceSample(t=times, p=empty, v=empty.copy(), a=empty.copy(), yaw=np.zeros(0))
        # A 1-by-n row makes CasADi evaluate the scalar-input Function n
        # times in one call (horizontal repetition), giving 3-by-n outputs.
        p, v, a, yaw = (np.asarray(out, dtype=float) for out in self._function(times.reshape(1, n)))
        return ReferenceSample(t=times, p=p.T.copy(), v=v.T.copy(), a=a.T.copy(), yaw=yaw.reshape(n))

    def feedforward_force(self, t: Any, params: VehicleParams) -> np.ndarray:
        """Feed-forward world force ``u_r = m (a_r + g e3)``.

        Parameters
        ----------
        t : float or array_like, shape () or (n,)
            Time(s), s.
        params : VehicleParams
            Mass (kg) and gravity (m/s²).

        Returns
        -------
        numpy.ndarray, shape (3,) or (n, 3)
            Force, N.
        """
        a = self.evaluate(t).a
        return params.mass * (a + np.array([0.0, 0.0, params.gravity]))

    def key(self) -> str:
        """Stable text identifying the reference: class name and all fields.

        Floats are written at full precision, so two references have the same
        key exactly when they have the same parameters. Used in content
        hashes of generated code.
        """
        parts = [
            f"{item.name}={_format(getattr(self, item.name))}"
            for item in dataclasses.fields(self)  # type: ignore[arg-type]
        ]
        return f"{type(self).__name__}(" + ",".join(parts) + ")"

    def __getstate__(self) -> dict[str, Any]:
        state = dict(self.__dict__)
        state.pop(_FUNCTION_ATTR, None)
        return state


def _times(t: Any) -> np.ndarray:
    """Validate evaluation times: finite, 0-d or 1-d; returns a float array."""
    try:
        times = np.asarray(t, dtype=float)
    except (TypeError, ValueError):
        raise ValueError(f"t must be a finite number or 1-D array of finite numbers (s), got {t!r}") from None
    if times.ndim > 1:
        raise ValueError(f"t must be a scalar or a 1-D array (s), got shape {times.shape}")
    if not np.all(np.isfinite(times)):
        raise ValueError("t must be finite (s); got a NaN or infinite time")
    return times
