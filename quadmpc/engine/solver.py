"""The C/GMRES engine at run time: buffers, reset and the fused update.

:class:`Engine` owns every buffer the C loops of ``engine.c`` use (settings,
inputs, stage and global parameters, state, outputs, work), so one update is
one native call (:meth:`Engine.update`). Its settings are an
:class:`~quadmpc.engine.settings.EngineSettings`; :meth:`Engine.update_python`
is the readable numpy twin of the update (:mod:`quadmpc.engine.twin`); the two
agree to 1e-9 relative (tests/test_engine.py). The initialisation
(:meth:`Engine.reset`, dense Newton along the ε sequence) runs in C for both.

Layouts (indices in the double arrays) come from one table,
:mod:`quadmpc.engine.layout`: the ``QE_*`` macros ``engine.c`` includes and
:data:`SETTINGS_INDEX` / :func:`output_index`; sizes are checked against the
library at load.
"""

from __future__ import annotations

import ctypes
import dataclasses
import math

import numpy as np

from quadmpc.engine import native, pystep
from quadmpc.engine.description import OcpDescription
from quadmpc.engine.generate import engine_spec, interior_margins
from quadmpc.engine.layout import SETTINGS_INDEX, SETTINGS_SIZE, output_index, output_size
from quadmpc.engine.settings import EngineSettings
from quadmpc.engine.twin import NumpyTwin
from quadmpc.engine.validation import check_start_time


class _Ctx(ctypes.Structure):
    _fields_ = [("set", ctypes.c_void_p), ("inp", ctypes.c_void_p), ("ps", ctypes.c_void_p), ("psd", ctypes.c_void_p),
                ("pg", ctypes.c_void_p), ("st", ctypes.c_void_p), ("out", ctypes.c_void_p), ("w", ctypes.c_void_p),
                ("iw", ctypes.c_void_p), ("nmax", ctypes.c_longlong), ("kmax", ctypes.c_longlong),
                ("prog", ctypes.c_void_p), ("pconst", ctypes.c_void_p), ("pwork", ctypes.c_void_p)]


@dataclasses.dataclass(frozen=True)
class ResetInfo:
    """Outcome of :meth:`Engine.reset`: Newton iterations (all ε), final ‖F‖, converged, F_U singular."""

    iterations: int
    residual_norm: float
    converged: bool
    singular: bool


def build_engine(desc: OcpDescription, build_dir=None) -> native.NativeLibrary:
    """Compile (or reuse from the content-hash cache) the engine library of ``desc``."""
    return native.build(engine_spec(desc), build_dir=build_dir)


class Engine(NumpyTwin):
    """One C/GMRES controller instance of a description: buffers, reset, update.

    Parameters
    ----------
    description : OcpDescription
    settings : EngineSettings
    library : NativeLibrary, optional
        The compiled engine of ``description`` (default: built or reused now).
    build_dir : path, optional
        Kernel cache directory.
    kmax_capacity : int, optional
        GMRES buffer capacity (default ``settings.kmax``).
    compiled_step : bool
        Let :meth:`update_input` call the update through the compiled step
        entry (:mod:`quadmpc.engine.pystep`, built beside the library) instead of
        ctypes, when it can be built; default True. The same update either way.

    Attributes
    ----------
    p_stage : (N_max+1, n_ps) array
        Stage parameters read by the next reset/update (row i = stage i); write in place.
        With the description's time symbol, its column (``time_index``) is
        written by the engine (:meth:`write_time`).
    p_stage_rate : (N_max+1, n_ps) array
        Their time rates (predictor only), default zeros (the time column's: the engine's).
    p_global : (n_pg,) array
        Global parameters read by the next reset/update (the description's
        derived entries, the last ``n_derived``, are recomputed by each call);
        NaN until written, and a reset without them is refused.
    out : array
        Outputs of the last update (see :func:`output_index`).
    step_entry : str
        How :meth:`update_input` calls the update: "compiled" or "ctypes (<why>)".
    nu : int
        The engine's unknowns per stage: the description's ``nu``, plus its
        ``n_mult`` multipliers with ``constraint_formulation="fb"`` (``U``,
        ``W`` and the ``u`` slots of ``out`` have this width; the applied input
        is the first ``description.nu`` entries, what :meth:`update_input` returns).
    """

    def __init__(self, description: OcpDescription, settings: EngineSettings | None = None, library=None,
                 build_dir=None, kmax_capacity: int | None = None, compiled_step: bool = True):
        if not isinstance(description, OcpDescription):
            raise ValueError("Engine needs an OcpDescription")
        self.description = d = description
        self.settings = s = settings if settings is not None else EngineSettings()
        if not isinstance(s, EngineSettings):
            raise ValueError("Engine settings must be an EngineSettings")
        if d.growing and s.dt is None:
            raise ValueError("EngineSettings.dt is required with the growing horizon (there is no fixed step δ)")
        if s.lyapunov != "off" and d.lyapunov is None:
            raise ValueError(f"EngineSettings.lyapunov={s.lyapunov!r} needs the description's lyapunov check")
        self.lib = library if library is not None else build_engine(d, build_dir)
        raw = self.lib.raw
        raw.qe_layout.restype = ctypes.c_longlong
        raw.qe_layout.argtypes = [ctypes.c_longlong] * 3
        self.nmax = d.n_max
        self.kcap = int(kmax_capacity if kmax_capacity is not None else s.kmax)
        nm, kc = self.nmax, self.kcap
        lay = lambda i: int(raw.qe_layout(i, nm, kc))  # noqa: E731
        if lay(0) != SETTINGS_SIZE or lay(1) != 1 + d.nx or lay(3) != output_size(d.n_unknown) or lay(12) != ctypes.sizeof(_Ctx):
            raise RuntimeError(f"native engine {self.lib.path.name} does not match this quadmpc version")
        # The engine's unknowns per stage: the input, then (fb formulation) the multipliers.
        self.nu, self.nx = d.n_unknown, d.nx
        self.set = np.zeros(SETTINGS_SIZE)
        self.inp = np.zeros(1 + d.nx)
        self.p_stage = np.zeros((nm + 1, d.n_ps))
        self.p_stage_rate = np.zeros((nm + 1, d.n_ps))
        # NaN until the caller writes them: a reset without the description's global parameters is refused.
        self.p_global = np.full(d.n_pg, math.nan)
        self.state = np.zeros(lay(2))
        self.out = np.zeros(lay(3))
        self.work = np.zeros(lay(4))
        self.iwork = np.zeros(lay(5), dtype=np.int64)
        self._off = dict(W=lay(6), uprev=lay(7), z=lay(8), eps=lay(9), count=lay(10), D0=lay(11))
        self.oi = output_index(d.n_unknown)
        # The update's input written through memoryviews: half the cost of numpy's item and slice
        # assignment, a sizeable part of an update at small N (numpy is the fallback for other inputs).
        self._inp_mv = memoryview(self.inp)
        self._inp_x = self._inp_mv[1:]
        self._ctx = _Ctx(*(a.ctypes.data for a in (self.set, self.inp, self.p_stage, self.p_stage_rate, self.p_global,
                                                   self.state, self.out, self.work, self.iwork)), nm, kc,
                         None, None, None)
        self._program = None
        self._ctxp = ctypes.addressof(self._ctx)
        vp = ctypes.c_void_p
        self._update = raw.qe_update
        self._update.restype, self._update.argtypes = ctypes.c_int, [vp]
        self._reset = raw.qe_reset
        self._reset.restype, self._reset.argtypes = ctypes.c_int, [vp]
        self._refine = raw.qe_refine
        self._refine.restype, self._refine.argtypes = ctypes.c_int, [vp, ctypes.c_longlong]
        self._precond = raw.qe_precondition
        self._precond.restype, self._precond.argtypes = ctypes.c_int, [vp]
        self._res = raw.qe_eval_residual
        self._res.restype, self._res.argtypes = ctypes.c_int, [vp, ctypes.c_double] + [vp] * 4 + [ctypes.c_double, vp]
        self._sample = raw.qe_sample_stages
        self._sample.restype, self._sample.argtypes = ctypes.c_int, [vp, ctypes.c_double]
        self._jvp = raw.qe_eval_jvp
        self._jvp.restype, self._jvp.argtypes = ctypes.c_int, [vp, ctypes.c_double] + [vp] * 4 + [ctypes.c_double] + [vp] * 5
        self._u_slice = slice(self.oi["u"].start, self.oi["u"].start + d.nu)  # the input (not the multipliers)
        self._binding = None
        self.step_entry = "ctypes (compiled_step=False)"
        if compiled_step:
            entry = pystep.load(self.lib.path.parent)
            if entry.module is not None:
                # The capsule holds addresses of this engine's buffers and library (both live as long as it).
                self._step = entry.module.step
                self._binding = entry.module.bind(
                    ctypes.cast(raw.qe_update, ctypes.c_void_p).value, self._ctxp, self.inp.ctypes.data, d.nx,
                    self.out.ctypes.data + self.out.itemsize * self._u_slice.start, d.nu)
                self.step_entry = "compiled"
            else:
                self.step_entry = f"ctypes ({entry.reason})"
        self.dt = float(s.dt if s.dt is not None else d.step)
        self.zeta = float(s.zeta if s.zeta is not None else 1.0 / self.dt)
        self._margin = np.asarray(interior_margins(d))
        self._lo = np.asarray(d.unknown_bounds[0])
        self._hi = np.asarray(d.unknown_bounds[1])
        self._N = d.horizon
        self._time = d.time_index
        if self._time is not None:
            self._binding = None  # the time column is written before every update: the general path does it
            self.step_entry = "ctypes (the description's time symbol is written by Python)"
        self._write_settings()
        self.set_horizon(d.horizon)

    # ------------------------------------------------------------------ settings and views
    def _write_settings(self) -> None:
        s, d, v, i = self.settings, self.description, self.set, SETTINGS_INDEX
        v[i["dt"]] = self.dt
        v[i["zeta"]] = self.zeta
        v[i["fd_step"]] = s.fd_step
        v[i["gmres_tol"]] = s.gmres_tol
        v[i["kmax"]] = s.kmax
        v[i["jvp_ad"]] = 1.0 if s.jvp == "ad" else 0.0
        v[i["predictor"]] = 1.0 if s.predictor else 0.0
        v[i["lyapunov"]] = {"off": 0.0, "strict": 1.0, "ball": 2.0}[s.lyapunov]
        v[i["vmin"]] = s.v_min
        v[i["tau"]] = s.boundary_fraction
        v[i["precond"]] = 1.0 if s.preconditioner == "jacobi" else 0.0
        v[i["diverge"]] = s.diverge_norm
        v[i["step"]] = 0.0 if d.growing else d.step
        v[i["tf"]] = d.horizon_length if d.growing else 0.0
        v[i["alpha"]] = d.alpha if d.growing else 0.0
        v[i["barrier"]] = 1.0 if (d.barrier and d.constraint_formulation == "barrier"
                                  and any(math.isfinite(b) for b in d.u_min + d.u_max)) else 0.0
        v[i["newton_tol"]] = s.newton_tol
        v[i["newton_max"]] = s.newton_max_iter
        v[i["eps0"]] = s.eps0
        v[i["eps_min"]] = s.eps_min
        v[i["omega"]] = s.omega
        v[i["refresh"]] = s.precond_refresh
        v[i["step0"]] = d.first_step if d.first_step is not None else 0.0
        v[i["shift"]] = s.shift_stages

    @property
    def N(self) -> int:
        """The current horizon."""
        return self._N

    def set_horizon(self, N: int) -> None:
        """Set the runtime horizon N (in [1, N_max] and with k_max ≤ N nu); compiles nothing."""
        if isinstance(N, bool) or not isinstance(N, (int, np.integer)) or not 1 <= N <= self.nmax:
            raise ValueError(f"horizon N must be an integer in [1, N_max] = [1, {self.nmax}], got {N!r}")
        if self.settings.kmax > N * self.nu:
            raise ValueError(f"EngineSettings.kmax must be in [1, N nu] = [1, {N * self.nu}], got {self.settings.kmax}")
        self._N = int(N)
        self.set[SETTINGS_INDEX["N"]] = N

    def delta(self, t: float) -> float:
        """Shooting interval δ (s) used at time t with the current N."""
        return self.description.delta(t, self._N)

    @property
    def U(self) -> np.ndarray:
        """The iterate U (N nu,), a view."""
        return self.state[: self._N * self.nu]

    @property
    def W(self) -> np.ndarray:
        """U̇ (N nu,), a view."""
        o = self._off["W"]
        return self.state[o: o + self._N * self.nu]

    @property
    def u_prev(self) -> np.ndarray:
        """The previously applied input (nu,), a view."""
        o = self._off["uprev"]
        return self.state[o: o + self.nu]

    @property
    def z(self) -> np.ndarray:
        """The aux law's state (nz,), a view."""
        o = self._off["z"]
        return self.state[o: o + self.description.nz]

    @property
    def eps(self) -> float:
        """The barrier weight ε of the updates."""
        return float(self.state[self._off["eps"]])

    @property
    def barrier_active(self) -> bool:
        """Whether the updates run with the log barrier (the description's barrier and a finite bound)."""
        return bool(self.set[SETTINGS_INDEX["barrier"]])

    @property
    def D0(self) -> np.ndarray:
        """diag(F_U) without the barrier (N nu,), a view."""
        o = self._off["D0"]
        return self.state[o: o + self._N * self.nu]

    def project_inside(self, U: np.ndarray) -> np.ndarray:
        """U (k nu,) pulled strictly inside the box by the interior margins (a new array)."""
        k = U.size // self.nu
        lo = np.tile(self._lo + self._margin, k)
        hi = np.tile(self._hi - self._margin, k)
        return np.minimum(np.maximum(U, lo), hi)

    # ------------------------------------------------------------------ parameters
    def _complete_globals(self) -> None:
        """The derived entries of p_global recomputed from the others, as the native calls do."""
        nd = self.description.n_derived
        if nd:
            self.p_global[self.p_global.size - nd:] = self.description.complete_globals(self.p_global)[-nd:]

    def set_parameters(self, p_stage=None, p_global=None, p_stage_rate=None) -> None:
        """Copy runtime parameters into the engine's buffers (validated).

        Parameters
        ----------
        p_stage : (N+1, n_ps) array_like, optional
            Row i for stage i = 0..N (N the current horizon).
        p_global : (n_pg,) array_like, optional
        p_stage_rate : (N+1, n_ps) array_like, optional
            Time rates of the stage parameters (predictor).
        """
        d, N = self.description, self._N
        for name, val, buf in (("p_stage", p_stage, self.p_stage), ("p_stage_rate", p_stage_rate, self.p_stage_rate)):
            if val is None:
                continue
            a = np.asarray(val, dtype=float)
            if a.shape != (N + 1, d.n_ps):
                raise ValueError(f"{name} must have shape (N+1, n_ps) = ({N + 1}, {d.n_ps}), got {a.shape}")
            buf[: N + 1] = a
        if p_global is not None:
            a = np.asarray(p_global, dtype=float).reshape(-1)
            if a.shape != (d.n_pg,):
                raise ValueError(f"p_global must have n_pg = {d.n_pg} entries, got {a.size}")
            self.p_global[:] = a

    def set_stage_program(self, program) -> None:
        """Let the engine compute the stage parameters itself from ``program`` at every reset/update.

        Parameters
        ----------
        program : quadmpc.engine.program.StageProgram or None
            A function of time run by the engine's interpreter at the stage
            times (no compile; e.g. a reference trajectory); None: the caller
            fills :attr:`p_stage` again.
        """
        if program is None:
            self._program = None
            self._ctx.prog = self._ctx.pconst = self._ctx.pwork = None
            return
        if program.n_ps != self.description.n_ps:
            raise ValueError(f"the stage program writes {program.n_ps} values, the description has n_ps = "
                             f"{self.description.n_ps}")
        work = np.zeros(program.n_work * (self.nmax + 1))  # the interpreter runs every stage at once
        self._program = (program, work)  # keep the arrays alive
        self._ctx.prog = program.code.ctypes.data
        self._ctx.pconst = program.consts.ctypes.data
        self._ctx.pwork = work.ctypes.data

    def write_time(self, t: float) -> None:
        """Write the stage times t + iδ into the time column of :attr:`p_stage` and their rates ∂t_i/∂t
        (1, or 1 + i dδ/dt with the growing horizon) into :attr:`p_stage_rate`; nothing without a time symbol.
        Every reset and update calls it (a stage program, run after it, writes all columns itself)."""
        c = self._time
        if c is None or not math.isfinite(t):
            return
        d, N = self.description, self._N
        self.p_stage[: N + 1, c] = t + d.stage_offsets(t, N)
        rate = 1.0
        if d.growing and d.horizon_length * (1.0 - math.exp(-d.alpha * t)) > 1e-6 * d.horizon_length:
            rate = d.horizon_length * d.alpha * math.exp(-d.alpha * t) / N  # dδ/dt
            self.p_stage_rate[: N + 1, c] = 1.0 + np.arange(N + 1) * rate
        else:
            self.p_stage_rate[: N + 1, c] = rate

    def sample_stages(self, t: float) -> None:
        """Fill :attr:`p_stage` from the stage program at time t (the fused update does this itself)."""
        self._sample(self._ctxp, t)

    def _state_input(self, t, x, name) -> None:
        x = np.asarray(x, dtype=float).reshape(-1)
        if x.shape != (self.nx,):
            raise ValueError(f"{name} must have nx = {self.nx} entries, got {x.size}")
        self.inp[0] = t
        self.inp[1:] = x

    # ------------------------------------------------------------------ reset / update
    def _require_globals(self) -> None:
        d = self.description
        lead = self.p_global[: d.n_pg - d.n_derived]
        if not np.all(np.isfinite(lead)):
            raise ValueError(f"p_global is required: the description {d.name!r} has n_pg = {d.n_pg} global parameters "
                             f"({d.n_pg - d.n_derived} to give) and they are not all finite numbers "
                             f"(got {lead.tolist()}); pass p_global= or write Engine.p_global before the reset")

    def reset(self, t0: float, x0, p_stage=None, p_global=None, U0=None, u_prev=None,
              newton: bool = True) -> ResetInfo:
        """Solve F(U; x0, t0) = 0 along the ε sequence and prepare U̇ (Algorithm 2, lines 1–4).

        Parameters
        ----------
        t0 : float
            Time, s: a finite real scalar (first, as in :meth:`update`; a
            state here, the old order ``reset(x0, t0)``, is refused naming t0).
        x0 : (nx,) array_like
            State (finite).
        p_stage, p_global : arrays, optional
            Parameters (see :meth:`set_parameters`); default the buffers' contents.
        U0 : (N n_unknown,) array_like, optional
            Initial guess (per stage the input, then the fb multipliers); pulled strictly inside the box
            with the barrier. Default the
            description's initial input at every stage (evaluated in C).
        u_prev : (nu,) array_like, optional
            The input applied before t0, default the safe input (the fb multipliers' entries 0).
        newton : bool
            True (default): Newton's method along the ε sequence. False: the
            given guess (``U0``, or the description's initial input) is kept as
            it is, no Newton iteration (ε is set to eps_min; ``ResetInfo``
            reports 0 iterations and the guess's ‖F‖); the first updates then
            converge it by continuation.

        Raises
        ------
        ValueError
            Naming t0, x0, U0 or u_prev when invalid, or ``p_global`` when the
            description has global parameters and none were given (here or
            written into :attr:`p_global` before).
        """
        t0 = check_start_time(t0)
        d = self.description
        x0 = np.asarray(x0, dtype=float).reshape(-1)
        if x0.shape != (self.nx,) or not np.all(np.isfinite(x0)):
            raise ValueError(f"x0 must be {self.nx} finite numbers, got {x0.tolist()}")
        if not isinstance(newton, (bool, np.bool_)):
            raise ValueError(f"newton must be True or False, got {newton!r}")
        self.set_parameters(p_stage, p_global)
        self._require_globals()
        self.write_time(t0)
        self.state[:] = 0.0
        usafe = self.safe_input()
        n = self._N * self.nu
        self.set[SETTINGS_INDEX["init"]] = 1.0 if U0 is None else 0.0
        if U0 is not None:
            U0 = np.asarray(U0, dtype=float).reshape(-1)
            if U0.shape != (n,):
                raise ValueError(f"U0 must have N nu = {n} entries, got {U0.size}")
            self.U[:] = self.project_inside(U0) if self.barrier_active else U0
        if u_prev is None:
            self.u_prev[:] = usafe
        else:
            up = np.asarray(u_prev, dtype=float).reshape(-1)
            if up.shape != (d.nu,) and up.shape != (self.nu,):
                raise ValueError(f"u_prev must have nu = {d.nu} entries, got {up.size}")
            self.u_prev[:] = 0.0  # the multipliers of the fb formulation enter no term of u_prev
            self.u_prev[: up.size] = up
        self._state_input(t0, x0, "x0")
        if newton:
            singular = bool(self._reset(self._ctxp))
        else:
            # The C reset with no Newton iteration per ε (the ε loop then only sets eps_min).
            i = SETTINGS_INDEX["newton_max"]
            self.set[i] = 0.0
            try:
                singular = bool(self._reset(self._ctxp))
            finally:
                self.set[i] = self.settings.newton_max_iter
        self._multiplier_diagonal(t0)
        oi = self.oi
        return ResetInfo(int(self.out[oi["newton_iterations"]]), float(self.out[oi["newton_residual"]]),
                         bool(self.out[oi["newton_converged"]]), singular)

    def safe_input(self) -> np.ndarray:
        """u_safe(p_global) clipped into the box (nu,)."""
        self._complete_globals()
        f = self.description.functions()["qe_misc"]
        return np.array(f(np.zeros(self.nx), np.zeros(self.description.n_ps), self.p_global)[1]).reshape(-1)

    def refine(self, t: float, x, max_iter: int) -> None:
        """At most ``max_iter`` Newton iterations at the current ε (after a change of N), then diag(F_U)."""
        self._state_input(t, x, "x")
        self.write_time(t)
        self._refine(self._ctxp, int(max_iter))
        if self.settings.preconditioner == "jacobi":
            self._precond(self._ctxp)
            self._multiplier_diagonal(t)

    def _multiplier_diagonal(self, t: float) -> None:
        """The Jacobi base diagonal of the fb multipliers' rows set to that of an inactive constraint.

        Their exact diagonal δ (1 − μ/√(μ² + g² + 2ε)) falls towards 0 on an active constraint, and
        diag(F_U) is taken at reset only (``precond_refresh`` 0): a constraint active then would have its
        column scaled by ~μ²/ε for the rest of the run. δ (1 with the growing horizon, whose residual is
        scaled by 1/δ) is the exact value with the constraint inactive and within a factor 2 of it
        otherwise. (The native refresh of ``precond_refresh`` > 0 takes the exact diagonal.)
        """
        d = self.description
        if not d.n_mult:
            return
        N = self._N
        D = self.D0.reshape(N, self.nu)
        if d.growing:
            D[:, d.nu:] = 1.0
        else:
            D[:, d.nu:] = d.step
            D[0, d.nu:] = d.first_step if d.first_step is not None else d.step

    def update(self, t: float, x, p_stage=None, p_global=None) -> np.ndarray:
        """One fused native update at time t (s) with the measured state x (nx,).

        ``p_stage`` ((N+1, n_ps)) and ``p_global`` ((n_pg,)), when given, are
        validated and copied into the buffers first (:meth:`set_parameters`);
        otherwise the buffers' contents are used (the zero-copy path).

        Returns
        -------
        out : array
            The output buffer (a view, overwritten by the next update); ``out[oi["u"]]`` is the applied input.
        """
        if p_stage is not None or p_global is not None:
            self.set_parameters(p_stage, p_global)
        try:
            self._inp_mv[0] = t
            self._inp_x[:] = x
        except (TypeError, ValueError):
            # Not a float and an (nx,) float64 array: converted by numpy, or rejected here.
            xa = np.asarray(x, dtype=float).reshape(-1)
            if xa.shape != (self.nx,):
                raise ValueError(f"x must have nx = {self.nx} entries, got {xa.size}") from None
            self.inp[0] = float(t)
            self.inp[1:] = xa
        if self._time is not None:
            self.write_time(t)
        self._update(self._ctxp)
        return self.out

    def update_input(self, t: float, x) -> np.ndarray:
        """One fused native update (as :meth:`update`, with the buffers' parameters); returns the applied input.

        Through the compiled step entry when there is one (:attr:`step_entry`)
        and x is a C-contiguous float64 (nx,) array; otherwise (any other x is
        converted or rejected, naming x) through :meth:`update`.

        Returns
        -------
        u : (nu,) array
            A copy of ``out[oi["u"]]``.
        """
        if self._binding is not None:
            try:
                return self._step(self._binding, t, x)
            except TypeError:
                pass  # not a float64 array (or t not a number): the general path converts or rejects it
        self.update(t, x)
        return self.out[self._u_slice].copy()

    # ------------------------------------------------------------------ residual and products
    def residual(self, t: float, U, x0, p_stage, u_prev, eps: float) -> np.ndarray:
        """F (N nu,) at (U; x0, p_stage, u_prev, ε) for the current N and p_global (a new array)."""
        U = np.ascontiguousarray(U, dtype=float)
        x0 = np.ascontiguousarray(x0, dtype=float)
        ps = np.ascontiguousarray(p_stage, dtype=float)
        up = np.ascontiguousarray(u_prev, dtype=float)
        F = np.empty(self._N * self.nu)
        self._res(self._ctxp, t, U.ctypes.data, x0.ctypes.data, ps.ctypes.data, up.ctypes.data, eps, F.ctypes.data)
        return F

    def jvp(self, t: float, U, x0, p_stage, u_prev, eps: float, dU=None, dx0=None, dp_stage=None, du_prev=None):
        """Exact directional derivative of F (N nu,) in (dU, dx0, dp_stage, du_prev); None = zero."""
        arrs = [np.ascontiguousarray(a, dtype=float) for a in (U, x0, p_stage, u_prev)]
        dirs = [None if a is None else np.ascontiguousarray(a, dtype=float) for a in (dU, dx0, dp_stage, du_prev)]
        out = np.empty(self._N * self.nu)
        self._jvp(self._ctxp, t, *(a.ctypes.data for a in arrs), eps,
                  *(None if a is None else a.ctypes.data for a in dirs), out.ctypes.data)
        return out
