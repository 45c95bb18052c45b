"""Tests for quadmpc.quadrotor.references (the paper's lissajous of §4.1 and others)."""

import dataclasses
import pickle

import casadi as ca
import numpy as np
import pytest

from quadmpc.quadrotor.names import REFERENCE_NAMES
from quadmpc.quadrotor.params import VehicleParams
from quadmpc.quadrotor.references import (
    Circle,
    CsvReference,
    Figure8,
    Helix,
    Hover,
    Lissajous,
    Reference,
    ReferenceSample,
    Step,
    make_reference,
)

WAYPOINTS_T = (0.0, 1.0, 2.5, 3.0, 4.5)
WAYPOINTS_P = ((0.0, 0.0, 0.4), (0.5, 0.2, 0.6), (0.3, -0.4, 0.8), (0.0, 0.0, 1.0), (-0.2, 0.1, 0.7))
WAYPOINTS_YAW = (0.0, 0.3, -0.2, 0.5, 0.1)


def _csv_reference():
    return CsvReference(WAYPOINTS_T, WAYPOINTS_P, WAYPOINTS_YAW)


ALL_REFERENCES = [
    Lissajous(),
    Hover(),
    Step(),
    Step(start=(1, 2, 3), end=(-1, 0.5, 1), t_step=0.3, rise_time=0.7),
    Circle(),
    Figure8(),
    Helix(),
    _csv_reference(),
    CsvReference(WAYPOINTS_T, WAYPOINTS_P, boundary="natural"),
]


def test_lissajous_is_paper_formula():
    """p(t) = [0.5 sin 0.3t, 0.3 sin 0.6t, 0.4], its analytic v and a, yaw 0 (paper §4.1); tolerance 1e-12."""
    t = np.linspace(0.0, 30.0, 301)
    s = Lissajous().evaluate(t)
    np.testing.assert_allclose(s.p, np.column_stack([0.5 * np.sin(0.3 * t), 0.3 * np.sin(0.6 * t), np.full_like(t, 0.4)]), atol=1e-12)
    np.testing.assert_allclose(s.v, np.column_stack([0.15 * np.cos(0.3 * t), 0.18 * np.cos(0.6 * t), 0 * t]), atol=1e-12)
    np.testing.assert_allclose(s.a, np.column_stack([-0.045 * np.sin(0.3 * t), -0.108 * np.sin(0.6 * t), 0 * t]), atol=1e-12)
    np.testing.assert_array_equal(s.yaw, 0.0)


@pytest.mark.parametrize("ref", ALL_REFERENCES, ids=lambda r: type(r).__name__)
def test_derivatives_match_finite_differences(ref):
    """v vs central difference of p (h = 1e-5, tol 1e-6) and a vs second difference of p (h = 1e-4, tol 1e-5), absolute."""
    # Times avoid the knots / step edges by more than h so no stencil straddles a jerk jump.
    t = np.linspace(-0.37, 5.13, 57)
    h1, h2 = 1e-5, 1e-4
    s = ref.evaluate(t)
    v_fd = (ref.evaluate(t + h1).p - ref.evaluate(t - h1).p) / (2 * h1)
    a_fd = (ref.evaluate(t + h2).p - 2 * s.p + ref.evaluate(t - h2).p) / h2**2
    np.testing.assert_allclose(s.v, v_fd, rtol=0, atol=1e-6)
    np.testing.assert_allclose(s.a, a_fd, rtol=0, atol=1e-5)


@pytest.mark.parametrize("ref", ALL_REFERENCES, ids=lambda r: type(r).__name__)
def test_shapes_scalar_and_array(ref):
    """Scalar t -> p (3,), 0-d yaw; array t (n,) -> p (n, 3), yaw (n,); scalar and array agree to 1e-15."""
    for t in (1.7, np.float64(1.7), np.float32(1.7), 2, np.array(1.7)):
        s = ref.evaluate(t)
        assert isinstance(s, ReferenceSample)
        assert s.p.shape == s.v.shape == s.a.shape == (3,)
        assert s.yaw.shape == () and s.t.shape == ()
        float(s.yaw)
    times = np.array([0.0, 1.7, 3.2, 7.0])
    s = ref.evaluate(times)
    assert s.p.shape == s.v.shape == s.a.shape == (4, 3)
    assert s.yaw.shape == (4,) and s.t.shape == (4,)
    assert s.x.shape == (4, 6)
    np.testing.assert_allclose(s.p[1], ref.evaluate(1.7).p, atol=1e-15)
    np.testing.assert_allclose(s.yaw[2], ref.evaluate(3.2).yaw, atol=1e-15)
    assert ref.evaluate([0.0, 1.0]).p.shape == (2, 3)
    assert ref.evaluate(np.zeros(0)).p.shape == (0, 3)


@pytest.mark.parametrize("ref", ALL_REFERENCES, ids=lambda r: type(r).__name__)
def test_casadi_matches_evaluate_sx_and_mx(ref):
    """casadi(t) with SX, MX symbols and an expression of t gives evaluate()'s values; tolerance 1e-14."""
    t0 = 2.05
    expected = ref.evaluate(t0)
    for sym_type in (ca.SX, ca.MX):
        t = sym_type.sym("t")
        outputs = ref.casadi(0.5 * t + 0.05)  # an expression, as an OCP uses t0 + i δ
        assert all(isinstance(o, sym_type) for o in outputs)
        values = ca.Function("r", [t], list(outputs))(4.0)
        for value, exp in zip(values, (expected.p, expected.v, expected.a, expected.yaw)):
            np.testing.assert_allclose(np.asarray(value).ravel(), np.ravel(exp), atol=1e-14)
        p = ref.position_casadi(t)
        assert isinstance(p, sym_type) and p.shape == (3, 1)


@pytest.mark.parametrize("bad", [float("nan"), float("inf"), [0.0, float("nan")], "soon", np.zeros((2, 2))])
def test_evaluate_rejects_bad_times(bad):
    with pytest.raises(ValueError, match="t must"):
        Lissajous().evaluate(bad)


def test_feedforward_force():
    """u_r = m (a_r + g e3); hover gives [0, 0, m g]; tolerance 1e-12 absolute."""
    params = VehicleParams()
    np.testing.assert_allclose(Hover().feedforward_force(3.0, params), [0, 0, params.hover_force], atol=1e-12)
    t = np.linspace(0, 10, 11)
    ref = Lissajous()
    expected = params.mass * (ref.evaluate(t).a + np.array([0, 0, params.gravity]))
    u = ref.feedforward_force(t, params)
    assert u.shape == (11, 3)
    np.testing.assert_allclose(u, expected, atol=1e-12)


def test_step_profile():
    """Step holds start before t_step, end after t_step + rise_time, midpoint at half-way; C² at the edges; tolerance 1e-12."""
    ref = Step(start=(0, 0, 0.4), end=(1, 0, 0.4), t_step=1.0, rise_time=2.0)
    s = ref.evaluate(np.array([0.0, 1.0, 2.0, 3.0, 4.0]))
    np.testing.assert_allclose(s.p[:, 0], [0.0, 0.0, 0.5, 1.0, 1.0], atol=1e-12)
    np.testing.assert_allclose(s.p[:, 1:], [[0, 0.4]] * 5, atol=1e-12)
    edges = ref.evaluate(np.array([1.0 - 1e-9, 1.0 + 1e-9, 3.0 - 1e-9, 3.0 + 1e-9]))
    np.testing.assert_allclose(edges.v, 0.0, atol=1e-12)
    np.testing.assert_allclose(edges.a, 0.0, atol=1e-7)  # a = 60 s (1 − s)(1 − 2s)/T² → O(1e-9) next to an edge
    # Peak speed of the quintic smoothstep: 15/8 · Δ / T.
    assert abs(ref.evaluate(2.0).v[0] - 15 / 16) < 1e-12


def test_circle_helix_figure8_geometry():
    """Circle keeps its radius, helix climbs at climb_rate, figure-8 crosses the origin at t = π/ω; tolerance 1e-12."""
    t = np.linspace(0, 20, 41)
    c = Circle(radius=0.7, omega=0.3, center=(1, 2, 3)).evaluate(t)
    np.testing.assert_allclose(np.linalg.norm(c.p[:, :2] - [1, 2], axis=1), 0.7, atol=1e-12)
    np.testing.assert_allclose(np.linalg.norm(c.v, axis=1), 0.21, atol=1e-12)
    h = Helix(climb_rate=0.1, center=(0, 0, 0.2)).evaluate(t)
    np.testing.assert_allclose(h.p[:, 2], 0.2 + 0.1 * t, atol=1e-12)
    np.testing.assert_allclose(h.v[:, 2], 0.1, atol=1e-12)
    f = Figure8(omega=0.4, altitude=0.5).evaluate(np.pi / 0.4)
    np.testing.assert_allclose(f.p, [0, 0, 0.5], atol=1e-12)


def _write_csv(path, rows, header="t,x,y,z,yaw"):
    path.write_text(header + "\n" + "\n".join(",".join(repr(float(v)) for v in row) for row in rows) + "\n")
    return path


def test_csv_round_trip_passes_through_waypoints(tmp_path):
    """CSV file -> CsvReference: p and yaw equal the waypoints at the knots to 1e-12; C¹ and C² at interior knots (jump < 1e-6)."""
    rows = [(t, *p, y) for t, p, y in zip(WAYPOINTS_T, WAYPOINTS_P, WAYPOINTS_YAW)]
    path = _write_csv(tmp_path / "wp.csv", rows)
    ref = CsvReference.from_file(path)
    assert ref == _csv_reference()
    assert ref.key() == _csv_reference().key()
    s = ref.evaluate(np.asarray(WAYPOINTS_T))
    np.testing.assert_allclose(s.p, np.asarray(WAYPOINTS_P), atol=1e-12)
    np.testing.assert_allclose(s.yaw, np.asarray(WAYPOINTS_YAW), atol=1e-12)
    eps = 1e-9
    knots = np.asarray(WAYPOINTS_T[1:-1])
    left, right = ref.evaluate(knots - eps), ref.evaluate(knots + eps)
    np.testing.assert_allclose(left.v, right.v, atol=1e-6)
    np.testing.assert_allclose(left.a, right.a, atol=1e-6)
    # Clamped ends: zero velocity, so holding the end points is C¹ too.
    ends = ref.evaluate(np.array([WAYPOINTS_T[0] - eps, WAYPOINTS_T[0] + eps, WAYPOINTS_T[-1] - eps, WAYPOINTS_T[-1] + eps]))
    np.testing.assert_allclose(ends.v, 0.0, atol=1e-6)
    outside = ref.evaluate(np.array([-5.0, 100.0]))
    np.testing.assert_allclose(outside.p, [WAYPOINTS_P[0], WAYPOINTS_P[-1]], atol=1e-12)
    np.testing.assert_allclose(outside.v, 0.0, atol=1e-15)


def test_csv_matches_scipy_spline():
    """Inside the waypoint span the CasADi polynomial equals scipy's CubicSpline (clamped) and its derivatives; tolerance 1e-12."""
    from scipy.interpolate import CubicSpline

    ref = _csv_reference()
    spline = CubicSpline(WAYPOINTS_T, WAYPOINTS_P, bc_type="clamped")
    t = np.linspace(0.01, 4.49, 97)
    s = ref.evaluate(t)
    np.testing.assert_allclose(s.p, spline(t), atol=1e-12)
    np.testing.assert_allclose(s.v, spline(t, 1), atol=1e-12)
    np.testing.assert_allclose(s.a, spline(t, 2), atol=1e-11)


def test_csv_without_yaw_and_extra_columns(tmp_path):
    """Column order is free, extra columns ignored, missing yaw means yaw 0 (exact)."""
    path = tmp_path / "wp.csv"
    path.write_text("# comment\nz, note, t, x ,y\n0.4,a,0,0,0\n\n0.5,b,1,1,0\n0.6,c,2,1,1\n")
    ref = CsvReference.from_file(str(path))
    assert ref.yaws is None
    np.testing.assert_array_equal(ref.evaluate([0.0, 1.5]).yaw, 0.0)
    np.testing.assert_allclose(ref.evaluate(1.0).p, [1, 0, 0.5], atol=1e-12)


@pytest.mark.parametrize(
    "content, problem",
    [
        ("t,x,y\n0,0,0\n1,1,1\n", "missing column"),
        ("t,x,y,z\n0,0,0,0\n", "at least 2"),
        ("t,x,y,z\n0,0,0,0\n0,1,1,1\n", "strictly increasing"),
        ("t,x,y,z\n1,0,0,0\n0,1,1,1\n", "strictly increasing"),
        ("t,x,y,z\n0,0,0,0\n1,nan,1,1\n", "NaN"),
        ("t,x,y,z\n0,0,0,0\n1,one,1,1\n", "not a number"),
        ("t,x,y,z\n0,0,0,0\n1,1\n", "not a number"),
        ("", "empty"),
    ],
)
def test_csv_errors_name_file_and_problem(tmp_path, content, problem):
    path = tmp_path / "bad.csv"
    path.write_text(content)
    with pytest.raises(ValueError) as info:
        CsvReference.from_file(path)
    assert "bad.csv" in str(info.value) and problem in str(info.value)


def test_csv_missing_file(tmp_path):
    with pytest.raises(ValueError, match="nope.csv"):
        CsvReference.from_file(tmp_path / "nope.csv")


@pytest.mark.parametrize(
    "factory, name",
    [
        (lambda: Lissajous(amplitude=(-0.5, 0.3)), "amplitude"),
        (lambda: Lissajous(frequency=(0.3,)), "frequency"),
        (lambda: Lissajous(altitude=float("nan")), "altitude"),
        (lambda: Hover(position=(0, 0)), "position"),
        (lambda: Hover(position=(0, 0, float("inf"))), "position"),
        (lambda: Step(rise_time=0.0), "rise_time"),
        (lambda: Step(t_step=float("nan")), "t_step"),
        (lambda: Step(end=(1, 0)), "end"),
        (lambda: Circle(radius=-1.0), "radius"),
        (lambda: Circle(omega="fast"), "omega"),
        (lambda: Figure8(amplitude=(0.5, -0.1)), "amplitude"),
        (lambda: Helix(climb_rate=float("inf")), "climb_rate"),
        (lambda: Helix(center=(0, 0)), "center"),
        (lambda: CsvReference((0.0,), ((0, 0, 0),)), "times"),
        (lambda: CsvReference((0.0, 1.0), ((0, 0, 0),)), "positions"),
        (lambda: CsvReference((0.0, 1.0), ((0, 0, 0), (1, 1, 1)), yaws=(0.0,)), "yaws"),
        (lambda: CsvReference((0.0, 1.0), ((0, 0, 0), (1, 1, 1)), boundary="periodic"), "boundary"),
    ],
)
def test_bad_parameters_name_the_parameter(factory, name):
    with pytest.raises(ValueError, match=name):
        factory()


def test_key_is_stable_and_parameter_sensitive():
    assert Lissajous().key() == Lissajous().key()
    assert Lissajous().key() == Lissajous(amplitude=[0.5, 0.3], frequency=np.array([0.3, 0.6])).key()
    assert Lissajous().key().startswith("Lissajous(")
    assert Lissajous().key() != Lissajous(altitude=0.4 + 1e-15).key(), "floats must be written at full precision"
    assert Lissajous().key() != Figure8().key()
    assert Circle().key() != Circle(omega=0.51).key()
    assert Step().key() != Step(rise_time=1.5).key()
    assert _csv_reference().key() == _csv_reference().key()
    assert _csv_reference().key() != CsvReference(WAYPOINTS_T, WAYPOINTS_P).key()
    for ref in ALL_REFERENCES:
        assert "np.float" not in ref.key()
        for f in dataclasses.fields(ref):
            assert f.name in ref.key()


def test_references_are_frozen_hashable_picklable():
    """Frozen, hashable, equal by value; a pickled copy evaluates identically (tolerance 0)."""
    for ref in ALL_REFERENCES:
        ref.evaluate(1.0)  # populate the cached Function before pickling
        with pytest.raises(dataclasses.FrozenInstanceError):
            setattr(ref, dataclasses.fields(ref)[0].name, 1.0)
        hash(ref)
        copy = pickle.loads(pickle.dumps(ref))
        assert copy == ref and copy.key() == ref.key()
        np.testing.assert_array_equal(copy.evaluate(1.3).p, ref.evaluate(1.3).p)


def test_make_reference():
    for name in REFERENCE_NAMES:
        ref = make_reference(name)
        assert isinstance(ref, Reference)
    assert make_reference("Circle", radius=2.0) == Circle(radius=2.0)
    with pytest.raises(ValueError) as info:
        make_reference("spiral")
    for name in REFERENCE_NAMES:
        assert name in str(info.value)
    with pytest.raises(ValueError, match="radius"):
        make_reference("lissajous", radius=1.0)
    with pytest.raises(ValueError, match="radius"):
        make_reference("circle", radius=0.0)
