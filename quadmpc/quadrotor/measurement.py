"""The measurement every controller sees: mocap noise on p and v and a pure delay (beyond the paper).

The simulator (:func:`quadmpc.quadrotor.sim.simulate`) hands each controller
update not the plant's outer state but a :class:`Measurement` of it, so that
the NMPCs, ``smc`` and ``se3`` are compared on the same sensor:

* **delay**: the measurement at the controller instant ``t_k`` is the state
  of ``t_k − L``. The simulator knows the state at its controller instants
  only (one native call per period), so ``L = n Δt + f Δt`` (``n`` whole
  periods, ``0 ≤ f < 1``) is the state ``n`` instants back when ``f = 0``
  (exact: the true state L earlier), and otherwise the linear interpolation
  of the states ``n`` and ``n + 1`` instants back (second order in Δt).
  Before ``t0 + L`` the sensor reports the start state (it held its first
  sample).
* **noise**: independent Gaussian noise of standard deviation σ_p (m) on each
  position axis and σ_v (m/s) on each velocity axis, drawn from
  ``numpy.random.default_rng(seed)`` once per update (a run is reproducible
  from its seed); added after the delay.

Results keep the *true* state (the errors are the vehicle's, not the
sensor's); the settings go into ``SimResult.info["measurement"]``.
"""

from __future__ import annotations

import dataclasses
import math
from collections import deque
from types import MappingProxyType
from typing import Any, ClassVar, Mapping

import numpy as np

from quadmpc.engine.validation import Int, Real, Spec, check_fields

__all__ = ["MEASUREMENT_SPECS", "Measurement", "MeasurementSettings"]

# A delay within this fraction of a period of a whole number of periods is that whole number (the control
# instants are k·Δt in floating point: 0.01/0.01 may come out as 0.9999999999999999).
_WHOLE_RTOL = 1e-9

#: Valid values of :class:`MeasurementSettings`' fields (shared with the scenario's options).
MEASUREMENT_SPECS: Mapping[str, Spec] = MappingProxyType({
    "position_noise": Real(lo=0.0, hi=1.0, unit="m"),
    "velocity_noise": Real(lo=0.0, hi=10.0, unit="m/s"),
    "latency": Real(lo=0.0, hi=10.0, unit="s"),
    "seed": Int(lo=0, hi=2 ** 32 - 1),
})


@dataclasses.dataclass(frozen=True)
class MeasurementSettings:
    """The sensor's noise and delay (see the module docstring).

    Parameters
    ----------
    position_noise : float
        σ_p, standard deviation of the noise on each position axis, m; in
        [0, 1], default 0 (none).
    velocity_noise : float
        σ_v, standard deviation of the noise on each velocity axis, m/s; in
        [0, 10], default 0.
    latency : float
        Pure delay L of the measurement, s; in [0, 10], default 0. A
        scenario bounds it further by the horizon N·δ.
    seed : int
        Seed of the noise, in [0, 2³² − 1], default 0.
    """

    position_noise: float = 0.0
    velocity_noise: float = 0.0
    latency: float = 0.0
    seed: int = 0

    FIELD_SPECS: ClassVar[Mapping[str, Spec]] = MEASUREMENT_SPECS

    def __post_init__(self) -> None:
        check_fields(self, **self.FIELD_SPECS)

    @property
    def active(self) -> bool:
        """Whether the sensor differs from the true state (any noise or delay)."""
        return self.position_noise > 0.0 or self.velocity_noise > 0.0 or self.latency > 0.0

    def to_dict(self) -> dict:
        """JSON-serialisable fields."""
        return dataclasses.asdict(self)


class Measurement:
    """The sensor of :class:`MeasurementSettings` sampled every control period Δt.

    Parameters
    ----------
    settings : MeasurementSettings
    dt : float
        Control period Δt, s, > 0: the spacing of the calls of :meth:`measure`.

    Attributes
    ----------
    periods : int
        n, whole periods of the delay.
    fraction : float
        f in [0, 1), the rest of the delay in periods (0: the delay is exact).
    """

    def __init__(self, settings: MeasurementSettings, dt: float) -> None:
        if not isinstance(settings, MeasurementSettings):
            raise ValueError(f"settings must be a MeasurementSettings, got {type(settings).__name__}")
        self.settings = settings
        self.dt = Real(lo=0.0, lo_open=True, unit="s").check("Measurement.dt", dt)
        ratio = settings.latency / self.dt
        whole = round(ratio)
        if abs(ratio - whole) <= _WHOLE_RTOL * max(1.0, ratio):
            self.periods, self.fraction = int(whole), 0.0
        else:
            self.periods, self.fraction = int(math.floor(ratio)), ratio - math.floor(ratio)
        self._sigma = np.array([settings.position_noise] * 3 + [settings.velocity_noise] * 3)
        self._noisy = bool(np.any(self._sigma > 0.0))
        self._history: deque = deque(maxlen=self.periods + 2)
        self._rng = np.random.default_rng(settings.seed)

    def reset(self, x0: Any) -> None:
        """Start a run at the true state ``x0 = [p; v]`` (6,), m and m/s; the noise restarts from the seed."""
        x0 = np.asarray(x0, dtype=float).reshape(6).copy()
        self._history.clear()
        self._history.extend([x0] * (self.periods + 2))
        self._rng = np.random.default_rng(self.settings.seed)

    def measure(self, x: Any) -> np.ndarray:
        """The measurement at this control instant of the true state ``x = [p; v]`` (6,) now.

        Returns
        -------
        (6,) array
            The state L earlier (interpolated when L is not a whole number of
            periods), plus the noise; m and m/s.
        """
        if not self._history:
            raise RuntimeError("call reset(x0) before measure()")
        self._history.append(np.asarray(x, dtype=float).reshape(6).copy())
        # _history[-1] is now, _history[-1 - n] n periods back.
        y = self._history[-1 - self.periods]
        if self.fraction:
            y = (1.0 - self.fraction) * y + self.fraction * self._history[-2 - self.periods]
        y = np.array(y, dtype=float)
        if self._noisy:
            y = y + self._sigma * self._rng.standard_normal(6)
        return y
