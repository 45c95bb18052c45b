"""What a run will hold in memory, estimated before any work, and the limit it must stay under.

A closed-loop run keeps every controller update (state, input, reference,
records) until its files are written, and some plants keep a sample per
inner step (a gust drawn for the whole flight). A long run at a high rate
can so need more memory than the machine has; without a check it fails
after minutes (numpy ``MemoryError``, ``std::bad_alloc``) or drives the
machine into swap. The commands therefore estimate a run's bytes first
(:func:`run_bytes`) and refuse one over the limit (:func:`check_memory`),
naming the estimate, the limit and the options that set the size.

The limit is ``QUADMPC_MEMORY_LIMIT`` when set (bytes, with an optional unit
``K``/``M``/``G``/``T`` — powers of 1024, ``KiB``... too, ``kB``/``MB``...
powers of 1000 — or a share of the available memory such as ``25%``), else
:data:`DEFAULT_MEMORY_SHARE` of the memory available now (``MemAvailable``
of ``/proc/meminfo``, else ``os.sysconf``). Where neither can be read, no
limit applies.
"""

from __future__ import annotations

import math
import os
import re
from dataclasses import dataclass
from types import MappingProxyType
from typing import Mapping, Optional

from quadmpc.engine.validation import FieldError, Int, OrNone, Real

__all__ = [
    "DEFAULT_MEMORY_SHARE",
    "MEMORY_LIMIT_ENV",
    "MemoryLimit",
    "MemoryLimitError",
    "available_memory",
    "check_memory",
    "format_bytes",
    "memory_limit",
    "parse_bytes",
    "run_bytes",
    "updates_of",
]

#: Environment variable overriding the memory limit (``8GiB``, ``500M``, ``25%``, ``1e9``).
MEMORY_LIMIT_ENV = "QUADMPC_MEMORY_LIMIT"
#: Share of the available memory a run may use when :data:`MEMORY_LIMIT_ENV` is not set: the rest
#: stays for the operating system, the other processes and the estimate's error.
DEFAULT_MEMORY_SHARE = 0.5

# Relative tolerance when rounding duration / period to a whole number of updates
# (the simulator's rule, quadmpc.quadrotor.sim).
_PERIOD_RTOL = 1e-9

_UNITS = MappingProxyType({"": 1, "b": 1, "k": 1024, "m": 1024**2, "g": 1024**3, "t": 1024**4,
                           "kib": 1024, "mib": 1024**2, "gib": 1024**3, "tib": 1024**4,
                           "kb": 1000, "mb": 1000**2, "gb": 1000**3, "tb": 1000**4})
_SIZE = re.compile(r"^\s*([0-9]*\.?[0-9]+(?:[eE][+-]?[0-9]+)?)\s*([a-zA-Z]*)\s*$")
_SHARE = re.compile(r"^\s*([0-9]*\.?[0-9]+)\s*%\s*$")


class MemoryLimitError(FieldError):
    """A run whose estimated memory exceeds the limit; the message gives both and what sets the size.

    Parameters
    ----------
    field : str
        The setting that sets the size most directly (``"duration"``), as a
        :class:`~quadmpc.engine.validation.FieldError` names it.
    message : str
    needed : int
        Estimated bytes.
    limit : MemoryLimit
    """

    def __init__(self, field: str, message: str, needed: int, limit: "MemoryLimit") -> None:
        super().__init__(field, message)
        self.needed = needed
        self.limit = limit


@dataclass(frozen=True)
class MemoryLimit:
    """A limit in bytes and where it comes from (for the message).

    Parameters
    ----------
    bytes : int or None
        Bytes; None: no limit (the available memory is unknown).
    source : str
        How the message names it (``"QUADMPC_MEMORY_LIMIT"``, ``"half of the 20 GiB available"``).
    """

    bytes: Optional[int]
    source: str

    def __post_init__(self) -> None:
        OrNone(Int(lo=1)).check("MemoryLimit.bytes", self.bytes)


def format_bytes(n: float) -> str:
    """``n`` bytes for a person: ``512 B``, ``3.4 MiB``, ``7.45 GiB``."""
    for unit, size in (("TiB", 1024**4), ("GiB", 1024**3), ("MiB", 1024**2), ("KiB", 1024)):
        if abs(n) >= size:
            value = n / size
            return f"{value:.3g} {unit}" if value < 100 else f"{value:.0f} {unit}"
    return f"{int(n)} B"


def available_memory() -> Optional[int]:
    """Memory available to a new allocation now, bytes; None where it cannot be read.

    ``MemAvailable`` of ``/proc/meminfo`` (free memory plus reclaimable caches,
    Linux), else the free physical pages of ``os.sysconf``.
    """
    try:
        with open("/proc/meminfo", encoding="ascii") as fh:
            for line in fh:
                if line.startswith("MemAvailable:"):
                    return int(line.split()[1]) * 1024
    except (OSError, ValueError, IndexError):
        pass
    try:
        pages = os.sysconf("SC_AVPHYS_PAGES")
        size = os.sysconf("SC_PAGE_SIZE")
    except (AttributeError, ValueError, OSError):
        return None
    return pages * size if pages > 0 and size > 0 else None


def parse_bytes(text: str, name: str = MEMORY_LIMIT_ENV) -> int:
    """Bytes of a size such as ``8GiB``, ``500M``, ``2.5 G``, ``1e9`` (unit letters: powers of 1024 except ``kB``...).

    Raises
    ------
    ValueError
        Naming ``name``, for anything else or a size that is not positive.
    """
    match = _SIZE.match(text)
    unit = match.group(2).lower() if match else ""
    if match is None or unit not in _UNITS:
        raise ValueError(f"{name} must be a size such as 8GiB, 500M or 1e9 (bytes), or a share such as 25%, "
                         f"got {text!r}")
    value = float(match.group(1)) * _UNITS[unit]
    if not math.isfinite(value) or value < 1:
        raise ValueError(f"{name} must be at least 1 byte, got {text!r}")
    return int(value)


def memory_limit(environ: Optional[Mapping[str, str]] = None) -> MemoryLimit:
    """The memory a run may use: :data:`MEMORY_LIMIT_ENV`, else :data:`DEFAULT_MEMORY_SHARE` of what is available.

    Parameters
    ----------
    environ : mapping, optional
        Environment to read (default ``os.environ``).

    Raises
    ------
    ValueError
        For a malformed :data:`MEMORY_LIMIT_ENV` (the message names it).
    """
    env = os.environ if environ is None else environ
    text = env.get(MEMORY_LIMIT_ENV, "").strip()
    share = _SHARE.match(text) if text else None
    if text and share is None:
        return MemoryLimit(parse_bytes(text), MEMORY_LIMIT_ENV)
    fraction = DEFAULT_MEMORY_SHARE if share is None else float(share.group(1)) / 100.0
    if share is not None and not 0.0 < fraction <= 1.0:
        raise ValueError(f"{MEMORY_LIMIT_ENV} as a share must be in (0%, 100%], got {text!r}")
    available = available_memory()
    if available is None:
        return MemoryLimit(None, "no limit: the available memory is unknown")
    what = "half" if share is None and fraction == 0.5 else f"{fraction:.0%}"
    source = f"{what} of the {format_bytes(available)} available"
    if share is None:
        source += f"; set {MEMORY_LIMIT_ENV} to change it"
    return MemoryLimit(int(fraction * available), source)


def updates_of(duration: float, period: float) -> int:
    """Controller updates of a run of ``duration`` s at ``period`` s: ``ceil(duration / period)``, at least 1.

    ``duration / period`` within 1e-9 (relative) of a whole number counts as that number,
    as in the simulator.
    """
    duration = Real(lo=0.0, lo_open=True, unit="s").check("duration", duration)
    period = Real(lo=0.0, lo_open=True, unit="s").check("period", period)
    ratio = duration / period
    nearest = round(ratio)
    count = nearest if abs(ratio - nearest) <= _PERIOD_RTOL * max(1.0, ratio) else math.ceil(ratio)
    return max(int(count), 1)


def run_bytes(updates: int, per_update: float, *, inner_steps: int = 0, per_inner_step: float = 0.0,
              fixed: float = 0.0) -> int:
    """Bytes a run holds at its peak: ``fixed + updates·per_update + updates·inner_steps·per_inner_step``.

    Parameters
    ----------
    updates : int
        Controller updates of the run (:func:`updates_of`), >= 0.
    per_update : float
        Bytes held per update (what the run records, plus what writing it needs), >= 0.
    inner_steps : int
        Plant steps per update (1 ms steps in a 0.1 s period: 100), >= 0; counted only with ``per_inner_step``.
    per_inner_step : float
        Bytes a plant holds per inner step (e.g. a gust drawn for the whole flight), >= 0.
    fixed : float
        Bytes independent of the length, >= 0.

    Returns
    -------
    int
    """
    updates = Int(lo=0).check("updates", updates)
    inner_steps = Int(lo=0).check("inner_steps", inner_steps)
    per_update = Real(lo=0.0, unit="B").check("per_update", per_update)
    per_inner_step = Real(lo=0.0, unit="B").check("per_inner_step", per_inner_step)
    fixed = Real(lo=0.0, unit="B").check("fixed", fixed)
    return int(math.ceil(fixed + updates * (per_update + inner_steps * per_inner_step)))


def check_memory(needed: int, what: str, options: str, limit: Optional[MemoryLimit] = None, *,
                 field: str = "duration") -> None:
    """Refuse a run of ``needed`` bytes over the limit, before any work.

    Parameters
    ----------
    needed : int
        Estimated bytes (:func:`run_bytes`).
    what : str
        The run, as the message names it (``"the flight of 1e+09 updates"``).
    options : str
        What sets the size, for the message's advice (``"--duration or --rate"``).
    limit : MemoryLimit, optional
        Default :func:`memory_limit`.
    field : str
        The setting the error names (:attr:`~quadmpc.engine.validation.FieldError.field`), default ``"duration"``.

    Raises
    ------
    MemoryLimitError
        ``"<what> needs ~X GiB of memory, the limit is Y GiB (<source>); shorten <options>"``.
    ValueError
        For a malformed :data:`MEMORY_LIMIT_ENV`.
    """
    limit = memory_limit() if limit is None else limit
    if limit.bytes is None or needed <= limit.bytes:
        return
    raise MemoryLimitError(
        field, f"{what} needs ~{format_bytes(needed)} of memory, the limit is {format_bytes(limit.bytes)} "
        f"({limit.source}); lower {options}", needed, limit)
