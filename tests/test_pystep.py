"""The compiled step entry (quadmpc.engine.pystep): the same update as the ctypes path, and its fallbacks.

Reference: the engine's ctypes path (Engine.update + a copy of the applied input) on the same
description, library and inputs; tolerance: none (the same native update, compared with array_equal).
"""

import os

import numpy as np
import pytest

from quadmpc.engine import pystep
from quadmpc.engine.settings import EngineSettings
from quadmpc.engine.solver import Engine
from quadmpc.quadrotor.solvers.cgmres import CgmresController, CgmresSettings, controller_description
from quadmpc.quadrotor.ocp import Ocp

X0 = np.array([0.1, 0.01, 0.01, 0.0, 0.0, 0.0])


@pytest.fixture
def step_headers(toolchain_missing):
    """Python's and numpy's C headers, which the compiled step entry is built with (a missing one: skip, or
    fail when the toolchains are required)."""
    try:
        pystep._headers()
    except OSError as exc:
        toolchain_missing(f"the compiled step entry cannot be built here: {exc}")


def _fly(engine_of, n=60):
    """Inputs of n closed-loop updates of the point mass (exact discretisation of the double integrator)."""
    c = engine_of()
    us, x, dt = [], X0.copy(), c.dt  # at the controller's own updates (its grid t0 + k·Δt)
    c.reset(0.0, x)
    for i in range(n):
        u = c.step(i * dt, x)
        us.append(u)
        a = u / 1.12 - np.array([0.0, 0.0, 9.81])
        x = np.concatenate([x[:3] + x[3:] * dt + 0.5 * a * dt * dt, x[3:] + a * dt])
    return np.array(us), c


def test_compiled_entry_gives_the_ctypes_inputs(step_headers, kernels_n10):
    st = CgmresSettings(ocp=Ocp(horizon=10), engine=EngineSettings(lyapunov="off"))
    u_c, c = _fly(lambda: CgmresController(st, libraries=kernels_n10))
    assert c.engine.step_entry == "compiled"

    def ctypes_controller():
        ctl = CgmresController(st, libraries=kernels_n10)
        ctl._engine._binding = None  # the general path of Engine.update_input
        return ctl

    u_t, _ = _fly(ctypes_controller)
    assert np.array_equal(u_c, u_t)


def test_engine_update_input_paths_agree(step_headers, kernels_n10):
    desc = controller_description(CgmresSettings(ocp=Ocp(horizon=10)))
    lib = kernels_n10["engine"]
    fast = Engine(desc, library=lib)
    slow = Engine(desc, library=lib, compiled_step=False)
    assert fast.step_entry == "compiled" and slow.step_entry.startswith("ctypes")
    for e in (fast, slow):
        e.p_global[:] = CgmresController(CgmresSettings(ocp=Ocp(horizon=10)), libraries=kernels_n10).engine.p_global
        e.reset(0.0, X0)
    strided = np.zeros(12)[::2]  # not contiguous: the general path
    strided[:] = X0
    for i, x in enumerate((X0, X0.tolist(), X0.astype(np.float32), strided, np.full(6, np.nan), X0)):
        a, b = fast.update_input(0.01 * (i + 1), x), slow.update_input(0.01 * (i + 1), x)
        assert a.shape == (3,) and np.array_equal(a, b) and np.all(np.isfinite(a))
        same = np.arange(fast.out.size) != fast.oi["kernel_ns"]  # every output but the update's own clock
        assert np.array_equal(fast.out[same], slow.out[same], equal_nan=True)
        assert not np.shares_memory(a, fast.out)  # a new array, not a view of the buffer
    with pytest.raises(ValueError, match="x must have nx = 6 entries, got 5"):
        fast.update_input(0.2, X0[:5])


def test_missing_headers_fall_back_to_ctypes(monkeypatch, kernels_n10, tmp_path):
    def no_headers():
        raise OSError("no Python.h in /nowhere")

    monkeypatch.setattr(pystep, "_headers", no_headers)
    entry = pystep.load(tmp_path)
    assert entry.module is None and "Python.h" in entry.reason
    e = Engine(controller_description(CgmresSettings(ocp=Ocp(horizon=10))), library=kernels_n10["engine"])
    assert e.step_entry == "ctypes (no Python.h in /nowhere)"


def test_failed_build_falls_back_and_cache_is_reused(step_headers, monkeypatch, tmp_path):
    first = pystep.load(tmp_path)
    assert first.module is not None and first.reason == "built"
    again = pystep.load(tmp_path)
    assert again.module is not None and again.reason == "reused"
    # A corrupted library is rebuilt, not loaded (the manifest's checksum).
    lib = next(p for p in tmp_path.iterdir() if p.name.startswith(pystep.MODULE) and p.suffix == ".so")
    spoilt = tmp_path / "spoilt"
    spoilt.write_bytes(b"not a library")
    os.replace(spoilt, lib)  # a new file (the loaded one stays mapped)
    assert pystep.load(tmp_path).reason == "built"
    # A compiler that fails: the reason names it and nothing is left half-written.
    monkeypatch.setenv("CC", "false")
    broken = pystep.load(tmp_path / "other")
    assert broken.module is None and "false" in broken.reason
    assert not (tmp_path / "other").exists() or not any(p.suffix == ".so" for p in (tmp_path / "other").iterdir())
