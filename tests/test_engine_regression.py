"""The quadrotor controllers on the general engine reproduce the former whole-horizon kernel.

Reference: ``tests/data/regression_lissajous.npz``, written by
``tests/data/record_regression.py`` on main f1246d4 (the fused whole-horizon
kernel, before the engine): 30 s of the paper's lissajous, N = 10,
k_max = 5, point mass and rigid body, seven configurations.

What matches, and to what tolerance (measured on this machine, gcc -O3):

* every configuration: the fallback code (0 none, 1 Lyapunov → ζ_aux) and the
  GMRES iteration count at every one of the 300 updates, exactly;
* exact products (``jvp="ad"``, improved and cgmres): the applied inputs to
  1e-9 relative (measured ≤ 5.7e-13 since the cost is written ½ Σ Q_j e_j²,
  ≤ 1.1e-13 before);
* forward-difference products (the paper's FDGMRES: improved, cgmres,
  mcgmres, RK4): the inputs to 5e-7 relative (measured ≤ 9.9e-8), and the
  offset-free configuration to 5e-7 on the point mass (measured 1.9e-8) and
  5e-5 on the rigid body (measured 1.1e-5).

Why the FD configurations cannot match to 1e-9: the former kernel evaluated
F as one CasADi expression of the whole horizon, in which CasADi simplified
across stage boundaries when it inlined the stage functions; the engine
evaluates the same stage functions in C loops. Near the solution (‖F‖ ~ 1e-15,
all cancellation) the two differ in the last bit of about a quarter of F's
entries, even when the old stage functions are composed numerically. A
forward difference divides such differences by h = 1e-6, so each update of
an FD configuration carries ~1e-10 relative noise that no reordering
removes; over 300 updates the two runs separate to the measured 1e-8..1e-7
(1e-6 where the offset-free estimate differentiates the measured velocity).
Exact products do not amplify the last bit: they stay at rounding level.

The relative error of an update is ``max_j |u_j − u_rec,j| / max_j |u_rec,j|``.
"""

from pathlib import Path

import numpy as np
import pytest

from quadmpc.controllers import ControllerConfig, make_controller
from quadmpc.plants import PointMassPlant, RigidBodyPlant
from quadmpc.references import Lissajous
from quadmpc.sim import simulate

DATA = Path(__file__).parent / "data" / "regression_lissajous.npz"

#: case -> (ControllerConfig fields, tolerance point mass, tolerance rigid body)
CASES = {
    "improved": (dict(name="improved"), 5e-7, 5e-7),
    "cgmres": (dict(name="cgmres"), 5e-7, 5e-7),
    "mcgmres": (dict(name="mcgmres"), 5e-7, 5e-7),
    "improved_ad": (dict(name="improved", jvp="ad"), 1e-9, 1e-9),
    "cgmres_ad": (dict(name="cgmres", jvp="ad"), 1e-9, 1e-9),
    "improved_offset_free": (dict(name="improved", offset_free=True), 5e-7, 5e-5),
    "cgmres_rk4": (dict(name="cgmres", discretization="rk4"), 5e-7, 5e-7),
}


@pytest.fixture(scope="module")
def recorded():
    return np.load(DATA)


@pytest.fixture(scope="module")
def plants():
    return {"point_mass": PointMassPlant().compile(), "rigid_body": RigidBodyPlant().compile()}


@pytest.mark.parametrize("plant", ["point_mass", "rigid_body"])
@pytest.mark.parametrize("case", sorted(CASES))
def test_engine_reproduces_the_former_kernel(case, plant, recorded, plants):
    fields, tol_pm, tol_rb = CASES[case]
    tol = tol_pm if plant == "point_mass" else tol_rb
    config = ControllerConfig(horizon=10, kmax=5, reference=Lissajous(), **fields)
    res = simulate(make_controller(config), Lissajous(), plants[plant], duration=30.0)
    key = f"{plant}/{case}"
    u_rec = recorded[f"{key}/u"]
    assert res.u.shape == u_rec.shape
    np.testing.assert_array_equal(res.records.fallback, recorded[f"{key}/fallback"])
    np.testing.assert_array_equal(res.records.iterations, recorded[f"{key}/iterations"])
    rel = np.abs(res.u - u_rec).max(axis=1) / np.abs(u_rec).max(axis=1)
    assert rel.max() <= tol, (key, float(rel.max()), int(rel.argmax()))
