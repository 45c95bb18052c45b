"""Property-based hardening of the settings and the controllers' safety.

Settings: every field is drawn (a) from inside its valid range, where the
object must build and store exactly the drawn value, and (b) from just outside
it (the bound itself when open, the next float beyond a closed bound, far
beyond, NaN, bools and strings), where the error must be a ValueError whose
message names the field and states its range. The ranges come from each
class's ``FIELD_SPECS`` (:mod:`quadmpc.engine.validation`), so the tests follow the
declaration; ``Ocp`` and ``CgmresSettings`` are also drawn
from their documented ranges.

Controllers: no state, however bad, makes a controller return a non-finite or
out-of-box input.
"""

from __future__ import annotations

import math
import re

import numpy as np
import pytest
from hypothesis import HealthCheck, assume, given, settings
from hypothesis import strategies as st

from quadmpc.experiments.compare import CompareSettings
from quadmpc.experiments.config import TRACK_SPECS, SettingError, TrackSettings
from quadmpc.experiments.config_file import load_config
from quadmpc.experiments.names import PLANT_CONTROLLERS
from quadmpc.experiments.scenario import Scenario
from quadmpc.quadrotor.controller import FALLBACK_NONFINITE
from quadmpc.quadrotor.disturbances import Disturbance, GustEvent
from quadmpc.experiments.faults import FaultScenario, SaturationSpec, SensorFaultSpec
from quadmpc.quadrotor.inner import PidGains
from quadmpc.quadrotor.ocp import Ocp
from quadmpc.quadrotor.params import VehicleParams
from quadmpc.quadrotor.plants import PointMassPlant, RigidBodyPlant
from quadmpc.quadrotor.references import Circle, CsvReference, Figure8, Helix, Hover, Lissajous, Step
from quadmpc.engine.settings import EngineSettings
from quadmpc.quadrotor.solvers.adaptive import AdaptiveHorizon
from quadmpc.quadrotor.solvers.cgmres import CgmresController, CgmresSettings
from quadmpc.quadrotor.solvers.smc import SmcController
from quadmpc.experiments.sweep_spec import SweepSpec
from quadmpc.engine.validation import Flag, InstanceOf, Int, OneOf, OrNone, Real, Seq, Text, Vector

fast = settings(max_examples=25, deadline=None, suppress_health_check=[HealthCheck.function_scoped_fixture])

# Values that are never numbers, flags or names (the one behaviour of quadmpc.engine.validation).
NOT_A_NUMBER = (True, False, "1", "0.5", None, [1.0])


# ------------------------------------------------------------------ strategies
def valid_values(spec):
    """Hypothesis strategy of values ``spec`` accepts."""
    if isinstance(spec, Real):
        lo = -1e9 if math.isinf(spec.lo) else spec.lo
        hi = 1e9 if math.isinf(spec.hi) else spec.hi
        return st.floats(lo, hi, exclude_min=spec.lo_open, exclude_max=spec.hi_open, allow_nan=False)
    if isinstance(spec, Int):
        return st.integers(-(10**6) if spec.lo is None else spec.lo, 10**6 if spec.hi is None else spec.hi)
    if isinstance(spec, Flag):
        return st.booleans()
    if isinstance(spec, OneOf):
        return st.sampled_from(spec.options)
    if isinstance(spec, OrNone):
        return st.one_of(st.none(), valid_values(spec.spec))
    if isinstance(spec, Vector):
        return st.lists(valid_values(spec.item), min_size=spec.n, max_size=spec.n)
    if isinstance(spec, Seq):
        items = st.lists(valid_values(spec.item), min_size=spec.min_len, max_size=spec.max_len or spec.min_len + 3,
                         unique=spec.unique)
        return items
    if isinstance(spec, Text):
        return st.text(min_size=1, max_size=8)
    raise NotImplementedError(spec)


def outside_values(spec):
    """Values just outside (and well outside) the range of a scalar ``spec``: a list."""
    out = list(NOT_A_NUMBER) + [math.nan]
    if isinstance(spec, Real):
        for bound, open_, direction in ((spec.lo, spec.lo_open, -math.inf), (spec.hi, spec.hi_open, math.inf)):
            if math.isinf(bound):
                continue
            out.append(bound if open_ else float(np.nextafter(bound, direction)))
            out.append(bound + (-1.0 if direction < 0 else 1.0) * max(1.0, abs(bound)))
        if spec.finite:
            out += [math.inf, -math.inf]
    elif isinstance(spec, Int):
        out = [v for v in out if v is not None] + [2.0]
        if spec.lo is not None:
            out.append(spec.lo - 1)
        if spec.hi is not None:
            out.append(spec.hi + 1)
    elif isinstance(spec, Flag):
        out = [0, 1, "yes", "true", None]
    elif isinstance(spec, OneOf):
        out = ["not-an-option", None, 1]
    return out


def assert_names_field_and_range(exc, field, spec):
    """The message states which field is wrong and its valid range."""
    msg = str(exc)
    assert isinstance(exc, ValueError), f"{type(exc).__name__}: {msg}"
    assert msg.startswith(f"{field} must be {spec.describe()}"), msg


# Scalar fields whose range is the whole story (cross-field rules are tested below).
SCALAR_CLASSES = [
    (VehicleParams, ("mass", "gravity")),
    (GustEvent, ("start", "duration")),
    (Disturbance, ("mode", "drag_coefficient")),
    (RigidBodyPlant, ("hold_pitch",)),
    (PidGains, ("derivative",)),
    (Lissajous, ("altitude",)),
    (Step, ("t_step", "rise_time")),
    (Circle, ("radius", "omega")),
    (Figure8, ("omega", "altitude")),
    (Helix, ("radius", "omega", "climb_rate")),
    (SensorFaultSpec, ("kind", "start", "duration")),
    (FaultScenario, ("mass_scale", "inertia_scale", "duration", "x0_relative", "seed")),
    (SweepSpec, ("scenario", "runs", "seed")),
    (Scenario, ("duration", "plant", "offset_free", "estimator", "discretization", "first_interval")),
    (CompareSettings, ("quick", "wind_model")),
    (EngineSettings, ("dt", "zeta", "kmax", "jvp", "fd_step", "predictor", "lyapunov", "v_min", "omega", "newton_tol",
                      "newton_max_iter", "gmres_tol", "diverge_norm", "boundary_fraction", "preconditioner",
                      "precond_refresh", "shift_stages")),
    (CgmresSettings, ("disturbance_gain", "model_drag", "path")),
    (AdaptiveHorizon, ("grow_residual", "calm_updates", "newton_iterations")),
]
VECTOR_CLASSES = [
    (VehicleParams, ("inertia",)),
    (GustEvent, ("vector",)),
    (PidGains, ("kp", "ki", "kd", "integral_limit")),
    (Lissajous, ("amplitude", "frequency")),
    (Hover, ("position",)),
    (Circle, ("center",)),
]
REQUIRED = {GustEvent: {"start": 1.0, "duration": 0.2, "vector": (0.0, 0.0, 1.0)}, FaultScenario: {"name": "test"}}
SCALAR_CASES = [(cls, f) for cls, fields in SCALAR_CLASSES for f in fields]
VECTOR_CASES = [(cls, f) for cls, fields in VECTOR_CLASSES for f in fields]


def _build(cls, **kwargs):
    return cls(**{**REQUIRED.get(cls, {}), **kwargs})


def _inner(spec):
    return spec.spec if isinstance(spec, OrNone) else spec


@pytest.mark.parametrize("cls, field", SCALAR_CASES, ids=[f"{c.__name__}.{f}" for c, f in SCALAR_CASES])
def test_scalar_field_inside_its_range_is_stored(cls, field):
    spec = cls.FIELD_SPECS[field]

    @fast
    @given(value=valid_values(spec))
    def check(value):
        obj = _build(cls, **{field: value})
        assert getattr(obj, field) == value and type(getattr(obj, field)) is type(value)

    check()


@pytest.mark.parametrize("cls, field", SCALAR_CASES, ids=[f"{c.__name__}.{f}" for c, f in SCALAR_CASES])
def test_scalar_field_outside_its_range_names_field_and_range(cls, field):
    spec = cls.FIELD_SPECS[field]
    values = outside_values(_inner(spec))
    if isinstance(spec, OrNone):
        values = [v for v in values if v is not None]
    for value in values:
        with pytest.raises(ValueError) as err:
            _build(cls, **{field: value})
        assert_names_field_and_range(err.value, f"{cls.__name__}.{field}", spec)


@pytest.mark.parametrize("cls, field", VECTOR_CASES, ids=[f"{c.__name__}.{f}" for c, f in VECTOR_CASES])
def test_vector_field_inside_and_outside(cls, field):
    spec = cls.FIELD_SPECS[field]

    @fast
    @given(value=valid_values(spec), index=st.integers(0, spec.n - 1), bad=st.sampled_from(outside_values(spec.item)))
    def check(value, index, bad):
        assert getattr(_build(cls, **{field: value}), field) == tuple(value)
        broken = list(value)
        broken[index] = bad
        with pytest.raises(ValueError) as err:
            _build(cls, **{field: broken})
        assert_names_field_and_range(err.value, f"{cls.__name__}.{field}[{index}]", spec.item)
        with pytest.raises(ValueError) as err:
            _build(cls, **{field: list(value) + [1.0]})
        assert_names_field_and_range(err.value, f"{cls.__name__}.{field}", spec)

    check()


# The ranges the docstrings promise (the paper's values and each class's Parameters
# section), pinned here so that a spec cannot drift from its documentation.
DOCUMENTED_RANGES = [
    ("VehicleParams.mass", "a finite number in (0, 10000] kg"),
    ("VehicleParams.gravity", "a finite number in (0, 100] m/s²"),
    ("VehicleParams.inertia", "a sequence of 3 items, each a finite number in (0, 10000] kg·m²"),
    ("GustEvent.start", "a finite number >= 0 s"),
    ("GustEvent.duration", "a finite number > 0 s"),
    ("Disturbance.drag_coefficient", "a finite number > 0 N·s/m"),
    ("RigidBodyPlant.hold_pitch", "a finite number in (0, 1.5708) rad"),
    ("RigidBodyPlant.outer_dt", "a finite number in (0, 10] s"),
    ("PidGains.kp", "a sequence of 3 items, each a finite number >= 0"),
    ("PidGains.integral_limit", "a sequence of 3 items, each a finite number > 0"),
    ("Circle.radius", "a finite number in (0, 1000000]"),
    ("Lissajous.amplitude", "a sequence of 2 items, each a finite number in [0, 1000000]"),
    ("SensorFaultSpec.start", "a finite number >= 0 s"),
    ("FaultScenario.mass_scale", "a finite number > 0"),
    ("SweepSpec.runs", "an integer in [1, 1000000]"),
    ("Scenario.horizon", "an integer in [1, 500]"),
    ("EngineSettings.dt", "None or a finite number in (0, 10] s"),
    ("EngineSettings.kmax", "an integer in [1, 100000]"),
    ("EngineSettings.newton_max_iter", "an integer in [1, 1000]"),
    ("EngineSettings.precond_refresh", "an integer in [0, 1000000]"),
    ("EngineSettings.shift_stages", "an integer in [0, 500]"),
    ("CgmresSettings.disturbance_gain", "a finite number in [0, 1]"),
    ("AdaptiveHorizon.n_max", "an integer in [1, 100]"),
    ("AdaptiveHorizon.newton_iterations", "an integer in [0, 50]"),
]
_CLASSES = {c.__name__: c for c, _ in SCALAR_CLASSES + VECTOR_CLASSES}


@pytest.mark.parametrize("field, text", DOCUMENTED_RANGES)
def test_declared_ranges_match_the_documentation(field, text):
    owner, name = field.split(".")
    assert _CLASSES[owner].FIELD_SPECS[name].describe() == text


def test_every_spec_class_has_a_spec_per_checked_field():
    for cls, fields in SCALAR_CLASSES + VECTOR_CLASSES:
        assert set(fields) <= set(cls.FIELD_SPECS), cls.__name__
        assert not any(isinstance(s, InstanceOf) for f, s in cls.FIELD_SPECS.items() if f in fields)


# ------------------------------------------------------------ cross-field rules
@fast
@given(n=st.integers(1, 200), outer=st.sampled_from([0.01, 0.02, 0.05, 0.1, 0.2]))
def test_plant_inner_step_must_divide_the_outer_period(n, outer):
    for cls in (RigidBodyPlant, PointMassPlant):
        inner = outer / n
        plant = cls(outer_dt=outer, inner_dt=inner)
        assert plant.n_inner == n
        with pytest.raises(ValueError, match=rf"^{cls.__name__}.inner_dt .*must divide outer_dt"):
            cls(outer_dt=outer, inner_dt=outer / (n + 0.5))
    with pytest.raises(ValueError, match=r"^RigidBodyPlant.inner_dt must be in \(0, outer_dt\]"):
        RigidBodyPlant(outer_dt=0.1, inner_dt=0.2)


@fast
@given(lo=st.lists(st.floats(-50, 50), min_size=3, max_size=3), width=st.lists(st.floats(0, 50), min_size=3, max_size=3))
def test_saturation_box_valid_or_named_error(lo, width):
    hi = [a + w for a, w in zip(lo, width)]
    spec = SaturationSpec(u_min=lo, u_max=hi)
    assert spec.u_min == tuple(lo) and spec.u_max == tuple(hi)
    assume(any(w > 0 for w in width))
    with pytest.raises(ValueError, match=r"^SaturationSpec.u_min must be <= u_max componentwise"):
        SaturationSpec(u_min=hi, u_max=[a - 1.0 for a in lo])


@fast
@given(horizon=st.integers(1, 100), kmax=st.integers(1, 400))
def test_kmax_at_most_3n_in_every_settings_class(horizon, kmax):
    """The k_max <= 3N rule (quadmpc.engine.validation.check_kmax) reads the same everywhere."""
    rng = rf"\[1, 3N\] = \[1, {3 * horizon}\]"
    builders = [
        ("kmax", lambda: TrackSettings.from_keys(horizon=horizon, kmax=kmax)),
        ("SweepSpec.flight.kmax", lambda: SweepSpec(flight=Scenario(horizon=horizon, kmax=kmax))),
        ("CgmresSettings.engine.kmax", lambda: CgmresSettings(ocp=Ocp(horizon=horizon), engine=EngineSettings(kmax=kmax))),
    ]
    for name, build in builders:
        if kmax <= 3 * horizon:
            built = build()
            assert (built.engine.kmax if isinstance(built, CgmresSettings) else built.flight.kmax) == kmax
        else:
            with pytest.raises(ValueError, match=rf"^{re.escape(name)} must be an integer in {rng}, got {kmax}"):
                build()


def test_compare_flight_duration_inside_and_outside_its_range():
    """CompareSettings holds the scenario; its flight time must lie in COMPARE_DURATION_RANGE ([1, 1e5] s,
    inside the scenario's own range), named as the scenario's field of the comparison."""
    from quadmpc.experiments.compare import COMPARE_DURATION_RANGE

    @fast
    @given(value=valid_values(COMPARE_DURATION_RANGE))
    def inside(value):
        assert CompareSettings(flight=Scenario(duration=value)).flight.duration == value

    inside()
    for value in (0.5, 1e5 * 1.01, 2e5):  # outside the comparison's range, inside the scenario's
        with pytest.raises(ValueError) as err:
            CompareSettings(flight=Scenario(duration=value))
        assert_names_field_and_range(err.value, "CompareSettings.flight.duration", COMPARE_DURATION_RANGE)


# ------------------------------------------------------ TrackSettings and TOML
TRACK_FIELD = {"N": "horizon"}
# Keys of the file that are not TrackSettings fields, or whose valid values
# depend on other fields (tested in test_kmax_at_most_3n... and test_cli).
TRACK_SKIP = {"out", "json", "animate", "progress", "N", "kmax", "duration", "rate", "compare", "reference_csv",
              "latency", "compensate_latency"}  # below N·δ: tests/test_measurement.py
TRACK_CASES = sorted(k for k in TRACK_SPECS if k not in TRACK_SKIP)


@pytest.mark.parametrize("key", TRACK_CASES)
def test_track_setting_inside_and_outside_its_range(key):
    spec = TRACK_SPECS[key]
    field = TRACK_FIELD.get(key, key)
    # The rotorpy plant's options need that plant (a cross-field rule).
    base = {"plant": "rotorpy"} if key.startswith("rotorpy_") else {}

    @fast
    @given(value=valid_values(spec))
    def check(value):
        try:
            settings_ = TrackSettings.from_keys(**base, **{field: value})
        except SettingError as exc:  # only a cross-field rule may refuse a value in range
            # (a plant-specific controller such as se3 needs its plant: PLANT_CONTROLLERS)
            plant_rule = exc.key == "controller" and value in PLANT_CONTROLLERS
            # dt: a whole number of the plant's inner steps; estimator_bandwidth: with the estimator only.
            assert exc.key in ("adaptive", "offset_free", "dt", "estimator_bandwidth") or plant_rule, str(exc)
            return
        stored = settings_.setting(field)
        assert stored == (tuple(value) if isinstance(value, list) else value)

    check()
    values = outside_values(_inner(spec)) if not isinstance(spec, Vector) else [[1.0, 2.0], "abc", [1.0, math.nan, 0.0]]
    if isinstance(spec, OrNone):
        values = [v for v in values if v is not None]
    for value in values:
        with pytest.raises(SettingError) as err:
            TrackSettings.from_keys(**base, **{field: value})
        assert err.value.key == key
        msg = str(err.value)
        ranges = [spec.describe(), _inner(spec).describe()] + ([spec.item.describe()] if isinstance(spec, Vector) else [])
        assert msg.startswith(key) and any(r in msg for r in ranges), msg


@pytest.mark.parametrize("key, text", [
    ("duration", 'duration = "20"'),
    ("dt", "dt = true"),
    ("N", "N = 5.0"),
    ("kmax", 'kmax = "5"'),
    ("adaptive", "adaptive = 1"),
    ("x0", "x0 = [0.1, 0.0]"),
    ("wind", 'wind = "gale"'),
    ("mass_scale", "mass_scale = 0"),
    ("progress", 'progress = "no"'),
])
def test_toml_values_checked_by_the_same_specs(tmp_path, key, text):
    path = tmp_path / "c.toml"
    path.write_text(text + "\n")
    with pytest.raises(SettingError) as err:
        load_config(path)
    assert err.value.key == key
    assert f"'{key}' must be {TRACK_SPECS[key].describe()}" in str(err.value)
    assert str(path) in str(err.value)


# ------------------------------------------------ Ocp and CgmresSettings (eng)
def _numbers(msg):
    return {float(m) for m in re.findall(r"-?\d+(?:\.\d+)?(?:e[-+]?\d+)?", msg)}


def _assert_names(exc, field, *bounds):
    msg = str(exc)
    assert isinstance(exc, ValueError) and field in msg, msg
    assert all(b in _numbers(msg) for b in bounds), f"{msg!r} does not state {bounds}"


@fast
@given(
    horizon=st.integers(1, 100),
    step=st.floats(0, 10, exclude_min=True),
    rho=st.floats(0, 1e6),
    q=st.lists(st.floats(0, 1e6), min_size=6, max_size=6),
    r=st.lists(st.floats(0, 1e6, exclude_min=True), min_size=3, max_size=3),
    margin_lo=st.lists(st.floats(0.01, 30), min_size=3, max_size=3),
    margin_hi=st.lists(st.floats(0.01, 30), min_size=3, max_size=3),
)
def test_ocp_inside_its_documented_ranges(horizon, step, rho, q, r, margin_lo, margin_hi):
    hover = (0.0, 0.0, VehicleParams().hover_force)
    lo = [h - m for h, m in zip(hover, margin_lo)]
    hi = [h + m for h, m in zip(hover, margin_hi)]
    ocp = Ocp(horizon=horizon, step=step, rho=rho, Q=q, R=r, u_min=lo, u_max=hi)
    assert (ocp.horizon, ocp.step, ocp.rho) == (horizon, step, rho)
    assert ocp.Q == tuple(q) and ocp.R == tuple(r) and ocp.u_min == tuple(lo) and ocp.u_max == tuple(hi)


@pytest.mark.parametrize("kwargs, field, bounds", [
    ({"horizon": 0}, "horizon", (1, 500)),
    ({"horizon": 501}, "horizon", (1, 500)),
    ({"horizon": True}, "horizon", (1, 500)),
    ({"horizon": 5.0}, "horizon", (1, 500)),
    ({"step": 0.0}, "step", (0, 10)),
    ({"step": float(np.nextafter(10.0, 11.0))}, "step", (0, 10)),
    ({"step": "0.1"}, "step", (0, 10)),
    ({"rho": float(np.nextafter(0.0, -1.0))}, "rho", (0, 1e6)),
    ({"rho": 2e6}, "rho", (0, 1e6)),
    ({"rho": math.nan}, "rho", (0, 1e6)),
    ({"Q": (1, 1, 1, 1, 1, -1e-9)}, "Q", (0,)),
    ({"R": (1.0, 0.0, 1.0)}, "R", (0,)),
    ({"u_min": (-8, -8, 11.0)}, "hover", ()),
    ({"barrier": "yes"}, "barrier", ()),
    ({"barrier": 1}, "barrier", ()),
    ({"Q": (True,) * 6}, "Q", (0,)),
    ({"u_max": (8, 8, "22")}, "u_max", ()),
    ({"first_step": 0.2}, "first_step", (0, 0.1)),
    ({"discretization": "rk45"}, "discretization", ()),
])
def test_ocp_just_outside_names_field_and_range(kwargs, field, bounds):
    with pytest.raises(ValueError) as err:
        Ocp(**kwargs)
    _assert_names(err.value, field, *bounds)


@fast
@given(
    dt=st.floats(0, 10, exclude_min=True),
    zeta=st.floats(0, 1e6, exclude_min=True),
    fd_step=st.floats(0, 1e-2, exclude_min=True),
    v_min=st.floats(0, 1e6),
    gain=st.floats(0, 1),
    fraction=st.floats(0, 1, exclude_min=True, exclude_max=True),
    predictor=st.booleans(),
)
def test_cgmres_settings_inside_their_documented_ranges(dt, zeta, fd_step, v_min, gain, fraction, predictor):
    s = CgmresSettings(ocp=Ocp(horizon=5), disturbance_gain=gain).with_engine(
        dt=dt, zeta=zeta, fd_step=fd_step, v_min=v_min, boundary_fraction=fraction, predictor=predictor)
    e = s.engine
    assert (e.dt, e.zeta, e.fd_step, e.v_min, s.disturbance_gain, e.boundary_fraction, e.predictor) == (
        dt, zeta, fd_step, v_min, gain, fraction, predictor)
    assert s.update_period == dt


@pytest.mark.parametrize("kwargs, field, bounds", [
    ({"dt": 0.0}, "EngineSettings.dt", (0, 10)),
    ({"dt": 10.5}, "EngineSettings.dt", (0, 10)),
    ({"zeta": 0.0}, "EngineSettings.zeta", (0, 1e6)),
    ({"zeta": 2e6}, "EngineSettings.zeta", (0, 1e6)),
    ({"fd_step": 0.0}, "EngineSettings.fd_step", (0, 1e-2)),
    ({"fd_step": 0.0100001}, "EngineSettings.fd_step", (0, 1e-2)),
    ({"v_min": -1e-12}, "EngineSettings.v_min", (0,)),
    ({"disturbance_gain": 1.0000001}, "CgmresSettings.disturbance_gain", (0, 1)),
    ({"boundary_fraction": 1.0}, "EngineSettings.boundary_fraction", (0, 1)),
    ({"boundary_fraction": 0.0}, "EngineSettings.boundary_fraction", (0, 1)),
    ({"kmax": 0}, "EngineSettings.kmax", (1, 100000)),
    ({"kmax": 16}, "CgmresSettings.engine.kmax", (1, 15)),
    ({"predictor": "yes"}, "EngineSettings.predictor", ()),
    ({"predictor": 1}, "EngineSettings.predictor", ()),
    ({"newton_max_iter": 5000}, "EngineSettings.newton_max_iter", (1, 1000)),
])
def test_cgmres_settings_just_outside_names_field_and_range(kwargs, field, bounds):
    """The controller's own fields are checked by CgmresSettings, the engine's by its EngineSettings."""
    own = {k: v for k, v in kwargs.items() if k == "disturbance_gain"}
    engine = {k: v for k, v in kwargs.items() if k not in own}
    with pytest.raises(ValueError) as err:
        CgmresSettings(ocp=Ocp(horizon=5), **own).with_engine(**engine)
    _assert_names(err.value, field, *bounds)


# ----------------------------------------------------------------- references
any_float = st.one_of(
    st.floats(allow_nan=True, allow_infinity=True, width=64),
    st.sampled_from([0.0, -0.0, 1e-300, -1e-300, 1e300, -1e300]),
)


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


@fast
@given(
    times=st.lists(st.floats(-1e3, 1e3), min_size=2, max_size=6, unique=True),
    positions=st.lists(st.tuples(*[st.floats(-1e3, 1e3)] * 3), min_size=6, max_size=6),
)
def test_csv_reference_valid_waypoints_interpolate(times, positions):
    """Reference: a spline through the waypoints passes through every one (tolerance 1e-9 m relative)."""
    times = sorted(times)
    assume(min(np.diff(times)) >= 1e-3)
    pts = positions[: len(times)]
    ref = CsvReference(times=tuple(times), positions=tuple(pts))
    np.testing.assert_allclose(ref.evaluate(np.array(times)).p, np.array(pts), rtol=1e-9, atol=1e-9)


# ---------------------------------------------------------------- controllers
state_entry = st.one_of(
    st.floats(min_value=-5.0, max_value=5.0),
    st.floats(allow_nan=True, allow_infinity=True),
    st.sampled_from([1e6, -1e6, 1e12]),
)


@settings(max_examples=60, deadline=None, suppress_health_check=[HealthCheck.function_scoped_fixture])
@given(x=st.lists(state_entry, min_size=6, max_size=6),
       t=st.one_of(st.integers(0, 1000).map(lambda k: 0.1 * k), st.just(float("nan"))))  # its grid k·Δt, or NaN
@pytest.mark.parametrize("path", ["fused", "python"])
def test_cgmres_never_returns_bad_input(kernels_n10, path, x, t):
    """Whatever the measurement, the applied input is finite and inside the box."""
    c = CgmresController(CgmresSettings(ocp=Ocp(horizon=10), path=path), libraries=kernels_n10)
    c.reset(0.0, np.array([0.1, 0.01, 0.01, 0.0, 0.0, 0.0]))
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
    c.reset(0.0, np.array([0.1, 0.01, 0.01, 0.0, 0.0, 0.0]))
    u = c.step(1.0, np.array(x, dtype=float))
    assert np.all(np.isfinite(u)) and np.all(u >= c.u_min) and np.all(u <= c.u_max)


@pytest.mark.parametrize("bad", [np.zeros(5), np.full(6, np.nan), np.zeros((2, 6))])
def test_reset_rejects_bad_initial_state(kernels_n10, bad):
    c = CgmresController(CgmresSettings(ocp=Ocp(horizon=10)), libraries=kernels_n10)
    with pytest.raises(ValueError, match="x0"):
        c.reset(0.0, bad)


def test_track_horizon_range_is_the_ocp_range():
    """TrackSettings accepts exactly the horizons Ocp accepts ([1, 500]; reference: Ocp.horizon's spec)."""
    assert TrackSettings.from_keys(horizon=500).flight.horizon == Ocp(horizon=500).horizon == 500
    with pytest.raises(SettingError, match=r"\[1, 500\]"):
        TrackSettings.from_keys(horizon=501)
    with pytest.raises(ValueError, match=r"\[1, 500\]"):
        Ocp(horizon=501)
