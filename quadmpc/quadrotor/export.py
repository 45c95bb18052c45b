"""``quadmpc export``: a controller as dependency-free C for a flight computer.

Describe, then generate, then solve — and here, ship: :func:`export_controller`
takes a controller configuration, asks the general engine
(:mod:`quadmpc.engine`) for exactly the C it compiles for the Python fused
controller (the per-stage CasADi functions and the hand-written sweeps,
GMRES, Newton initialiser, Lyapunov check and fallbacks), and writes it as a
folder an embedded engineer can drop into a firmware build::

    <prefix>.h    the API: init, set_global, reset, update, status struct, sizes
    <prefix>.c    the controller: C99, <math.h> only, no allocation, no clock,
                  no file-scope mutable state (all of it lives in the caller's
                  <prefix>_t, whose size the header states)
    main.c        example: flies the closed loop against a C copy of the
                  point-mass plant and prints the trajectory
    README.md     how to build, call and check it
    export.json   what was exported (configuration, sizes, file digests)

The CasADi part is made embeddable by :func:`quadmpc.engine.embed.embeddable`
(internal linkage, dead code removed) without changing an operation, so the
exported update computes what the Python fused controller computes.

Nothing is written before every check has passed (configuration, precision,
prefix, target folder); the folder is written under a temporary name next to
the target and renamed into place.
"""

from __future__ import annotations

import dataclasses
import hashlib
import json
import os
import re
import shutil
import tempfile
from pathlib import Path
from typing import Any, Union

from quadmpc.engine.records import FALLBACK_DIVERGED, FALLBACK_LYAPUNOV, FALLBACK_NONE, FALLBACK_NONFINITE
from quadmpc.engine.validation import Flag, Int, OneOf, Real, check_fields

__all__ = [
    "PRECISIONS",
    "ExportError",
    "ExportSettings",
    "ExportResult",
    "check_target_folder",
    "export_controller",
]

PathLike = Union[str, "os.PathLike[str]"]

#: Real types of an export: ``double`` (default) or ``float32`` (single-precision FPUs).
PRECISIONS = ("double", "float32")
_PREFIX = re.compile(r"^[a-z][a-z0-9_]{0,23}$")
#: The manifest that marks a folder as written by this module.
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
        Flight time of the example ``main.c``, s, default 10; in (0, 3600].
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
    """What :func:`export_controller` wrote.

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


def _write_folder(out: Path, files: dict, overwrite: bool) -> None:
    """Write ``files`` (name -> text) as the folder ``out``: temp folder, fsync, rename."""
    out.parent.mkdir(parents=True, exist_ok=True)
    tmp = Path(tempfile.mkdtemp(dir=out.parent, prefix=f".{out.name}.tmp-"))
    old = None
    try:
        for name, text in files.items():
            path = tmp / name
            with open(path, "w", encoding="utf-8", newline="\n") as fh:
                fh.write(text)
                fh.flush()
                os.fsync(fh.fileno())
            os.chmod(path, 0o644)
        os.chmod(tmp, 0o755)
        if out.exists() and any(out.iterdir()):
            if not overwrite:  # checked before; re-checked against a race
                raise ExportError(f"export folder {out} was filled while the export was written")
            old = Path(tempfile.mkdtemp(dir=out.parent, prefix=f".{out.name}.old-"))
            os.replace(out, old / out.name)
        try:
            os.replace(tmp, out)  # an empty target directory is replaced atomically
        except OSError:
            if old is not None:  # put the previous export back
                os.replace(old / out.name, out)
            raise
        tmp = None
    finally:
        if tmp is not None:
            shutil.rmtree(tmp, ignore_errors=True)
        if old is not None:
            shutil.rmtree(old, ignore_errors=True)


def _digest(text: str) -> str:
    return hashlib.sha256(text.encode("utf-8")).hexdigest()


def _casadi_c(functions, name: str) -> str:
    """The C text CasADi generates for ``functions`` (no header, no main), unmodified."""
    import casadi as ca

    from quadmpc.engine.codegen import densify

    with tempfile.TemporaryDirectory(prefix="quadmpc-export-") as tmpdir:
        gen = ca.CodeGenerator(f"{name}.c", {"with_header": False})
        for f in functions:
            gen.add(densify(f))
        gen.generate(tmpdir + os.sep)
        return (Path(tmpdir) / f"{name}.c").read_text()


_REAL_FMT = {"double": ("double", "%.17g"), "float32": ("float", "%.9g")}


#: The paper's lissajous (SPEC §7) written by hand in C as ``samples(t, ps)``: the (N + 1, 9)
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
        ``x0`` (nx,), ``t0`` (s), ``steps`` (updates), ``dt`` (s), ``delta`` (s),
        ``horizon``.
    """
    from quadmpc.engine.embed import embeddable

    real, fmt = _REAL_FMT[precision]
    P = prefix.upper()
    body = f"""
/* ---- example closed loop ------------------------------------------------ */

/* Per-stage parameters of stage i at t + i*delta: the reference sample. */
static void example_stage_parameters(double t, double delta, {prefix}_real* p_stage) {{
  const casadi_real* arg[{max(1, int(stage_function.sz_arg()))}];
  casadi_real* res[{max(1, int(stage_function.sz_res()))}];
  casadi_int iw[{max(1, int(stage_function.sz_iw()))}];
  casadi_real w[{max(1, int(stage_function.sz_w()))}];
  casadi_real ti, row[{P}_NP_STAGE];
  int i, j;
  arg[0] = &ti;
  res[0] = row;
  for (i = 0; i <= {P}_N; ++i) {{
    ti = (casadi_real)(t + i * delta);
    example_stage(arg, res, iw, w, 0);
    for (j = 0; j < {P}_NP_STAGE; ++j) p_stage[i * {P}_NP_STAGE + j] = ({prefix}_real)row[j];
  }}
}}

/* The point-mass plant p' = v, v' = u/m - g e3 (quadmpc.quadrotor.plants.PointMassPlant
 * without disturbances): classical RK4 with the input held over the period. */
static void plant_rhs(const double* x, const double* u, double* dx) {{
  const double m = {plant["mass"]!r}, g = {plant["gravity"]!r};
  dx[0] = x[3]; dx[1] = x[4]; dx[2] = x[5];
  dx[3] = u[0] / m; dx[4] = u[1] / m; dx[5] = u[2] / m - g;
}}

static void plant_period(double* x, const double* u) {{
  const double h = {example["dt"]!r} / {plant["inner_steps"]};
  double k1[6], k2[6], k3[6], k4[6], xs[6];
  int s, j;
  for (s = 0; s < {plant["inner_steps"]}; ++s) {{
    plant_rhs(x, u, k1);
    for (j = 0; j < 6; ++j) xs[j] = x[j] + (h / 2) * k1[j];
    plant_rhs(xs, u, k2);
    for (j = 0; j < 6; ++j) xs[j] = x[j] + (h / 2) * k2[j];
    plant_rhs(xs, u, k3);
    for (j = 0; j < 6; ++j) xs[j] = x[j] + h * k3[j];
    plant_rhs(xs, u, k4);
    for (j = 0; j < 6; ++j) x[j] = x[j] + (h / 6) * (k1[j] + 2 * k2[j] + 2 * k3[j] + k4[j]);
  }}
}}

int main(int argc, char** argv) {{
  static {prefix}_t ctrl; /* {P}_SIZEOF bytes; any storage the caller likes */
  static {prefix}_real p_stage[({P}_N + 1) * {P}_NP_STAGE];
  {prefix}_status_t st;
  double x[6] = {{{", ".join(repr(float(v)) for v in example["x0"])}}};
  double u[3];
  {prefix}_real xr[6], ur[3];
  const double dt = {example["dt"]!r}, t0 = {example["t0"]!r}, delta = {example["delta"]!r};
  long steps = {example["steps"]}, k;
  int j;
  if (argc > 1) steps = strtol(argv[1], 0, 10);
  if ({prefix}_init(&ctrl) != 0) {{ fprintf(stderr, "{prefix}_init failed\\n"); return 1; }}
  for (j = 0; j < 6; ++j) xr[j] = ({prefix}_real)x[j];
  example_stage_parameters(t0, delta, p_stage);
  if ({prefix}_reset(&ctrl, ({prefix}_real)t0, xr, p_stage, &st) < 0) {{ fprintf(stderr, "{prefix}_reset failed\\n"); return 1; }}
  printf("# reset: %d Newton iterations, ||F|| = %g, converged %d\\n", st.newton_iterations,
         (double)st.newton_residual, st.newton_converged);
  printf("# k t px py pz vx vy vz ux uy uz fallback residual iterations\\n");
  for (k = 0; k < steps; ++k) {{
    const double t = t0 + k * dt;
    for (j = 0; j < 6; ++j) xr[j] = ({prefix}_real)x[j];
    example_stage_parameters(t, delta, p_stage);
    {prefix}_update(&ctrl, ({prefix}_real)t, xr, p_stage, ur, &st);
    for (j = 0; j < 3; ++j) u[j] = (double)ur[j];
    printf("%ld {fmt} {fmt} {fmt} {fmt} {fmt} {fmt} {fmt} {fmt} {fmt} {fmt} %d {fmt} %d\\n", k, t, x[0], x[1], x[2],
           x[3], x[4], x[5], u[0], u[1], u[2], st.fallback, (double)st.residual, st.iterations);
    plant_period(x, u);
  }}
  return 0;
}}
"""
    generated = embeddable(_casadi_c([stage_function], "example_stage"), body)
    head = f"""/*
 * Example for the exported controller {prefix}.h: the closed loop against a C
 * copy of the point-mass plant, printing one line per update
 * (k, t [s], x = [p (m); v (m/s)], u [N], fallback code, ||F||, GMRES iterations).
 *
 *   cc -std=c99 -O2 {prefix}.c main.c -lm -o example && ./example [updates]
 *
 * The reference samples below are CasADi-generated from quadmpc's reference
 * (the controller itself contains none: a new trajectory needs no new export).
 */
#include <stdio.h>
#include <stdlib.h>
#include "{prefix}.h"

#define casadi_real {real}
#define casadi_int int
"""
    return head + generated + body


def _c_real(v: float) -> str:
    import math

    if math.isnan(v):
        return "NAN"
    if math.isinf(v):
        return "INFINITY" if v > 0 else "(-INFINITY)"
    return repr(float(v))


def _c_list(values) -> str:
    return "{" + ", ".join(_c_real(float(v)) for v in values) + "}"


@dataclasses.dataclass(frozen=True)
class _EngineView:
    """What the export needs from one configured engine (taken from the Python controller)."""

    source: str  # engine C (CasADi part + template), clock left out
    nx: int
    nu: int
    n_ps: int
    n_pg: int
    nz: int
    horizon: int
    nmax: int
    kcap: int
    dt: float
    delta: float
    settings: tuple  # the engine's settings vector, exactly as the Python engine holds it
    p_global: tuple  # default global parameters
    n_real: int  # reals of the state struct
    n_int: int  # ints of the state struct
    describe: dict  # configuration, for the manifest and the README


def _sizeof(view: _EngineView, precision: str) -> int:
    real = 8 if precision == "double" else 4
    raw = view.n_real * real + view.n_int * 4
    align = max(real, 4)
    return -(-raw // align) * align


def _api_c(view: _EngineView, prefix: str) -> str:
    """The exported API, appended after the engine's loops (the roots of the dead-code pass)."""
    p, P = prefix, prefix.upper()
    return f"""
/* ======================================================================= */
/* Exported API ({p}.h). Every buffer is a slice of the caller's {p}_t.      */

#define {P}_NMAX_ {view.nmax}
#define {P}_KMAX_ {view.kcap}
#define {P}_O_SET_ 0
#define {P}_O_IN_ ({P}_O_SET_ + QE_S_SIZE)
#define {P}_O_PG_ ({P}_O_IN_ + QE_I_SIZE)
#define {P}_O_ST_ ({P}_O_PG_ + QE_NPG)
#define {P}_O_OUT_ ({P}_O_ST_ + QE_ST_SIZE({P}_NMAX_))
#define {P}_O_W_ ({P}_O_OUT_ + QE_O_SIZE)
#define {P}_O_END_ ({P}_O_W_ + QE_WORK_SIZE({P}_NMAX_, {P}_KMAX_))

/* Compile-time proofs that the header's sizes are the engine's (a negative array size otherwise). */
typedef char {p}_check_reals_[({P}_O_END_ == {P}_NREAL_) ? 1 : -1];
typedef char {p}_check_ints_[(QE_IWORK_SIZE({P}_NMAX_) == {P}_NINT_) ? 1 : -1];
typedef char {p}_check_sizeof_[(sizeof({p}_t) == {P}_SIZEOF) ? 1 : -1];
typedef char {p}_check_dims_[(QE_NX == {P}_NX && QE_NU == {P}_NU && QE_NPS == {P}_NP_STAGE && QE_NPG == {P}_NP_GLOBAL) ? 1 : -1];

/* The settings of the exported configuration (the Python engine's settings vector). */
static const casadi_real {p}_settings_[QE_S_SIZE] = {_c_list(view.settings)};
/* Default global parameters. */
static const casadi_real {p}_p_global_[QE_NPG] = {_c_list(view.p_global)};

static void {p}_ctx_({p}_t* c, const {p}_real* p_stage, qe_ctx* q) {{
  casadi_real* r = c->r_;
  q->set = r + {P}_O_SET_;
  q->in = r + {P}_O_IN_;
  q->ps = p_stage;
  q->psd = 0;
  q->pg = r + {P}_O_PG_;
  q->st = r + {P}_O_ST_;
  q->out = r + {P}_O_OUT_;
  q->w = r + {P}_O_W_;
  q->iw = c->i_;
  q->nmax = {P}_NMAX_;
  q->kmax = {P}_KMAX_;
  q->prog = 0; /* the caller fills the stage parameters */
  q->pconst = 0;
  q->pwork = 0;
}}

static void {p}_status_(const casadi_real* out, {p}_status_t* s) {{
  int j;
  if (!s) return;
  for (j = 0; j < QE_NU; ++j) {{
    s->u_star[j] = out[QE_O_USTAR + j];
    s->u_aux[j] = out[QE_O_UAUX + j];
  }}
  s->residual = out[QE_O_RES];
  s->gmres_residual = out[QE_O_GMRES_RES];
  s->V = out[QE_O_V];
  s->vdot_star = out[QE_O_VDOT_STAR];
  s->vdot_aux = out[QE_O_VDOT_AUX];
  s->tracking_error = out[QE_O_ERR];
  s->delta = out[QE_O_DELTA];
  s->newton_residual = out[QE_O_NEWTON_RES];
  s->iterations = (int)out[QE_O_ITERS];
  s->fallback = (int)out[QE_O_FALLBACK];
  s->newton_iterations = (int)out[QE_O_NEWTON_ITERS];
  s->newton_converged = (int)out[QE_O_NEWTON_OK];
}}

int {p}_init({p}_t* c) {{
  int i;
  if (!c) return -1;
  for (i = 0; i < {P}_NREAL_; ++i) c->r_[i] = 0;
  for (i = 0; i < {P}_NINT_; ++i) c->i_[i] = 0;
  for (i = 0; i < QE_S_SIZE; ++i) c->r_[{P}_O_SET_ + i] = {p}_settings_[i];
  for (i = 0; i < QE_NPG; ++i) c->r_[{P}_O_PG_ + i] = {p}_p_global_[i];
  return 0;
}}

int {p}_set_global({p}_t* c, const {p}_real* p_global) {{
  int i;
  if (!c || !p_global) return -1;
  for (i = 0; i < QE_NPG; ++i) if (!isfinite(p_global[i])) return -1;
  for (i = 0; i < QE_NPG; ++i) c->r_[{P}_O_PG_ + i] = p_global[i];
  return 0;
}}

int {p}_reset({p}_t* c, {p}_real t0, const {p}_real* x0, const {p}_real* p_stage, {p}_status_t* status) {{
  qe_ctx q;
  casadi_real usafe[QE_NU], err;
  const casadi_real* arg[QE_ARG];
  casadi_real* res[QE_RES];
  casadi_int i, j;
  const casadi_int nm = {P}_NMAX_;
  casadi_real* in;
  int r;
  if (!c || !x0 || !p_stage || !isfinite(t0)) return -1;
  in = c->r_ + {P}_O_IN_;
  for (j = 0; j < QE_NX; ++j) if (!isfinite(x0[j])) return -1;
  {p}_ctx_(c, p_stage, &q);
  for (i = 0; i < QE_ST_SIZE({P}_NMAX_); ++i) q.st[i] = 0;
  /* Previous input: the safe input u_safe(p_global). */
  for (j = 0; j < QE_NX; ++j) in[1 + j] = 0;
  for (j = 0; j < QE_NPS; ++j) q.w[QE_W + j] = 0;
  arg[0] = q.in + 1; arg[1] = q.w + QE_W; arg[2] = q.pg;
  res[0] = &err; res[1] = usafe;
  qe_misc(arg, res, q.iw, q.w, 0);
  for (j = 0; j < QE_NU; ++j) q.st[QE_ST_UPREV(nm) + j] = usafe[j];
  /* U0: the description's initial input at every stage, evaluated by qe_reset (QE_S_INIT = 1). */
  in[0] = t0;
  for (j = 0; j < QE_NX; ++j) in[1 + j] = x0[j];
  r = qe_reset(&q);
  {p}_status_(q.out, status);
  return r;
}}

int {p}_update({p}_t* c, {p}_real t, const {p}_real* x, const {p}_real* p_stage, {p}_real* u, {p}_status_t* status) {{
  qe_ctx q;
  casadi_real* in;
  int j;
  if (!c || !x || !p_stage || !u) return -1;
  in = c->r_ + {P}_O_IN_;
  {p}_ctx_(c, p_stage, &q);
  in[0] = t;
  for (j = 0; j < QE_NX; ++j) in[1 + j] = x[j];
  qe_update(&q);
  for (j = 0; j < QE_NU; ++j) u[j] = q.out[QE_O_U + j];
  {p}_status_(q.out, status);
  return 0;
}}
"""


def _header(view: _EngineView, prefix: str, precision: str, about: str) -> str:
    p, P = prefix, prefix.upper()
    real = "double" if precision == "double" else "float"
    size = _sizeof(view, precision)
    return f"""/*
 * {p}.h - {about}
 * Exported by quadmpc (`quadmpc export`). C99; the controller ({p}.c) uses
 * only <math.h>, allocates nothing, never reads a clock and has no
 * file-scope mutable state: everything lives in the caller's {p}_t, so any
 * number of controllers can run side by side (one {p}_t each).
 *
 * Typical use (one update every {P}_DT seconds):
 *
 *   static {p}_t ctrl;                       {size} bytes ({P}_SIZEOF)
 *   {p}_init(&ctrl);
 *   fill p_stage (rows i = 0..{P}_N for the times t0 + i*{P}_DELTA);
 *   {p}_reset(&ctrl, t0, x0, p_stage, 0);    initial solution (Newton along the barrier sequence)
 *   every period: fill p_stage for t, then
 *   {p}_update(&ctrl, t, x, p_stage, u, &status);   u is always finite and inside the input box
 *
 * Reentrant: the functions touch only the {p}_t passed to them.
 */
#ifndef {P}_H
#define {P}_H

#ifdef __cplusplus
extern "C" {{
#endif

/* Real type of every argument and of the controller's arithmetic. */
typedef {real} {p}_real;

#define {P}_NX {view.nx}              /* state size */
#define {P}_NU {view.nu}              /* input size */
#define {P}_N {view.horizon}              /* horizon (stages) */
#define {P}_NP_STAGE {view.n_ps}        /* parameters per stage (one row per stage) */
#define {P}_NP_GLOBAL {view.n_pg}       /* global parameters */
#define {P}_NREF (({P}_N + 1) * {P}_NP_STAGE) /* entries of p_stage */
#define {P}_DT {_c_real(view.dt)}            /* update period, s */
#define {P}_DELTA {_c_real(view.delta)}         /* shooting interval: row i of p_stage is for time t + i * {P}_DELTA, s */

/* Fallback codes of {p}_status_t.fallback. */
#define {P}_FALLBACK_NONE {FALLBACK_NONE}       /* the C/GMRES input was applied */
#define {P}_FALLBACK_LYAPUNOV {FALLBACK_LYAPUNOV}   /* the Lyapunov check chose the auxiliary law */
#define {P}_FALLBACK_NONFINITE {FALLBACK_NONFINITE}  /* non-finite state or time: the safe input was applied */
#define {P}_FALLBACK_DIVERGED {FALLBACK_DIVERGED}   /* residual diverged: the iterate restarts, the auxiliary law flies */

/* Every buffer of one controller: settings, parameters, iterate, outputs, work.
 * Opaque: use the functions below. sizeof({p}_t) == {P}_SIZEOF (checked at compile time). */
#define {P}_NREAL_ {view.n_real}
#define {P}_NINT_ {view.n_int}
#define {P}_SIZEOF {size}
typedef struct {{
  {p}_real r_[{P}_NREAL_];
  int i_[{P}_NINT_];
}} {p}_t;

/* What one update did (also filled by {p}_reset: the newton_* fields). */
typedef struct {{
  {p}_real u_star[{P}_NU];     /* C/GMRES input (clipped to the box) */
  {p}_real u_aux[{P}_NU];      /* auxiliary law (clipped to the box) */
  {p}_real residual;         /* ||F|| at the start of the update */
  {p}_real gmres_residual;   /* GMRES residual estimate */
  {p}_real V;                /* Lyapunov function */
  {p}_real vdot_star;        /* dV/dt with u_star */
  {p}_real vdot_aux;         /* dV/dt with u_aux */
  {p}_real tracking_error;   /* the description's tracking error (NaN if none) */
  {p}_real delta;            /* shooting interval used, s */
  {p}_real newton_residual;  /* ||F|| after the initial Newton solve ({p}_reset) */
  int iterations;            /* GMRES iterations */
  int fallback;              /* {P}_FALLBACK_* */
  int newton_iterations;     /* Newton iterations, all barrier weights ({p}_reset) */
  int newton_converged;      /* 1 if the initial solve reached its tolerance ({p}_reset) */
}} {p}_status_t;

/* Load the exported settings and default global parameters. Returns 0 (-1: c is NULL). */
int {p}_init({p}_t* c);

/* Replace the global parameters ({P}_NP_GLOBAL finite values; see README). Returns 0, or -1
 * (nothing changed) when a value is not finite. Takes effect at the next reset/update. */
int {p}_set_global({p}_t* c, const {p}_real* p_global);

/* Initial solution at time t0 (s) and state x0 ({P}_NX): Newton along the barrier sequence.
 * p_stage: {P}_NREF values, row i (stride {P}_NP_STAGE) for time t0 + i*{P}_DELTA.
 * status may be 0. Returns 0; 1 if the final Jacobian was singular (the first
 * updates then start from a zero rate); -1 on a NULL pointer or a non-finite t0/x0 (nothing done). */
int {p}_reset({p}_t* c, {p}_real t0, const {p}_real* x0, const {p}_real* p_stage, {p}_status_t* status);

/* One control update at time t (s) with the measured state x ({P}_NX) and the stage parameters
 * for t (as in {p}_reset). Writes the input to apply into u ({P}_NU): always finite and inside
 * the input box (a non-finite x gives the safe input, fallback {P}_FALLBACK_NONFINITE).
 * status may be 0. Returns 0 (-1 on a NULL pointer). */
int {p}_update({p}_t* c, {p}_real t, const {p}_real* x, const {p}_real* p_stage, {p}_real* u, {p}_status_t* status);

#ifdef __cplusplus
}}
#endif

#endif /* {P}_H */
"""


def _reset_settings(engine) -> tuple:
    """The engine's settings vector as :meth:`Engine.reset` with ``U0=None`` leaves it (the C reset
    starts from the description's initial input at every stage)."""
    from quadmpc.engine.solver import SETTINGS_INDEX

    values = [float(v) for v in engine.set]
    values[SETTINGS_INDEX["init"]] = 1.0
    return tuple(values)


def _view_from_engine(engine, describe: dict) -> _EngineView:
    """The export view of a configured :class:`quadmpc.engine.Engine` (its settings and default parameters)."""
    from quadmpc.engine.generate import engine_source

    d = engine.description
    # The export evaluates qe_grad_pre at each stage call (QE_HOIST 0): its work lacks the fused kernel's
    # 2 N_max n_c doubles of per-stage values (QE_WORK_SIZE; the header checks the sum at compile time).
    work = int(engine.work.size) - 2 * int(engine.nmax) * d.n_grad_invariant
    n_real = sum(int(a.size) for a in (engine.set, engine.inp, engine.p_global, engine.state, engine.out)) + work
    return _EngineView(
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


def _controller_c(view: _EngineView, prefix: str, about: str) -> str:
    """``<prefix>.c``: the engine's C made embeddable, then the API."""
    from quadmpc.engine.embed import check_embeddable, embeddable, resolve_conditional

    api = _api_c(view, prefix)
    engine = resolve_conditional(view.source, "QM_WITH_CLOCK", None)  # the export never reads a clock
    has_aux = re.search(r"^#define QE_HAS_AUX (\d+)", engine, re.M)
    if has_aux:
        engine = resolve_conditional(engine, "QE_HAS_AUX", int(has_aux.group(1)))
    body = embeddable(engine, api)
    head = f"""/*
 * {prefix}.c - {about}
 * Exported by quadmpc: the general C/GMRES engine's per-stage CasADi functions
 * and loops (the same C the Python fused controller runs), then the API of
 * {prefix}.h. Do not edit; export again instead.
 */
#include <math.h>
#include "{prefix}.h"

#define casadi_real {prefix}_real
#define casadi_int int
"""
    text = head + body + api
    check_embeddable(text, own_headers=(f"{prefix}.h",))
    return text


def _readme(view: _EngineView, prefix: str, precision: str, about: str, layout: str, measured: str) -> str:
    p, P = prefix, prefix.upper()
    size = _sizeof(view, precision)
    real = "double" if precision == "double" else "float"
    return f"""# {p}: {about}

Exported by quadmpc (`quadmpc export`). Files:

| file | what |
|---|---|
| `{p}.h` | the API (below), the sizes, the `{p}_real` typedef (`{real}` in this export) |
| `{p}.c` | the controller: the general C/GMRES engine's per-stage CasADi functions and loops — the same C the Python fused controller runs — plus the API |
| `main.c` | example: the closed loop against a C copy of the point-mass plant, one printed line per update |
| `export.json` | what was exported: configuration, sizes, SHA-256 of every file |

## Build

    cc -std=c99 -O2 -c {p}.c                       # the controller alone: C99, only <math.h>
    cc -std=c99 -O2 {p}.c main.c -lm -o example && ./example 100   # the example, 100 updates

Cortex-M7 (hard float), for example:

    arm-none-eabi-gcc -std=c99 -O2 -mcpu=cortex-m7 -mthumb -mfloat-abi=hard -mfpu=fpv5-d16 -c {p}.c

The code allocates nothing, reads no clock and has no file-scope mutable
state; it builds without a diagnostic under `-std=c99 -Wall -Wextra -Werror
-pedantic` with gcc and clang (tested by quadmpc). Link with `-lm`
(`sqrt`, `exp`, `log`, `pow`, … as the model needs).

## Memory

Everything lives in one caller-owned `{p}_t` of `{P}_SIZEOF` = {size} bytes
(`{p}.c` checks at compile time that this is the engine's exact need):
settings, global parameters, the iterate U and its rate, the auxiliary law's
state, the outputs and the work arrays (GMRES basis, Newton Jacobian for the
reset). Put it anywhere (static, stack of a task, a struct of your own); one
`{p}_t` per controller — two controllers never share anything. The stage
parameters are read from the caller's array during the call, never stored.

## API

```c
{p}_t ctrl;  {p}_status_t st;  {p}_real u[{P}_NU];
{p}_init(&ctrl);                                   /* exported settings + default global parameters */
{p}_set_global(&ctrl, p_global);                   /* optional: {P}_NP_GLOBAL values (see below) */
{p}_reset(&ctrl, t0, x0, p_stage, &st);            /* initial solution: Newton along the barrier sequence */
for (;;) {{                                         /* every {P}_DT s */
  /* measure x, fill p_stage for the current t */
  {p}_update(&ctrl, t, x, p_stage, u, &st);        /* u: finite, inside the input box */
}}
```

`p_stage` holds `{P}_N + 1` rows of `{P}_NP_STAGE` values; row `i` is for
time `t + i * {P}_DELTA`. A new trajectory needs no new export: only new
samples.

{layout}

`{p}_update` returns 0 and fills `{p}_status_t` (may be NULL): the C/GMRES
input `u_star`, the auxiliary law `u_aux`, `‖F‖`, GMRES iterations and
residual, `V`, `V̇(u*)`, `V̇(u_aux)`, the tracking error and the fallback code:

| code | meaning |
|---|---|
| 0 `{P}_FALLBACK_NONE` | the C/GMRES input was applied |
| 1 `{P}_FALLBACK_LYAPUNOV` | the Lyapunov check chose the auxiliary law |
| 2 `{P}_FALLBACK_NONFINITE` | non-finite state or time: the safe input was applied |
| 3 `{P}_FALLBACK_DIVERGED` | the residual diverged: the iterate restarts, the auxiliary law flies |

A NaN never reaches `u`. `{p}_reset` returns -1 (and does nothing) on a
NULL pointer or a non-finite `t0`/`x0`, 1 if the final Jacobian was singular.

## Configuration

```json
{json.dumps(view.describe, indent=2, sort_keys=True)}
```

## Accuracy and cost (measured by quadmpc's tests and benchmark)

{measured}
"""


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


def _manifest(view: _EngineView, settings: ExportSettings, files: dict) -> dict:
    import casadi as ca

    from quadmpc import __version__ as quadmpc_version

    return {
        "format": "quadmpc-export-1",
        "quadmpc": quadmpc_version,
        "casadi": ca.__version__,
        "prefix": settings.prefix,
        "precision": settings.precision,
        "sizeof_bytes": _sizeof(view, settings.precision),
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


#: Controllers of the registry that run on the engine and can be exported.
EXPORTABLE = ("improved", "cgmres", "mcgmres")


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
    settings : ExportSettings, optional
        Precision, prefix, overwrite, example flight time.

    Returns
    -------
    ExportResult

    Raises
    ------
    ExportError
        Before anything is written: unsupported configuration, bad settings,
        a target folder that holds other files, an unwritable location.
    """
    settings = ExportSettings() if settings is None else settings
    if not isinstance(settings, ExportSettings):
        raise ExportError(f"settings must be an ExportSettings, got {type(settings).__name__}")
    _check_config(config)
    out = check_target_folder(out_dir, overwrite=settings.overwrite)
    files, view = export_files(config, settings)
    _write_folder(out, files, settings.overwrite)
    return ExportResult(path=out, files=tuple(sorted(files)), state_bytes=_sizeof(view, settings.precision),
                        manifest=json.loads(files[MANIFEST]))


def export_files(config, settings: ExportSettings) -> tuple:
    """The files of an export as texts (nothing written): ``(dict name -> text, view)``.

    The controller is constructed (building or reusing the engine library of
    its description, as the Python fused controller does) to take its
    settings vector and default parameters exactly.
    """
    import casadi as ca

    from quadmpc.quadrotor.controllers import make_controller
    from quadmpc.quadrotor.plants import PointMassPlant

    _check_config(config)
    ctrl = make_controller(config)
    engine = ctrl.engine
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
    view = _view_from_engine(engine, describe)
    if settings.precision == "float32":
        view = _single_precision(view)
    prefix, precision = settings.prefix, settings.precision
    about = f"quadmpc {config.name} C/GMRES NMPC, N = {config.horizon}, k_max = {config.kmax} ({precision})"
    t = ca.SX.sym("t")
    p, v, a, _ = config.reference.function()(t)
    stage = ca.Function("example_stage", [t], [ca.vertcat(p, v, a)])
    plant = PointMassPlant(params=config.params, outer_dt=view.dt)
    steps = int(round(settings.example_duration / view.dt))
    files = {
        f"{prefix}.h": _header(view, prefix, precision, about),
        f"{prefix}.c": _controller_c(view, prefix, about),
        "main.c": _example_main(
            prefix,
            precision,
            stage,
            {"mass": config.params.mass, "gravity": config.params.gravity, "inner_steps": plant.n_inner},
            {"x0": (0.1, 0.01, 0.01, 0.0, 0.0, 0.0), "t0": 0.0, "steps": max(steps, 1), "dt": view.dt,
             "delta": view.delta, "horizon": view.horizon},
        ),
    }
    files["README.md"] = _readme(view, prefix, precision, about, _quadrotor_layout(prefix), _MEASURED)
    files[MANIFEST] = json.dumps(_manifest(view, settings, files), indent=2, sort_keys=True) + "\n"
    return files, view


_MEASURED = """- **double**: the exported closed loop reproduces the Python fused
  controller's inputs on the paper's lissajous (N = 10, k_max = 5, point-mass
  plant) to 1e-12 N (tested; measured: identical bits), and an aarch64 build
  run under qemu reproduces the x86-64 inputs to 1e-12 N (tested).
- **float32** (`--float32`; products by exact forward-mode AD, Newton
  tolerance 1e-5): against the double export on the lissajous, `improved`
  N = 10, 30 s: input RMSE 2.5e-3 N, max |Δu| 0.025 N (a few updates where
  the Lyapunov check picks the other law), position ≤ 0.28 mm, median ‖F‖
  0.311 vs 0.315. Tested over 10 s: RMSE ≤ 1e-3 N, |Δu| ≤ 0.05 N,
  |Δp| ≤ 1 mm, median ‖F‖ within 5 %.
- Cortex-M7 (`-O2`, fpv5-d16), `improved` N = 10: `.text` 23364 bytes
  (float32: 23880), `.data` = `.bss` = 0 (no file-scope state); state
  `sizeof(qmpc_t)` = 15528 bytes (double), 7828 bytes (float32).
- Time per update on the build machine: quadmpc's
  `python benchmarks/bench_export.py --N 5 10 15` (its README, "Export")."""


#: Newton tolerance of a float32 export: ‖F‖ cannot fall much below ~1e-6 in
#: single precision (measured 2e-6 on the lissajous, N = 10), so 1e-8 would
#: never be reached and every reset would run all its iterations.
FLOAT32_NEWTON_TOL = 1e-5


def _single_precision(view: _EngineView) -> _EngineView:
    """Settings of a float32 export: exact forward-mode products, a reachable Newton tolerance.

    A forward difference with h = 1e-6 cancels to noise in single precision
    (ε_float ≈ 6e-8: measured ‖F‖ ≈ 370 instead of 0.3 on the lissajous), so
    the float32 export computes F_U·v by the engine's exact forward-mode
    products (the ``jvp="ad"`` path of the same C).
    """
    from quadmpc.engine.solver import SETTINGS_INDEX

    values = list(view.settings)
    values[SETTINGS_INDEX["jvp_ad"]] = 1.0
    values[SETTINGS_INDEX["newton_tol"]] = max(values[SETTINGS_INDEX["newton_tol"]], FLOAT32_NEWTON_TOL)
    describe = dict(view.describe, jvp="ad (float32: forward differences cancel in single precision)",
                    newton_tol=values[SETTINGS_INDEX["newton_tol"]])
    return dataclasses.replace(view, settings=tuple(values), describe=describe)


def _generic_main(prefix: str, precision: str, desc, problem, view: _EngineView, table) -> str:
    """``main.c`` of a general OCP: the closed loop against the description's own model (RK4).

    ``table`` (steps, (N+1) n_ps) holds the stage parameters of every update
    of the example flight (computed in Python from ``problem.stage_parameters``).
    """
    import casadi as ca

    from quadmpc.engine.embed import embeddable

    real, fmt = _REAL_FMT[precision]
    P = prefix.upper()
    f = ca.Function("example_f", [desc.x, desc.u, desc.p_stage, desc.p_global], [desc.f])
    nx, nu, n_ps = desc.nx, desc.nu, desc.n_ps
    steps = table.shape[0]
    flat = [float(v) for v in table.reshape(-1)] or [0.0]
    x_fmt = " ".join([fmt] * nx)
    u_fmt = " ".join([fmt] * nu)
    x_args = ", ".join(f"x[{j}]" for j in range(nx))
    u_args = ", ".join(f"(double)u[{j}]" for j in range(nu))
    body = f"""
/* ---- example closed loop ------------------------------------------------ */

/* Stage parameters of every update of this flight (row k: stages 0..N at t_k + i*delta). */
static const double example_p_stage[{len(flat)}] = {_c_list(flat)};

/* The plant: the description's own model x' = f(x, u, p_stage row 0, p_global),
 * classical RK4 with {problem.substeps} steps per period, the input held. */
static void plant_rhs(const double* x, const double* u, const double* ps, const double* pg, double* dx) {{
  const casadi_real* arg[{max(1, int(f.sz_arg()))}];
  casadi_real* res[{max(1, int(f.sz_res()))}];
  casadi_int iw[{max(1, int(f.sz_iw()))}];
  casadi_real w[{max(1, int(f.sz_w()))}];
  arg[0] = x; arg[1] = u; arg[2] = ps; arg[3] = pg;
  res[0] = dx;
  example_f(arg, res, iw, w, 0);
}}

static void plant_period(double* x, const double* u, const double* ps, const double* pg) {{
  const double h = {view.dt!r} / {problem.substeps};
  double k1[{nx}], k2[{nx}], k3[{nx}], k4[{nx}], xs[{nx}];
  int s, j;
  for (s = 0; s < {problem.substeps}; ++s) {{
    plant_rhs(x, u, ps, pg, k1);
    for (j = 0; j < {nx}; ++j) xs[j] = x[j] + (h / 2) * k1[j];
    plant_rhs(xs, u, ps, pg, k2);
    for (j = 0; j < {nx}; ++j) xs[j] = x[j] + (h / 2) * k2[j];
    plant_rhs(xs, u, ps, pg, k3);
    for (j = 0; j < {nx}; ++j) xs[j] = x[j] + h * k3[j];
    plant_rhs(xs, u, ps, pg, k4);
    for (j = 0; j < {nx}; ++j) x[j] = x[j] + (h / 6) * (k1[j] + 2 * k2[j] + 2 * k3[j] + k4[j]);
  }}
}}

int main(int argc, char** argv) {{
  static {prefix}_t ctrl; /* {P}_SIZEOF bytes; any storage the caller likes */
  static {prefix}_real ps[{max(1, (view.horizon + 1) * n_ps)}];
  const double pg[{max(1, view.n_pg)}] = {_c_list(view.p_global or (0.0,))};
  {prefix}_status_t st;
  double x[{nx}] = {_c_list(problem.x0)};
  double u[{nu}];
  {prefix}_real xr[{nx}], ur[{nu}];
  const double dt = {view.dt!r};
  long steps = {steps}, k;
  int j;
  if (argc > 1) steps = strtol(argv[1], 0, 10);
  if (steps > {steps}) steps = {steps}; /* the table of stage parameters covers this flight */
  if ({prefix}_init(&ctrl) != 0) {{ fprintf(stderr, "{prefix}_init failed\\n"); return 1; }}
  for (j = 0; j < {nx}; ++j) xr[j] = ({prefix}_real)x[j];
  for (j = 0; j < {(view.horizon + 1) * n_ps}; ++j) ps[j] = ({prefix}_real)example_p_stage[j];
  if ({prefix}_reset(&ctrl, 0, xr, ps, &st) < 0) {{ fprintf(stderr, "{prefix}_reset failed\\n"); return 1; }}
  printf("# reset: %d Newton iterations, ||F|| = %g, converged %d\\n", st.newton_iterations,
         (double)st.newton_residual, st.newton_converged);
  printf("# k t x[{nx}] u[{nu}] fallback residual iterations\\n");
  for (k = 0; k < steps; ++k) {{
    const double t = k * dt;
    for (j = 0; j < {nx}; ++j) xr[j] = ({prefix}_real)x[j];
    for (j = 0; j < {(view.horizon + 1) * n_ps}; ++j) ps[j] = ({prefix}_real)example_p_stage[k * {(view.horizon + 1) * n_ps} + j];
    {prefix}_update(&ctrl, ({prefix}_real)t, xr, ps, ur, &st);
    for (j = 0; j < {nu}; ++j) u[j] = (double)ur[j];
    printf("%ld {fmt} {x_fmt} {u_fmt} %d {fmt} %d\\n", k, t, {x_args}, {u_args}, st.fallback,
           (double)st.residual, st.iterations);
    plant_period(x, u, example_p_stage + k * {(view.horizon + 1) * n_ps}, pg);
  }}
  return 0;
}}
"""
    generated = embeddable(_casadi_c([f], "example_f"), body)
    head = f"""/*
 * Example for the exported controller {prefix}.h: the closed loop against the
 * description's own model (RK4), printing one line per update
 * (k, t [s], x, u, fallback code, ||F||, GMRES iterations).
 *
 *   cc -std=c99 -O2 {prefix}.c main.c -lm -o example && ./example [updates]
 */
#include <stdio.h>
#include <stdlib.h>
#include "{prefix}.h"

#define casadi_real double
#define casadi_int int
"""
    return head + generated + body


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
        As for :func:`export_controller`.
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

    from quadmpc.engine.settings import EngineSettings
    from quadmpc.engine.solver import Engine
    from quadmpc.engine.closed_loop import ClosedLoopProblem

    settings = ExportSettings() if settings is None else settings
    if not isinstance(settings, ExportSettings):
        raise ExportError(f"settings must be an ExportSettings, got {type(settings).__name__}")
    if not isinstance(problem, ClosedLoopProblem):
        raise ExportError(f"problem must be a quadmpc.engine.closed_loop.ClosedLoopProblem, got {type(problem).__name__}")
    if not isinstance(engine_settings, EngineSettings):
        raise ExportError(f"engine_settings must be an EngineSettings, got {type(engine_settings).__name__}")
    out = check_target_folder(out_dir, overwrite=settings.overwrite)
    desc = problem.description
    engine = Engine(desc, engine_settings.replace(dt=problem.dt) if engine_settings.dt is None else engine_settings)
    engine.p_global[:] = problem.p_global
    describe = {"description": desc.name, "nx": desc.nx, "nu": desc.nu, "horizon": desc.horizon,
                "engine_settings": dataclasses.asdict(engine.settings), "p_global": list(problem.p_global)}
    view = _view_from_engine(engine, describe)
    if settings.precision == "float32":
        view = _single_precision(view)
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
        f"{prefix}.h": _header(view, prefix, precision, about),
        f"{prefix}.c": _controller_c(view, prefix, about),
        "main.c": _generic_main(prefix, precision, desc, problem, view, table),
    }
    files["README.md"] = _readme(view, prefix, precision, about, layout, _MEASURED_GENERIC)
    files[MANIFEST] = json.dumps(_manifest(view, settings, files), indent=2, sort_keys=True, default=str) + "\n"
    _write_folder(out, files, settings.overwrite)
    return ExportResult(path=out, files=tuple(sorted(files)), state_bytes=_sizeof(view, precision),
                        manifest=json.loads(files[MANIFEST]))


_MEASURED_GENERIC = """quadmpc's tests check a general export (the cart-pole example) against the
Python engine: the exported update reproduces `Engine.update` to 1e-12
along the same closed loop. Accuracy of a float32 build of this OCP has not
been measured: compare it with the double export before flying it."""
