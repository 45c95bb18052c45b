"""The general C/GMRES engine: describe an OCP, generate its C, solve it in closed loop.

The three steps, each its own object:

- :class:`OcpDescription` (with :class:`LyapunovCheck`): the OCP in CasADi;
  describing compiles nothing.
- :func:`build_engine`: the description's generated C and the hand-written
  C/GMRES loops compiled into a shared library, reused from a content-hash
  cache.
- :class:`Engine` with :class:`EngineSettings`: one controller instance on
  that library (``reset``, then one ``update`` per control period);
  :class:`EngineController`, :class:`ClosedLoopProblem` and
  :func:`run_closed_loop` (with :class:`ClosedLoopSettings`: the violation
  tolerance, the applied-input timing, the reset's Newton) fly it against a
  plant into an :class:`ExampleResult`; :class:`IpoptOcpController`
  (:class:`IpoptOcpSettings`) solves the same description to convergence.

Every name but :data:`HORIZON_RANGE` is loaded on first use, so that importing
the description does not load the solver side, and importing any module of
the engine (its light ones: :mod:`quadmpc.engine.names`,
:mod:`quadmpc.engine.validation`, :mod:`quadmpc.engine.io`) does not load CasADi.
"""

from __future__ import annotations

import importlib
from types import MappingProxyType
from typing import Any

from quadmpc.engine.names import HORIZON_RANGE

#: Public name -> the module that defines it (imported on first access).
_LAZY = MappingProxyType({
    "LyapunovCheck": "quadmpc.engine.description",
    "OcpDescription": "quadmpc.engine.description",
    "Engine": "quadmpc.engine.solver",
    "build_engine": "quadmpc.engine.solver",
    "EngineSettings": "quadmpc.engine.settings",
    "ClosedLoopProblem": "quadmpc.engine.closed_loop",
    "ClosedLoopSettings": "quadmpc.engine.closed_loop",
    "ExampleResult": "quadmpc.engine.closed_loop",
    "EngineController": "quadmpc.engine.closed_loop",
    "run_closed_loop": "quadmpc.engine.closed_loop",
    "IpoptOcpController": "quadmpc.engine.ipopt",
    "IpoptOcpSettings": "quadmpc.engine.ipopt_settings",
})

__all__ = ["HORIZON_RANGE", *_LAZY]


def __getattr__(name: str) -> Any:
    if name in _LAZY:
        return getattr(importlib.import_module(_LAZY[name]), name)
    raise AttributeError(f"module 'quadmpc.engine' has no attribute {name!r}")


def __dir__() -> list:
    return sorted(__all__)
