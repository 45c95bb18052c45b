/*
 * quadmpc general C/GMRES engine: hand-written loops around per-stage CasADi functions.
 *
 * Appended after the CasADi-generated per-stage functions of an engine
 * description (quadmpc/engine/description.py): qe_step, qe_step_jvp, qe_grad_pre and
 * qe_grad_c (the stage gradient cut at its values that depend on the parameters, eps and delta
 * alone), qe_grad_jvp, qe_phix, qe_phix_jvp, qe_xdot, qe_h, qe_misc, qe_aux, qe_vdot,
 * qe_zinit, qe_uinit, qe_lyap, qe_derive. The horizon N (<= the capacity nmax), the stage parameters of
 * every stage, the global parameters and every setting are runtime inputs:
 * code size and compile time do not depend on N.
 *
 * One update (qe_update) performs the paper's Algorithm 2 step: the residual by a forward and a
 * backward sweep, the continuation right-hand side, k_max Arnoldi steps
 * (modified Gram-Schmidt, Givens rotations) on F_U M^-1 with the right
 * Jacobi preconditioner M = diag(F_U), forward-difference or exact
 * forward-mode products, U <- U + dt Udot with the fraction-to-boundary
 * rule, the Lyapunov contraction check against the auxiliary law and the
 * safety fallbacks (record codes 0 none, 1 Lyapunov -> aux, 2 non-finite
 * state -> safe input, 3 diverged residual -> aux law). qe_reset solves
 * F = 0 by dense Newton along the barrier sequence eps0, omega eps0, ...,
 * eps_min.
 *
 * Portable C99: only <math.h>; no allocation, no global mutable state
 * (every buffer is the caller's, reached through one qe_ctx), the clock is
 * read only when QM_WITH_CLOCK is defined. The numpy driver in
 * quadmpc/engine/solver.py is the readable twin of qe_update; both agree to
 * 1e-9 relative (tests/test_engine.py).
 *
 * Required macros (emitted by quadmpc/engine/generate.py): QE_NX, QE_NU,
 * QE_NPS, QE_NPG, QE_NPD (derived globals, the last entries of pg), QE_NZ, QE_NC (qe_grad_pre's
 * values), QE_HAS_AUX, QE_ARG, QE_RES, QE_IW, QE_W and the constant arrays QE_UMIN_INIT, QE_UMAX_INIT,
 * QE_MARGIN_INIT (brace lists). Optional: QE_HOIST (default 1; 0 for a smaller work, below).
 */
#include <math.h>
#ifdef QM_WITH_CLOCK
#include <time.h>
#endif

#ifndef QE_NX
#error "QE_NX and the other engine macros must be defined"
#endif

/* ---------------------------------------------------------------- layouts */
#include "qe_layout.h" /* generated beside this source from quadmpc.engine.layout (an export inlines it) */

/* qe_grad's invariant values (qe_grad_pre): kept per stage in the work for all the sweeps of an update
 * (QE_HOIST 1, the default), or evaluated at each stage call (QE_HOIST 0: QE_NC doubles of stack instead
 * of 2 nmax QE_NC of work, for a small RAM; the same operations, hence the same bits). */
#ifndef QE_HOIST
#define QE_HOIST 1
#endif
#if QE_HOIST && QE_NC > 0
#define QE_NC_BUF QE_NC
#else
#define QE_NC_BUF 0
#endif

/* Work (casadi_real) for a capacity nmax and kmax. */
#define QE_WK_NV(nm) ((nm) * QE_NU)
/* The GMRES block (update only) and the Newton block (reset/refine only) share one region. */
#define QE_WK_GMRES(nm, km) (((km) + 1) * QE_WK_NV(nm) + ((km) + 1) * (km) + 2 * (km) + 2 * ((km) + 1))
#define QE_WK_NEWTON(nm) (4 * QE_WK_NV(nm) + QE_WK_NV(nm) * QE_WK_NV(nm))
#define QE_WK_SHARED(nm, km) (QE_WK_GMRES(nm, km) > QE_WK_NEWTON(nm) ? QE_WK_GMRES(nm, km) : QE_WK_NEWTON(nm))
#define QE_WORK_SIZE(nm, km)                                                                        \
  (QE_W + 4 * ((nm) + 1) * QE_NX + 2 * QE_NX + 10 * QE_WK_NV(nm) + QE_WK_SHARED(nm, km) +           \
   ((nm) + 1) * QE_NPS + 4 * QE_NU + QE_NX + QE_NZ + 2 * (nm) * QE_NC_BUF + 8)
#define QE_IWORK_SIZE(nm) (QE_IW + QE_WK_NV(nm) + 1)

static const casadi_real qe_umin[QE_NU] = QE_UMIN_INIT;
static const casadi_real qe_umax[QE_NU] = QE_UMAX_INIT;
static const casadi_real qe_margin[QE_NU] = QE_MARGIN_INIT;

/* Every buffer of one controller. Sizes: set QE_S_SIZE, in QE_I_SIZE, ps and psd (nmax+1) x QE_NPS
 * (row i = stage i), pg QE_NPG (its last QE_NPD entries are overwritten with the derived globals), st QE_ST_SIZE(nmax), out QE_O_SIZE, w QE_WORK_SIZE(nmax, kmax),
 * iw QE_IWORK_SIZE(nmax). psd (the time rates of ps, predictor only) may be 0 (zero rates).
 * With a stage-parameter program (prog != 0) the update and the reset fill the rows 0..N of ps
 * (which must then be writable) from the program at the stage times; pwork then holds
 * prog[1] (nmax + 1) values. */
typedef struct {
  const casadi_real* set;
  const casadi_real* in;
  const casadi_real* ps;
  const casadi_real* psd;
  casadi_real* pg; /* the last QE_NPD entries (derived globals) are written by the engine */
  casadi_real* st;
  casadi_real* out;
  casadi_real* w;
  casadi_int* iw;
  casadi_int nmax;
  casadi_int kmax;
  const casadi_int* prog;    /* stage-parameter program (quadmpc/engine/program.py), or 0 */
  const casadi_real* pconst; /* its constants */
  casadi_real* pwork;        /* its work (prog[1] (nmax + 1) values: every stage at once) */
} qe_ctx;

/* Scratch pointers carved out of c->w. */
typedef struct {
  casadi_real *cw, *xs, *lam, *xt, *lt, *dx, *dl, *F0, *Fs, *b, *r, *Ut, *minv, *zv, *tmp, *hup, *dhup, *Fn, *Un,
      *dU, *e, *V, *H, *cs, *sn, *g, *y, *J, *pss, *xsft, *ups, *upd, *ua, *zd, *us, *pc, *pcs;
  casadi_int* piv;
  casadi_int* ciw;
} qe_ws;

static void qe_carve(const qe_ctx* c, qe_ws* s) {
  const casadi_int nm = c->nmax, km = c->kmax, nv = nm * QE_NU;
  casadi_real* p = c->w;
  s->cw = p; p += QE_W;
  s->xs = p; p += (nm + 1) * QE_NX;
  s->lam = p; p += (nm + 1) * QE_NX;
  s->xt = p; p += (nm + 1) * QE_NX;
  s->lt = p; p += (nm + 1) * QE_NX;
  s->dx = p; p += QE_NX;
  s->dl = p; p += QE_NX;
  s->F0 = p; p += nv;
  s->Fs = p; p += nv;
  s->b = p; p += nv;
  s->r = p; p += nv;
  s->Ut = p; p += nv;
  s->minv = p; p += nv;
  s->zv = p; p += nv;
  s->tmp = p; p += nv;
  s->hup = p; p += nv;
  s->dhup = p; p += nv;
  {
    /* Shared region: the GMRES block is used only by qe_update, the Newton block only by
     * qe_reset/qe_refine (never both in one call), so they overlay each other. */
    casadi_real* q = p;
    s->V = q; q += (km + 1) * nv;
    s->H = q; q += (km + 1) * km; /* column-major, leading dimension km + 1 */
    s->cs = q; q += km;
    s->sn = q; q += km;
    s->g = q; q += km + 1;
    s->y = q;
    q = p;
    s->Fn = q; q += nv;
    s->Un = q; q += nv;
    s->dU = q; q += nv;
    s->e = q; q += nv;
    s->J = q;
    p += QE_WK_SHARED(nm, km);
  }
  s->pss = p; p += (nm + 1) * QE_NPS;
  s->ups = p; p += QE_NU;
  s->upd = p; p += QE_NU;
  s->ua = p; p += QE_NU;
  s->us = p; p += QE_NU;
  s->xsft = p; p += QE_NX;
  s->zd = p; p += QE_NZ;
  s->pc = p; p += nm * QE_NC_BUF;
  s->pcs = p; p += nm * QE_NC_BUF;
  s->ciw = c->iw;
  s->piv = c->iw + QE_IW;
}

/* The derived global parameters (the description's derived_globals, e.g. 1/m, so that the stage
 * functions multiply instead of dividing) from the other entries of pg, once per call of an entry
 * point: whatever the caller wrote into the last QE_NPD entries is replaced. */
static void qe_derive_globals(const qe_ctx* c, qe_ws* s) {
#if QE_NPD > 0
  const casadi_real* arg[QE_ARG];
  casadi_real* res[QE_RES];
  casadi_real d[QE_NPD];
  casadi_int j;
  arg[0] = c->pg; res[0] = d;
  qe_derive(arg, res, s->ciw, s->cw, 0);
  for (j = 0; j < QE_NPD; ++j) c->pg[QE_NPG - QE_NPD + j] = d[j];
#else
  (void)c; (void)s;
  (void)qe_derive; /* generated (empty) for every description: used, for compilers that warn */
#endif
}

/* ---------------------------------------------------------------- helpers */
/* Eight interleaved partial sums (quadmpc.engine.gmres.seq_dot sums in exactly this order): four
 * independent two-wide chains, so the additions' latency does not bound the dot products of GMRES. */
static casadi_real qe_dot(const casadi_real* a, const casadi_real* b, casadi_int n) {
  casadi_real s0 = 0.0, s1 = 0.0, s2 = 0.0, s3 = 0.0, s4 = 0.0, s5 = 0.0, s6 = 0.0, s7 = 0.0;
  casadi_int i = 0;
  for (; i + 8 <= n; i += 8) {
    s0 += a[i] * b[i];
    s1 += a[i + 1] * b[i + 1];
    s2 += a[i + 2] * b[i + 2];
    s3 += a[i + 3] * b[i + 3];
    s4 += a[i + 4] * b[i + 4];
    s5 += a[i + 5] * b[i + 5];
    s6 += a[i + 6] * b[i + 6];
    s7 += a[i + 7] * b[i + 7];
  }
  for (; i < n; ++i) s0 += a[i] * b[i];
  return ((s0 + s1) + (s2 + s3)) + ((s4 + s5) + (s6 + s7));
}

/* The fused passes of GMRES below: each updates a vector entry by entry and returns a dot product of
 * the updated entries summed in qe_dot's order, i.e. the same bits as the update followed by qe_dot,
 * in one pass over the vectors instead of two. */
#define QE_SUM8_LOOP(n, UPDATE, TERM)                                                               \
  casadi_real s_[8] = {0.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0};                                      \
  casadi_int i = 0, l_;                                                                              \
  for (; i + 8 <= (n); i += 8)                                                                       \
    for (l_ = 0; l_ < 8; ++l_) { const casadi_int k_ = i + l_; UPDATE(k_); s_[l_] += TERM(k_); }     \
  for (; i < (n); ++i) { UPDATE(i); s_[0] += TERM(i); }                                              \
  return ((s_[0] + s_[1]) + (s_[2] + s_[3])) + ((s_[4] + s_[5]) + (s_[6] + s_[7]))

/* y <- y - a x; returns y . z (z is neither y nor x). */
static casadi_real qe_axmy_dot(casadi_real* restrict y, casadi_real a, const casadi_real* restrict x,
                               const casadi_real* restrict z, casadi_int n) {
#define QE_U_(k) y[k] -= a * x[k]
#define QE_T_(k) y[k] * z[k]
  QE_SUM8_LOOP(n, QE_U_, QE_T_);
#undef QE_U_
#undef QE_T_
}

/* y <- y - a x; returns y . y. */
static casadi_real qe_axmy_nrm2(casadi_real* restrict y, casadi_real a, const casadi_real* restrict x, casadi_int n) {
#define QE_U_(k) y[k] -= a * x[k]
#define QE_T_(k) y[k] * y[k]
  QE_SUM8_LOOP(n, QE_U_, QE_T_);
#undef QE_U_
#undef QE_T_
}

/* y <- (y - b) inv_h (the forward difference's quotient, as a product with 1/h); returns y . z. */
static casadi_real qe_difference_dot(casadi_real* restrict y, const casadi_real* restrict b, casadi_real inv_h,
                                     const casadi_real* restrict z, casadi_int n) {
#define QE_U_(k) y[k] = (y[k] - b[k]) * inv_h
#define QE_T_(k) y[k] * z[k]
  QE_SUM8_LOOP(n, QE_U_, QE_T_);
#undef QE_U_
#undef QE_T_
}

/* r <- b - (r - fs) inv_h (the residual of the forward difference's product); returns r . r. */
static casadi_real qe_fd_rsub_nrm2(casadi_real* restrict r, const casadi_real* restrict fs, casadi_real inv_h,
                                   const casadi_real* restrict b, casadi_int n) {
#define QE_U_(k) r[k] = b[k] - (r[k] - fs[k]) * inv_h
#define QE_T_(k) r[k] * r[k]
  QE_SUM8_LOOP(n, QE_U_, QE_T_);
#undef QE_U_
#undef QE_T_
}

/* r <- b - r; returns r . r. */
static casadi_real qe_rsub_nrm2(casadi_real* restrict r, const casadi_real* restrict b, casadi_int n) {
#define QE_U_(k) r[k] = b[k] - r[k]
#define QE_T_(k) r[k] * r[k]
  QE_SUM8_LOOP(n, QE_U_, QE_T_);
#undef QE_U_
#undef QE_T_
}
#undef QE_SUM8_LOOP

/* v <- src a (src may be v) and, with ut, ut <- u + h (minv .* v): the Krylov vector's normalisation
 * and the point of the next forward difference in one pass (the bits of qe_mul and qe_shift_along). */
static void qe_scale_shift(casadi_real* v, const casadi_real* src, casadi_real a, casadi_real* restrict ut,
                           const casadi_real* restrict u, casadi_real h, const casadi_real* restrict minv, casadi_int n) {
  casadi_int i;
  if (ut) {
    for (i = 0; i < n; ++i) { const casadi_real vi = src[i] * a; v[i] = vi; ut[i] = u[i] + h * (minv[i] * vi); }
  } else {
    for (i = 0; i < n; ++i) v[i] = src[i] * a;
  }
}

/* w <- w + m .* (V y), V's ncol columns of length n: V y summed from 0 in the order j = 0, 1, ...
 * for each entry (axpy passes over the columns, each vectorised). z: n values of scratch. */
static void qe_add_combination(casadi_real* restrict w, const casadi_real* restrict m, const casadi_real* restrict V,
                               const casadi_real* restrict y, casadi_int ncol, casadi_int n, casadi_real* restrict z) {
  casadi_int i, j;
  for (i = 0; i < n; ++i) z[i] = 0.0;
  for (j = 0; j < ncol; ++j) {
    const casadi_real a = y[j];
    const casadi_real* restrict v = V + j * n;
    for (i = 0; i < n; ++i) z[i] += a * v[i];
  }
  for (i = 0; i < n; ++i) w[i] += m[i] * z[i];
}

/* y <- a .* b (y overlaps neither). */
static void qe_mul(casadi_real* restrict y, const casadi_real* restrict a, const casadi_real* restrict b, casadi_int n) {
  casadi_int i;
  for (i = 0; i < n; ++i) y[i] = a[i] * b[i];
}

/* y <- a + h x, element by element (non-overlapping). */
static void qe_shift_along(casadi_real* restrict y, const casadi_real* restrict a, casadi_real h,
                           const casadi_real* restrict x, casadi_int n) {
  casadi_int i;
  for (i = 0; i < n; ++i) y[i] = a[i] + h * x[i];
}

static int qe_finite(const casadi_real* a, casadi_int n) {
  casadi_int i;
  for (i = 0; i < n; ++i) if (!isfinite(a[i])) return 0;
  return 1;
}

static casadi_real qe_clip(casadi_real v, casadi_real lo, casadi_real hi) { return v < lo ? lo : (v > hi ? hi : v); }

static void qe_copy(casadi_real* dst, const casadi_real* src, casadi_int n) {
  casadi_int i;
  for (i = 0; i < n; ++i) dst[i] = src[i];
}

static void qe_zero(casadi_real* dst, casadi_int n) {
  casadi_int i;
  for (i = 0; i < n; ++i) dst[i] = 0.0;
}

/* The auxiliary law ua clipped to the box into zc, or the safe input when that is not finite (or
 * without an auxiliary law); returns 1 when zc is the safe input. */
static int qe_aux_clip(const casadi_real* ua, const casadi_real* usafe, casadi_real* zc) {
  casadi_int j;
#if QE_HAS_AUX
  for (j = 0; j < QE_NU; ++j) zc[j] = qe_clip(ua[j], qe_umin[j], qe_umax[j]);
  if (qe_finite(zc, QE_NU)) return 0;
#else
  (void)ua;
#endif
  for (j = 0; j < QE_NU; ++j) zc[j] = usafe[j];
  return 1;
}

/* Shooting interval and residual scale at time t: fixed delta (scale 1), or the growing
 * horizon delta = max(T(t), 1e-6 T_f)/N with the residual scaled by 1/delta (the stationarity
 * of the continuous Hamiltonian, defined at T = 0). ddelta: d delta/dt. delta0: the first
 * interval (QE_S_STEP0 on a fixed grid, else delta). */
static void qe_delta(const casadi_real* set, casadi_real t, casadi_int N, casadi_real* delta, casadi_real* scale,
                     casadi_real* ddelta, casadi_real* delta0) {
  const casadi_real tf = set[QE_S_TF];
  if (tf > 0.0) {
    const casadi_real a = set[QE_S_ALPHA];
    casadi_real T = tf * (1.0 - exp(-a * t));
    casadi_real floor_ = 1e-6 * tf;
    *ddelta = T > floor_ ? tf * a * exp(-a * t) / (casadi_real)N : 0.0;
    if (T < floor_) T = floor_;
    *delta = T / (casadi_real)N;
    *scale = 1.0 / *delta;
    *delta0 = *delta;
  } else {
    *delta = set[QE_S_STEP];
    *scale = 1.0;
    *ddelta = 0.0;
    *delta0 = set[QE_S_STEP0] > 0.0 ? set[QE_S_STEP0] : *delta;
  }
}

/* ---------------------------------------------------------------- stage-parameter program */
/* Evaluate the program at the times t_i of the stages i = 0..nst-1 into the rows ps + i QE_NPS (an
 * interpreter of CasADi's SX instructions; each operation as CasADi's own virtual machine computes it).
 * One pass over the instructions serves every stage: the work holds value v of stage i at
 * w[v stride + i] (stride >= nst), so each instruction is decoded once and applied in a loop over the
 * stages. t_i = t + i delta, or t, t + delta0, t + delta0 + delta, ... when delta0 != delta. Every value
 * has its own slot (quadmpc.engine.program writes single-assignment code), so the destination row of an
 * instruction never overlaps its operands' rows (restrict). */
#define QE_PLOOP(expr)                                                                             \
  do {                                                                                             \
    casadi_real* restrict wd_ = w + d * stride;                                                    \
    const casadi_real* restrict wa_ = w + a * stride;                                              \
    const casadi_real* restrict wb_ = w + b * stride;                                              \
    for (i = 0; i < nst; ++i) {                                                                    \
      const casadi_real va = wa_[i], vb = wb_[i];                                                  \
      (void)vb;                                                                                    \
      wd_[i] = (expr);                                                                             \
    }                                                                                              \
  } while (0)
static void qe_program(const casadi_int* prog, const casadi_real* cst, casadi_real* w, casadi_int stride,
                       casadi_int nst, casadi_real t, casadi_real delta, casadi_real delta0, casadi_real* ps) {
  const casadi_int n = prog[0];
  const casadi_int* in = prog + 4;
  casadi_int k, i;
  for (k = 0; k < n; ++k, in += 4) {
    const casadi_int d = in[1], a = in[0] == 44 ? 0 : in[2], b = in[3];
    switch (in[0]) {
      case 0: QE_PLOOP(va); break;                          /* OP_ASSIGN */
      case 1: QE_PLOOP(va + vb); break;                     /* OP_ADD */
      case 2: QE_PLOOP(va - vb); break;                     /* OP_SUB */
      case 3: QE_PLOOP(va * vb); break;                     /* OP_MUL */
      case 4: QE_PLOOP(va / vb); break;                     /* OP_DIV */
      case 5: QE_PLOOP(-va); break;                         /* OP_NEG */
      case 6: QE_PLOOP(exp(va)); break;
      case 7: QE_PLOOP(log(va)); break;
      case 8: case 9: QE_PLOOP(pow(va, vb)); break;         /* OP_POW, OP_CONSTPOW */
      case 10: QE_PLOOP(sqrt(va)); break;
      case 11: QE_PLOOP(va * va); break;                    /* OP_SQ */
      case 12: QE_PLOOP(2. * va); break;                    /* OP_TWICE */
      case 13: QE_PLOOP(sin(va)); break;
      case 14: QE_PLOOP(cos(va)); break;
      case 15: QE_PLOOP(tan(va)); break;
      case 16: QE_PLOOP(asin(va)); break;
      case 17: QE_PLOOP(acos(va)); break;
      case 18: QE_PLOOP(atan(va)); break;
      case 19: QE_PLOOP(va < vb); break;
      case 20: QE_PLOOP(va <= vb); break;
      case 21: QE_PLOOP(va == vb); break;
      case 22: QE_PLOOP(va != vb); break;
      case 23: QE_PLOOP(!va); break;
      case 24: QE_PLOOP(va && vb); break;
      case 25: QE_PLOOP(va || vb); break;
      case 26: QE_PLOOP(floor(va)); break;
      case 27: QE_PLOOP(ceil(va)); break;
      case 28: QE_PLOOP(fmod(va, vb)); break;
      case 29: QE_PLOOP(fabs(va)); break;
      case 30: QE_PLOOP(va < 0 ? -1 : (va > 0 ? 1 : va)); break; /* OP_SIGN */
      case 31: QE_PLOOP(copysign(va, vb)); break;
      case 32: QE_PLOOP(va == 0 ? 0 : vb); break;           /* OP_IF_ELSE_ZERO */
      case 34: QE_PLOOP(fmin(va, vb)); break;
      case 35: QE_PLOOP(fmax(va, vb)); break;
      case 36: QE_PLOOP(1. / va); break;                    /* OP_INV */
      case 37: QE_PLOOP(sinh(va)); break;
      case 38: QE_PLOOP(cosh(va)); break;
      case 39: QE_PLOOP(tanh(va)); break;
      case 43: QE_PLOOP(atan2(va, vb)); break;
      case 44: {                                            /* OP_CONST */
        const casadi_real v = cst[in[2]];
        casadi_real* wd = w + d * stride;
        for (i = 0; i < nst; ++i) wd[i] = v;
        break;
      }
      case 45: {                                            /* OP_INPUT: the stage times */
        casadi_real* wd = w + d * stride;
        for (i = 0; i < nst; ++i)
          wd[i] = delta0 == delta ? t + (casadi_real)i * delta : (i ? t + (delta0 + (casadi_real)(i - 1) * delta) : t);
        break;
      }
      case 46:                                              /* OP_OUTPUT */
        if (d >= 0) {
          const casadi_real* wa = w + a * stride;
          for (i = 0; i < nst; ++i) ps[i * QE_NPS + d] = wa[i];
        }
        break;
      case 100: {                                           /* sin and cos of one value: one sincos call */
        casadi_real* ws = w + d * stride;
        casadi_real* wc = w + b * stride;
        const casadi_real* wa = w + a * stride;
        for (i = 0; i < nst; ++i) {
          const casadi_real v = wa[i], sv = sin(v), cv = cos(v);
          ws[i] = sv; wc[i] = cv;
        }
        break;
      }
      case 101: {                                           /* sin and cos of a value affine in time */
        /* w[a] = omega t_i + phi with the slope omega = cst[k] of the data row (102, k, 0, 0) that follows:
         * a sincos at stages 0, 1 and every 16th, in between the previous pair rotated by
         * omega (t_{i+1} - t_i) = omega delta (a few ulp from the direct evaluation, a sixth of the cost).
         * Up to 16 stages every pair is evaluated directly (CasADi's bits; the rotation would save little). */
        casadi_real* ws = w + d * stride;
        casadi_real* wc = w + b * stride;
        const casadi_real* wa = w + a * stride;
        const int rotate = nst > 16;
        const casadi_real inc = rotate ? cst[in[5]] * delta : 0.0, si = rotate ? sin(inc) : 0.0, ci = rotate ? cos(inc) : 1.0;
        for (i = 0; i < nst; ++i) {
          if (!rotate || i < 2 || (i & 15) == 0) {
            const casadi_real v = wa[i], sv = sin(v), cv = cos(v);
            ws[i] = sv; wc[i] = cv;
          } else {
            const casadi_real s0 = ws[i - 1], c0 = wc[i - 1];
            ws[i] = s0 * ci + c0 * si;
            wc[i] = c0 * ci - s0 * si;
          }
        }
        ++k; in += 4; /* the data row */
        break;
      }
      default: break; /* including a lone data row (102) */
    }
  }
}
#undef QE_PLOOP

/* Fill the rows 0..N of ps from the program at the stage times t + i delta (or t, t + delta_0,
 * t + delta_0 + delta, ...), when there is a program. */
static void qe_fill_stages(const qe_ctx* c, casadi_real t, casadi_int N, casadi_real delta, casadi_real delta0) {
  casadi_real* ps = (casadi_real*)c->ps;
  casadi_int i;
  if (!c->prog) return;
  for (i = 0; i < (N + 1) * QE_NPS; ++i) ps[i] = 0.0; /* structural zeros of the program's outputs */
  qe_program(c->prog, c->pconst, c->pwork, c->nmax + 1, N + 1, t, delta, delta0, ps);
}

/* ---------------------------------------------------------------- sweeps */
/* The values of qe_grad that depend on the stage parameters, eps and delta alone (qe_grad_pre) at the
 * stages 0..N-1, into pc (N QE_NC): once for all the sweeps that share ps, eps and delta (the k_max + 2
 * of an update), which qe_grad_c then spare the work. */
#if QE_NC > 0
/* qe_grad_pre of one stage (its parameters ps_i and interval *delta_i) into c_i (QE_NC). */
static void qe_grad_pre_stage(const qe_ctx* c, qe_ws* s, const casadi_real* ps_i, const casadi_real* eps,
                              const casadi_real* delta_i, casadi_real* c_i) {
  const casadi_real* arg[QE_ARG];
  casadi_real* res[QE_RES];
  arg[0] = ps_i; arg[1] = c->pg; arg[2] = eps; arg[3] = delta_i; res[0] = c_i;
  qe_grad_pre(arg, res, s->ciw, s->cw, 0);
}
#endif

static void qe_grad_constants(const qe_ctx* c, qe_ws* s, casadi_int N, const casadi_real* ps, casadi_real eps,
                              casadi_real delta, casadi_real delta0, casadi_real* pc) {
#if QE_NC_BUF > 0
  casadi_int i;
  for (i = 0; i < N; ++i) qe_grad_pre_stage(c, s, ps + i * QE_NPS, &eps, i ? &delta : &delta0, pc + i * QE_NC);
#else
  (void)c; (void)s; (void)N; (void)ps; (void)eps; (void)delta; (void)delta0; (void)pc;
#endif
}

/* Inlining every per-stage call into the sweeps spares their argument arrays (GCC and clang). */
#if defined(__GNUC__) || defined(__clang__)
#define QE_FLATTEN __attribute__((flatten))
#else
#define QE_FLATTEN
#endif

/* F(U; x0, ps, up, eps, delta) (N NU, times scale) by the forward and backward sweeps; the states
 * and costates stay in xs, lam ((N+1) NX each) for the directional derivatives. pc holds
 * qe_grad_constants(ps, eps, delta, delta0). */
static QE_FLATTEN void qe_residual(const qe_ctx* c, qe_ws* s, casadi_int N, const casadi_real* U, const casadi_real* x0,
                                   const casadi_real* ps, const casadi_real* up, casadi_real eps, casadi_real delta,
                                   casadi_real delta0, casadi_real scale, casadi_real* F, casadi_real* xs, casadi_real* lam,
                                   const casadi_real* pc) {
  const casadi_real* arg[QE_ARG];
  casadi_real* res[QE_RES];
  const casadi_real* pg = c->pg;
  casadi_int i, j;
  qe_copy(xs, x0, QE_NX);
  for (i = 0; i < N; ++i) {
    arg[0] = xs + i * QE_NX; arg[1] = U + i * QE_NU; arg[2] = ps + i * QE_NPS; arg[3] = pg; arg[4] = i ? &delta : &delta0;
    res[0] = xs + (i + 1) * QE_NX;
    qe_step(arg, res, s->ciw, s->cw, 0);
  }
  arg[0] = xs + N * QE_NX; arg[1] = ps + N * QE_NPS; arg[2] = pg;
  res[0] = lam + N * QE_NX;
  qe_phix(arg, res, s->ciw, s->cw, 0);
  for (i = N - 1; i >= 0; --i) {
    arg[0] = xs + i * QE_NX; arg[1] = U + i * QE_NU; arg[2] = i ? U + (i - 1) * QE_NU : up;
    arg[3] = lam + (i + 1) * QE_NX; arg[4] = ps + i * QE_NPS; arg[5] = pg; arg[6] = &eps; arg[7] = i ? &delta : &delta0;
#if QE_NC_BUF > 0
    arg[8] = pc + i * QE_NC;
#elif QE_NC > 0
    casadi_real cst[QE_NC];
    qe_grad_pre_stage(c, s, arg[4], &eps, arg[7], cst);
    arg[8] = cst;
    (void)pc;
#else
    arg[8] = pc;
#endif
    res[0] = lam + i * QE_NX; res[1] = F + i * QE_NU; res[2] = s->hup + i * QE_NU;
    qe_grad_c(arg, res, s->ciw, s->cw, 0);
  }
  /* The smoothing's coupling: stage i's H_u gains stage i+1's H_up. */
  for (i = 0; i + 1 < N; ++i)
    for (j = 0; j < QE_NU; ++j) F[i * QE_NU + j] = F[i * QE_NU + j] + s->hup[(i + 1) * QE_NU + j];
  if (scale != 1.0)
    for (i = 0; i < N * QE_NU; ++i) F[i] *= scale;
}

/* Directional derivative of F at the point whose sweeps are in xs, lam (from qe_residual), in the
 * direction (dU, dx0, dps, dup, ddelta); a null direction is zero. Output times scale (the
 * derivative of the scale itself is added by the caller where delta moves). */
static void qe_jvp(const qe_ctx* c, qe_ws* s, casadi_int N, const casadi_real* U, const casadi_real* ps,
                   const casadi_real* up, casadi_real eps, casadi_real delta, casadi_real delta0, casadi_real scale,
                   const casadi_real* xs, const casadi_real* lam, const casadi_real* dU, const casadi_real* dx0,
                   const casadi_real* dps, const casadi_real* dup, const casadi_real* ddelta, casadi_real* out) {
  const casadi_real* arg[QE_ARG];
  casadi_real* res[QE_RES];
  const casadi_real* pg = c->pg;
  casadi_real* dxs = s->xt; /* (N+1) NX */
  casadi_real* dls = s->lt;
  casadi_int i, j;
  if (dx0) qe_copy(dxs, dx0, QE_NX); else qe_zero(dxs, QE_NX);
  for (i = 0; i < N; ++i) {
    arg[0] = xs + i * QE_NX; arg[1] = U + i * QE_NU; arg[2] = ps + i * QE_NPS; arg[3] = pg; arg[4] = i ? &delta : &delta0;
    arg[5] = dxs + i * QE_NX; arg[6] = dU ? dU + i * QE_NU : 0; arg[7] = dps ? dps + i * QE_NPS : 0; arg[8] = ddelta;
    res[0] = dxs + (i + 1) * QE_NX;
    qe_step_jvp(arg, res, s->ciw, s->cw, 0);
  }
  arg[0] = xs + N * QE_NX; arg[1] = ps + N * QE_NPS; arg[2] = pg; arg[3] = dxs + N * QE_NX;
  arg[4] = dps ? dps + N * QE_NPS : 0;
  res[0] = dls + N * QE_NX;
  qe_phix_jvp(arg, res, s->ciw, s->cw, 0);
  for (i = N - 1; i >= 0; --i) {
    arg[0] = xs + i * QE_NX; arg[1] = U + i * QE_NU; arg[2] = i ? U + (i - 1) * QE_NU : up;
    arg[3] = lam + (i + 1) * QE_NX; arg[4] = ps + i * QE_NPS; arg[5] = pg; arg[6] = &eps; arg[7] = i ? &delta : &delta0;
    arg[8] = dxs + i * QE_NX; arg[9] = dU ? dU + i * QE_NU : 0; arg[10] = i ? (dU ? dU + (i - 1) * QE_NU : 0) : dup;
    arg[11] = dls + (i + 1) * QE_NX; arg[12] = dps ? dps + i * QE_NPS : 0; arg[13] = ddelta;
    res[0] = dls + i * QE_NX; res[1] = out + i * QE_NU; res[2] = s->dhup + i * QE_NU;
    qe_grad_jvp(arg, res, s->ciw, s->cw, 0);
    if (i + 1 < N)
      for (j = 0; j < QE_NU; ++j) out[i * QE_NU + j] = out[i * QE_NU + j] + s->dhup[(i + 1) * QE_NU + j];
  }
  if (scale != 1.0)
    for (i = 0; i < N * QE_NU; ++i) out[i] *= scale;
}

/* ---------------------------------------------------------------- dense Newton */
/* LU with partial pivoting of the n x n column-major A, in place; 0 if singular. */
static int qe_lu(casadi_real* A, casadi_int n, casadi_int* piv) {
  casadi_int i, j, k;
  for (k = 0; k < n; ++k) {
    casadi_int p = k;
    casadi_real best = fabs(A[k + k * n]);
    for (i = k + 1; i < n; ++i) if (fabs(A[i + k * n]) > best) { best = fabs(A[i + k * n]); p = i; }
    piv[k] = p;
    if (!(best > 0.0) || !isfinite(best)) return 0;
    if (p != k)
      for (j = 0; j < n; ++j) { casadi_real t_ = A[k + j * n]; A[k + j * n] = A[p + j * n]; A[p + j * n] = t_; }
    for (i = k + 1; i < n; ++i) A[i + k * n] /= A[k + k * n];
    for (j = k + 1; j < n; ++j) {
      const casadi_real a = A[k + j * n];
      if (a != 0.0)
        for (i = k + 1; i < n; ++i) A[i + j * n] -= A[i + k * n] * a;
    }
  }
  return 1;
}

static void qe_lu_solve(const casadi_real* A, casadi_int n, const casadi_int* piv, casadi_real* x) {
  casadi_int i, j;
  for (i = 0; i < n; ++i) { casadi_int p = piv[i]; if (p != i) { casadi_real t_ = x[i]; x[i] = x[p]; x[p] = t_; } }
  for (j = 0; j < n; ++j) for (i = j + 1; i < n; ++i) x[i] -= A[i + j * n] * x[j];
  for (j = n - 1; j >= 0; --j) { x[j] /= A[j + j * n]; for (i = 0; i < j; ++i) x[i] -= A[i + j * n] * x[j]; }
}

/* The dense Jacobian F_U at U (column j = the exact product with e_j) into s->J. */
static void qe_jacobian(const qe_ctx* c, qe_ws* s, casadi_int N, const casadi_real* U, const casadi_real* x0,
                        const casadi_real* ps, const casadi_real* up, casadi_real eps, casadi_real delta, casadi_real delta0,
                        casadi_real scale, const casadi_real* pc) {
  const casadi_int n = N * QE_NU;
  casadi_int j;
  qe_residual(c, s, N, U, x0, ps, up, eps, delta, delta0, scale, s->tmp, s->xs, s->lam, pc);
  qe_zero(s->e, n);
  for (j = 0; j < n; ++j) {
    s->e[j] = 1.0;
    qe_jvp(c, s, N, U, ps, up, eps, delta, delta0, scale, s->xs, s->lam, s->e, 0, 0, 0, 0, s->J + j * n);
    s->e[j] = 0.0;
  }
}

/* Newton's method on F(U, eps) = 0 at one eps, from st U: the line search and the
 * fraction-to-boundary rule of quadmpc.quadrotor.solvers.initializer.newton_continuation. */
static int qe_newton_eps(const qe_ctx* c, qe_ws* s, casadi_int N, const casadi_real* x0, casadi_real eps,
                         casadi_real delta, casadi_real delta0, casadi_real scale, casadi_int max_iter, casadi_real* fnorm_out,
                         int* converged) {
  const casadi_real* set = c->set;
  const casadi_int n = N * QE_NU;
  const casadi_real tol = set[QE_S_NEWTON_TOL];
  const int bounds = set[QE_S_BARRIER] != 0.0;
  casadi_real* U = c->st + QE_ST_U(c->nmax);
  const casadi_real* up = c->st + QE_ST_UPREV(c->nmax);
  casadi_int it, i, ls, total = 0;
  casadi_real fnorm, fn = 0.0, alpha;
  qe_grad_constants(c, s, N, c->ps, eps, delta, delta0, s->pc);
  qe_residual(c, s, N, U, x0, c->ps, up, eps, delta, delta0, scale, s->Fn, s->xs, s->lam, s->pc);
  fnorm = sqrt(qe_dot(s->Fn, s->Fn, n));
  *converged = fnorm < tol;
  for (it = 0; it < max_iter; ++it) {
    if (*converged || !isfinite(fnorm)) break;
    qe_jacobian(c, s, N, U, x0, c->ps, up, eps, delta, delta0, scale, s->pc);
    for (i = 0; i < n; ++i) s->dU[i] = -s->Fn[i];
    if (!qe_lu(s->J, n, s->piv)) break; /* singular Jacobian: stop at this eps */
    qe_lu_solve(s->J, n, s->piv, s->dU);
    alpha = 1.0;
    if (bounds) {
      for (i = 0; i < n; ++i) {
        const casadi_int j = i % QE_NU;
        if (s->dU[i] < 0.0 && isfinite(qe_umin[j])) {
          casadi_real a = 0.995 * (qe_umin[j] - U[i]) / s->dU[i];
          if (a < alpha) alpha = a;
        } else if (s->dU[i] > 0.0 && isfinite(qe_umax[j])) {
          casadi_real a = 0.995 * (qe_umax[j] - U[i]) / s->dU[i];
          if (a < alpha) alpha = a;
        }
      }
      if (alpha < 0.0) alpha = 0.0;
    }
    for (ls = 0; ls < 30; ++ls) {
      for (i = 0; i < n; ++i) s->Un[i] = U[i] + alpha * s->dU[i];
      qe_residual(c, s, N, s->Un, x0, c->ps, up, eps, delta, delta0, scale, s->Fs, s->xs, s->lam, s->pc);
      fn = sqrt(qe_dot(s->Fs, s->Fs, n));
      if ((isfinite(fn) && fn < fnorm * (1.0 - 1e-4 * alpha)) || fn < tol) break;
      alpha *= 0.5;
    }
    qe_copy(U, s->Un, n);
    qe_copy(s->Fn, s->Fs, n);
    fnorm = fn;
    ++total;
    *converged = fnorm < tol;
  }
  *fnorm_out = fnorm;
  return (int)total;
}

/* diag(F_U) at eps = 0 (the barrier's exact diagonal is added at every update). */
static void qe_diag(const qe_ctx* c, qe_ws* s, casadi_int N, const casadi_real* x0, casadi_real delta, casadi_real delta0,
                    casadi_real scale) {
  const casadi_int n = N * QE_NU;
  const casadi_real* U = c->st + QE_ST_U(c->nmax);
  const casadi_real* up = c->st + QE_ST_UPREV(c->nmax);
  casadi_real* D0 = c->st + QE_ST_D0(c->nmax);
  casadi_int j;
  qe_grad_constants(c, s, N, c->ps, 0.0, delta, delta0, s->pc);
  qe_residual(c, s, N, U, x0, c->ps, up, 0.0, delta, delta0, scale, s->tmp, s->xs, s->lam, s->pc);
  qe_zero(s->e, n);
  for (j = 0; j < n; ++j) {
    s->e[j] = 1.0;
    qe_jvp(c, s, N, U, c->ps, up, 0.0, delta, delta0, scale, s->xs, s->lam, s->e, 0, 0, 0, 0, s->r);
    D0[j] = s->r[j];
    s->e[j] = 0.0;
  }
}

/* Continuation right-hand side b = -zeta F0 (- the exact parameter-rate terms with the predictor)
 * at the point of s->xs, s->lam. */
static void qe_rhs_exact(const qe_ctx* c, qe_ws* s, casadi_int N, const casadi_real* U, const casadi_real* x,
                         const casadi_real* up, casadi_real eps, casadi_real delta, casadi_real delta0, casadi_real scale,
                         casadi_real ddelta, const casadi_real* F0, casadi_real* b) {
  const casadi_real* set = c->set;
  const casadi_int n = N * QE_NU;
  const casadi_real zeta = set[QE_S_ZETA], dt = set[QE_S_DT];
  casadi_int i;
  if (set[QE_S_PREDICTOR] != 0.0) {
    const casadi_real* arg[QE_ARG];
    casadi_real* res[QE_RES];
    casadi_real xd[QE_NX > 0 ? QE_NX : 1];
    arg[0] = x; arg[1] = U; arg[2] = c->ps; arg[3] = c->pg; res[0] = xd;
    qe_xdot(arg, res, s->ciw, s->cw, 0);
    for (i = 0; i < QE_NU; ++i) s->upd[i] = (U[i] - up[i]) / dt;
    qe_jvp(c, s, N, U, c->ps, up, eps, delta, delta0, scale, s->xs, s->lam, 0, xd, c->psd, s->upd, &ddelta, b);
    for (i = 0; i < n; ++i) b[i] = -zeta * F0[i] - (b[i] - F0[i] * scale * ddelta);
  } else {
    for (i = 0; i < n; ++i) b[i] = -zeta * F0[i];
  }
}

/* U_i <- U_{min(i+k, N-1)} (and the same for Udot): the plan moved k stages on (Delta t = k delta). */
static void qe_shift(casadi_real* U, casadi_real* W, casadi_int N, casadi_int k) {
  casadi_int i, j;
  for (i = 0; i < N; ++i) {
    const casadi_int src = i + k < N ? i + k : N - 1;
    for (j = 0; j < QE_NU; ++j) {
      U[i * QE_NU + j] = U[src * QE_NU + j];
      W[i * QE_NU + j] = W[src * QE_NU + j];
    }
  }
}

/* ---------------------------------------------------------------- entry points */
/* Newton along eps0, omega eps0, ..., eps_min (continuation != 0) or at the state's eps, with at
 * most max_iter iterations per eps; then eps = eps_min (continuation) and the outputs
 * QE_O_NEWTON_*. in = [t, x]. */
static void qe_newton_run(const qe_ctx* c, qe_ws* s, int continuation, casadi_int max_iter) {
  const casadi_real* set = c->set;
  const casadi_int N = (casadi_int)set[QE_S_N];
  const casadi_real t = c->in[0];
  const casadi_real* x0 = c->in + 1;
  casadi_real delta, scale, ddelta, delta0, fnorm = NAN;
  casadi_real* st = c->st;
  int conv = 0;
  casadi_int total = 0;
  qe_delta(set, t, N, &delta, &scale, &ddelta, &delta0);
  if (continuation) {
    const casadi_real eps_min = set[QE_S_EPS_MIN], omega = set[QE_S_OMEGA];
    casadi_real eps = set[QE_S_BARRIER] != 0.0 ? set[QE_S_EPS0] : eps_min;
    for (;;) {
      total += qe_newton_eps(c, s, N, x0, eps, delta, delta0, scale, max_iter, &fnorm, &conv);
      if (eps * omega > eps_min) eps = eps * omega;
      else if (eps != eps_min) eps = eps_min;
      else break;
    }
    st[QE_ST_EPS(c->nmax)] = eps_min;
  } else {
    total = qe_newton_eps(c, s, N, x0, st[QE_ST_EPS(c->nmax)], delta, delta0, scale, max_iter, &fnorm, &conv);
  }
  c->out[QE_O_NEWTON_ITERS] = (casadi_real)total;
  c->out[QE_O_NEWTON_RES] = fnorm;
  c->out[QE_O_NEWTON_OK] = conv ? 1.0 : 0.0;
  c->out[QE_O_DELTA] = delta;
}

/* Recompute diag(F_U) (the Jacobi preconditioner's base) at the current iterate; in = [t, x]. */
CASADI_SYMBOL_EXPORT int qe_precondition(const qe_ctx* c) {
  qe_ws s;
  casadi_real delta, scale, ddelta, delta0;
  const casadi_int N = (casadi_int)c->set[QE_S_N];
  qe_carve(c, &s);
  qe_derive_globals(c, &s);
  qe_delta(c->set, c->in[0], N, &delta, &scale, &ddelta, &delta0);
  qe_diag(c, &s, N, c->in + 1, delta, delta0, scale);
  c->st[QE_ST_COUNT(c->nmax)] = 0.0;
  return 0;
}

/* Refine the iterate by at most max_iter Newton iterations at the current eps (after a change of N). */
CASADI_SYMBOL_EXPORT int qe_refine(const qe_ctx* c, casadi_int max_iter) {
  qe_ws s;
  qe_carve(c, &s);
  qe_derive_globals(c, &s);
  qe_newton_run(c, &s, 0, max_iter);
  return 0;
}

/*
 * Initialise from in = [t0, x0]: the caller has put the initial guess in st U (strictly inside the
 * box) and the previous input in st u_prev. Solves F = 0 along the eps sequence, sets eps = eps_min,
 * diag(F_U), Udot = F_U^-1 b (the warm start of the first GMRES; 0 if F_U is singular), the aux
 * law's state z = z_init(x0) and the update counter. Returns 0, or 1 when F_U was singular.
 */
CASADI_SYMBOL_EXPORT int qe_reset(const qe_ctx* c) {
  qe_ws s;
  const casadi_real* set = c->set;
  const casadi_int N = (casadi_int)set[QE_S_N], n = N * QE_NU, nm = c->nmax;
  const casadi_real t = c->in[0];
  const casadi_real* x0 = c->in + 1;
  casadi_real* st = c->st;
  casadi_real* U = st + QE_ST_U(nm);
  casadi_real* W = st + QE_ST_W(nm);
  const casadi_real* up = st + QE_ST_UPREV(nm);
  casadi_real delta, scale, ddelta, delta0, eps;
  int status = 0;
  casadi_int i;
  qe_carve(c, &s);
  qe_derive_globals(c, &s);
  qe_delta(set, t, N, &delta, &scale, &ddelta, &delta0);
  qe_fill_stages(c, t, N, delta, delta0);
  if (set[QE_S_INIT] != 0.0) {
    /* The description's initial input at every stage, strictly inside the box. */
    const casadi_real* arg[QE_ARG];
    casadi_real* res[QE_RES];
    casadi_int j;
    for (i = 0; i < N; ++i) {
      arg[0] = c->ps + i * QE_NPS; arg[1] = c->pg; res[0] = U + i * QE_NU;
      qe_uinit(arg, res, s.ciw, s.cw, 0);
      if (set[QE_S_BARRIER] != 0.0)
        for (j = 0; j < QE_NU; ++j)
          U[i * QE_NU + j] = qe_clip(U[i * QE_NU + j], qe_umin[j] + qe_margin[j], qe_umax[j] - qe_margin[j]);
    }
  }
  qe_newton_run(c, &s, 1, (casadi_int)set[QE_S_NEWTON_MAX]);
  eps = st[QE_ST_EPS(nm)];
  qe_delta(set, t, N, &delta, &scale, &ddelta, &delta0);
  if (set[QE_S_PRECOND] != 0.0) qe_diag(c, &s, N, x0, delta, delta0, scale);
  else qe_zero(st + QE_ST_D0(nm), n);
  st[QE_ST_COUNT(nm)] = 0.0;
  qe_grad_constants(c, &s, N, c->ps, eps, delta, delta0, s.pc);
  qe_jacobian(c, &s, N, U, x0, c->ps, up, eps, delta, delta0, scale, s.pc); /* leaves F in s.tmp and the sweeps in s.xs, s.lam */
  qe_rhs_exact(c, &s, N, U, x0, up, eps, delta, delta0, scale, ddelta, s.tmp, s.b);
  if (qe_lu(s.J, n, s.piv)) {
    qe_copy(W, s.b, n);
    qe_lu_solve(s.J, n, s.piv, W);
  } else {
    qe_zero(W, n);
    status = 1;
  }
  for (i = n; i < nm * QE_NU; ++i) W[i] = 0.0;
  {
    const casadi_real* arg[QE_ARG];
    casadi_real* res[QE_RES];
    arg[0] = x0; arg[1] = c->ps; arg[2] = c->pg; res[0] = st + QE_ST_Z(nm);
    qe_zinit(arg, res, s.ciw, s.cw, 0);
  }
  return status;
}

/* Fill the stage parameters from the program at time t (no-op without a program). */
CASADI_SYMBOL_EXPORT int qe_sample_stages(const qe_ctx* c, casadi_real t) {
  casadi_real delta, scale, ddelta, delta0;
  const casadi_int N = (casadi_int)c->set[QE_S_N];
  qe_delta(c->set, t, N, &delta, &scale, &ddelta, &delta0);
  qe_fill_stages(c, t, N, delta, delta0);
  return 0;
}

/* The residual F(U; x0, ps, up, eps) at time t (N from the settings; scaled like the update's). */
CASADI_SYMBOL_EXPORT int qe_eval_residual(const qe_ctx* c, casadi_real t, const casadi_real* U, const casadi_real* x0,
                                          const casadi_real* ps, const casadi_real* up, casadi_real eps,
                                          casadi_real* F) {
  qe_ws s;
  casadi_real delta, scale, ddelta, delta0;
  const casadi_int N = (casadi_int)c->set[QE_S_N];
  qe_carve(c, &s);
  qe_derive_globals(c, &s);
  qe_delta(c->set, t, N, &delta, &scale, &ddelta, &delta0);
  qe_grad_constants(c, &s, N, ps, eps, delta, delta0, s.pc);
  qe_residual(c, &s, N, U, x0, ps, up, eps, delta, delta0, scale, F, s.xs, s.lam, s.pc);
  return 0;
}

/* The exact directional derivative of F at (U; x0, ps, up, eps) in the direction (dU, dx0, dps, dup)
 * at time t (the growing horizon's d delta/dt is not included). */
CASADI_SYMBOL_EXPORT int qe_eval_jvp(const qe_ctx* c, casadi_real t, const casadi_real* U, const casadi_real* x0,
                                     const casadi_real* ps, const casadi_real* up, casadi_real eps,
                                     const casadi_real* dU, const casadi_real* dx0, const casadi_real* dps,
                                     const casadi_real* dup, casadi_real* out) {
  qe_ws s;
  casadi_real delta, scale, ddelta, delta0;
  const casadi_int N = (casadi_int)c->set[QE_S_N];
  qe_carve(c, &s);
  qe_derive_globals(c, &s);
  qe_delta(c->set, t, N, &delta, &scale, &ddelta, &delta0);
  qe_grad_constants(c, &s, N, ps, eps, delta, delta0, s.pc);
  qe_residual(c, &s, N, U, x0, ps, up, eps, delta, delta0, scale, s.tmp, s.xs, s.lam, s.pc);
  qe_jvp(c, &s, N, U, ps, up, eps, delta, delta0, scale, s.xs, s.lam, dU, dx0, dps, dup, 0, out);
  return 0;
}

/* ---------------------------------------------------------------- one update, in phases */
/* The values one update shares between its phases (on the caller's stack; every phase is a static
 * function called once, so the compiler inlines them into qe_update: the same code as one body). */
typedef struct {
  casadi_int N, n, kmax;
  casadi_real t, dt, eps, delta, scale, ddelta, delta0;
  const casadi_real* x;
  casadi_real *U, *W, *uprev, *z;
  /* The point of the forward-difference products: the parameters shifted along their rates. */
  const casadi_real* psS;
  const casadi_real* pcS; /* qe_grad_constants at (psS, delta_s): those of F0 unless they move */
  casadi_real delta_s, delta0_s, scale_s;
  /* Results: the safe input, the clipped auxiliary law, V, GMRES iterations and residual. */
  casadi_real usafe[QE_NU], zc[QE_NU], Vv, gres;
  casadi_int iters;
} qe_upd;

/* Prepare: the horizon, the derived globals, the grid, the stage parameters, the tracking error and
 * the safe input (which depends on the global parameters only). */
static void qe_update_prepare(const qe_ctx* c, qe_ws* s, qe_upd* u) {
  const casadi_real* set = c->set;
  const casadi_int nm = c->nmax;
  const casadi_real* arg[QE_ARG];
  casadi_real* res[QE_RES];
  casadi_real err;
  casadi_int i;
  u->N = (casadi_int)set[QE_S_N];
  u->n = u->N * QE_NU;
  u->dt = set[QE_S_DT];
  u->kmax = (casadi_int)set[QE_S_KMAX];
  u->t = c->in[0];
  u->x = c->in + 1;
  u->U = c->st + QE_ST_U(nm);
  u->W = c->st + QE_ST_W(nm);
  u->uprev = c->st + QE_ST_UPREV(nm);
  u->z = c->st + QE_ST_Z(nm);
  u->eps = c->st[QE_ST_EPS(nm)];
  u->Vv = 0.0;
  u->gres = 0.0;
  u->iters = 0;
  if (u->kmax > c->kmax) u->kmax = c->kmax;
  if (u->kmax > u->n) u->kmax = u->n;
  if (u->kmax < 1) u->kmax = 1;
  qe_carve(c, s);
  qe_derive_globals(c, s);
  for (i = 0; i < QE_O_SIZE; ++i) c->out[i] = 0.0;
  qe_delta(set, u->t, u->N, &u->delta, &u->scale, &u->ddelta, &u->delta0);
  c->out[QE_O_DELTA] = u->delta;

  if (isfinite(u->t)) qe_fill_stages(c, u->t, u->N, u->delta, u->delta0);

  arg[0] = u->x; arg[1] = c->ps; arg[2] = c->pg; res[0] = &err; res[1] = u->usafe;
  qe_misc(arg, res, s->ciw, s->cw, 0);
  /* The auxiliary law at the measured state is evaluated after GMRES (it depends on neither U nor
   * Udot), together with the contraction check's V-dot (qe_lyap), or alone when the iterate diverged. */
  c->out[QE_O_ERR] = err;
}

/* No trustworthy state: neither the NMPC nor the auxiliary law can be evaluated; the safe input. */
static void qe_update_nonfinite(const qe_ctx* c, qe_upd* u) {
  casadi_int j;
  for (j = 0; j < QE_NU; ++j) { c->out[QE_O_U + j] = u->usafe[j]; u->uprev[j] = u->usafe[j]; }
  c->out[QE_O_FALLBACK] = 2;
  c->out[QE_O_RES] = NAN;
  c->out[QE_O_ERR] = NAN;
}

/* Residual: the preconditioner's refresh, the stage shift, F0 = F(U, x) and its norm; 1 if diverged. */
static int qe_update_residual(const qe_ctx* c, qe_ws* s, qe_upd* u) {
  const casadi_real* set = c->set;
  casadi_real* st = c->st;
  const casadi_int nm = c->nmax;
  casadi_real fnorm;
  if (set[QE_S_REFRESH] > 0.0 && set[QE_S_PRECOND] != 0.0) {
    st[QE_ST_COUNT(nm)] += 1.0;
    if (st[QE_ST_COUNT(nm)] >= set[QE_S_REFRESH]) {
      qe_diag(c, s, u->N, u->x, u->delta, u->delta0, u->scale);
      st[QE_ST_COUNT(nm)] = 0.0;
    }
  }

  if (set[QE_S_SHIFT] > 0.0) qe_shift(u->U, u->W, u->N, (casadi_int)set[QE_S_SHIFT]);
  qe_grad_constants(c, s, u->N, c->ps, u->eps, u->delta, u->delta0, s->pc);
  qe_residual(c, s, u->N, u->U, u->x, c->ps, u->uprev, u->eps, u->delta, u->delta0, u->scale, s->F0, s->xs, s->lam,
              s->pc);
  fnorm = sqrt(qe_dot(s->F0, s->F0, u->n));
  c->out[QE_O_RES] = fnorm;
  return !isfinite(fnorm) || fnorm > set[QE_S_DIVERGE];
}

/* The continuation right-hand side b = -zeta F0 (- the parameter-rate terms with the predictor), and for
 * the forward-difference products the shifted point (xsft, ups, psS, delta_s) with F there (Fs). */
static void qe_update_rhs(const qe_ctx* c, qe_ws* s, qe_upd* u) {
  const casadi_real* set = c->set;
  const casadi_real zeta = set[QE_S_ZETA], h = set[QE_S_FD_STEP];
  const int use_ad = set[QE_S_JVP_AD] != 0.0, predictor = set[QE_S_PREDICTOR] != 0.0;
  const casadi_int N = u->N, n = u->n;
  const casadi_real* x = u->x;
  const casadi_real* ps = c->ps;
  const casadi_real* psd = c->psd;
  const casadi_real* arg[QE_ARG];
  casadi_real* res[QE_RES];
  casadi_real xd[QE_NX];
  casadi_int i, j;
  u->psS = ps;
  u->pcS = s->pc;
  u->delta_s = u->delta; u->delta0_s = u->delta0; u->scale_s = u->scale;
  for (j = 0; j < QE_NX; ++j) xd[j] = 0.0;
  for (j = 0; j < QE_NU; ++j) s->upd[j] = 0.0;
  if (predictor) {
    arg[0] = x; arg[1] = u->U; arg[2] = ps; arg[3] = c->pg; res[0] = xd;
    qe_xdot(arg, res, s->ciw, s->cw, 0);
    for (j = 0; j < QE_NU; ++j) s->upd[j] = (u->U[j] - u->uprev[j]) / u->dt;
  }
  if (use_ad) {
    qe_rhs_exact(c, s, N, u->U, x, u->uprev, u->eps, u->delta, u->delta0, u->scale, u->ddelta, s->F0, s->b);
  } else {
    /* The paper's FDGMRES: products at the point shifted along the parameters. */
    for (j = 0; j < QE_NX; ++j) s->xsft[j] = x[j] + h * xd[j];
    for (j = 0; j < QE_NU; ++j) s->ups[j] = u->uprev[j] + h * s->upd[j];
    if (predictor) {
      if (psd) {
        for (i = 0; i < (N + 1) * QE_NPS; ++i) s->pss[i] = ps[i] + h * psd[i];
        u->psS = s->pss;
      }
      if (u->ddelta != 0.0) { u->delta_s = u->delta + h * u->ddelta; u->delta0_s = u->delta_s; u->scale_s = 1.0 / u->delta_s; }
      if (u->psS != ps || u->delta_s != u->delta || u->delta0_s != u->delta0) {
        qe_grad_constants(c, s, N, u->psS, u->eps, u->delta_s, u->delta0_s, s->pcs);
        u->pcS = s->pcs;
      }
      qe_residual(c, s, N, u->U, s->xsft, u->psS, s->ups, u->eps, u->delta_s, u->delta0_s, u->scale_s, s->Fs, s->xt,
                  s->lt, u->pcS);
      for (i = 0; i < n; ++i) s->b[i] = -zeta * s->F0[i] - (s->Fs[i] - s->F0[i]) / h;
    } else {
      qe_copy(s->Fs, s->F0, n);
      for (i = 0; i < n; ++i) s->b[i] = -zeta * s->F0[i];
    }
  }
}

/* Right preconditioner M^-1 = 1/diag(F_U): the base diagonal plus the barrier's exact one. */
static void qe_update_preconditioner(const qe_ctx* c, qe_ws* s, const qe_upd* u) {
  const casadi_real* set = c->set;
  const int barrier = set[QE_S_BARRIER] != 0.0;
  const casadi_int N = u->N, n = u->n;
  const casadi_real* U = u->U;
  const casadi_real* D0 = c->st + QE_ST_D0(c->nmax);
  casadi_int i;
  if (set[QE_S_PRECOND] != 0.0) {
    const casadi_real de1 = u->delta * u->eps * u->scale, de0 = u->delta0 * u->eps * u->scale;
    casadi_int st_;
    /* Stage by stage, the input index jj innermost: the bounds of each jj are compile-time constants. */
    /* 1 / (D0 + de (1/a^2 + 1/b^2)) written as a^2 b^2 / (D0 a^2 b^2 + de (a^2 + b^2)): one division per
     * entry instead of three (a, b > 0 inside the box, so the sign test on the denominator is mm > 0). */
    for (st_ = 0, i = 0; st_ < N; ++st_) {
      const casadi_real de = st_ ? de1 : de0;
      casadi_int jj;
      for (jj = 0; jj < QE_NU; ++jj, ++i) {
        casadi_real num = 1.0, den = D0[i];
        if (barrier) {
          const casadi_real a = U[i] - qe_umin[jj], bb = qe_umax[jj] - U[i], a2 = a * a, b2 = bb * bb;
          const int lo_f = isfinite(qe_umin[jj]), hi_f = isfinite(qe_umax[jj]);
          if (lo_f && hi_f) { num = a2 * b2; den = D0[i] * num + de * (a2 + b2); }
          else if (lo_f) { num = a2; den = D0[i] * a2 + de; }
          else if (hi_f) { num = b2; den = D0[i] * b2 + de; }
          /* A box so wide (or one-sided) that a^2 b^2 may overflow (|u| beyond ~1e77): then the three
           * divisions. For a box narrower than 1e75 (a, b < the width) the test folds away at compile time. */
          if ((!(lo_f && hi_f) || qe_umax[jj] - qe_umin[jj] > 1e75) && !(isfinite(num) && isfinite(den))) {
            num = 1.0;
            den = D0[i] + (lo_f && hi_f ? de * (1.0 / a2 + 1.0 / b2) : lo_f ? de / a2 : hi_f ? de / b2 : 0.0);
          }
        }
        s->minv[i] = den > 0.0 ? num / den : 1.0;
      }
    }
  } else {
    for (i = 0; i < n; ++i) s->minv[i] = 1.0;
  }
}

/* GMRES(kmax) warm-started from the previous Udot, on A M^-1 (modified Gram-Schmidt): W += M^-1 V y.
 * Passes over the vectors are fused where one's result feeds the next (qe_axmy_dot and its kin): the
 * bits are those of the separate loops of quadmpc.engine.gmres. */
static void qe_update_gmres(const qe_ctx* c, qe_ws* s, qe_upd* u) {
  const casadi_real* set = c->set;
  const casadi_real h = set[QE_S_FD_STEP], inv_h = 1.0 / h;
  const int use_ad = set[QE_S_JVP_AD] != 0.0;
  const casadi_int N = u->N, n = u->n, kmax = u->kmax;
  const casadi_real* ps = c->ps;
  casadi_real* U = u->U;
  casadi_real* W = u->W;
  casadi_real beta2, bnorm;
  casadi_int i, j, iters = 0;
  if (use_ad) {
    qe_jvp(c, s, N, U, ps, u->uprev, u->eps, u->delta, u->delta0, u->scale, s->xs, s->lam, W, 0, 0, 0, 0, s->r);
    beta2 = qe_rsub_nrm2(s->r, s->b, n);
  } else {
    qe_shift_along(s->Ut, U, h, W, n);
    qe_residual(c, s, N, s->Ut, s->xsft, u->psS, s->ups, u->eps, u->delta_s, u->delta0_s, u->scale_s, s->r, s->xt,
                s->lt, u->pcS);
    beta2 = qe_fd_rsub_nrm2(s->r, s->Fs, inv_h, s->b, n);
  }
  bnorm = sqrt(qe_dot(s->b, s->b, n));
  {
    const casadi_real beta = sqrt(beta2);
    const casadi_real tol = set[QE_S_GMRES_TOL] * (bnorm > 0.0 ? bnorm : 1.0);
    const casadi_int ld = c->kmax + 1;
    u->gres = beta;
    if (isfinite(beta) && beta > 0.0) {
      const casadi_real binv = 1.0 / beta;
      casadi_int k;
      /* V_0 = r / beta and, for the forward difference, the point U + h M^-1 V_0 of the first product. */
      qe_scale_shift(s->V, s->r, binv, use_ad ? 0 : s->Ut, U, h, s->minv, n);
      for (k = 0; k <= kmax; ++k) s->g[k] = 0.0;
      s->g[0] = beta;
      for (k = 0; k < kmax; ++k) {
        casadi_real* vk1 = s->V + (k + 1) * n;
        casadi_real* Hk = s->H + k * ld;
        casadi_real hnext, den;
        /* vk1 = A M^-1 V_k, and its projection on V_0. */
        if (use_ad) {
          qe_mul(s->zv, s->minv, s->V + k * n, n);
          qe_jvp(c, s, N, U, ps, u->uprev, u->eps, u->delta, u->delta0, u->scale, s->xs, s->lam, s->zv, 0, 0, 0, 0,
                 vk1);
          Hk[0] = qe_dot(vk1, s->V, n);
        } else {
          /* s->Ut = U + h M^-1 V_k was left by the pass that normalised V_k. */
          qe_residual(c, s, N, s->Ut, s->xsft, u->psS, s->ups, u->eps, u->delta_s, u->delta0_s, u->scale_s, vk1,
                      s->xt, s->lt, u->pcS);
          Hk[0] = qe_difference_dot(vk1, s->Fs, inv_h, s->V, n);
        }
        /* vk1 -= H_jk V_j, each subtraction fused with the next projection (the last with the norm). */
        for (j = 0; j < k; ++j) Hk[j + 1] = qe_axmy_dot(vk1, Hk[j], s->V + j * n, s->V + (j + 1) * n, n);
        hnext = sqrt(qe_axmy_nrm2(vk1, Hk[k], s->V + k * n, n));
        for (j = 0; j < k; ++j) { /* previous rotations */
          const casadi_real a = Hk[j], bb = Hk[j + 1];
          Hk[j] = s->cs[j] * a + s->sn[j] * bb;
          Hk[j + 1] = -s->sn[j] * a + s->cs[j] * bb;
        }
        den = sqrt(Hk[k] * Hk[k] + hnext * hnext);
        if (den == 0.0) { s->cs[k] = 1.0; s->sn[k] = 0.0; } else { s->cs[k] = Hk[k] / den; s->sn[k] = hnext / den; }
        Hk[k] = den;
        s->g[k + 1] = -s->sn[k] * s->g[k];
        s->g[k] = s->cs[k] * s->g[k];
        iters = k + 1;
        u->gres = fabs(s->g[k + 1]);
        if (!(hnext > 1e-14 * beta) || u->gres <= tol) break; /* lucky breakdown or converged */
        /* V_{k+1} = vk1 / hnext, with the point of the next product when there is one. */
        qe_scale_shift(vk1, vk1, 1.0 / hnext, (use_ad || k + 1 == kmax) ? 0 : s->Ut, U, h, s->minv, n);
      }
      /* Back substitution R y = g. */
      for (i = iters - 1; i >= 0; --i) {
        casadi_real acc = s->g[i], d;
        for (j = i + 1; j < iters; ++j) acc -= s->H[j * ld + i] * s->y[j];
        d = s->H[i * ld + i];
        s->y[i] = d != 0.0 ? acc / d : 0.0;
      }
      qe_add_combination(W, s->minv, s->V, s->y, iters, n, s->zv);
    }
  }
  u->iters = iters;
}

/* The iterate diverged: the auxiliary law at the measured state, clipped (the safe input if it is not
 * finite), flies while the iterate starts again from the safe input. */
static void qe_update_diverged(const qe_ctx* c, qe_ws* s, qe_upd* u) {
  const casadi_real* arg[QE_ARG];
  casadi_real* res[QE_RES];
  casadi_int i, j;
  arg[0] = u->x; arg[1] = u->z; arg[2] = c->ps; arg[3] = c->pg; res[0] = s->ua; res[1] = s->zd; res[2] = &u->Vv;
  qe_aux(arg, res, s->ciw, s->cw, 0);
  qe_aux_clip(s->ua, u->usafe, u->zc);
  for (i = 0; i < u->n; ++i) { u->U[i] = u->usafe[i % QE_NU]; u->W[i] = 0.0; }
  for (j = 0; j < QE_NU; ++j) { c->out[QE_O_U + j] = u->zc[j]; c->out[QE_O_USTAR + j] = NAN; }
  c->out[QE_O_FALLBACK] = 3;
}

/* U <- the step s.Ut = U + dt Udot, with the fraction to the boundary: an input whose step would leave the
 * box moves only a fraction tau of its remaining distance, so the barrier never sees an iterate at the edge. */
static void qe_update_step(const qe_ctx* c, qe_ws* s, qe_upd* u) {
  const casadi_real tau = c->set[QE_S_TAU];
  casadi_real* U = u->U;
  casadi_int i;
  if (c->set[QE_S_BARRIER] != 0.0) {
    for (i = 0; i < u->n; i += QE_NU) {
      casadi_int jj;
      for (jj = 0; jj < QE_NU; ++jj) {
        const casadi_real lo = qe_umin[jj] + qe_margin[jj], hi = qe_umax[jj] - qe_margin[jj];
        casadi_real* ut = s->Ut + i + jj;
        if (*ut > hi) *ut = U[i + jj] + tau * (hi - U[i + jj]);
        else if (*ut < lo) *ut = U[i + jj] + tau * (lo - U[i + jj]);
        U[i + jj] = qe_clip(*ut, lo, hi);
      }
    }
  } else {
    qe_copy(U, s->Ut, u->n);
  }
}

/* The applied input: u* (the first stage, clipped) or, by the Lyapunov contraction check (Algorithm 2,
 * lines 9-10), the auxiliary law at the measured state (clipped: zc). */
static void qe_update_lyapunov(const qe_ctx* c, qe_ws* s, qe_upd* u) {
  const casadi_real* arg[QE_ARG];
  casadi_real* res[QE_RES];
  casadi_real* out = c->out;
  const int lyap = (int)c->set[QE_S_LYAPUNOV];
  casadi_real vdot_s = 0.0, vdot_z = 0.0;
  int use_aux = 0;
  casadi_int j;
  for (j = 0; j < QE_NU; ++j) s->us[j] = qe_clip(u->U[j], qe_umin[j], qe_umax[j]);
  /* The auxiliary law and V-dot at u* and at zc in one call. */
  arg[0] = u->x; arg[1] = u->z; arg[2] = s->us; arg[3] = c->ps; arg[4] = c->pg;
  res[0] = s->ua; res[1] = s->zd; res[2] = &u->Vv; res[3] = &vdot_s; res[4] = &vdot_z;
  qe_lyap(arg, res, s->ciw, s->cw, 0);
#if QE_HAS_AUX
  if (qe_aux_clip(s->ua, u->usafe, u->zc)) {
    /* zc is the safe input: V-dot there instead of at the clipped law. */
    arg[2] = u->zc; res[0] = &vdot_z;
    qe_vdot(arg, res, s->ciw, s->cw, 0);
  }
  if (lyap == 1 || (lyap == 2 && u->Vv > c->set[QE_S_VMIN])) use_aux = vdot_s > vdot_z;
#else
  qe_aux_clip(s->ua, u->usafe, u->zc);
  vdot_s = vdot_z = 0.0;
  (void)lyap;
#endif
  for (j = 0; j < QE_NU; ++j) {
    out[QE_O_USTAR + j] = s->us[j];
    out[QE_O_U + j] = use_aux ? u->zc[j] : s->us[j];
  }
  out[QE_O_FALLBACK] = use_aux ? 1 : 0;
  out[QE_O_V] = u->Vv;
  out[QE_O_VDOT_STAR] = vdot_s;
  out[QE_O_VDOT_AUX] = vdot_z;
}

/* Outputs: the auxiliary law, the previous input for the next update, the aux law's state (which runs
 * whichever law flies), the GMRES iterations and residual. */
static void qe_update_outputs(const qe_ctx* c, const qe_ws* s, qe_upd* u) {
  casadi_real* out = c->out;
  casadi_int j;
  for (j = 0; j < QE_NU; ++j) {
    out[QE_O_UAUX + j] = u->zc[j];
    u->uprev[j] = out[QE_O_U + j];
  }
  for (j = 0; j < QE_NZ; ++j) u->z[j] += s->zd[j] * u->dt;
  out[QE_O_ITERS] = (casadi_real)u->iters;
  out[QE_O_GMRES_RES] = u->gres;
}

/* One control update from in = [t, x]; the state st is advanced, the outputs written to out. */
CASADI_SYMBOL_EXPORT int qe_update(const qe_ctx* c) {
#ifdef QM_WITH_CLOCK
  struct timespec t_start, t_end;
  clock_gettime(CLOCK_MONOTONIC, &t_start);
#endif
  qe_ws s;
  qe_upd u;
  int diverged;
  qe_update_prepare(c, &s, &u);
  if (!(isfinite(u.t) && qe_finite(u.x, QE_NX))) {
    qe_update_nonfinite(c, &u);
  } else {
    diverged = qe_update_residual(c, &s, &u);
    if (!diverged) {
      qe_update_rhs(c, &s, &u);
      qe_update_preconditioner(c, &s, &u);
      qe_update_gmres(c, &s, &u);
      {
        casadi_int i;
        for (i = 0; i < u.n; ++i) s.Ut[i] = u.U[i] + u.dt * u.W[i];
      }
      if (!qe_finite(s.Ut, u.n)) diverged = 1;
    }
    if (diverged) {
      qe_update_diverged(c, &s, &u);
    } else {
      qe_update_step(c, &s, &u);
      qe_update_lyapunov(c, &s, &u);
    }
    qe_update_outputs(c, &s, &u);
  }
#ifdef QM_WITH_CLOCK
  clock_gettime(CLOCK_MONOTONIC, &t_end);
  c->out[QE_O_KERNEL_NS] = (casadi_real)(t_end.tv_sec - t_start.tv_sec) * 1e9 + (casadi_real)(t_end.tv_nsec - t_start.tv_nsec);
#endif
  return 0;
}

/* Sizes and layout indices for a capacity (nmax, kmax), for callers that allocate at run time. */
CASADI_SYMBOL_EXPORT long long qe_layout(long long which, long long nmax, long long kmax) {
  switch (which) {
    case 0: return QE_S_SIZE;
    case 1: return QE_I_SIZE;
    case 2: return QE_ST_SIZE(nmax);
    case 3: return QE_O_SIZE;
    case 4: return QE_WORK_SIZE(nmax, kmax);
    case 5: return QE_IWORK_SIZE(nmax);
    case 6: return QE_ST_W(nmax);
    case 7: return QE_ST_UPREV(nmax);
    case 8: return QE_ST_Z(nmax);
    case 9: return QE_ST_EPS(nmax);
    case 10: return QE_ST_COUNT(nmax);
    case 11: return QE_ST_D0(nmax);
    case 12: return (long long)sizeof(qe_ctx);
    default: return -1;
  }
}
