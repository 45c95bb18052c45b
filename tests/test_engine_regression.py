"""The quadrotor controllers on the general engine reproduce the former whole-horizon kernel.

Reference: ``tests/data/regression_lissajous.npz``, written by
``tests/data/record_regression.py`` on main f1246d4 (the fused whole-horizon
kernel, before the engine): 30 s of the paper's lissajous, N = 10,
k_max = 5, point mass and rigid body, seven configurations.

What matches, and to what tolerance (measured on this machine, gcc -O3):

* every configuration: the fallback code (0 none, 1 Lyapunov → ζ_aux) and the
  GMRES iteration count at every one of the 300 updates, exactly;
* exact products (``jvp="ad"``, improved and cgmres): the applied inputs to
  1e-9 relative (measured ≤ 1.5e-13; ≤ 5.7e-13 before this session's
  rounding-level engine changes, ≤ 1.1e-13 before the cost was written
  ½ Σ Q_j e_j²);
* forward-difference products (the paper's FDGMRES: improved, cgmres,
  mcgmres, RK4, offset-free): the inputs to ``FLOOR_FACTOR`` times the former
  kernel's own floor (at least 1e-9). The floor
  (``tests/data/regression_fd_floor.json``, written by
  ``tests/data/record_fd_floor.py`` on f1246d4) is how far the former kernel's
  inputs move when its initial state moves by one ulp: 1.9e-9..7.9e-7, and
  9.1e-6 for the offset-free rigid body (with exact products 4e-14..4e-13).
  The engine's deviation is 0.17..1.34 times the floor (1.3e-7 at most,
  5.2e-6 offset-free rigid); before the rounding-level changes of the
  preconditioner, the difference quotient, 1/m, the reference's rotations and
  the eight-sum dot product it was 0.13..2.4 times (9.9e-8, 1.1e-5), in
  between 0.01..1.45: which last bits differ moves it within the floor, not
  beyond.

Why the FD configurations cannot match to 1e-9: a forward difference divides
last-bit differences of F by h = 1e-6, so every update of an FD configuration
carries ~1e-10 relative noise, and over 300 updates two flights whose
arithmetic differs anywhere in the last bit separate to 1e-9..1e-5. The former
kernel does that to itself when only its initial state changes by one ulp (the
floor). The engine cannot be bit-identical to it: the former kernel evaluated
F as one CasADi expression of the whole horizon, simplified across stage
boundaries, and the engine evaluates the stage functions in C loops; near the
solution (‖F‖ ~ 1e-15, all cancellation) the two differ in the last bit of
about a quarter of F's entries. Exact products do not amplify the last bit:
they stay at rounding level.

The relative error of an update is ``max_j |u_j − u_rec,j| / max_j |u_rec,j|``.
"""

import json
from pathlib import Path

import numpy as np
import pytest

from quadmpc.quadrotor.controllers import ControllerConfig, make_controller
from quadmpc.quadrotor.plants import PointMassPlant, RigidBodyPlant
from quadmpc.quadrotor.references import Lissajous
from quadmpc.quadrotor.sim import simulate

DATA = Path(__file__).parent / "data" / "regression_lissajous.npz"
FLOOR = Path(__file__).parent / "data" / "regression_fd_floor.json"

#: case -> (ControllerConfig fields, exact products: the 1e-9 tolerance; else the floor's)
CASES = {
    "improved": (dict(name="improved"), False),
    "cgmres": (dict(name="cgmres"), False),
    "mcgmres": (dict(name="mcgmres"), False),
    "improved_ad": (dict(name="improved", jvp="ad"), True),
    "cgmres_ad": (dict(name="cgmres", jvp="ad"), True),
    "improved_offset_free": (dict(name="improved", offset_free=True), False),
    "cgmres_rk4": (dict(name="cgmres", discretization="rk4"), False),
}
#: Relative tolerance of the exact-product configurations (the issue's).
EXACT_TOL = 1e-9
#: A forward-difference configuration may deviate from the recording by this many times the former kernel's
#: own one-ulp floor (the engine measured at most 1.34 times, up to 2.4 times with other last bits).
FLOOR_FACTOR = 5.0


@pytest.fixture(scope="module")
def recorded():
    return np.load(DATA)


@pytest.fixture(scope="module")
def floor():
    return json.loads(FLOOR.read_text())["floor"]


@pytest.fixture(scope="module")
def plants():
    return {"point_mass": PointMassPlant().compile(), "rigid_body": RigidBodyPlant().compile()}


@pytest.mark.parametrize("plant", ["point_mass", "rigid_body"])
@pytest.mark.parametrize("case", sorted(CASES))
def test_engine_reproduces_the_former_kernel(case, plant, recorded, floor, plants):
    fields, exact = CASES[case]
    key = f"{plant}/{case}"
    tol = EXACT_TOL if exact else max(EXACT_TOL, FLOOR_FACTOR * floor[key])
    config = ControllerConfig(horizon=10, kmax=5, reference=Lissajous(), **fields)
    res = simulate(make_controller(config), Lissajous(), plants[plant], duration=30.0)
    u_rec = recorded[f"{key}/u"]
    assert res.u.shape == u_rec.shape
    np.testing.assert_array_equal(res.records.fallback, recorded[f"{key}/fallback"])
    np.testing.assert_array_equal(res.records.iterations, recorded[f"{key}/iterations"])
    rel = np.abs(res.u - u_rec).max(axis=1) / np.abs(u_rec).max(axis=1)
    assert rel.max() <= tol, (key, float(rel.max()), int(rel.argmax()))


def test_floor_was_recorded_on_the_former_kernel(floor):
    """The floor file is the former kernel's (f1246d4), covers every case, and is at rounding level exactly
    where the products are exact: it measures the forward difference's amplification, not a defect."""
    data = json.loads(FLOOR.read_text())
    assert data["commit"].startswith("f1246d4")
    assert set(floor) == {f"{p}/{c}" for p in ("point_mass", "rigid_body") for c in CASES}
    for key, value in floor.items():
        exact = CASES[key.split("/")[1]][1]
        assert 0.0 < value < (1e-12 if exact else 1e-4), (key, value)
