"""The numpy twin of the engine's fused update: the same algorithm, readable.

:class:`NumpyTwin` gives :class:`quadmpc.engine.solver.Engine` its
:meth:`~NumpyTwin.update_python`: one update written in numpy over the
compiled residual and directional derivative (``Engine.residual``,
``Engine.jvp``), on the engine's own buffers, so that the C loops of
``engine.c`` have a reference to be checked against (the two agree to 1e-9
relative, tests/test_engine.py). It is a mixin of the Engine, not a class of
its own: it reads the same buffers and private offsets the native update does.
"""

from __future__ import annotations

import math

import numpy as np

from quadmpc.engine.gmres import gmres, seq_dot
from quadmpc.engine.records import FALLBACK_DIVERGED, FALLBACK_LYAPUNOV, FALLBACK_NONE, FALLBACK_NONFINITE

__all__ = ["NumpyTwin", "jacobi_fraction"]


def jacobi_fraction(D0, U, lo, hi, de) -> tuple:
    """The right Jacobi preconditioner's 1 / (D0 + de (1/a² + 1/b²)) as num / den, like the kernel.

    a = U − lo, b = hi − U (either term absent for an infinite bound); num/den = a²b² / (D0 a²b² +
    de (a² + b²)), one division per entry, or (1, D0 + de (1/a² + 1/b²)) where a²b² overflows (a bound
    beyond ~1e77). All arguments are (n,) arrays; returns two (n,) arrays.
    """
    lo_f, hi_f = np.isfinite(lo), np.isfinite(hi)
    # The entries of the branches np.where discards may overflow or be NaN.
    with np.errstate(invalid="ignore", over="ignore", divide="ignore"):
        a2, b2 = (U - lo) ** 2, (hi - U) ** 2
        num = np.where(lo_f & hi_f, a2 * b2, np.where(lo_f, a2, np.where(hi_f, b2, 1.0)))
        den = np.where(lo_f & hi_f, D0 * num + de * (a2 + b2),
                       np.where(lo_f, D0 * a2 + de, np.where(hi_f, D0 * b2 + de, D0)))
        bad = ~(np.isfinite(num) & np.isfinite(den))
        if np.any(bad):
            far = D0 + np.where(lo_f & hi_f, de * (1.0 / a2 + 1.0 / b2),
                                np.where(lo_f, de / a2, np.where(hi_f, de / b2, 0.0)))
            num = np.where(bad, 1.0, num)
            den = np.where(bad, far, den)
    return num, den


class NumpyTwin:
    """The numpy twin of :meth:`Engine.update`, mixed into :class:`~quadmpc.engine.solver.Engine`.

    Uses the Engine's settings, description, buffers (``U``, ``W``, ``u_prev``,
    ``z``, ``D0``, ``p_stage``, ``p_global``, ``out``), its compiled residual and
    product (``residual``, ``jvp``) and the native preconditioner refresh.
    """

    def update_python(self, t: float, x, p_stage=None, p_global=None) -> np.ndarray:
        """The readable twin of :meth:`update`: the same algorithm in numpy (same outputs to 1e-9)."""
        if p_stage is not None or p_global is not None:
            self.set_parameters(p_stage, p_global)
        with np.errstate(all="ignore"):
            return self._update_python(t, np.asarray(x, dtype=float))

    def _update_python(self, t: float, x: np.ndarray) -> np.ndarray:
        s, d = self.settings, self.description
        oi, out = self.oi, self.out
        out[:] = 0.0
        fs = d.functions()
        N, nu = self._N, self.nu
        n = N * nu
        U, W, uprev, z = self.U, self.W, self.u_prev, self.z
        eps = self.eps
        dt, zeta, h = self.dt, self.zeta, s.fd_step
        delta = d.delta(t, N) if math.isfinite(t) else math.nan
        out[oi["delta"]] = delta
        self.write_time(t)  # the description's time column (nothing without one)
        if self._program is not None and math.isfinite(t):
            self.sample_stages(t)
        ps = self.p_stage[: N + 1]
        self._complete_globals()
        pg = self.p_global
        err, usafe = (np.array(a, dtype=float).reshape(-1) for a in fs["qe_misc"](x, ps[0], pg))
        if not (math.isfinite(t) and np.all(np.isfinite(x))):
            out[oi["u"]] = usafe
            uprev[:] = usafe
            out[oi["fallback"]] = FALLBACK_NONFINITE
            out[oi["residual_norm"]] = math.nan
            out[oi["error"]] = math.nan
            return out
        ua, zd, V = (np.array(a, dtype=float).reshape(-1) for a in fs["qe_aux"](x, z, ps[0], pg))
        if d.lyapunov is not None:
            zc = np.clip(ua, self._lo, self._hi)
            if not np.all(np.isfinite(zc)):
                zc = usafe.copy()
        else:
            zc = usafe.copy()
        out[oi["error"]] = err[0]
        if s.precond_refresh > 0 and s.preconditioner == "jacobi":
            c = self._off["count"]
            self.state[c] += 1.0
            if self.state[c] >= s.precond_refresh:
                self.inp[0] = t
                self.inp[1:] = x
                self._precond(self._ctxp)
        k = s.shift_stages
        if k:
            src = np.minimum(np.arange(N) + k, N - 1)
            U[:] = U.reshape(N, nu)[src].reshape(-1)
            W[:] = W.reshape(N, nu)[src].reshape(-1)
        F0 = self.residual(t, U, x, ps, uprev, eps)
        fnorm = math.sqrt(seq_dot(F0, F0))
        out[oi["residual_norm"]] = fnorm
        diverged = not math.isfinite(fnorm) or fnorm > s.diverge_norm
        iters, gres = 0, 0.0
        if not diverged:
            xd = np.zeros(self.nx)
            upd = np.zeros(nu)
            if s.predictor:
                xd = np.array(fs["qe_xdot"](x, U[0:nu], ps[0], pg), dtype=float).reshape(-1)
                upd = (U[0:nu] - uprev) / dt
            if s.jvp == "ad":
                if s.predictor:
                    if d.growing:
                        raise NotImplementedError("the numpy twin has no predictor with the growing horizon")
                    jv = self.jvp(t, U, x, ps, uprev, eps, None, xd, self.p_stage_rate[: N + 1], upd)
                    b = -zeta * F0 - jv
                else:
                    b = -zeta * F0
                Uc, upc = U.copy(), uprev.copy()

                def matvec(v):
                    return self.jvp(t, Uc, x, ps, upc, eps, v, None, None, None)
            else:
                xs, ups = x + h * xd, uprev + h * upd
                if s.predictor:
                    if d.growing:
                        raise NotImplementedError("the numpy twin has no predictor with the growing horizon")
                    pss = ps + h * self.p_stage_rate[: N + 1]
                    Fs = self.residual(t, U, xs, pss, ups, eps)
                    b = -zeta * F0 - (Fs - F0) / h
                else:
                    pss, Fs = ps, F0
                    b = -zeta * F0
                Uc = U.copy()

                inv_h = 1.0 / h

                def matvec(v):
                    return (self.residual(t, Uc + h * v, xs, pss, ups, eps) - Fs) * inv_h
            minv = None
            if s.preconditioner == "jacobi":
                mm = self.D0.copy()
                if self.barrier_active:
                    scale = 1.0 / delta if d.growing else 1.0
                    d0 = d.first_step if d.first_step is not None and not d.growing else delta
                    de = np.full(n, delta * eps * scale)
                    de[:nu] = d0 * eps * scale
                    lo, hi = np.tile(self._lo, N), np.tile(self._hi, N)
                    num, den = jacobi_fraction(mm, U, lo, hi, de)
                else:
                    num, den = np.ones(n), mm
                minv = np.where(den > 0.0, num / np.where(den > 0.0, den, 1.0), 1.0)
            Wn, info = gmres(matvec, b, W, min(s.kmax, self.kcap, n), s.gmres_tol, minv=minv)
            iters, gres = info.iterations, info.residual
            W[:] = Wn
            Ut = U + dt * W
            diverged = not np.all(np.isfinite(Ut))
        if diverged:
            U[:] = np.tile(usafe, N)
            W[:] = 0.0
            out[oi["u"]] = zc
            out[oi["u_star"]] = np.nan
            out[oi["fallback"]] = FALLBACK_DIVERGED
        else:
            if self.barrier_active:
                tau = s.boundary_fraction
                U_lo = np.tile(self._lo + self._margin, N)
                U_hi = np.tile(self._hi - self._margin, N)
                Ut = np.where(Ut > U_hi, U + tau * (U_hi - U), np.where(Ut < U_lo, U + tau * (U_lo - U), Ut))
                np.clip(Ut, U_lo, U_hi, out=U)
            else:
                U[:] = Ut
            ustar = np.clip(U[0:nu], self._lo, self._hi)
            vdot_s = vdot_z = 0.0
            use_aux = False
            if d.lyapunov is not None:
                vdot_s = float(fs["qe_vdot"](x, z, ustar, ps[0], pg))
                vdot_z = float(fs["qe_vdot"](x, z, zc, ps[0], pg))
                if s.lyapunov == "strict" or (s.lyapunov == "ball" and V[0] > s.v_min):
                    use_aux = vdot_s > vdot_z
            out[oi["u_star"]] = ustar
            out[oi["u"]] = zc if use_aux else ustar
            out[oi["fallback"]] = FALLBACK_LYAPUNOV if use_aux else FALLBACK_NONE
            out[oi["V"]], out[oi["Vdot_star"]], out[oi["Vdot_aux"]] = V[0], vdot_s, vdot_z
        out[oi["u_aux"]] = zc
        uprev[:] = out[oi["u"]]
        if d.nz:
            z += zd * dt
        out[oi["iterations"]] = iters
        out[oi["gmres_residual"]] = gres
        return out
