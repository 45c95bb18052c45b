"""The metrics of a run, defined once here and used everywhere."""

from __future__ import annotations

import math
from typing import TYPE_CHECKING, Any, Mapping

import numpy as np

from quadmpc.quadrotor.params import PAPER_Q, PAPER_R, VehicleParams
from quadmpc.engine.validation import OrNone, Real

if TYPE_CHECKING:
    from quadmpc.quadrotor.results.result import SimResult

__all__ = ["DEFAULT_DEGRADED_THRESHOLD_M", "compute_metrics"]

# Specs of the scalar arguments (see :mod:`quadmpc.engine.validation`).
_TIME = Real()
_POSITIVE = Real(lo=0.0, lo_open=True)
_NONNEGATIVE = Real(lo=0.0)
_MAYBE_POSITIVE = OrNone(_POSITIVE)

#: Median position error after settling (t >= after_s) above which a run that
#: did not diverge is flagged ``degraded``: it no longer tracks, m. 0.3 m is
#: far beyond every nominal, windy or mismatched run of the documentation (the worst,
#: cgmres in the Dryden turbulence on rotorpy, has a median near 0.2 m) and
#: well below the 1.1 m limit cycles of a loop that oscillates on rotorpy.
DEFAULT_DEGRADED_THRESHOLD_M = 0.3


def _info_number(info: Mapping[str, Any], key: str) -> float | None:
    """``info[key]`` or ``info["params"][key]`` as a float, if present."""
    for source in (info, info.get("params") if isinstance(info.get("params"), Mapping) else None):
        if source is not None and isinstance(source.get(key), (int, float)) and not isinstance(
            source.get(key), bool
        ):
            return float(source[key])
    return None


def _first_number(*candidates: float | None) -> float:
    """The first candidate that is not None, as a float."""
    return float(next(c for c in candidates if c is not None))


def _weight_matrix(w: Any, n: int, name: str) -> np.ndarray:
    """A weight given as a diagonal (n,) or a matrix (n, n), as (n, n)."""
    arr = np.asarray(w, dtype=float)
    if arr.shape == (n,):
        return np.diag(arr)
    if arr.shape == (n, n):
        return arr
    raise ValueError(f"{name} must have shape ({n},) (diagonal) or ({n}, {n}), got {arr.shape}")


def _gust_intervals(gusts: Any, info: Mapping[str, Any]) -> list[tuple[float, float]]:
    """(start, duration) pairs from an argument or from ``info``.

    Accepts a Disturbance-like object (with ``.gusts``), GustEvent-like objects
    (``.start``, ``.duration``), mappings with those keys, or pairs.
    """
    if gusts is None:
        dist = info.get("disturbance")
        if isinstance(dist, Mapping) and "gusts" in dist:
            gusts = dist["gusts"]
        elif "gusts" in info:
            gusts = info["gusts"]
        else:
            return []
    if hasattr(gusts, "gusts"):
        gusts = gusts.gusts
    out = []
    for g in gusts:
        if hasattr(g, "start") and hasattr(g, "duration"):
            out.append((float(g.start), float(g.duration)))
        elif isinstance(g, Mapping):
            out.append((float(g["start"]), float(g["duration"])))
        else:
            start, duration = g[0], g[1]
            out.append((float(start), float(duration)))
    return sorted(out)


def _stat(values: np.ndarray, fn: Any) -> float:
    """``fn(values)`` as a float, NaN for an empty array."""
    return float(fn(values)) if values.size else float("nan")


def compute_metrics(
    result: SimResult,
    q: Any = None,
    r: Any = None,
    *,
    mass: float | None = None,
    gravity: float | None = None,
    after_s: float = 5.0,
    dt: float | None = None,
    gusts: Any = None,
    gust_window_s: float = 2.0,
    pre_gust_s: float = 1.0,
    recovery_floor_m: float = 5e-3,
    bound_tol: float = 1e-9,
    degraded_threshold_m: float = DEFAULT_DEGRADED_THRESHOLD_M,
) -> dict[str, Any]:
    """Metrics of a run, as plain JSON-serialisable Python types.

    Rows with a non-finite value are ignored, so a run that stopped early
    (``status != OK``) still gets metrics over its finite part. A metric with
    no data is ``float("nan")`` (written as ``null`` by
    :func:`save_summary_json`).

    Parameters
    ----------
    result : SimResult
    q : array_like, shape (6,) or (6, 6), optional
        State weight of the closed-loop cost; default
        diag(:data:`~quadmpc.quadrotor.params.PAPER_Q`) = diag(100, 100, 320, 300, 340, 160) (paper §4.1).
    r : array_like, shape (3,) or (3, 3), optional
        Input weight; default diag(:data:`~quadmpc.quadrotor.params.PAPER_R`), the identity.
    mass : float, optional
        Mass for the feed-forward force ``u_r = m (a_r + g e3)``, kg. Default
        ``info["mass"]`` (or ``info["params"]["mass"]``), else
        :class:`~quadmpc.quadrotor.params.VehicleParams`'s default (1.12).
    gravity : float, optional
        m/s²; default from ``info`` likewise, else VehicleParams' 9.81.
    after_s : float, default 5.0
        Start of the window of ``rmse_after_5s_m``, s (samples with
        ``t >= after_s − 1e-9``, the slack absorbing rounding of ``k·Δt``).
    dt : float, optional
        Length of the last sample's interval in the cost, s. Default
        ``info["dt"]``, else the previous interval.
    gusts : Disturbance, sequence of GustEvent / mappings / (start, duration), optional
        Gusts to analyse; default ``info["disturbance"]["gusts"]`` or
        ``info["gusts"]`` if present, else none.
    gust_window_s : float, default 2.0
        Window after each gust onset in which the peak deviation is taken, s.
    pre_gust_s : float, default 1.0
        Window before the onset defining the pre-gust error, s.
    recovery_floor_m : float, default 5e-3
        Lowest recovery threshold, m.
    bound_tol : float, default 1e-9
        Tolerance of the bound-violation count, N.
    degraded_threshold_m : float, default 0.3
        Threshold of the ``degraded`` flag, m (:data:`DEFAULT_DEGRADED_THRESHOLD_M`).

    Returns
    -------
    dict
        ``rmse_m``
            ``sqrt(mean ‖p − p_r‖²)`` over the controller instants, m.
        ``rmse_after_5s_m``
            The same over ``t >= after_s``, m.
        ``max_error_m``
            ``max ‖p − p_r‖``, m.
        ``median_error_after_5s_m``
            Median of ``‖p − p_r‖`` over ``t >= after_s``, m.
        ``degraded``, ``degraded_threshold_m``
            True when the run ended ``ok`` but no longer tracks: its error
            stays above ``degraded_threshold_m`` after settling (the median
            error over ``t >= after_s`` exceeds it, i.e. more than half of the
            settled samples do). False without settled samples.
        ``rotor_saturation_share``
            Fraction of the plant's inner steps in which a rotor command was
            clipped to its speed limits (``info["plant_run"]``, reported by
            the rotorpy plant); NaN for plants without rotors.
        ``closed_loop_cost``
            ``Σ_k [½ e_kᵀ Q e_k + ½ (u_k − u_r,k)ᵀ R (u_k − u_r,k)] Δt_k`` with
            ``e = [p − p_r; v − v_r]``, ``Δt_k = t_{k+1} − t_k`` (left
            Riemann sum: ``u_k`` acts on ``[t_k, t_{k+1})``).
        ``median_update_us``, ``p95_update_us``, ``p99_update_us``, ``max_update_us``
            Statistics of ``records.update_ns`` in µs (``numpy.percentile``,
            linear interpolation); ``median_solver_us`` and ``p99_solver_us``
            likewise for ``records.solver_ns``.
        ``mean_residual_norm``, ``max_residual_norm``
            Over the finite ‖F‖ records.
        ``fallbacks``, ``fallback_rate``, ``fallbacks_by_code``
            Number and fraction of updates with a nonzero fallback code, and
            the count per code (string keys).
        ``bound_violations``
            Samples (with finite u) where some component of u lies outside
            ``[u_min − tol, u_max + tol]``; 0 without bounds.
        ``mean_horizon``
            Mean N over the records with N > 0.
        ``gust_start_s``, ``gust_pre_error_m``, ``gust_peak_deviation_m``, ``gust_recovery_time_s``
            One entry per gust (sorted by onset ``s``, end ``e = s + duration``):
            the pre-gust error is ``max ‖p − p_r‖`` over ``[s − pre_gust_s, s)``
            (0 without samples); the peak deviation is ``max ‖p − p_r‖`` over
            ``[s, s + gust_window_s]``; with the threshold
            ``max(2 × pre-gust error, recovery_floor_m)`` the recovery time is
            ``t_k − e`` for the first sample ``t_k >= e`` after which the
            error stays below the threshold up to the next gust's onset (or
            the end of the run): a settling time, resolved to the controller
            period. 0 when the error is already below at ``e``; NaN if it has
            not settled by then.
        ``status``, ``sim_wall_s``, ``n_samples``, ``n_updates``, ``duration_s``
            Run bookkeeping.
    """
    mass = _MAYBE_POSITIVE.check("mass", mass)
    gravity = _MAYBE_POSITIVE.check("gravity", gravity)
    dt = _MAYBE_POSITIVE.check("dt", dt)
    after_s = _TIME.check("after_s", after_s)
    gust_window_s = _POSITIVE.check("gust_window_s", gust_window_s)
    pre_gust_s = _NONNEGATIVE.check("pre_gust_s", pre_gust_s)
    recovery_floor_m = _NONNEGATIVE.check("recovery_floor_m", recovery_floor_m)
    bound_tol = _NONNEGATIVE.check("bound_tol", bound_tol)
    threshold = _POSITIVE.check("degraded_threshold_m", degraded_threshold_m)
    info = result.info
    nan = float("nan")
    nominal = VehicleParams()
    m = _first_number(mass, _info_number(info, "mass"), nominal.mass)
    g = _first_number(gravity, _info_number(info, "gravity"), nominal.gravity)
    Q = _weight_matrix(PAPER_Q if q is None else q, 6, "q")
    R = _weight_matrix(PAPER_R if r is None else r, 3, "r")
    t = result.t
    K = t.shape[0]

    # Position error at the controller instants, ignoring non-finite rows.
    err = np.linalg.norm(result.position_error, axis=1)
    ok = np.isfinite(err)
    err_ok = err[ok]
    late = ok & (t >= after_s - 1e-9)
    rmse = math.sqrt(float(np.mean(err_ok**2))) if err_ok.size else nan
    rmse_late = math.sqrt(float(np.mean(err[late] ** 2))) if late.any() else nan
    max_err = float(np.max(err_ok)) if err_ok.size else nan
    median_late = float(np.median(err[late])) if late.any() else nan
    degraded = bool(result.status.value == "ok" and late.any() and median_late > threshold)
    plant_run = info.get("plant_run") if isinstance(info.get("plant_run"), Mapping) else {}
    saturation = plant_run.get("rotor_saturation_share")
    saturation = float(saturation) if isinstance(saturation, (int, float)) and not isinstance(saturation, bool) else nan

    # Closed-loop cost: stage cost weighted by the interval each input acts on.
    e_x = np.hstack([result.position_error, result.velocity_error])
    u_r = m * (result.ref_a + np.array([0.0, 0.0, g]))
    du = result.u - u_r
    with np.errstate(invalid="ignore", over="ignore"):
        stage = 0.5 * np.einsum("ki,ij,kj->k", e_x, Q, e_x) + 0.5 * np.einsum("ki,ij,kj->k", du, R, du)
    last_dt = dt if dt is not None else _info_number(info, "dt")
    if K >= 2:
        dts = np.append(np.diff(t), t[-1] - t[-2] if last_dt is None else last_dt)
    else:
        dts = np.full(K, nan if last_dt is None else last_dt)
    weighted = stage * dts
    cost_ok = np.isfinite(weighted)
    cost = float(np.sum(weighted[cost_ok])) if cost_ok.any() else nan

    # Controller timing and solver diagnostics.
    rec = result.records
    n_upd = len(rec)
    upd_us = rec.update_ns.astype(np.float64) / 1e3
    sol_us = rec.solver_ns.astype(np.float64) / 1e3
    res = rec.residual_norm[np.isfinite(rec.residual_norm)]
    nonzero_fb = rec.fallback != 0
    codes, counts = np.unique(rec.fallback[nonzero_fb], return_counts=True)
    horizons = rec.horizon[rec.horizon > 0]

    # Input bounds (the simulator's own bounds, not the controller's claim).
    u_ok = np.all(np.isfinite(result.u), axis=1)
    violating = np.zeros(K, dtype=bool)
    if result.u_min is not None:
        violating |= np.any(result.u < result.u_min - bound_tol, axis=1)
    if result.u_max is not None:
        violating |= np.any(result.u > result.u_max + bound_tol, axis=1)
    violations = int(np.count_nonzero(violating & u_ok))

    # Gust response.
    intervals = _gust_intervals(gusts, info)
    t_end = float(t[ok][-1]) if ok.any() else nan
    starts_all = [s for s, _ in intervals]
    g_start, g_pre, g_peak, g_rec = [], [], [], []
    for s, d in intervals:
        e_end = s + d
        pre_mask = ok & (t >= s - pre_gust_s) & (t < s)
        pre = float(np.max(err[pre_mask])) if pre_mask.any() else 0.0
        peak_mask = ok & (t >= s) & (t <= s + gust_window_s)
        peak = float(np.max(err[peak_mask])) if peak_mask.any() else nan
        threshold = max(2.0 * pre, recovery_floor_m)
        later = [s2 for s2 in starts_all if s2 >= e_end and s2 > s]
        horizon_end = min(later) if later else t_end
        win = ok & (t >= e_end - 1e-12) & (t <= horizon_end)
        t_win, err_win = t[win], err[win]
        if t_win.size == 0:
            recovery = nan
        else:
            above = np.nonzero(err_win >= threshold)[0]
            if above.size == 0:
                recovery = 0.0
            elif above[-1] == t_win.size - 1:
                recovery = nan  # still above the threshold at the end of the window
            else:
                recovery = max(float(t_win[above[-1] + 1] - e_end), 0.0)
        g_start.append(float(s))
        g_pre.append(pre)
        g_peak.append(peak)
        g_rec.append(recovery)

    return {
        "status": result.status.value,
        "rmse_m": rmse,
        "rmse_after_5s_m": rmse_late,
        "max_error_m": max_err,
        "median_error_after_5s_m": median_late,
        "degraded": degraded,
        "degraded_threshold_m": threshold,
        "rotor_saturation_share": saturation,
        "closed_loop_cost": cost,
        "median_update_us": _stat(upd_us, np.median),
        "p95_update_us": _stat(upd_us, lambda a: np.percentile(a, 95)),
        "p99_update_us": _stat(upd_us, lambda a: np.percentile(a, 99)),
        "max_update_us": _stat(upd_us, np.max),
        "median_solver_us": _stat(sol_us, np.median),
        "p99_solver_us": _stat(sol_us, lambda a: np.percentile(a, 99)),
        "mean_residual_norm": _stat(res, np.mean),
        "max_residual_norm": _stat(res, np.max),
        "fallbacks": int(np.count_nonzero(nonzero_fb)),
        "fallback_rate": float(np.count_nonzero(nonzero_fb) / n_upd) if n_upd else nan,
        "fallbacks_by_code": {str(int(c)): int(n) for c, n in zip(codes, counts)},
        "bound_violations": violations,
        "mean_horizon": _stat(horizons.astype(np.float64), np.mean),
        "gust_start_s": g_start,
        "gust_pre_error_m": g_pre,
        "gust_peak_deviation_m": g_peak,
        "gust_recovery_time_s": g_rec,
        "sim_wall_s": result.sim_wall_s,
        "n_samples": int(K),
        "n_updates": int(n_upd),
        "duration_s": float(t[-1] - t[0]) if K else 0.0,
    }
