"""Property-based hardening: any input gives a clear ValueError or a valid object,
and no state, however bad, makes a controller return a non-finite or out-of-box input."""

from __future__ import annotations

import math

import numpy as np
import pytest
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st

from quadmpc.controller import FALLBACK_NONFINITE
from quadmpc.ocp import Ocp
from quadmpc.params import VehicleParams
from quadmpc.references import CsvReference, make_reference
from quadmpc.solvers.cgmres import CgmresController, CgmresSettings
from quadmpc.solvers.smc import SmcController

# Floats including the nasty ones.
any_float = st.one_of(
    st.floats(allow_nan=True, allow_infinity=True, width=64),
    st.sampled_from([0.0, -0.0, 1e-300, -1e-300, 1e300, -1e300]),
)
state_entry = st.one_of(
    st.floats(min_value=-5.0, max_value=5.0),
    st.floats(allow_nan=True, allow_infinity=True),
    st.sampled_from([1e6, -1e6, 1e12]),
)
fast = settings(max_examples=40, deadline=None, suppress_health_check=[HealthCheck.function_scoped_fixture])


@fast
@given(mass=any_float, gravity=any_float, i1=any_float, i2=any_float, i3=any_float)
def test_vehicle_params_valid_or_value_error(mass, gravity, i1, i2, i3):
    try:
        p = VehicleParams(mass=mass, gravity=gravity, inertia=(i1, i2, i3))
    except ValueError as exc:
        assert str(exc)
        return
    assert p.mass > 0 and math.isfinite(p.hover_force)


@fast
@given(
    horizon=st.one_of(st.integers(-5, 120), st.floats(allow_nan=True)),
    step=any_float,
    rho=any_float,
    q=st.lists(any_float, min_size=6, max_size=6),
    r=st.lists(any_float, min_size=3, max_size=3),
    lo=st.lists(st.floats(-30, 30), min_size=3, max_size=3),
    hi=st.lists(st.floats(-30, 30), min_size=3, max_size=3),
)
def test_ocp_valid_or_value_error(horizon, step, rho, q, r, lo, hi):
    try:
        ocp = Ocp(horizon=horizon, step=step, rho=rho, Q=q, R=r, u_min=lo, u_max=hi)
    except (ValueError, TypeError) as exc:
        assert isinstance(exc, ValueError), f"expected ValueError, got {type(exc).__name__}: {exc}"
        return
    assert 1 <= ocp.horizon <= 100 and all(a < b for a, b in zip(ocp.u_min, ocp.u_max))
    assert ocp.u_min[2] < ocp.params.hover_force < ocp.u_max[2]


@fast
@given(kmax=st.integers(-3, 40), zeta=any_float, fd_step=any_float, v_min=any_float, eps_min=any_float)
def test_cgmres_settings_valid_or_value_error(kmax, zeta, fd_step, v_min, eps_min):
    try:
        s = CgmresSettings(ocp=Ocp(horizon=5), kmax=kmax, zeta=zeta, fd_step=fd_step, v_min=v_min, eps_min=eps_min)
    except ValueError:
        return
    assert 1 <= s.kmax <= 15 and s.zeta > 0 and 0 < s.eps_min <= s.eps0


@fast
@given(name=st.sampled_from(["lissajous", "hover", "step", "circle", "figure8", "helix"]),
       value=any_float, t=st.floats(-1e3, 1e3))
def test_references_valid_or_value_error(name, value, t):
    param = {"lissajous": "altitude", "hover": "position", "step": "rise_time", "circle": "radius",
             "figure8": "omega", "helix": "climb_rate"}[name]
    arg = (value, value, value) if param == "position" else value
    try:
        ref = make_reference(name, **{param: arg})
    except ValueError:
        return
    sample = ref.evaluate(t)
    assert np.all(np.isfinite(sample.p)) and np.all(np.isfinite(sample.a))


@settings(max_examples=30, deadline=None, suppress_health_check=[HealthCheck.function_scoped_fixture])
@given(rows=st.lists(st.tuples(any_float, any_float, any_float, any_float), min_size=0, max_size=6),
       header=st.sampled_from(["t,x,y,z", "time,x,y,z", "t,x,y", "t,x,y,z,yaw"]))
def test_csv_reference_valid_or_value_error(tmp_path_factory, rows, header):
    path = tmp_path_factory.mktemp("csv") / "ref.csv"
    cols = header.count(",") + 1
    lines = [header] + [",".join(repr(v) for v in (row + (0.0,))[:cols]) for row in rows]
    path.write_text("\n".join(lines) + "\n")
    try:
        ref = CsvReference.from_file(path)
    except ValueError as exc:
        assert str(path) in str(exc) or "csv" in str(exc).lower()
        return
    ts = np.linspace(ref.times[0], ref.times[-1], 7)
    assert np.all(np.isfinite(ref.evaluate(ts).p))


@settings(max_examples=60, deadline=None, suppress_health_check=[HealthCheck.function_scoped_fixture])
@given(x=st.lists(state_entry, min_size=6, max_size=6), t=st.one_of(st.floats(0, 100), st.just(float("nan"))))
@pytest.mark.parametrize("path", ["fused", "python"])
def test_cgmres_never_returns_bad_input(kernels_n10, path, x, t):
    """Whatever the measurement, the applied input is finite and inside the box."""
    c = CgmresController(CgmresSettings(ocp=Ocp(horizon=10), path=path), libraries=kernels_n10)
    c.reset(np.array([0.1, 0.01, 0.01, 0.0, 0.0, 0.0]), 0.0)
    xs = np.array(x, dtype=float)
    for _ in range(3):
        u = c.step(t, xs)
        assert u.shape == (3,) and np.all(np.isfinite(u))
        assert np.all(u >= c.u_min) and np.all(u <= c.u_max)
    if not (np.all(np.isfinite(xs)) and math.isfinite(t)):
        assert c.records().fallback[-1] == FALLBACK_NONFINITE


@settings(max_examples=40, deadline=None, suppress_health_check=[HealthCheck.function_scoped_fixture])
@given(x=st.lists(state_entry, min_size=6, max_size=6))
def test_smc_never_returns_bad_input(smc_library, x):
    c = SmcController(library=smc_library)
    c.reset(np.array([0.1, 0.01, 0.01, 0.0, 0.0, 0.0]), 0.0)
    u = c.step(1.0, np.array(x, dtype=float))
    assert np.all(np.isfinite(u)) and np.all(u >= c.u_min) and np.all(u <= c.u_max)


@pytest.mark.parametrize("bad", [np.zeros(5), np.full(6, np.nan), np.zeros((2, 6))])
def test_reset_rejects_bad_initial_state(kernels_n10, bad):
    c = CgmresController(CgmresSettings(ocp=Ocp(horizon=10)), libraries=kernels_n10)
    with pytest.raises(ValueError, match="x0"):
        c.reset(bad, 0.0)
