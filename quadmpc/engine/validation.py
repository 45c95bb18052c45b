"""One way to validate settings: declarative field specs with one behaviour.

Every settings class of quadmpc (frozen dataclasses) and the TOML
configuration check their values through the specs of this module, so that
the same input is accepted or rejected the same way everywhere:

* numbers are ``int``/``float`` (and numpy) values; **bools and strings are
  never numbers** (``True`` is not 1, ``"20"`` is not 20);
* NaN is never valid, infinities only where a spec says ``finite=False``;
* integers are integral types (``5.0`` is not an integer);
* flags are ``True``/``False`` only (``"yes"`` and ``1`` are not flags);
* sequences are lists, tuples or 1-D arrays, never a bare scalar or a string;
* every error is a :class:`FieldError` (a :class:`ValueError`) whose message
  names the field and states its valid range::

      GustEvent.start must be a finite number >= 0 s, got True (a bool)

A spec describes a field once: :meth:`Spec.check` converts and validates a
value, :meth:`Spec.describe` gives the valid range as text (used in the
messages, and by tests to draw values inside and just outside the range).

Examples
--------
>>> DT = Real(lo=0.0, hi=10.0, lo_open=True, unit="s")
>>> DT.check("dt", 0.1)
0.1
>>> DT.describe()
'a finite number in (0, 10] s'
>>> Seq(Int(lo=1, hi=100), min_len=1).check("horizons", [5, 10])
(5, 10)

In a frozen dataclass, :func:`check_fields` validates and stores the
normalised values::

    @dataclass(frozen=True)
    class PlantSettings:
        dt: float = 0.1
        def __post_init__(self):
            check_fields(self, dt=Real(lo=0, hi=10, lo_open=True, unit="s"))
"""

from __future__ import annotations

import math
import numbers
from dataclasses import dataclass
from typing import Any, Callable, Optional as _Opt

import numpy as np

__all__ = [
    "FieldError",
    "Flag",
    "InstanceOf",
    "Int",
    "OneOf",
    "OrNone",
    "Real",
    "Seq",
    "Spec",
    "Text",
    "Vector",
    "check_fields",
    "check_kmax",
    "real_array",
]


class FieldError(ValueError):
    """An invalid setting. ``field`` names it (e.g. ``"GustEvent.start"``).

    Parameters
    ----------
    field : str
        The field or parameter at fault, as written in the message.
    message : str
        One line naming the field and its valid range.
    """

    def __init__(self, field: str, message: str) -> None:
        super().__init__(message)
        self.field = field


def _got(value: Any) -> str:
    """``value!r`` with its type where the repr alone would mislead (bools, strings)."""
    if isinstance(value, (bool, np.bool_)):
        return f"{value!r} (a bool)"
    if isinstance(value, str):
        return f"{value!r} (a string)"
    text = repr(value)
    return text if len(text) <= 80 else text[:77] + "..."


def _is_number(value: Any) -> bool:
    """True for real numbers that are not bools (Python or numpy scalars, 0-d arrays)."""
    if isinstance(value, np.ndarray) and value.ndim == 0 and value.dtype.kind in "iuf":
        return True
    return isinstance(value, numbers.Real) and not isinstance(value, (bool, np.bool_))


def _is_integer(value: Any) -> bool:
    if isinstance(value, np.ndarray) and value.ndim == 0 and value.dtype.kind in "iu":
        return True
    return isinstance(value, numbers.Integral) and not isinstance(value, (bool, np.bool_))


def _fmt(x: float) -> str:
    if math.isinf(x):
        return "inf" if x > 0 else "-inf"
    if float(x).is_integer() and abs(x) < 1e16:
        return str(int(x))
    return f"{x:g}"


class Spec:
    """Base of the field specs: ``check(name, value)`` returns the normalised value."""

    def describe(self) -> str:  # pragma: no cover - every spec overrides
        """The valid values, as text (e.g. ``"an integer in [1, 100]"``)."""
        raise NotImplementedError

    def check(self, name: str, value: Any) -> Any:  # pragma: no cover - every spec overrides
        """``value`` converted and validated; :class:`FieldError` naming ``name`` otherwise."""
        raise NotImplementedError

    def _ranged(self, name: str, value: Any, is_kind: Callable[[Any], bool], convert: Callable[[Any], Any]) -> Any:
        """The check of a number in a range (:class:`Real`, :class:`Int`): ``value`` must be of the kind,
        its conversion must lie in ``self.contains``; the converted value, or :meth:`fail`."""
        if not is_kind(value):
            raise self.fail(name, value)
        x = convert(value)
        if not self.contains(x):
            raise self.fail(name, value)
        return x

    def fail(self, name: str, value: Any, detail: str = "") -> FieldError:
        """The error for an invalid ``value`` of field ``name``."""
        extra = f" ({detail})" if detail else ""
        return FieldError(name, f"{name} must be {self.describe()}, got {_got(value)}{extra}")


@dataclass(frozen=True)
class Real(Spec):
    """A real number in a range.

    Parameters
    ----------
    lo, hi : float
        Bounds, default unbounded.
    lo_open, hi_open : bool
        Whether the bound itself is excluded (default included).
    unit : str
        Unit shown after the range in messages, e.g. ``"s"``.
    finite : bool
        Default True: infinities are rejected (NaN always is).
    """

    lo: float = -math.inf
    hi: float = math.inf
    lo_open: bool = False
    hi_open: bool = False
    unit: str = ""
    finite: bool = True

    def describe(self) -> str:
        kind = "a finite number" if self.finite else "a number (not NaN)"
        lo_set, hi_set = self.lo > -math.inf, self.hi < math.inf
        if lo_set and hi_set:
            rng = f" in {'(' if self.lo_open else '['}{_fmt(self.lo)}, {_fmt(self.hi)}{')' if self.hi_open else ']'}"
        elif lo_set:
            rng = f" {'>' if self.lo_open else '>='} {_fmt(self.lo)}"
        elif hi_set:
            rng = f" {'<' if self.hi_open else '<='} {_fmt(self.hi)}"
        else:
            rng = ""
        return kind + rng + (f" {self.unit}" if self.unit else "")

    def contains(self, x: float) -> bool:
        """Whether the float ``x`` lies in the range (finiteness included)."""
        if math.isnan(x) or (self.finite and math.isinf(x)):
            return False
        above = x > self.lo if self.lo_open else x >= self.lo
        below = x < self.hi if self.hi_open else x <= self.hi
        return above and below

    def check(self, name: str, value: Any) -> float:
        return self._ranged(name, value, _is_number, float)


@dataclass(frozen=True)
class Int(Spec):
    """An integer in ``[lo, hi]`` (integral types only: not bools, not ``5.0``).

    Parameters
    ----------
    lo, hi : int or None
        Inclusive bounds, default unbounded.
    unit : str
        Unit shown in messages.
    """

    lo: _Opt[int] = None
    hi: _Opt[int] = None
    unit: str = ""

    def describe(self) -> str:
        if self.lo is not None and self.hi is not None:
            rng = f" in [{self.lo}, {self.hi}]"
        elif self.lo is not None:
            rng = f" >= {self.lo}"
        elif self.hi is not None:
            rng = f" <= {self.hi}"
        else:
            rng = ""
        return "an integer" + rng + (f" {self.unit}" if self.unit else "")

    def contains(self, n: int) -> bool:
        """Whether the integer ``n`` lies in the range."""
        return (self.lo is None or n >= self.lo) and (self.hi is None or n <= self.hi)

    def check(self, name: str, value: Any) -> int:
        return self._ranged(name, value, _is_integer, int)


@dataclass(frozen=True)
class Flag(Spec):
    """``True`` or ``False`` (numpy bools accepted; ``1``, ``"yes"`` are not flags)."""

    def describe(self) -> str:
        return "true or false (a bool)"

    def check(self, name: str, value: Any) -> bool:
        if not isinstance(value, (bool, np.bool_)):
            raise self.fail(name, value)
        return bool(value)


@dataclass(frozen=True)
class Text(Spec):
    """A non-empty string (a path, a name), stored as given."""

    def describe(self) -> str:
        return "a non-empty string"

    def check(self, name: str, value: Any) -> str:
        if not isinstance(value, str) or not value:
            raise self.fail(name, value)
        return value


@dataclass(frozen=True)
class OneOf(Spec):
    """One of a fixed set of values (compared with ``==``, exact type for strings).

    Parameters
    ----------
    options : tuple
        The valid values, in the order shown in messages.
    bare : bool
        Default False: messages show the options' reprs (``'euler', 'rk4'``);
        True shows them as written (``rotorpy, quadmpc``), for names that
        read as words.
    """

    options: tuple
    bare: bool = False

    def describe(self) -> str:
        return "one of " + ", ".join(str(o) if self.bare else repr(o) for o in self.options)

    def check(self, name: str, value: Any) -> Any:
        for option in self.options:
            if type(value) is type(option) and value == option:
                return option
        raise self.fail(name, value)


@dataclass(frozen=True)
class InstanceOf(Spec):
    """An instance of ``cls`` (e.g. a :class:`~quadmpc.quadrotor.params.VehicleParams`), stored as given."""

    cls: type

    def describe(self) -> str:
        return f"a {self.cls.__name__}"

    def check(self, name: str, value: Any) -> Any:
        if not isinstance(value, self.cls):
            raise FieldError(name, f"{name} must be {self.describe()}, got {type(value).__name__}")
        return value


@dataclass(frozen=True)
class OrNone(Spec):
    """``None`` or a value valid for ``spec``."""

    spec: Spec

    def describe(self) -> str:
        return f"None or {self.spec.describe()}"

    def check(self, name: str, value: Any) -> Any:
        if value is None:
            return None
        try:
            return self.spec.check(name, value)
        except FieldError:
            raise self.fail(name, value) from None


def _items(value: Any) -> _Opt[tuple]:
    """The items of a list, tuple or 1-D array; None for anything else."""
    if isinstance(value, (str, bytes)) or isinstance(value, (numbers.Number, np.bool_)):
        return None
    if isinstance(value, np.ndarray):
        return tuple(value.tolist()) if value.ndim == 1 else None
    if isinstance(value, (list, tuple)):
        return tuple(value)
    return None


@dataclass(frozen=True)
class Vector(Spec):
    """Exactly ``n`` items, each valid for ``item``; stored as a tuple.

    Parameters
    ----------
    item : Spec
        Spec of every item (its messages name ``field[i]``).
    n : int
        Required length.
    """

    item: Spec
    n: int

    def describe(self) -> str:
        return f"a sequence of {self.n} items, each {self.item.describe()}"

    def check(self, name: str, value: Any) -> tuple:
        items = _items(value)
        if items is None or len(items) != self.n:
            detail = "" if items is None else f"{len(items)} items"
            raise self.fail(name, value, detail)
        return tuple(self.item.check(f"{name}[{i}]", v) for i, v in enumerate(items))


@dataclass(frozen=True)
class Seq(Spec):
    """A sequence of integers (or of any ``item``) with a length in ``[min_len, max_len]``.

    Parameters
    ----------
    item : Spec
        Spec of every item.
    min_len : int
        Fewest items, default 1.
    max_len : int or None
        Most items, default unbounded.
    unique : bool
        Default False; True rejects repeated items.
    """

    item: Spec
    min_len: int = 1
    max_len: _Opt[int] = None
    unique: bool = False

    def describe(self) -> str:
        if self.max_len is None:
            count = f"{self.min_len} or more"
        elif self.max_len == self.min_len:
            count = f"{self.min_len}"
        else:
            count = f"{self.min_len} to {self.max_len}"
        uniq = " distinct" if self.unique else ""
        return f"a sequence of {count}{uniq} items, each {self.item.describe()}"

    def check(self, name: str, value: Any) -> tuple:
        items = _items(value)
        if items is None or len(items) < self.min_len or (self.max_len is not None and len(items) > self.max_len):
            raise self.fail(name, value)
        out = tuple(self.item.check(f"{name}[{i}]", v) for i, v in enumerate(items))
        if self.unique and len(set(out)) != len(out):
            raise self.fail(name, value, "repeated items")
        return out


def check_fields(obj: Any, owner: _Opt[str] = None, **specs: Spec) -> None:
    """Validate fields of a (frozen) dataclass instance and store the normalised values.

    Parameters
    ----------
    obj : dataclass instance
        Checked in place: ``obj.<field>`` is replaced by ``spec.check(...)``'s
        result (via ``object.__setattr__``, so frozen classes work).
    owner : str, optional
        Prefix of the field names in messages, default the class name
        (``"GustEvent.start must be ..."``).
    **specs : Spec
        One spec per field to check, in the order to check them.

    Raises
    ------
    FieldError
        For the first invalid field.
    """
    prefix = type(obj).__name__ if owner is None else owner
    for field_name, spec in specs.items():
        label = f"{prefix}.{field_name}" if prefix else field_name
        object.__setattr__(obj, field_name, spec.check(label, getattr(obj, field_name)))


def real_array(name: str, value: Any, what: str) -> np.ndarray:
    """``value`` as a float array, with the one behaviour for arrays: items must be real numbers.

    For array-valued fields (waypoint tables) checked as a whole with numpy:
    bools, strings and other objects are rejected before conversion, so
    ``("0", "1")`` is not the times 0 and 1 s. Shape and range checks are the
    caller's.

    Parameters
    ----------
    name : str
        Field name for the message.
    value : array_like
        The value.
    what : str
        The valid values, e.g. ``"a 1-D sequence of finite numbers (s)"``.

    Returns
    -------
    numpy.ndarray of float64

    Raises
    ------
    FieldError
        ``name must be <what>, got <value>``.
    """
    error = FieldError(name, f"{name} must be {what}, got {_got(value)}")
    if isinstance(value, np.ndarray):
        if value.dtype.kind not in "iuf":
            raise error
        return value.astype(float)
    try:
        items = np.asarray(value, dtype=object)
    except (TypeError, ValueError):
        raise error from None
    if items.ndim == 0 or not all(_is_number(v) for v in items.reshape(-1)):
        raise error
    return items.astype(float)


def check_kmax(name: str, kmax: Any, n_unknowns: int, what: str = "3N") -> int:
    """The GMRES iteration count ``k_max``: an integer in ``[1, n_unknowns]``.

    GMRES on a system of ``n_unknowns`` unknowns (``3N`` for the quadrotor's
    stacked inputs; with an adaptive horizon the smallest horizon counts)
    cannot take more iterations than there are unknowns. This is the one
    statement of that rule.

    Parameters
    ----------
    name : str
        Field name for the message, e.g. ``"CgmresSettings.kmax"``.
    kmax : int
        The value to check.
    n_unknowns : int
        Number of unknowns of the linear system, ``>= 1``.
    what : str
        How the bound reads in the message, default ``"3N"``.

    Returns
    -------
    int

    Raises
    ------
    FieldError
        ``name must be an integer in [1, 3N] = [1, 30], got ...``.
    """
    spec = Int(lo=1, hi=int(n_unknowns))
    if not _is_integer(kmax) or not spec.contains(int(kmax)):
        raise FieldError(name, f"{name} must be an integer in [1, {what}] = [1, {int(n_unknowns)}], got {_got(kmax)}")
    return int(kmax)


START_TIME = Real(unit="s")
"""The spec of a reset's start time ``t0``: a finite number, s."""


def check_start_time(t0: Any, name: str = "t0") -> float:
    """The start time of a ``reset(t0, x0, ...)``: a finite real scalar, s.

    Every reset of quadmpc takes the time first, as every update
    (``step(t, x)``, ``update(t, x, ...)``). A call in the other order,
    ``reset(x0, t0)``, would hand the state here: it is refused, naming ``t0``
    and the order, instead of silently swapping time and state.

    Parameters
    ----------
    t0 : float
        The value to check (Python or numpy real scalar, or a 0-d array).
    name : str
        Parameter name for the message, default ``"t0"``.

    Returns
    -------
    float

    Raises
    ------
    FieldError
        ``t0 must be a finite number s, got ...`` (bools, strings, NaN,
        infinities and arrays are refused).
    """
    if _is_number(t0):
        return START_TIME.check(name, t0)
    try:
        array_like = np.ndim(t0) > 0
    except ValueError:  # a ragged sequence: still not a time
        array_like = True
    raise START_TIME.fail(name, t0, "reset takes (t0, x0, ...): the time first" if array_like else "")
