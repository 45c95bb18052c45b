"""Export an engine: any OCP description as a dependency-free C controller for a flight computer.

Describe, then generate, then solve — and here, ship: the engine's C (the
per-stage CasADi functions and the hand-written sweeps, GMRES, Newton
initialiser, Lyapunov check and fallbacks, exactly what the Python engine
runs) is written as a folder an embedded engineer can drop into a firmware
build::

    <prefix>.h    the API: init, set_global, reset, update, status struct, sizes
    <prefix>.c    the controller: C99, <math.h> only, no allocation, no clock,
                  no file-scope mutable state (all of it lives in the caller's
                  <prefix>_t, whose size the header states)
    main.c        example: flies a closed loop and prints the trajectory
    README.md     how to build, call and check it
    export.json   what was exported (configuration, sizes, file digests)

:func:`export_problem` exports a :class:`~quadmpc.engine.closed_loop.ClosedLoopProblem`;
an application exports its own configurations through :func:`write_export`
with its own example (``quadmpc.quadrotor.export``). The C texts are the
templates of :mod:`quadmpc.engine.export_c`; the CasADi part is made
embeddable by :func:`quadmpc.engine.embed.embeddable` (internal linkage, dead
code removed) without changing an operation.

Nothing is written before every check has passed (configuration, precision,
prefix, target folder); the folder is staged next to the target and moved
into place (:func:`quadmpc.engine.io.staged_directory`).
"""

from __future__ import annotations

import dataclasses
import glob
import hashlib
import json
import os
import re
from pathlib import Path
from typing import Union

from quadmpc.engine.export_c import EngineView, controller_c, generic_main, header, sizeof
from quadmpc.engine.io import staged_directory
from quadmpc.engine.layout import SETTINGS_INDEX
from quadmpc.engine.validation import Flag, OneOf, Real, check_fields

__all__ = [
    "FLOAT32_NEWTON_TOL",
    "MANIFEST",
    "PRECISIONS",
    "ExportError",
    "ExportResult",
    "ExportSettings",
    "check_target_folder",
    "export_problem",
    "view_from_engine",
    "write_export",
    "write_folder",
]

PathLike = Union[str, "os.PathLike[str]"]

#: Real types of an export: ``double`` (default) or ``float32`` (single-precision FPUs).
PRECISIONS = ("double", "float32")
_PREFIX = re.compile(r"^[a-z][a-z0-9_]{0,23}$")
#: The manifest that marks a folder as written by an export.
MANIFEST = "export.json"


class ExportError(ValueError):
    """An export that cannot be written; the message names the parameter or path and what is expected."""


@dataclasses.dataclass(frozen=True)
class ExportSettings:
    """How to write an export.

    Parameters
    ----------
    precision : {"double", "float32"}
        Real type of the exported C (a ``typedef`` in the header), default
        ``"double"``.
    prefix : str
        Prefix of every exported C name and of the file names, default
        ``"qmpc"``; lower-case C identifier of 1–24 characters.
    overwrite : bool
        Replace a folder that holds a previous export (recognised by its
        ``export.json`` and nothing else), default False. A folder with any
        other file is never replaced.
    example_duration : float
        Flight time of the example ``main.c`` of an application's export
        (``quadmpc.quadrotor.export``), s, default 10; in (0, 3600].
    """

    precision: str = "double"
    prefix: str = "qmpc"
    overwrite: bool = False
    example_duration: float = 10.0

    def __post_init__(self):
        check_fields(
            self,
            precision=OneOf(PRECISIONS),
            overwrite=Flag(),
            example_duration=Real(lo=0.0, hi=3600.0, lo_open=True, unit="s"),
        )
        if not isinstance(self.prefix, str) or not _PREFIX.match(self.prefix):
            raise ExportError(
                f"ExportSettings.prefix must be a lower-case C identifier of 1-24 characters "
                f"(letters, digits, _; starting with a letter), got {self.prefix!r}"
            )


@dataclasses.dataclass(frozen=True)
class ExportResult:
    """What an export wrote.

    Attributes
    ----------
    path : pathlib.Path
        The export folder.
    files : tuple of str
        File names inside it.
    state_bytes : int
        ``sizeof(<prefix>_t)``: every buffer of the controller, bytes.
    manifest : dict
        The content of ``export.json``.
    """

    path: Path
    files: tuple
    state_bytes: int
    manifest: dict


def check_settings(settings) -> ExportSettings:
    """``settings`` (None: the defaults) if it is an :class:`ExportSettings`; raises :class:`ExportError` otherwise."""
    settings = ExportSettings() if settings is None else settings
    if not isinstance(settings, ExportSettings):
        raise ExportError(f"settings must be an ExportSettings, got {type(settings).__name__}")
    return settings


def _nearest_existing(path: Path) -> Path:
    p = path
    while not p.exists():
        if p.parent == p:
            break
        p = p.parent
    return p


def check_target_folder(out_dir: PathLike, overwrite: bool = False) -> Path:
    """Check that an export may be written to ``out_dir``; return it as an absolute path.

    Valid: a path that does not exist yet (its nearest existing ancestor a
    writable directory), an empty directory, or — with ``overwrite`` — a
    previous export (``export.json`` listing exactly the files present).

    Raises
    ------
    ExportError
        Naming the path and the reason (not a folder, holds other files, not
        writable).
    """
    out = Path(os.path.abspath(os.fspath(out_dir)))
    if out.exists():
        if not out.is_dir():
            raise ExportError(f"export folder {out} exists and is not a directory")
        present = sorted(p.name for p in out.iterdir())
        if present:
            previous = _previous_export_files(out)
            if previous is None or sorted(previous) != present:
                raise ExportError(
                    f"export folder {out} exists and holds other files ({', '.join(present[:5])}"
                    f"{', …' if len(present) > 5 else ''}); choose a new or empty folder"
                )
            if not overwrite:
                raise ExportError(
                    f"export folder {out} holds a previous export; pass overwrite=True (CLI: --force) to replace it"
                )
        parent = out.parent
    else:
        parent = _nearest_existing(out.parent)
        if not parent.is_dir():
            raise ExportError(f"cannot create export folder {out}: {parent} is not a directory")
    if not os.access(parent, os.W_OK | os.X_OK):
        raise ExportError(f"cannot write export folder {out}: {parent} is not writable")
    return out


def _previous_export_files(folder: Path) -> Union[list, None]:
    manifest = folder / MANIFEST
    try:
        data = json.loads(manifest.read_text())
        files = list(data["files"])
    except (OSError, ValueError, KeyError, TypeError):
        return None
    if not all(isinstance(f, str) for f in files):
        return None
    return files + [MANIFEST]


def write_folder(out: Path, files: dict, overwrite: bool) -> None:
    """Write ``files`` (name -> text) as the folder ``out`` through :func:`quadmpc.engine.io.staged_directory`.

    Every file is written (and fsynced) in a staging folder beside ``out``,
    then moved into place; a previous export's files that the new one does
    not write are removed (two exports never mix). On any error nothing of
    the new export remains and ``out`` is as it was.

    Raises
    ------
    ExportError
        If ``out`` was filled with other files while the export was written.
    """
    out = Path(out)
    previous = _previous_export_files(out) if out.is_dir() else None
    with staged_directory(out, clean=tuple(glob.escape(name) for name in previous or ())) as stage:
        for name, text in files.items():
            path = stage / name
            with open(path, "w", encoding="utf-8", newline="\n") as fh:
                fh.write(text)
                fh.flush()
                os.fsync(fh.fileno())
            os.chmod(path, 0o644)
        present = sorted(p.name for p in out.iterdir()) if out.is_dir() else []
        # Checked before; re-checked against a race (staged_directory would keep a stranger's files).
        if present and (not overwrite or previous is None or sorted(previous) != present):
            raise ExportError(f"export folder {out} was filled while the export was written")


def _digest(text: str) -> str:
    return hashlib.sha256(text.encode("utf-8")).hexdigest()


def _reset_settings(engine) -> tuple:
    """The engine's settings vector as :meth:`Engine.reset` with ``U0=None`` leaves it (the C reset
    starts from the description's initial input at every stage)."""
    values = [float(v) for v in engine.set]
    values[SETTINGS_INDEX["init"]] = 1.0
    return tuple(values)


def view_from_engine(engine, describe: dict) -> EngineView:
    """The export view of a configured :class:`quadmpc.engine.Engine` (its settings and default parameters)."""
    from quadmpc.engine.generate import engine_source

    d = engine.description
    # The export evaluates qe_grad_pre at each stage call (QE_HOIST 0): its work lacks the fused kernel's
    # 2 N_max n_c doubles of per-stage values (QE_WORK_SIZE; the header checks the sum at compile time).
    work = int(engine.work.size) - 2 * int(engine.nmax) * d.n_grad_invariant
    n_real = sum(int(a.size) for a in (engine.set, engine.inp, engine.p_global, engine.state, engine.out)) + work
    return EngineView(
        source=engine_source(d, with_clock=False, hoist=False),
        nx=d.nx,
        nu=d.nu,
        n_ps=d.n_ps,
        n_pg=d.n_pg,
        nz=d.nz,
        horizon=int(engine.N),
        nmax=int(engine.nmax),
        kcap=int(engine.kcap),
        dt=float(engine.dt),
        delta=float(engine.delta(0.0)),
        settings=_reset_settings(engine),
        p_global=tuple(float(v) for v in engine.p_global),
        n_real=n_real,
        n_int=int(engine.iwork.size),
        describe=describe,
    )


#: Newton tolerance of a float32 export: ‖F‖ cannot fall much below ~1e-6 in
#: single precision (measured 2e-6 on the quadrotor's lissajous, N = 10), so 1e-8
#: would never be reached and every reset would run all its iterations.
FLOAT32_NEWTON_TOL = 1e-5


def single_precision(view: EngineView) -> EngineView:
    """Settings of a float32 export: exact forward-mode products, a reachable Newton tolerance.

    A forward difference with h = 1e-6 cancels to noise in single precision
    (ε_float ≈ 6e-8: measured ‖F‖ ≈ 370 instead of 0.3 on the quadrotor's
    lissajous), so the float32 export computes F_U·v by the engine's exact
    forward-mode products (the ``jvp="ad"`` path of the same C).
    """
    values = list(view.settings)
    values[SETTINGS_INDEX["jvp_ad"]] = 1.0
    values[SETTINGS_INDEX["newton_tol"]] = max(values[SETTINGS_INDEX["newton_tol"]], FLOAT32_NEWTON_TOL)
    describe = dict(view.describe, jvp="ad (float32: forward differences cancel in single precision)",
                    newton_tol=values[SETTINGS_INDEX["newton_tol"]])
    return dataclasses.replace(view, settings=tuple(values), describe=describe)


def _manifest(view: EngineView, settings: ExportSettings, files: dict) -> dict:
    import casadi as ca

    from quadmpc import __version__ as quadmpc_version

    return {
        "format": "quadmpc-export-1",
        "quadmpc": quadmpc_version,
        "casadi": ca.__version__,
        "prefix": settings.prefix,
        "precision": settings.precision,
        "sizeof_bytes": sizeof(view, settings.precision),
        "reals": view.n_real,
        "ints": view.n_int,
        "nx": view.nx,
        "nu": view.nu,
        "horizon": view.horizon,
        "n_p_stage": view.n_ps,
        "n_p_global": view.n_pg,
        "dt_s": view.dt,
        "delta_s": view.delta,
        "configuration": view.describe,
        "files": sorted(files),
        "sha256": {name: _digest(text) for name, text in sorted(files.items())},
    }


def write_export(out: Path, files: dict, view: EngineView, settings: ExportSettings) -> ExportResult:
    """Add the README.md's companion ``export.json`` to ``files`` (name -> text) and write the folder ``out``.

    ``out`` must have passed :func:`check_target_folder`; ``files`` holds
    ``<prefix>.h``, ``<prefix>.c``, ``main.c`` and ``README.md``.
    """
    files = dict(files)
    files[MANIFEST] = json.dumps(_manifest(view, settings, files), indent=2, sort_keys=True, default=str) + "\n"
    write_folder(out, files, settings.overwrite)
    return ExportResult(path=out, files=tuple(sorted(files)), state_bytes=sizeof(view, settings.precision),
                        manifest=json.loads(files[MANIFEST]))


def export_problem(problem, engine_settings, out_dir: PathLike, settings: Union[ExportSettings, None] = None,
                   example_steps: Union[int, None] = None) -> ExportResult:
    """Export the engine of any OCP: a :class:`quadmpc.engine.closed_loop.ClosedLoopProblem` and its settings.

    Parameters
    ----------
    problem : ClosedLoopProblem
        The description, and the example flight of ``main.c`` (x0, Δt,
        stage parameters, global parameters, plant substeps); its
        ``p_global`` becomes the exported default.
    engine_settings : quadmpc.engine.EngineSettings
        Runtime settings of the engine (k_max, products, Lyapunov rule, ε schedule, ...).
    out_dir : path
        Folder to create (must not exist, or be empty; a previous export only
        with ``settings.overwrite``). Its parent is created if needed.
    settings : ExportSettings, optional
        ``example_duration`` is ignored (the problem's duration is flown,
        or ``example_steps`` updates).

    Returns
    -------
    ExportResult

    Raises
    ------
    ExportError
        Before anything is written (bad problem, settings or target folder).
    """
    import numpy as np

    from quadmpc.engine.closed_loop import ClosedLoopProblem
    from quadmpc.engine.export_readme import readme
    from quadmpc.engine.settings import EngineSettings
    from quadmpc.engine.solver import Engine

    settings = check_settings(settings)
    if not isinstance(problem, ClosedLoopProblem):
        raise ExportError(f"problem must be a quadmpc.engine.closed_loop.ClosedLoopProblem, got {type(problem).__name__}")
    if not isinstance(engine_settings, EngineSettings):
        raise ExportError(f"engine_settings must be an EngineSettings, got {type(engine_settings).__name__}")
    if problem.description.constraint_formulation != "barrier":
        raise ExportError("the export supports constraint_formulation='barrier' only (its C interface has no "
                          f"multipliers), got {problem.description.constraint_formulation!r}")
    out = check_target_folder(out_dir, overwrite=settings.overwrite)
    desc = problem.description
    engine = Engine(desc, engine_settings.replace(dt=problem.dt) if engine_settings.dt is None else engine_settings)
    engine.p_global[:] = problem.p_global
    describe = {"description": desc.name, "nx": desc.nx, "nu": desc.nu, "horizon": desc.horizon,
                "engine_settings": dataclasses.asdict(engine.settings), "p_global": list(problem.p_global)}
    view = view_from_engine(engine, describe)
    if settings.precision == "float32":
        view = single_precision(view)
    steps = problem.steps if example_steps is None else int(example_steps)
    N = engine.N
    table = np.array([problem.parameters_at(np.array([k * view.dt + i * desc.delta(k * view.dt, N)
                                                       for i in range(N + 1)])).reshape(-1)
                      for k in range(steps)])
    prefix, precision = settings.prefix, settings.precision
    about = f"quadmpc C/GMRES engine of {desc.name}, N = {N}, k_max = {engine.settings.kmax} ({precision})"
    layout = (f"Description {desc.name}: x ({desc.nx}), u ({desc.nu}), p_stage rows of {desc.n_ps}, "
              f"p_global ({desc.n_pg}) as in the OcpDescription's symbols.")
    files = {
        f"{prefix}.h": header(view, prefix, precision, about),
        f"{prefix}.c": controller_c(view, prefix, about),
        "main.c": generic_main(prefix, precision, desc, problem, view, table),
    }
    files["README.md"] = readme(view, prefix, precision, about, layout, MEASURED_GENERIC,
                                example="the closed loop against the description's own model (RK4)")
    return write_export(out, files, view, settings)


#: What quadmpc's tests check of a general export (true of every export: no number of one build).
MEASURED_GENERIC = """quadmpc's tests check a general export (the cart-pole example) against the
Python engine: the exported update reproduces `Engine.update` to 1e-12
along the same closed loop. Accuracy of a float32 build of this OCP has not
been measured: compare it with the double export before flying it."""
