"""``quadmpc export``: a quadrotor controller as dependency-free C for a flight computer.

:func:`export_controller` takes a controller configuration of the registry,
builds its engine exactly as the Python fused controller does (the same
description, settings vector and default parameters) and hands it to the
general export (:mod:`quadmpc.engine.export`), with this application's own
example ``main.c`` (the closed loop against a C copy of the point-mass plant,
its reference samples CasADi-generated from the configuration's reference)
and the quadrotor notes of the export's README.md. Files, checks and writing are the general
export's: nothing is written before every check has passed.
"""

from __future__ import annotations

import os
from typing import Union

from quadmpc.engine.export import (
    ExportError,
    ExportResult,
    ExportSettings,
    check_settings,
    check_target_folder,
    single_precision,
    view_from_engine,
    write_export,
)
from quadmpc.engine.export_c import REAL_FMT, casadi_c, controller_c, fill, header, sizeof, work_sizes
from quadmpc.engine.export_readme import readme
from quadmpc.quadrotor.names import EXPORTABLE

__all__ = ["LISSAJOUS_SAMPLES_C", "export_controller", "export_files"]

PathLike = Union[str, "os.PathLike[str]"]


#: The paper's lissajous (§4.1) written by hand in C as ``samples(t, ps)``: the (N + 1, 9)
#: reference rows [p_r, v_r, a_r] of an exported quadrotor controller (prefix ``qmpc``) at the stage
#: times t + i δ. For drivers that check or time an export against a reference that does not come
#: from quadmpc's own generated code (tests/test_export.py, benchmarks/bench_export.py); needs <math.h>.
LISSAJOUS_SAMPLES_C = r"""static void samples(double t, qmpc_real* ps) {
  int i;
  for (i = 0; i <= QMPC_N; ++i) {
    double ti = t + i * QMPC_DELTA;
    ps[i * 9 + 0] = 0.5 * sin(0.3 * ti); ps[i * 9 + 1] = 0.3 * sin(0.6 * ti); ps[i * 9 + 2] = 0.4;
    ps[i * 9 + 3] = 0.15 * cos(0.3 * ti); ps[i * 9 + 4] = 0.18 * cos(0.6 * ti); ps[i * 9 + 5] = 0;
    ps[i * 9 + 6] = -0.045 * sin(0.3 * ti); ps[i * 9 + 7] = -0.108 * sin(0.6 * ti); ps[i * 9 + 8] = 0;
  }
}
"""


def _example_main(prefix: str, precision: str, stage_function, plant: dict, example: dict) -> str:
    """``main.c``: the closed loop of the export against a C copy of the point-mass plant.

    Parameters
    ----------
    stage_function : casadi.Function
        ``t -> p_stage (n_ps, 1)``: the per-stage parameters of the example's
        reference (generated into ``main.c``; the controller itself never
        contains a reference).
    plant : dict
        ``mass`` (kg), ``gravity`` (m/s²), ``inner_steps`` (RK4 steps per period).
    example : dict
        ``x0`` (nx,), ``t0`` (s), ``steps`` (updates), ``dt`` (s), ``delta`` (s).
    """
    from quadmpc.engine.embed import embeddable

    real, fmt = REAL_FMT[precision]
    body = fill("export_main_pointmass.c", prefix=prefix, PREFIX=prefix.upper(), MASS=repr(plant["mass"]),
                GRAVITY=repr(plant["gravity"]), INNER_STEPS=plant["inner_steps"], DT=repr(example["dt"]),
                X0=", ".join(repr(float(v)) for v in example["x0"]), T0=repr(example["t0"]),
                DELTA=repr(example["delta"]), STEPS=example["steps"], FMT=fmt, **work_sizes(stage_function))
    generated = embeddable(casadi_c([stage_function], "example_stage"), body)
    return fill("export_main_pointmass_head.c", prefix=prefix, REAL=real) + generated + body


def _quadrotor_layout(prefix: str) -> str:
    from quadmpc.quadrotor.description import GLOBAL_LAYOUT

    P = prefix.upper()
    parts = ", ".join(f"{k} [{v.start}:{v.stop}]" for k, v in GLOBAL_LAYOUT.items())
    return f"""Quadrotor instance (the paper's point mass): x = [p (m); v (m/s)] in the
world frame (z up), u = the world-frame force (N). Row i of p_stage is the
reference sample [p_r (3, m); v_r (3, m/s); a_r (3, m/s²)] at t + i·{P}_DELTA.
p_global = {parts}: mass (kg), the diagonal weights Q, R, P of the cost, an
acceleration bias d (m/s², in the prediction model v̇ = u/m − g e3 + d; 0 by
default), linear drag, the bias weight of the auxiliary law and 1/mass
(derived: every call recomputes it from the mass, so set the mass only)."""


def _measured(prefix: str, size: int) -> str:
    """What quadmpc's tests check of its quadrotor exports (true of every export), and this one's state size."""
    return f"""- quadmpc's tests fly the double export of `improved` (N = 10, k_max = 5,
  the paper's lissajous, point-mass plant) against the Python fused
  controller and require the same inputs to 1e-12 N; an aarch64 build run
  under qemu must reproduce the x86-64 inputs to 1e-12 N.
- They compare the float32 export (products by exact forward-mode AD, Newton
  tolerance at least 1e-5) with the double one over 10 s of the same flight
  and require an input RMSE <= 1e-3 N, max |du| <= 0.05 N, |dp| <= 1 mm and
  a median ||F|| within 5 %.
- They build those exports for Cortex-M7 (`-O2`, fpv5-d16) and require
  `.data` = `.bss` = 0 (no file-scope state). This export's state
  `sizeof({prefix}_t)` is {size} bytes (computed by the export; `{prefix}.c`
  checks it at compile time).
- Time per update on your machine: quadmpc's
  `python benchmarks/bench_export.py --N 5 10 15` (quadmpc's docs/export.md, "Measured")."""


#: Controllers of the registry that run on the engine and can be exported.


def _check_config(config) -> None:
    from quadmpc.quadrotor.controllers import ControllerConfig

    if not isinstance(config, ControllerConfig):
        raise ExportError(f"export needs a quadmpc.quadrotor.controllers.ControllerConfig, got {type(config).__name__}")
    if config.name not in EXPORTABLE:
        raise ExportError(
            f"controller {config.name!r} cannot be exported: supported are {', '.join(EXPORTABLE)} "
            "(the C/GMRES engine's fused configurations; improved-python is the numpy twin of improved)"
        )
    if config.adaptive:
        raise ExportError(
            "the adaptive horizon cannot be exported: its rule runs in Python (export a fixed N; "
            "the engine serves any N <= N_max at run time)"
        )
    if getattr(config, "first_interval", "step") != "step":
        raise ExportError(
            "first_interval='update' cannot be exported yet: the export's API and example assume the "
            "uniform grid (row i of p_stage at t + i*delta); export with first_interval='step'"
        )
    if getattr(config, "estimator", None) is not None:
        raise ExportError(
            "estimator cannot be exported: the Kalman filter runs in Python; export without it and pass "
            "your estimate as the bias entries of p_global (<prefix>_set_global)"
        )
    if getattr(config, "aux_leak", 0.0):
        raise ExportError(
            "aux_leak cannot be exported: the washout of zeta_aux's integrator state runs in Python; "
            "export with aux_leak=0"
        )
    if config.offset_free:
        raise ExportError(
            "offset_free cannot be exported: its bias estimate runs in Python; export without it and "
            "pass your estimate as the bias entries of p_global (<prefix>_set_global)"
        )


def export_controller(config, out_dir: PathLike, settings: Union[ExportSettings, None] = None) -> ExportResult:
    """Write ``config`` as a dependency-free C controller in the folder ``out_dir``.

    Parameters
    ----------
    config : quadmpc.quadrotor.controllers.ControllerConfig
        One of :data:`EXPORTABLE` (``improved``, ``cgmres``, ``mcgmres``) with
        a fixed horizon and without ``offset_free``; its reference is used
        only by the example ``main.c`` (the controller reads reference
        samples at run time).
    out_dir : path
        Folder to create (must not exist, or be empty; a previous export only
        with ``settings.overwrite``). Its parent is created if needed.
    settings : quadmpc.engine.export.ExportSettings, optional
        Precision, prefix, overwrite, example flight time.

    Returns
    -------
    quadmpc.engine.export.ExportResult

    Raises
    ------
    quadmpc.engine.export.ExportError
        Before anything is written: unsupported configuration, bad settings,
        a target folder that holds other files, an unwritable location.
    """
    settings = check_settings(settings)
    _check_config(config)
    out = check_target_folder(out_dir, overwrite=settings.overwrite)
    files, view = export_files(config, settings)
    return write_export(out, files, view, settings)


def export_files(config, settings: ExportSettings) -> tuple:
    """The files of an export but its manifest, as texts (nothing written): ``(dict name -> text, view)``.

    The controller is constructed (building or reusing the engine library of
    its description, as the Python fused controller does) to take its
    settings vector and default parameters exactly.
    """
    import casadi as ca

    from quadmpc.quadrotor.controllers import make_controller
    from quadmpc.quadrotor.plants import PointMassPlant

    _check_config(config)
    ctrl = make_controller(config)
    s = ctrl.settings.engine
    describe = {
        "controller": config.name,
        "horizon": config.horizon,
        "kmax": config.kmax,
        "dt_s": config.dt,
        "u_min_N": list(config.u_min),
        "u_max_N": list(config.u_max),
        "discretization": config.discretization,
        "jvp": s.jvp,
        "lyapunov": s.lyapunov,
        "preconditioner": s.preconditioner,
        "barrier_eps": [s.eps0, s.eps_min, s.omega],
        "mass_kg": config.params.mass,
        "gravity_m_s2": config.params.gravity,
        "example_reference": config.reference.key(),
    }
    view = view_from_engine(ctrl.engine, describe)
    if settings.precision == "float32":
        view = single_precision(view)
    prefix, precision = settings.prefix, settings.precision
    about = f"quadmpc {config.name} C/GMRES NMPC, N = {config.horizon}, k_max = {config.kmax} ({precision})"
    t = ca.SX.sym("t")
    p, v, a, _ = config.reference.function()(t)
    stage = ca.Function("example_stage", [t], [ca.vertcat(p, v, a)])
    plant = PointMassPlant(params=config.params, outer_dt=view.dt)
    steps = int(round(settings.example_duration / view.dt))
    files = {
        f"{prefix}.h": header(view, prefix, precision, about),
        f"{prefix}.c": controller_c(view, prefix, about),
        "main.c": _example_main(
            prefix,
            precision,
            stage,
            {"mass": config.params.mass, "gravity": config.params.gravity, "inner_steps": plant.n_inner},
            {"x0": (0.1, 0.01, 0.01, 0.0, 0.0, 0.0), "t0": 0.0, "steps": max(steps, 1), "dt": view.dt,
             "delta": view.delta},
        ),
    }
    files["README.md"] = readme(view, prefix, precision, about, _quadrotor_layout(prefix),
                                _measured(prefix, sizeof(view, precision)),
                                example="the closed loop against a C copy of the point-mass plant")
    return files, view
