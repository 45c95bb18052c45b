"""The washout of ζ_aux's integrator state (``aux_leak``): its rule, its preset value, its checks."""

from __future__ import annotations

import math

import numpy as np
import pytest

from quadmpc.quadrotor.controllers import ControllerConfig, make_controller
from quadmpc.quadrotor.export import ExportError, export_controller
from quadmpc.quadrotor.plants import RigidBodyPlant
from quadmpc.quadrotor.presets import preset_config
from quadmpc.quadrotor.references import Circle


def _two_steps(leak: float):
    """(z after reset, z after two updates, the state, the reference) of ``improved`` with ``aux_leak=leak``."""
    reference = Circle(radius=1.5, omega=2.0)
    ctrl = make_controller(ControllerConfig(name="improved", reference=reference, aux_leak=leak))
    x0 = np.array([1.4, 0.1, 0.3, 0.2, 2.7, -0.1])
    ctrl.reset(0.0, x0)
    z0 = ctrl._engine.z.copy()
    ctrl.step(0.0, x0)
    z1 = ctrl._engine.z.copy()
    x1 = x0 + np.array([0.0, 0.0, 0.0, 0.05, -0.1, 0.02])
    ctrl.step(ctrl.dt, x1)
    return z0, z1, ctrl._engine.z.copy(), x1, reference, ctrl.dt


def test_leak_moves_c_towards_e2_by_the_exact_factor():
    # Reference: the rule c ← c + (1 − e^{−λΔt})(e2 − c) before the engine's own update c += (u_nom/m) Δt,
    # whose u_nom depends on x only (not on c); the difference of two runs is therefore the leak alone
    # while the inputs agree. The first update's c is e2(0) (reset), so the leak first acts at the second.
    z0, z1, z2, x1, reference, dt = _two_steps(0.0)
    w0, w1, w2, _, _, _ = _two_steps(4.0)
    np.testing.assert_array_equal(w0, z0)
    np.testing.assert_allclose(w1, z1, rtol=0, atol=1e-12)  # e2 − c = 0 at the first update: 1e-12 m/s
    e2 = x1[3:6] - np.asarray(reference.evaluate(np.array([dt])).v).reshape(-1)
    factor = -math.expm1(-4.0 * dt)
    np.testing.assert_allclose(w2 - z2, factor * (e2 - z1), rtol=0, atol=1e-12)  # 1e-12 m/s
    assert np.linalg.norm(e2 - z1) > 1e-3  # the test moves c at all


def test_leak_off_is_the_paper_law():
    assert ControllerConfig(name="improved").settings().aux_leak == 0.0
    assert "aux_leak" not in make_controller(ControllerConfig(name="improved")).describe()


def test_offset_free_preset_washes_out_at_the_filter_bandwidth():
    c = preset_config("offset-free", RigidBodyPlant(), name="improved")
    assert c.aux_leak == c.estimator.bandwidth == 4.0
    assert c.settings().aux_leak == 4.0


def test_bad_leak_is_rejected(tmp_path):
    with pytest.raises(ValueError, match="aux_leak"):
        ControllerConfig(name="improved", aux_leak=-1.0)
    with pytest.raises(ValueError, match="aux_leak"):
        ControllerConfig(name="improved", aux_leak=float("nan"))
    with pytest.raises(ValueError, match="^aux_leak is available for the C/GMRES controllers, not 'smc'"):
        ControllerConfig(name="smc", aux_leak=4.0)
    with pytest.raises(ExportError, match="aux_leak cannot be exported"):
        export_controller(ControllerConfig(name="improved", aux_leak=4.0), tmp_path)
