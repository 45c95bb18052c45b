"""Wind for the rotorpy plant: none, constant, or rotorpy's Dryden turbulence, calibrated.

rotorpy's ``DrydenGust`` (``rotorpy/wind/dryden_winds.py`` and
``dryden_utils.py``) filters uniform noise ``u_k ~ U(−1, 1)`` through the
Tustin discretisation of the Dryden transfer function
``H(s) = σ sqrt(2L/(πV)) (1 + 2√3 L/V s) / (1 + 2L/V s)²`` with ``V = 1 m/s``
and the MIL-F-8785C low-altitude scale lengths (at 2 m altitude
``L_z = 2 m``, ``L_x = L_y = 15.4 m``), one sample per simulator step. The
noise has variance 1/3 whatever the step, so the gust it produces is
``σ sqrt(dt/(3π))``: at a 1 ms step σ = 1 m/s gives a *stationary* standard
deviation of 0.0103 m/s, and starting from rest (rotorpy's filter starts at
zero) a 30 s flight sees 0.0054 m/s on average (0.003–0.008 over seeds) —
the ~0.006 m/s such a flight shows.

:class:`WindSpec` keeps rotorpy's filter (same coefficients, same uniform
noise, the same recursion run by :func:`scipy.signal.lfilter`) and fixes the
level instead of rescaling by trial:

* the σ handed to the filter is ``σ_target / s₁`` where ``s₁`` is the exact
  stationary standard deviation of the discrete filter for σ = 1 (from its
  impulse response; it equals ``sqrt(dt/(3π))`` to 1e-5, so the scale is
  ``sqrt(3π/dt)`` ≈ 97 at 1 ms);
* the filter is run for ``10 × 2 L_max / V`` (308 s at 2 m altitude) before
  t = 0 and that burn-in is discarded, so the gust is stationary from the
  first step: at every instant its ensemble standard deviation is σ_target.

A single 30 s flight is shorter than the x/y gusts' correlation time
(``2 L/V`` = 31 s), so the standard deviation *measured over one flight* is
below σ on x and y (and the flight's mean wind differs from the nominal mean
by a slowly varying offset); :func:`measured_gust_std` reports it, and
docs/rotorpy.md states both.

rotorpy's ``DrydenGust`` itself cannot be imported without torch
(``dryden_utils.py`` imports it unconditionally), which is one more reason
the filter is reproduced here; :class:`DrydenWindProfile` offers the
calibrated wind with rotorpy's ``update(t, position)`` interface.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from types import MappingProxyType
from typing import Any, ClassVar, Mapping, Optional

import numpy as np

from quadmpc.engine.validation import FieldError, InstanceOf, Int, OneOf, Real, Spec, Vector, check_fields, real_array
from quadmpc.quadrotor.names import ROTORPY_WIND_KINDS

__all__ = [
    "WIND_KINDS",
    "DrydenWindProfile",
    "WindSpec",
    "WindStream",
    "dryden_filter",
    "dryden_scale_lengths",
    "measured_gust_std",
    "stationary_std",
]

#: Valid :attr:`WindSpec.kind` values (``--wind`` on the command line).
WIND_KINDS: tuple[str, ...] = ROTORPY_WIND_KINDS

#: rotorpy's Dryden airspeed, m/s (hard-coded ``V = 1.0`` in ``DrydenWind``).
DRYDEN_AIRSPEED = 1.0

#: Burn-in before t = 0, in multiples of the slowest filter time constant 2L/V.
BURN_IN_TIME_CONSTANTS = 10.0


def dryden_scale_lengths(altitude: float) -> tuple[float, float, float]:
    """rotorpy's Dryden scale lengths ``(L_x, L_y, L_z)`` at ``altitude`` (m), in m.

    ``L_z = h`` and ``L_x = L_y = h / (0.177 + 0.000823 h)^1.2`` with ``h`` in
    feet (``DrydenWind.__init__``).
    """
    lz_ft = 3.281 * altitude
    lx_ft = lz_ft / ((0.177 + 0.000823 * lz_ft) ** 1.2)
    return lx_ft / 3.281, lx_ft / 3.281, lz_ft / 3.281


def dryden_filter(scale_length: float, sigma: float, dt: float) -> tuple[np.ndarray, np.ndarray]:
    """Coefficients ``(b, a)`` of rotorpy's ``GustModelBase.run`` as a linear filter.

    ``y_k = (C4 u_k + C5 u_{k−1} + C6 u_{k−2} − C2 y_{k−1} − C3 y_{k−2}) / C1``,
    i.e. ``b = [C4, C5, C6] / C1`` and ``a = [1, C2/C1, C3/C1]`` for
    :func:`scipy.signal.lfilter`.

    Parameters
    ----------
    scale_length : float
        Dryden scale length L, m.
    sigma : float
        The σ given to rotorpy's filter, m/s.
    dt : float
        Step, s.
    """
    v = DRYDEN_AIRSPEED
    b_ = 2.0 * math.sqrt(3.0) * scale_length / v
    c_ = 2.0 * scale_length / v
    alpha = sigma * math.sqrt(2.0 * scale_length / math.pi / v)
    beta = alpha * b_
    delta = 2.0 * c_
    gamma = c_ * c_
    c1 = 1.0 + 2.0 * delta / dt + 4.0 * gamma / dt / dt
    c2 = 2.0 - 8.0 * gamma / dt / dt
    c3 = 1.0 - 2.0 * delta / dt + 4.0 * gamma / dt / dt
    c4 = alpha + 2.0 * beta / dt
    c5 = 2.0 * alpha
    c6 = alpha - 2.0 * beta / dt
    return np.array([c4, c5, c6]) / c1, np.array([1.0, c2 / c1, c3 / c1])


def stationary_std(scale_length: float, sigma: float, dt: float) -> float:
    """Stationary standard deviation of rotorpy's gust filter output, m/s.

    For input noise ``U(−1, 1)`` (variance 1/3) the output variance is
    ``Σ h_k² / 3`` with ``h`` the filter's impulse response, summed until it
    has decayed by ``e^−40`` (40 time constants ``2L/V``). (A discrete
    Lyapunov solve is ill-conditioned here: the double pole sits within
    1e-4 of 1 at a 1 ms step.) Close to ``σ sqrt(dt/(3π))``.
    """
    from scipy.signal import lfilter

    b, a = dryden_filter(scale_length, sigma, dt)
    n = int(math.ceil(40.0 * 2.0 * scale_length / DRYDEN_AIRSPEED / dt)) + 16
    impulse = np.zeros(n)
    impulse[0] = 1.0
    h = lfilter(b, a, impulse)
    return float(math.sqrt(float(np.dot(h, h)) / 3.0))


#: A wind speed per world axis, m/s (the mean wind may point either way).
_WIND_AXIS = Real(lo=-100.0, hi=100.0, unit="m/s")
#: A gust standard deviation per world axis, m/s.
_SIGMA_AXIS = Real(lo=0.0, hi=100.0, unit="m/s")
#: A positive time (step or duration), s.
_POSITIVE_TIME = Real(lo=0.0, lo_open=True, unit="s")


@dataclass(frozen=True)
class WindSpec:
    """Wind acting on the rotorpy plant (through rotorpy's aerodynamics: the airspeed is ``v − w``).

    Parameters
    ----------
    kind : {"none", "constant", "dryden"}
        No wind; a constant wind ``mean``; or ``mean`` plus rotorpy's Dryden
        gust calibrated to ``sigma`` (module docstring). Default "none".
    mean : tuple of 3 float
        Mean (or constant) wind in the world frame, m/s. Default (0, 0, 0).
        Valid: finite, each |·| <= 100. Ignored for "none".
    sigma : tuple of 3 float
        Target stationary standard deviation of the gust per world axis,
        m/s (used by "dryden" only). Default (1, 1, 0.5). Valid: finite,
        in [0, 100].
    altitude : float
        Altitude that sets the Dryden scale lengths, m. Default 2
        (rotorpy's default). Valid: (0, 1000].
    seed : int
        Seed of the gust noise (numpy ``default_rng``). Default 0. Valid:
        integer >= 0.

    Raises
    ------
    ValueError
        If a field is outside its valid range; the message names the field.
    """

    kind: str = "none"
    mean: tuple[float, float, float] = (0.0, 0.0, 0.0)
    sigma: tuple[float, float, float] = (1.0, 1.0, 0.5)
    altitude: float = 2.0
    seed: int = 0

    #: Valid values of each field (see :mod:`quadmpc.engine.validation`).
    FIELD_SPECS: ClassVar[Mapping[str, Spec]] = MappingProxyType({
        "kind": OneOf(WIND_KINDS, bare=True),
        "mean": Vector(_WIND_AXIS, 3),
        "sigma": Vector(_SIGMA_AXIS, 3),
        "altitude": Real(lo=0.0, hi=1000.0, lo_open=True, unit="m"),
        "seed": Int(lo=0),
    })

    def __post_init__(self) -> None:
        check_fields(self, **self.FIELD_SPECS)

    def with_seed(self, seed: int) -> "WindSpec":
        """A copy with another noise seed."""
        return WindSpec(kind=self.kind, mean=self.mean, sigma=self.sigma, altitude=self.altitude, seed=seed)

    def rotorpy_sigma(self, dt: float) -> tuple[float, float, float]:
        """The σ to give rotorpy's ``DrydenGust`` at step ``dt`` (s) for the target :attr:`sigma`, m/s."""
        lengths = dryden_scale_lengths(self.altitude)
        return tuple(s / stationary_std(L, 1.0, dt) for s, L in zip(self.sigma, lengths))  # type: ignore[return-value]

    def sequence(self, n_steps: int, dt: float) -> np.ndarray:
        """Wind at each of ``n_steps`` steps of ``dt`` seconds from t = 0, m/s, shape (n_steps, 3).

        "dryden": rotorpy's recursion with the calibrated σ, after the
        burn-in (module docstring); deterministic for a given seed.
        """
        from scipy.signal import lfilter

        n = Int(lo=0).check("n_steps", n_steps)
        if self.kind == "none":
            return np.zeros((n, 3))
        out = np.tile(np.asarray(self.mean, dtype=float), (n, 1))
        if self.kind == "constant" or n == 0:
            return out
        lengths = dryden_scale_lengths(self.altitude)
        burn = int(math.ceil(BURN_IN_TIME_CONSTANTS * 2.0 * max(lengths) / DRYDEN_AIRSPEED / dt))
        rng = np.random.default_rng(self.seed)
        noise = rng.uniform(-1.0, 1.0, size=(burn + n, 3))
        scaled = self.rotorpy_sigma(dt)
        for axis in range(3):
            if self.sigma[axis] == 0.0:
                continue
            b, a = dryden_filter(lengths[axis], scaled[axis], dt)
            out[:, axis] += lfilter(b, a, noise[:, axis])[burn:]
        return out

    def to_dict(self) -> dict[str, Any]:
        """JSON-serialisable description."""
        return {"kind": self.kind, "mean": list(self.mean), "sigma": list(self.sigma),
                "altitude": self.altitude, "seed": self.seed}


def measured_gust_std(wind: np.ndarray) -> np.ndarray:
    """Standard deviation per axis of a wind record about its own mean, m/s, shape (3,).

    Parameters
    ----------
    wind : numpy.ndarray, shape (n, 3)
        Wind at the vehicle, m/s.
    """
    w = np.asarray(wind, dtype=float).reshape(-1, 3)
    return w.std(axis=0)


class DrydenWindProfile:
    """A rotorpy wind profile (``update(t, position) -> (3,) m/s``) playing a :class:`WindSpec`.

    Precomputes ``duration / dt`` samples of :meth:`WindSpec.sequence` and
    returns them in turn, one per call (like rotorpy's ``DrydenGust``, which
    advances its filter by ``dt`` at every call whatever ``t`` is); after the
    last sample it holds it.

    Parameters
    ----------
    spec : WindSpec
        The wind (any kind).
    dt : float
        The simulator step (rotorpy ``Environment``: ``1 / sim_rate``), s.
    duration : float
        Length of the flight, s.
    """

    def __init__(self, spec: WindSpec, dt: float, duration: float) -> None:
        InstanceOf(WindSpec).check("spec", spec)
        dt = _POSITIVE_TIME.check("dt", dt)
        duration = _POSITIVE_TIME.check("duration", duration)
        self._samples = spec.sequence(int(math.ceil(duration / dt)) + 2, dt)
        self._k = 0

    def update(self, t: float, position: Any) -> np.ndarray:
        """The next wind sample (world frame, m/s, shape (3,))."""
        k = min(self._k, self._samples.shape[0] - 1)
        self._k += 1
        return self._samples[k].copy()


class WindStream:
    """The wind one stepper flies, inner step by inner step (the plant's ``wind`` kernel input).

    A :class:`WindSpec`'s :meth:`~WindSpec.sequence` drawn once per run and
    grown as needed, or a record played instead (:meth:`play`). Implements
    :class:`quadmpc.quadrotor.plants.stepper.WindSource`.

    Parameters
    ----------
    spec : WindSpec
        The plant's wind.
    dt : float
        Inner step, s.
    """

    #: Length of the first Dryden draw of a run, s (longer runs regrow it).
    CHUNK_S = 60.0

    def __init__(self, spec: WindSpec, dt: float) -> None:
        self.spec = InstanceOf(WindSpec).check("spec", spec)
        self.dt = _POSITIVE_TIME.check("dt", dt)
        self._record: Optional[np.ndarray] = None
        self.restart()

    def restart(self) -> None:
        """Start a run: the next sample is that of t = 0 (a played record starts again)."""
        self._all: Optional[np.ndarray] = None
        self._pos = 0

    def play(self, record: Optional[Any]) -> None:
        """Fly ``record`` (world wind at each inner step from t = 0, m/s, shape (n, 3), finite) instead of the spec;
        None: back to the spec."""
        if record is None:
            self._record = None
            return
        what = "a finite array of shape (n, 3) (m/s)"
        arr = real_array("record", record, what)
        if arr.ndim != 2 or arr.shape[1] != 3 or arr.shape[0] < 1 or not np.all(np.isfinite(arr)):
            raise FieldError("record", f"record must be {what}, got shape {arr.shape}")
        self._record = arr

    def take(self, n: int) -> np.ndarray:
        """The next ``n`` wind samples (m/s, (n, 3)); the whole run's sequence is drawn once, grown as needed.

        Raises
        ------
        ValueError
            When a played record is shorter than the run.
        """
        if self._record is not None:
            need = self._pos + n
            if need > self._record.shape[0]:
                raise ValueError(f"the wind record has {self._record.shape[0]} steps, the run needs more")
            out = self._record[self._pos:need]
            self._pos = need
            return out
        spec = self.spec
        if spec.kind != "dryden":
            return np.tile(np.asarray(spec.mean if spec.kind == "constant" else (0.0, 0.0, 0.0)), (n, 1))
        need = self._pos + n
        if self._all is None or self._all.shape[0] < max(need, 1):
            # Regenerate a longer sequence from the same seed (the noise stream is
            # the same, so the samples already flown do not change).
            length = max(need, int(math.ceil(self.CHUNK_S / self.dt)),
                         0 if self._all is None else 2 * self._all.shape[0])
            self._all = spec.sequence(length, self.dt)
        out = self._all[self._pos:need]
        self._pos = need
        return out
