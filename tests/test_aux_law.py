"""ζ_aux's gains and its one CasADi definition (quadmpc.quadrotor.aux_law)."""

import casadi as ca
import numpy as np
import pytest

from quadmpc.engine.settings import EngineSettings
from quadmpc.quadrotor.aux_law import SmcSettings, aux_law, sig
from quadmpc.quadrotor.description import quadrotor_description
from quadmpc.quadrotor.ocp import Ocp
from quadmpc.quadrotor.params import VehicleParams
from quadmpc.quadrotor.references import Lissajous
from quadmpc.quadrotor.solvers.smc import smc_function


def test_numpy_numbers_are_numbers_as_in_engine_settings():
    """One number rule (quadmpc.engine.validation): numpy scalars are accepted, as EngineSettings takes them."""
    EngineSettings(kmax=np.int64(5))  # the engine's settings take numpy numbers ...
    s = SmcSettings(k1=np.float32(4), k2=np.float64(4.0), p1=np.float64(0.8), b=np.int64(3), c=np.int32(5))
    assert s == SmcSettings()  # ... and so do ζ_aux's gains, stored as Python numbers
    assert type(s.k1) is float and type(s.b) is int


@pytest.mark.parametrize("field, value, match", [
    ("k1", True, "SmcSettings.k1 must be a finite number > 0"),
    ("k2", "4", "SmcSettings.k2"),
    ("gamma1", 0.0, "SmcSettings.gamma1"),
    ("gamma2", float("inf"), "SmcSettings.gamma2"),
    ("p1", 1.0, r"SmcSettings.p1 must be a finite number in \(0, 1\)"),
    ("p2", 1.0, r"SmcSettings.p2 must be a finite number in \(1, 10\)"),
    ("b", 3.0, "SmcSettings.b must be an integer"),
    ("n", 4, "odd"),
    ("m", 0, "SmcSettings.m must be an integer >= 1"),
])
def test_bad_gains_name_the_field(field, value, match):
    with pytest.raises(ValueError, match=match):
        SmcSettings(**{field: value})


def test_sig_is_the_signed_power():
    z = ca.DM([-8.0, 0.0, 8.0])
    np.testing.assert_array_equal(np.array(sig(z, 1.0 / 3.0)).ravel(), [-2.0, 0.0, 2.0])


def test_one_law_for_the_controller_and_the_description():
    """The smc controller's law and the description's auxiliary law (no bias, no drag) agree (bit for bit: tests/test_model_drag.py)."""
    params, ref, gains = VehicleParams(), Lissajous(), SmcSettings()
    x, t, c = np.array([0.1, -0.2, 0.3, 0.4, -0.1, 0.2]), 1.3, np.array([0.05, -0.02, 0.01])
    zeta = np.array(smc_function(gains, ref, params)(x, t, c)[0]).ravel()
    smp = ref.evaluate(np.array([t]))
    law = aux_law(gains, ca.DM(x), ca.DM(c), ca.DM(smp.p[0]), ca.DM(smp.v[0]), ca.DM(smp.a[0]), params.mass,
                  params.gravity)
    np.testing.assert_allclose(np.array(law.zeta).ravel(), zeta, rtol=1e-13, atol=1e-13)  # reference by numpy vs CasADi
    desc = quadrotor_description(Ocp())
    assert desc.lyapunov is not None and desc.lyapunov.z.numel() == 3
