"""Tests of quadmpc.quadrotor.results and quadmpc.engine.io (data containers, metrics, files)."""

from __future__ import annotations

import csv
import json
import math
import os

import numpy as np
import pytest

from quadmpc.quadrotor.disturbances import gust_preset
from quadmpc.engine.io import atomic_path, atomic_write_bytes, atomic_write_text
from quadmpc.engine.recording import RecordBuffer
from quadmpc.quadrotor.results import (
    CSV_COLUMNS,
    ExitStatus,
    SimResult,
    UpdateRecords,
    compute_metrics,
    load_npz,
    save_csv,
    save_npz,
    save_summary_json,
)

DT = 0.1


def make_records(n: int, *, update_ns=None, residual=None, fallback=None, horizon=None) -> UpdateRecords:
    """Records of n updates at t = k·DT with optional overrides."""
    return UpdateRecords(
        t=np.arange(n) * DT,
        residual_norm=np.full(n, 1e-3) if residual is None else residual,
        iterations=np.full(n, 5),
        fallback=np.zeros(n, dtype=int) if fallback is None else fallback,
        horizon=np.full(n, 10) if horizon is None else horizon,
        update_ns=np.full(n, 4000) if update_ns is None else update_ns,
        solver_ns=np.full(n, 3000),
    )


def make_result(K: int = 300, *, offset=(0.01, 0.0, 0.0), du=(0.0, 0.0, 0.0), mass=1.12, **kwargs) -> SimResult:
    """A synthetic run on the lissajous reference: p = p_r + offset, v = v_r, u = u_r + du."""
    t = np.arange(K) * DT
    ref_p = np.column_stack([0.5 * np.sin(0.3 * t), 0.3 * np.sin(0.6 * t), np.full(K, 0.4)])
    ref_v = np.column_stack([0.15 * np.cos(0.3 * t), 0.18 * np.cos(0.6 * t), np.zeros(K)])
    ref_a = np.column_stack([-0.045 * np.sin(0.3 * t), -0.108 * np.sin(0.6 * t), np.zeros(K)])
    x = np.zeros((K, 12))
    x[:, 0:3] = ref_p + np.asarray(offset)
    x[:, 3:6] = ref_v
    x[:, 6:9] = 0.01 * np.sin(t)[:, None]
    u = mass * (ref_a + np.array([0.0, 0.0, 9.81])) + np.asarray(du)
    defaults = dict(
        t=t, x=x, u=u, ref_p=ref_p, ref_v=ref_v, ref_a=ref_a,
        records=make_records(K), info={"controller": "test", "mass": mass, "dt": DT},
        sim_wall_s=1.5, u_min=np.array([-8.0, -8.0, 2.0]), u_max=np.array([8.0, 8.0, 22.0]),
    )  # fmt: skip
    defaults.update(kwargs)
    return SimResult(**defaults)


def assert_plain_json(obj) -> None:
    """Recursively check that obj only holds plain Python JSON types."""
    if isinstance(obj, dict):
        assert all(isinstance(k, str) for k in obj)
        for v in obj.values():
            assert_plain_json(v)
    elif isinstance(obj, list):
        for v in obj:
            assert_plain_json(v)
    else:
        assert obj is None or type(obj) in (bool, int, float, str), type(obj)


# ---------------------------------------------------------------------------- metrics
def test_rmse_of_constant_offset():
    # Reference: p = p_r + a constant 1 cm offset => every error norm is 0.01 m
    # exactly up to rounding; tolerance 1e-12 m.
    res = make_result(offset=(0.006, 0.008, 0.0))
    m = compute_metrics(res)
    assert m["rmse_m"] == pytest.approx(0.01, abs=1e-12)
    assert m["rmse_after_5s_m"] == pytest.approx(0.01, abs=1e-12)
    assert m["max_error_m"] == pytest.approx(0.01, abs=1e-12)
    assert m["status"] == "ok"
    assert m["n_samples"] == 300 and m["n_updates"] == 300


def test_rmse_after_5s_uses_only_late_samples():
    # Offset 3 cm before t = 5 s and 1 cm after: the late RMSE is 0.01 (1e-12);
    # the whole-run RMSE is sqrt((50·0.03² + 250·0.01²)/300) (1e-12).
    res = make_result()
    x = res.x.copy()
    x[:50, 0] += 0.02
    res = make_result(x=x)
    m = compute_metrics(res)
    assert m["rmse_after_5s_m"] == pytest.approx(0.01, abs=1e-12)
    assert m["rmse_m"] == pytest.approx(math.sqrt((50 * 0.03**2 + 250 * 0.01**2) / 300), abs=1e-12)
    assert m["max_error_m"] == pytest.approx(0.03, abs=1e-12)


def test_update_time_percentiles():
    # Reference: numpy.percentile (linear) of the known update times; exact.
    rng = np.random.default_rng(0)
    ns = rng.integers(1_000, 100_000, size=300)
    res = make_result(records=make_records(300, update_ns=ns))
    m = compute_metrics(res)
    us = ns / 1e3
    assert m["median_update_us"] == pytest.approx(np.median(us), rel=1e-15)
    assert m["p95_update_us"] == pytest.approx(np.percentile(us, 95), rel=1e-15)
    assert m["p99_update_us"] == pytest.approx(np.percentile(us, 99), rel=1e-15)
    assert m["max_update_us"] == pytest.approx(us.max(), rel=1e-15)
    assert m["median_solver_us"] == pytest.approx(3.0, rel=1e-15)


def test_closed_loop_cost_known_value():
    # Reference: e = [0.01, 0, 0, 0, 0, 0], u − u_r = [1, 0, 0] at every sample,
    # so each stage cost is ½·100·1e-4 + ½·1 = 0.505, weighted by Δt = 0.1 s
    # over 300 samples: 15.15 (relative tolerance 1e-12).
    m = compute_metrics(make_result(du=(1.0, 0.0, 0.0)))
    assert m["closed_loop_cost"] == pytest.approx(300 * 0.1 * 0.505, rel=1e-12)


def test_closed_loop_cost_weights_and_mass_are_arguments():
    # With the run flown at mass 2 kg, u − u_r = 0 when the metric uses that
    # mass (from info or the argument); with 1.12 kg the gap is 0.88·(a_r + g e3).
    res = make_result(offset=(0.0, 0.0, 0.0), mass=2.0)
    assert compute_metrics(res)["closed_loop_cost"] == pytest.approx(0.0, abs=1e-20)
    no_mass = make_result(offset=(0.0, 0.0, 0.0), mass=2.0, info={})
    expected_du = 0.88 * (no_mass.ref_a + np.array([0, 0, 9.81]))
    expected = np.sum(0.5 * np.sum(expected_du**2, axis=1) * 0.1)
    assert compute_metrics(no_mass)["closed_loop_cost"] == pytest.approx(expected, rel=1e-12)
    assert compute_metrics(no_mass, mass=2.0)["closed_loop_cost"] == pytest.approx(0.0, abs=1e-20)
    # Custom weights: Q = diag(2, 0, ...) on a 1 cm x offset: ½·2·1e-4·0.1·300 (1e-12).
    m = compute_metrics(make_result(), q=[2, 0, 0, 0, 0, 0], r=np.zeros((3, 3)))
    assert m["closed_loop_cost"] == pytest.approx(0.5 * 2 * 1e-4 * 0.1 * 300, rel=1e-12)


def test_metrics_nan_safe_on_failed_run():
    # A run that diverged with NaN rows at the end gets the metrics of its finite
    # part (identical to a run truncated before the NaNs, to 1e-15 relative).
    good = make_result(K=120, du=(0.5, 0, 0))
    x = good.x.copy()
    x[100:] = np.nan
    u = good.u.copy()
    u[110:] = np.nan
    bad = make_result(K=120, du=(0.5, 0, 0), x=x, u=u, status=ExitStatus.NON_FINITE_STATE,
                      message="state became NaN")
    ref = make_result(K=100, du=(0.5, 0, 0))
    mb, mr = compute_metrics(bad), compute_metrics(ref)
    for key in ("rmse_m", "rmse_after_5s_m", "max_error_m", "closed_loop_cost"):
        assert math.isfinite(mb[key])
        assert mb[key] == pytest.approx(mr[key], rel=1e-15)
    assert mb["status"] == "non_finite_state"
    assert mb["bound_violations"] == 0
    json.dumps(mb)


def test_fallbacks_bounds_horizon_residuals():
    """Reference: counts by construction (4 fallbacks, 2 violations beyond the 1e-9 N bound tolerance),
    mean N = (5 + 15)/2 = 10 and mean ‖F‖ = mean(1, 2, 3, 6) = 3 over the finite records; 1e-15 relative."""
    K = 300
    fb = np.zeros(K, dtype=int)
    fb[[3, 4, 50]] = 1
    fb[7] = 3
    horizon = np.where(np.arange(K) < 150, 5, 15)
    residual = np.full(K, np.nan)
    residual[:4] = [1.0, 2.0, 3.0, 6.0]
    u_bad = make_result().u.copy()
    u_bad[10, 0] = 8.0 + 2e-9  # beyond the 1e-9 tolerance: a violation
    u_bad[11, 0] = -8.0 - 0.5e-9  # within the tolerance: not a violation
    u_bad[12, 2] = 1.0
    res = make_result(u=u_bad, records=make_records(K, fallback=fb, horizon=horizon, residual=residual))
    m = compute_metrics(res)
    assert m["fallbacks"] == 4
    assert m["fallback_rate"] == pytest.approx(4 / K, rel=1e-15)
    assert m["fallbacks_by_code"] == {"1": 3, "3": 1}
    assert m["bound_violations"] == 2
    assert m["mean_horizon"] == pytest.approx(10.0, rel=1e-15)
    assert m["mean_residual_norm"] == pytest.approx(3.0, rel=1e-15)
    assert m["max_residual_norm"] == 6.0
    # Without bounds nothing can be violated.
    assert compute_metrics(make_result(u=u_bad, u_min=None, u_max=None))["bound_violations"] == 0


def _gust_result(recovered: bool = True) -> SimResult:
    # Error 1 mm everywhere; after the gust at 10 s (0.2 s) it is 2 cm on
    # [10.0, 11.3) with a 5 cm peak at 10.5 s, then back to 1 mm.
    base = make_result(offset=(0.001, 0.0, 0.0), info={"controller": "test", "mass": 1.12,
                       "disturbance": gust_preset("small", times=(10.0,)).to_dict()})
    x = base.x.copy()
    idx = np.arange(100, 113 if recovered else 300)
    x[idx, 0] = base.ref_p[idx, 0] + 0.02
    x[105, 0] = base.ref_p[105, 0] + 0.05
    return make_result(x=x, info=base.info)


def test_gust_peak_and_recovery():
    # Reference values by construction: peak 0.05 m; pre-gust error 1 mm, so the
    # threshold is max(2 mm, 5 mm) = 5 mm; the last sample above it is t = 11.2 s,
    # hence recovery at 11.3 s, 1.1 s after the gust end 10.2 s (tolerance 1e-9 s).
    m = compute_metrics(_gust_result())
    assert m["gust_start_s"] == [10.0]
    assert m["gust_pre_error_m"][0] == pytest.approx(0.001, abs=1e-12)
    assert m["gust_peak_deviation_m"][0] == pytest.approx(0.05, abs=1e-12)
    assert m["gust_recovery_time_s"][0] == pytest.approx(1.1, abs=1e-9)
    # Passing the gusts explicitly gives the same answer.
    m2 = compute_metrics(_gust_result(), gusts=gust_preset("small", times=(10.0,)))
    assert m2["gust_recovery_time_s"] == m["gust_recovery_time_s"]
    # No recovery before the end of the run: NaN (null in JSON).
    m3 = compute_metrics(_gust_result(recovered=False))
    assert math.isnan(m3["gust_recovery_time_s"][0])
    # A gust that does not push the error above the threshold: recovery time 0.
    m4 = compute_metrics(make_result(offset=(0.001, 0, 0)), gusts=[(10.0, 0.2)])
    assert m4["gust_recovery_time_s"] == [0.0]


@pytest.mark.parametrize("kwargs, message", [
    ({"after_s": "5"}, "after_s must be a finite number, got '5' (a string)"),
    ({"mass": True}, "mass must be None or a finite number > 0, got True (a bool)"),
    ({"gravity": 0.0}, "gravity must be None or a finite number > 0, got 0.0"),
    ({"dt": -0.1}, "dt must be None or a finite number > 0, got -0.1"),
    ({"gust_window_s": 0.0}, "gust_window_s must be a finite number > 0, got 0.0"),
    ({"pre_gust_s": float("nan")}, "pre_gust_s must be a finite number >= 0, got nan"),
    ({"recovery_floor_m": -1e-3}, "recovery_floor_m must be a finite number >= 0, got -0.001"),
    ({"bound_tol": None}, "bound_tol must be a finite number >= 0, got None"),
    ({"degraded_threshold_m": False}, "degraded_threshold_m must be a finite number > 0, got False (a bool)"),
])
def test_metric_arguments_are_validated(kwargs, message):
    with pytest.raises(ValueError) as err:
        compute_metrics(make_result(), **kwargs)
    assert str(err.value) == message


def test_metrics_are_plain_json():
    m = compute_metrics(_gust_result())
    assert_plain_json(m)
    json.dumps(m)
    s = make_result().summary()
    assert set(s) == {"status", "message", "metrics", "violations", "info"}
    assert_plain_json(s)


# ------------------------------------------------------------------------ containers
def test_record_buffer_grows_and_freezes():
    buf = RecordBuffer(capacity=2)
    for k in range(37):
        buf.append(k * 0.1, float("nan") if k == 3 else 1.0 / (k + 1), k % 6, k % 4, 10, 1000 + k, 900 + k)
    assert len(buf) == 37 and buf.capacity == 64
    rec = buf.freeze()
    assert len(rec) == 37
    np.testing.assert_array_equal(rec.t, np.arange(37) * 0.1)
    np.testing.assert_array_equal(rec.update_ns, 1000 + np.arange(37))
    assert rec.update_ns.dtype == np.int64 and rec.fallback.dtype == np.int64
    assert math.isnan(rec.residual_norm[3])
    assert not rec.t.flags.writeable
    # freeze copies: later appends do not alter a frozen record set.
    buf.append(9.9, 0.0, 0, 0, 0, 0, 0)
    assert len(rec) == 37
    joined = UpdateRecords.concatenate([rec, buf.freeze()])
    assert len(joined) == 75
    assert len(UpdateRecords.empty()) == 0 and len(UpdateRecords.concatenate([])) == 0


def test_record_buffer_appends_without_allocating():
    """Appends write into preallocated storage, which only doubles when full
    (amortised O(1), no allocation per control update). The cost itself is a
    benchmark figure, not a test."""
    buf = RecordBuffer(capacity=16)
    storage = buf._data
    for k in range(16):
        buf.append(0.1 * k, 1e-3, 5, 0, 10, 4000, 3000)
        assert buf._data is storage
    buf.append(1.6, 1e-3, 5, 0, 10, 4000, 3000)
    assert buf.capacity == 32 and len(buf) == 17
    assert buf.freeze().t[-1] == 1.6


def test_validation_errors_name_the_field():
    res = make_result(K=10)
    with pytest.raises(ValueError, match="SimResult.x"):
        SimResult(t=res.t, x=res.x[:, :6], u=res.u, ref_p=res.ref_p, ref_v=res.ref_v, ref_a=res.ref_a)
    with pytest.raises(ValueError, match="SimResult.status"):
        make_result(K=10, status="exploded")
    with pytest.raises(ValueError, match="SimResult.info"):
        make_result(K=10, info={"bad": object()})
    with pytest.raises(ValueError, match="SimResult.t"):
        make_result(K=10, t=np.arange(10)[::-1] * 0.1)
    with pytest.raises(ValueError, match="u_min"):
        make_result(K=10, u_min=np.array([9.0, -8, 2]))
    with pytest.raises(ValueError, match="UpdateRecords.fallback"):
        UpdateRecords(t=[0.0, 0.1], residual_norm=[0, 0], iterations=[1, 1], fallback=[0],
                      horizon=[5, 5], update_ns=[1, 1], solver_ns=[1, 1])
    with pytest.raises(ValueError, match="UpdateRecords.iterations"):
        UpdateRecords(t=[0.0], residual_norm=[0], iterations=[1.5], fallback=[0],
                      horizon=[5], update_ns=[1], solver_ns=[1])


def test_defaults_and_views():
    K = 5
    z3 = np.zeros((K, 3))
    u = np.tile([0.0, 3.0, 4.0], (K, 1))
    res = SimResult(t=np.arange(K) * 0.1, x=np.zeros((K, 12)), u=u, ref_p=z3, ref_v=z3, ref_a=z3,
                    info={"tuple": (1, 2), "arr": np.arange(2), "f": np.float32(0.5)})
    np.testing.assert_array_equal(res.thrust, np.full(K, 5.0))  # ‖u‖ for a point mass
    assert res.status is ExitStatus.OK and len(res.records) == 0
    assert res.info == {"tuple": [1, 2], "arr": [0, 1], "f": 0.5}
    assert res.p.shape == (K, 3) and res.attitude_error.shape == (K, 3)
    assert str(ExitStatus.ATTITUDE_SINGULAR) == "attitude_singular"
    assert {s.value for s in ExitStatus} == {
        "ok", "diverged", "attitude_singular", "non_finite_state", "controller_error", "interrupted",
        "constraint_violated"}
    with pytest.raises(ValueError):
        res.x[0, 0] = 1.0  # read-only storage: the result is immutable


# ----------------------------------------------------------------------------- files
def _random_result() -> SimResult:
    rng = np.random.default_rng(42)
    K = 57
    r = lambda *shape: rng.normal(size=(K,) + shape)  # noqa: E731
    rec = make_records(K, update_ns=rng.integers(0, 10**9, K), residual=r(),
                       fallback=rng.integers(0, 4, K), horizon=rng.integers(5, 16, K))
    x = r(12)
    x[-1] = np.nan
    return SimResult(
        t=np.cumsum(rng.random(K)), x=x, u=r(3), thrust=r(), torque=r(3), ref_p=r(3), ref_v=r(3),
        ref_a=r(3), ref_yaw=r(), euler_d=r(3), f_ext=r(3), records=rec, status=ExitStatus.DIVERGED,
        message="position error 12.3 m > 10 m", sim_wall_s=0.123456789,
        info={"controller": "cgmres", "N": 10, "kmax": 5, "nested": {"a": [1.5, 2.5], "b": None},
              "wind": "strong", "flag": True, "pi": math.pi},
        u_min=np.array([-8.0, -8.0, 2.0]), u_max=np.array([8.0, 8.0, 22.0]),
    )


@pytest.mark.parametrize("with_bounds", [True, False])
def test_npz_round_trip_exact(tmp_path, with_bounds):
    res = _random_result()
    if not with_bounds:
        res = SimResult(**{**{f: getattr(res, f) for f in res.__dataclass_fields__},
                           "u_min": None, "u_max": None})
    path = save_npz(res, tmp_path / "sub" / "run.npz")
    assert path.exists() and sorted(os.listdir(path.parent)) == ["run.npz"]
    back = load_npz(path)
    for name in ("t", "x", "u", "thrust", "torque", "ref_p", "ref_v", "ref_a", "ref_yaw", "euler_d", "f_ext"):
        assert np.array_equal(getattr(back, name), getattr(res, name), equal_nan=True), name
    for name, arr in res.records.as_dict().items():
        assert np.array_equal(getattr(back.records, name), arr, equal_nan=True), name
        assert getattr(back.records, name).dtype == arr.dtype
    assert back.status is ExitStatus.DIVERGED
    assert back.message == res.message and back.info == res.info and back.sim_wall_s == res.sim_wall_s
    if with_bounds:
        assert np.array_equal(back.u_min, res.u_min) and np.array_equal(back.u_max, res.u_max)
    else:
        assert back.u_min is None and back.u_max is None
    assert back.equals(res)


def test_csv_header_units_and_rows(tmp_path):
    res = _random_result()
    path = save_csv(res, tmp_path / "run.csv")
    with open(path, newline="") as fh:
        rows = list(csv.reader(fh))
    header, body = rows[0], rows[1:]
    assert tuple(header) == CSV_COLUMNS and len(set(header)) == len(header)
    assert len(body) == len(res) and all(len(row) == len(header) for row in body)
    unitless = {"residual_norm", "iterations", "fallback", "horizon"}
    units = ("_s", "_m", "_m_s", "_m_s2", "_rad", "_rad_s", "_N", "_Nm", "_ns")
    for name in header:
        assert name in unitless or name.endswith(units), name
    for needle in ("t_s", "x_m", "vx_m_s", "ux_N", "thrust_N", "tau_x_Nm", "residual_norm", "fallback"):
        assert needle in header
    # Floats are written exactly (repr), so the table reloads bitwise.
    col = header.index("vz_m_s")
    np.testing.assert_array_equal([float(r[col]) for r in body], res.v[:, 2])
    assert [int(r[header.index("fallback")]) for r in body] == res.records.fallback.tolist()


def test_summary_json_is_strict(tmp_path):
    path = save_summary_json(_random_result(), tmp_path / "summary.json")
    text = path.read_text()
    assert "NaN" not in text
    data = json.loads(text)
    assert data["status"] == "diverged" and data["info"]["controller"] == "cgmres"
    assert data["metrics"]["rmse_m"] is not None


def test_atomic_writes_leave_no_temp_files(tmp_path):
    target = tmp_path / "a" / "b" / "file.txt"
    atomic_write_text(target, "first\n")
    atomic_write_bytes(target, b"second\n")
    assert target.read_bytes() == b"second\n"
    assert os.listdir(target.parent) == ["file.txt"]


def test_atomic_write_failure_keeps_previous_file(tmp_path):
    target = tmp_path / "file.bin"
    atomic_write_bytes(target, b"old contents")

    class WriterCrash(RuntimeError):
        pass

    with pytest.raises(WriterCrash):
        with atomic_path(target) as tmp:
            tmp.write_bytes(b"half-writ")
            raise WriterCrash("disk on fire")
    assert target.read_bytes() == b"old contents"
    assert os.listdir(tmp_path) == ["file.bin"]


def test_save_npz_failure_keeps_previous_file(tmp_path, monkeypatch):
    path = tmp_path / "run.npz"
    res = make_result(K=10)
    save_npz(res, path)
    before = path.read_bytes()

    def broken(*args, **kwargs):
        raise OSError("no space left on device")

    monkeypatch.setattr(np, "savez_compressed", broken)
    with pytest.raises(OSError, match="no space"):
        save_npz(make_result(K=20), path)
    assert path.read_bytes() == before
    assert os.listdir(tmp_path) == ["run.npz"]
    assert load_npz(path).equals(res)


def test_a_constraint_violated_run_reached_its_end():
    """constraint_violated is a run flown to its end (past a bound): not marked as stopped in the figures, not a
    failed run of track; every other status but ok is one that stopped early."""
    ends = {s for s in ExitStatus if s.reached_end}
    assert ends == {ExitStatus.OK, ExitStatus.CONSTRAINT_VIOLATED}
    from quadmpc.experiments.figure_style import scale_runs

    K = 4
    z3 = np.zeros((K, 3))
    done = SimResult(t=np.arange(K) * 0.1, x=np.zeros((K, 12)), u=z3 + [0.0, 0.0, 9.0], ref_p=z3, ref_v=z3,
                     ref_a=z3, status=ExitStatus.CONSTRAINT_VIOLATED)
    stopped = SimResult(t=np.arange(2) * 0.1, x=np.zeros((2, 12)), u=z3[:2], ref_p=z3[:2], ref_v=z3[:2],
                        ref_a=z3[:2], status=ExitStatus.DIVERGED)
    assert scale_runs({"a": done, "b": stopped}) == [done]
