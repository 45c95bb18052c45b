/*
 * quadmpc fused C/GMRES update: one call per control update.
 *
 * Appended after the CasADi-generated functions F, F_jvp, xdot and smc (same
 * translation unit, so the compiler may inline them). It performs the whole
 * update of SPEC §5: the residual, the continuation right-hand side, k_max
 * Arnoldi steps (modified Gram-Schmidt, Givens rotations), the small
 * triangular solve, U <- U + dt * Udot, the projection into the box, the
 * Lyapunov contraction check against zeta_aux and the safety fallbacks.
 * It allocates nothing: the caller passes every buffer.
 *
 * The Python driver (quadmpc/solvers/cgmres.py) implements the same
 * algorithm in numpy; the two must agree to 1e-9 relative.
 *
 * Required macros: QM_NU (= 3N), QM_NR (reference samples, 9N + 6).
 */
#include <math.h>
#include <string.h>
#include <time.h>

#if !defined(QM_NU) || !defined(QM_NR)
#error "QM_NU and QM_NR must be defined"
#endif

/* Settings vector layout (doubles); mirrored by SETTINGS_INDEX in cgmres.py. */
#define QS_DT 0
#define QS_ZETA 1
#define QS_FD_STEP 2
#define QS_GMRES_TOL 3
#define QS_MASS 4
#define QS_GRAVITY 5
#define QS_UMIN 6      /* 3 entries */
#define QS_UMAX 9      /* 3 entries */
#define QS_MARGIN 12   /* 3 entries */
#define QS_DIVERGE 15
#define QS_VMIN 16
#define QS_KMAX 17
#define QS_JVP_AD 18
#define QS_PREDICTOR 19
#define QS_LYAPUNOV 20 /* 0 off, 1 strict, 2 ball */
#define QS_BARRIER 21
#define QS_TAU 22
#define QS_PRECOND 23  /* 1: right Jacobi preconditioner diag(F_U) */
#define QS_DELTA 24    /* shooting interval, s */
#define QS_DGAIN 25    /* gain of the acceleration-bias estimate (0: off) */
#define QS_EXACT 26    /* 1: RK4 prediction (exact for a constant bias), 0: Euler */
#define QS_DEVCOST 27  /* 1: control cost on u - m(a_r + g e3) */
#define QS_DELTA0 28   /* first interval delta_0, s (= QS_DELTA on the uniform grid) */
#define QS_SIZE 29

/* State vector layout: U (NU) | W = Udot (NU) | u_prev (3) | c (3) | eps (1) | D0 (NU).
 * D0 is diag(F_U) without the barrier, set at reset (constant for the
 * linear prediction model); the barrier's exact diagonal is added here. */
#define QX_U 0
#define QX_W (QM_NU)
#define QX_UPREV (2 * QM_NU)
#define QX_C (2 * QM_NU + 3)
#define QX_EPS (2 * QM_NU + 6)
#define QX_D0 (2 * QM_NU + 7)
#define QX_DHAT (3 * QM_NU + 7)     /* acceleration-bias estimate (3), m/s^2 */
#define QX_XPREV (3 * QM_NU + 10)   /* previous measured state (6) */
#define QX_HAVEPREV (3 * QM_NU + 16)
#define QX_SIZE (3 * QM_NU + 17)

/* Output layout. */
#define QO_U 0          /* applied input (3) */
#define QO_USTAR 3      /* C/GMRES input (3) */
#define QO_ZETA 6       /* zeta_aux, clipped (3) */
#define QO_RES 9        /* ||F|| at the start of the update */
#define QO_ITERS 10
#define QO_GMRES_RES 11 /* GMRES residual estimate */
#define QO_FALLBACK 12  /* 0 none, 1 Lyapunov, 2 non-finite input, 3 diverged */
#define QO_V 13
#define QO_VDOT_STAR 14
#define QO_VDOT_ZETA 15
#define QO_KERNEL_NS 16
#define QO_ERR 17       /* ||p - p_r|| */
#define QO_SIZE 18

#define QM_K (QM_NU)

typedef struct {
  const casadi_real* arg[32];
  casadi_real* res[32];
} qm_io;

/* Scratch layout (doubles): CasADi work | F0 | Fs | b | r | tmp | Ut | xs | V | H | cs | sn | g | y */
static casadi_int qm_casadi_w(void) {
  casadi_int a, r, iw, w, best = 0;
  F_r_work(&a, &r, &iw, &w); if (w > best) best = w;
  F_r_jvp_work(&a, &r, &iw, &w); if (w > best) best = w;
  ref_work(&a, &r, &iw, &w); if (w > best) best = w;
  ref_dot_work(&a, &r, &iw, &w); if (w > best) best = w;
  xdot_work(&a, &r, &iw, &w); if (w > best) best = w;
  smc_work(&a, &r, &iw, &w); if (w > best) best = w;
  return best;
}

static casadi_int qm_casadi_iw(void) {
  casadi_int a, r, iw, w, best = 0;
  F_r_work(&a, &r, &iw, &w); if (iw > best) best = iw;
  F_r_jvp_work(&a, &r, &iw, &w); if (iw > best) best = iw;
  ref_work(&a, &r, &iw, &w); if (iw > best) best = iw;
  ref_dot_work(&a, &r, &iw, &w); if (iw > best) best = iw;
  xdot_work(&a, &r, &iw, &w); if (iw > best) best = iw;
  smc_work(&a, &r, &iw, &w); if (iw > best) best = iw;
  return best;
}

CASADI_SYMBOL_EXPORT long long qm_work_size(void) {
  return (long long)(qm_casadi_w() + 8 * QM_NU + 6 + 3 * QM_NR + (QM_K + 1) * QM_NU + (QM_K + 1) * QM_K + 2 * QM_K + 2 * (QM_K + 1));
}
CASADI_SYMBOL_EXPORT long long qm_iwork_size(void) { return (long long)(qm_casadi_iw() + 1); }
CASADI_SYMBOL_EXPORT long long qm_nu(void) { return QM_NU; }
CASADI_SYMBOL_EXPORT long long qm_layout(long long which) {
  switch (which) {
    case 0: return QS_SIZE;
    case 1: return QX_SIZE;
    case 2: return QO_SIZE;
    default: return -1;
  }
}

typedef struct {
  casadi_real* cw;
  casadi_int* iw;
  qm_io io;
} qm_ctx_t;

static void qm_F(qm_ctx_t* c, const double* U, const double* x, const double* R, const double* up, double eps,
                 double* out) {
  c->io.arg[0] = U; c->io.arg[1] = x; c->io.arg[2] = R; c->io.arg[3] = up; c->io.arg[4] = &eps;
  c->io.res[0] = out;
  F_r(c->io.arg, c->io.res, c->iw, c->cw, 0);
}

static void qm_jvp(qm_ctx_t* c, const double* U, const double* x, const double* R, const double* up, double eps,
                   const double* dU, const double* dx, const double* dR, const double* dup, double* out) {
  c->io.arg[0] = U; c->io.arg[1] = x; c->io.arg[2] = R; c->io.arg[3] = up; c->io.arg[4] = &eps;
  c->io.arg[5] = dU; c->io.arg[6] = dx; c->io.arg[7] = dR; c->io.arg[8] = dup;
  c->io.res[0] = out;
  F_r_jvp(c->io.arg, c->io.res, c->iw, c->cw, 0);
}

/* Four interleaved partial sums: four independent add chains instead of one
 * (the update is latency-bound). quadmpc.solvers.gmres.seq_dot sums in
 * exactly this order, so the Python driver agrees to rounding. */
static double qm_dot(const double* a, const double* b, int n) {
  double s0 = 0.0, s1 = 0.0, s2 = 0.0, s3 = 0.0;
  int i = 0;
  for (; i + 4 <= n; i += 4) {
    s0 += a[i] * b[i];
    s1 += a[i + 1] * b[i + 1];
    s2 += a[i + 2] * b[i + 2];
    s3 += a[i + 3] * b[i + 3];
  }
  for (; i < n; ++i) s0 += a[i] * b[i];
  return (s0 + s1) + (s2 + s3);
}

static int qm_finite(const double* a, int n) {
  for (int i = 0; i < n; ++i) if (!isfinite(a[i])) return 0;
  return 1;
}

static double qm_clip(double v, double lo, double hi) { return v < lo ? lo : (v > hi ? hi : v); }

/*
 * One control update.
 *   set: settings (QS_SIZE), in: [t, x(6)], st: state (QX_SIZE, updated),
 *   out: outputs (QO_SIZE), w / iw: scratch of qm_work_size() / qm_iwork_size().
 */
CASADI_SYMBOL_EXPORT int qm_update(const double* set, const double* in, double* st, double* out,
                                   double* w, casadi_int* iw) {
  struct timespec t_start, t_end;
  clock_gettime(CLOCK_MONOTONIC, &t_start);
  const int n = QM_NU;
  const double dt = set[QS_DT], zeta = set[QS_ZETA], h = set[QS_FD_STEP];
  const double m = set[QS_MASS], g0 = set[QS_GRAVITY];
  const double* umin = set + QS_UMIN;
  const double* umax = set + QS_UMAX;
  const double* margin = set + QS_MARGIN;
  int kmax = (int)set[QS_KMAX];
  if (kmax > QM_K) kmax = QM_K;
  if (kmax < 1) kmax = 1;
  const int use_ad = set[QS_JVP_AD] != 0.0, predictor = set[QS_PREDICTOR] != 0.0;
  const int lyap = (int)set[QS_LYAPUNOV], barrier = set[QS_BARRIER] != 0.0;
  const double t = in[0];
  const double* x = in + 1;
  double* U = st + QX_U;
  double* W = st + QX_W;
  double* uprev = st + QX_UPREV;
  double* cint = st + QX_C;
  const double eps = st[QX_EPS];
  const double* D0 = st + QX_D0;

  qm_ctx_t c;
  c.cw = w;
  c.iw = iw;
  double* p = w + qm_casadi_w();
  double* F0 = p; p += n;
  double* Fs = p; p += n;
  double* b = p; p += n;
  double* r = p; p += n;
  double* tmp = p; p += n;
  double* Ut = p; p += n;
  double* minv = p; p += n;
  double* zv = p; p += n;
  double* xs = p; p += 6;
  double* R = p; p += QM_NR;
  double* Rd = p; p += QM_NR;
  double* Rs = p; p += QM_NR;
  double* V = p; p += (QM_K + 1) * n;
  double* H = p; p += (QM_K + 1) * QM_K; /* column-major, leading dimension K+1 */
  double* cs = p; p += QM_K;
  double* sn = p; p += QM_K;
  double* gv = p; p += QM_K + 1;
  double* y = p; p += QM_K + 1;

  memset(out, 0, sizeof(double) * QO_SIZE);
  const double hover[3] = {qm_clip(0.0, umin[0], umax[0]), qm_clip(0.0, umin[1], umax[1]),
                           qm_clip(m * g0, umin[2], umax[2])};

  int finite_in = isfinite(t) && qm_finite(x, 6);
  if (!finite_in) {
    /* No trustworthy state: neither the NMPC nor zeta_aux can be evaluated. */
    for (int j = 0; j < 3; ++j) { out[QO_U + j] = hover[j]; uprev[j] = hover[j]; }
    st[QX_HAVEPREV] = 0.0; /* the next estimate needs two good measurements */
    out[QO_FALLBACK] = 2;
    out[QO_RES] = NAN;
    out[QO_ERR] = NAN;
    goto done;
  }

  /* zeta_aux and the sliding variable at the measured state. */
  double zraw[3], s[3], unom[3], ar[3], e1[3];
  c.io.arg[0] = x; c.io.arg[1] = &t; c.io.arg[2] = cint;
  c.io.res[0] = zraw; c.io.res[1] = s; c.io.res[2] = unom; c.io.res[3] = ar; c.io.res[4] = e1;
  smc(c.io.arg, c.io.res, c.iw, c.cw, 0);
  double zc[3];
  for (int j = 0; j < 3; ++j) zc[j] = qm_clip(zraw[j], umin[j], umax[j]);
  if (!qm_finite(zc, 3)) for (int j = 0; j < 3; ++j) zc[j] = hover[j];
  out[QO_ERR] = sqrt(qm_dot(e1, e1, 3));

  /* Offset-free prediction (beyond the paper): a constant acceleration bias
   * d, estimated from the last period's velocity prediction error, enters the
   * model v' = u/m - g e3 + d. The model being linear, that is exactly the
   * unbiased OCP with the reference moved by the bias response (and u_r by
   * -m d), so only the samples R change. */
  double* dhat = st + QX_DHAT;
  double* xprev = st + QX_XPREV;
  const double dgain = set[QS_DGAIN];
  if (dgain > 0.0) {
    if (st[QX_HAVEPREV] != 0.0) {
      for (int j = 0; j < 3; ++j) {
        double ainn = (x[3 + j] - xprev[3 + j]) / dt - (uprev[j] / m - (j == 2 ? g0 : 0.0));
        if (isfinite(ainn)) dhat[j] += dgain * (ainn - dhat[j]);
      }
    }
    for (int j = 0; j < 6; ++j) xprev[j] = x[j];
    st[QX_HAVEPREV] = 1.0;
  }

  /* Reference samples once per update, then the residual. */
  c.io.arg[0] = &t; c.io.res[0] = R;
  ref(c.io.arg, c.io.res, c.iw, c.cw, 0);
  if (dgain != 0.0) { /* > 0: the estimate above; < 0: d-hat set from outside (set_disturbance) */
    const double delta = set[QS_DELTA];
    const double delta0 = set[QS_DELTA0];
    const int uniform = delta0 == delta;
    const int nst = QM_NU / 3;
    for (int i = 0; i <= nst; ++i) {
      /* Time offset T_i of stage i and the bias response (as bias_response() in cgmres.py). */
      double ti = uniform ? i * delta : (i == 0 ? 0.0 : delta0 + (i - 1) * delta);
      double dp;
      if (set[QS_EXACT] != 0.0) dp = 0.5 * ti * ti;
      else if (uniform) dp = 0.5 * delta * delta * i * (i - 1);
      else dp = i == 0 ? 0.0 : delta * ((i - 1) * delta0 + 0.5 * delta * (i - 1) * (i - 2));
      for (int j = 0; j < 3; ++j) {
        R[6 * i + j] -= dp * dhat[j];
        R[6 * i + 3 + j] -= ti * dhat[j];
      }
    }
    if (set[QS_DEVCOST] != 0.0)
      for (int i = 0; i < nst; ++i)
        for (int j = 0; j < 3; ++j) R[6 * (nst + 1) + 3 * i + j] -= m * dhat[j];
  }
  qm_F(&c, U, x, R, uprev, eps, F0);
  double fnorm = sqrt(qm_dot(F0, F0, n));
  out[QO_RES] = fnorm;
  int diverged = !isfinite(fnorm) || fnorm > set[QS_DIVERGE];
  int iters = 0;
  double gres = 0.0;
  double xd[6] = {0, 0, 0, 0, 0, 0}, upd[3] = {0, 0, 0};
  if (!diverged) {
    if (predictor) {
      c.io.arg[0] = x; c.io.arg[1] = U; c.io.res[0] = xd;
      xdot(c.io.arg, c.io.res, c.iw, c.cw, 0);
      for (int j = 0; j < 3; ++j) upd[j] = (U[j] - uprev[j]) / dt;
      c.io.arg[0] = &t; c.io.res[0] = Rd;
      ref_dot(c.io.arg, c.io.res, c.iw, c.cw, 0);
    } else {
      for (int i = 0; i < QM_NR; ++i) Rd[i] = 0.0;
    }
    const double tdot = predictor ? 1.0 : 0.0;
    double ups[3];
    if (use_ad) {
      if (predictor) {
        for (int i = 0; i < n; ++i) tmp[i] = 0.0;
        qm_jvp(&c, U, x, R, uprev, eps, tmp, xd, Rd, upd, b);
        for (int i = 0; i < n; ++i) b[i] = -zeta * F0[i] - b[i];
      } else {
        for (int i = 0; i < n; ++i) b[i] = -zeta * F0[i];
      }
    } else {
      /* The paper's FDGMRES: products at the point shifted along the parameters. */
      for (int j = 0; j < 6; ++j) xs[j] = x[j] + h * xd[j];
      for (int j = 0; j < 3; ++j) ups[j] = uprev[j] + h * upd[j];
      if (predictor) for (int i = 0; i < QM_NR; ++i) Rs[i] = R[i] + h * tdot * Rd[i];
      else memcpy(Rs, R, sizeof(double) * QM_NR);
      if (predictor) {
        qm_F(&c, U, xs, Rs, ups, eps, Fs);
        for (int i = 0; i < n; ++i) b[i] = -zeta * F0[i] - (Fs[i] - F0[i]) / h;
      } else {
        memcpy(Fs, F0, sizeof(double) * n);
        for (int i = 0; i < n; ++i) b[i] = -zeta * F0[i];
      }
    }
    static const double zero6[6] = {0, 0, 0, 0, 0, 0};
    if (use_ad) for (int i = 0; i < QM_NR; ++i) Rs[i] = 0.0; /* dR of the matrix-vector products */

#define QM_MATVEC(vin, vout)                                                       \
    do {                                                                           \
      if (use_ad) {                                                                \
        qm_jvp(&c, U, x, R, uprev, eps, (vin), zero6, Rs, zero6, (vout));         \
      } else {                                                                     \
        for (int i_ = 0; i_ < n; ++i_) Ut[i_] = U[i_] + h * (vin)[i_];             \
        qm_F(&c, Ut, xs, Rs, ups, eps, (vout));                                    \
        for (int i_ = 0; i_ < n; ++i_) (vout)[i_] = ((vout)[i_] - Fs[i_]) / h;     \
      }                                                                            \
    } while (0)

    /* Right preconditioner M^-1 (identity unless QS_PRECOND). */
    if (set[QS_PRECOND] != 0.0) {
      for (int i = 0; i < n; ++i) {
        int j = i % 3;
        double mm = D0[i];
        if (barrier) {
          /* the barrier is weighted by the interval of its stage */
          const double de = (i < 3 ? set[QS_DELTA0] : set[QS_DELTA]) * eps;
          double a = U[i] - umin[j], bb = umax[j] - U[i];
          mm += de * (1.0 / (a * a) + 1.0 / (bb * bb));
        }
        minv[i] = mm > 0.0 ? 1.0 / mm : 1.0;
      }
    } else {
      for (int i = 0; i < n; ++i) minv[i] = 1.0;
    }

    /* GMRES(kmax) warm-started from the previous Udot, on A M^-1. */
    QM_MATVEC(W, r);
    for (int i = 0; i < n; ++i) r[i] = b[i] - r[i];
    double beta = sqrt(qm_dot(r, r, n));
    const double bnorm = sqrt(qm_dot(b, b, n));
    const double tol = set[QS_GMRES_TOL] * (bnorm > 0.0 ? bnorm : 1.0);
    gres = beta;
    if (isfinite(beta) && beta > 0.0) {
      const double binv = 1.0 / beta;
      for (int i = 0; i < n; ++i) V[i] = r[i] * binv;
      for (int k = 0; k <= kmax; ++k) gv[k] = 0.0;
      gv[0] = beta;
      int k;
      for (k = 0; k < kmax; ++k) {
        double* vk1 = V + (k + 1) * n;
        for (int i = 0; i < n; ++i) zv[i] = minv[i] * V[k * n + i];
        QM_MATVEC(zv, vk1);
        double* Hk = H + k * (QM_K + 1);
        for (int j = 0; j <= k; ++j) {
          Hk[j] = qm_dot(vk1, V + j * n, n);
          for (int i = 0; i < n; ++i) vk1[i] -= Hk[j] * V[j * n + i];
        }
        double hnext = sqrt(qm_dot(vk1, vk1, n));
        for (int j = 0; j < k; ++j) { /* previous rotations */
          double a = Hk[j], bb = Hk[j + 1];
          Hk[j] = cs[j] * a + sn[j] * bb;
          Hk[j + 1] = -sn[j] * a + cs[j] * bb;
        }
        double den = sqrt(Hk[k] * Hk[k] + hnext * hnext);
        if (den == 0.0) { cs[k] = 1.0; sn[k] = 0.0; } else { cs[k] = Hk[k] / den; sn[k] = hnext / den; }
        Hk[k] = den;
        gv[k + 1] = -sn[k] * gv[k];
        gv[k] = cs[k] * gv[k];
        iters = k + 1;
        gres = fabs(gv[k + 1]);
        if (!(hnext > 1e-14 * beta) || gres <= tol) break; /* lucky breakdown or converged */
        const double inv = 1.0 / hnext;
        for (int i = 0; i < n; ++i) vk1[i] *= inv;
      }
      /* Back substitution R y = g. */
      for (int i = iters - 1; i >= 0; --i) {
        double acc = gv[i];
        for (int j = i + 1; j < iters; ++j) acc -= H[j * (QM_K + 1) + i] * y[j];
        double d = H[i * (QM_K + 1) + i];
        y[i] = d != 0.0 ? acc / d : 0.0;
      }
      for (int i = 0; i < n; ++i) zv[i] = 0.0;
      for (int j = 0; j < iters; ++j)
        for (int i = 0; i < n; ++i) zv[i] += y[j] * V[j * n + i];
      for (int i = 0; i < n; ++i) W[i] += minv[i] * zv[i];
    }
#undef QM_MATVEC
    for (int i = 0; i < n; ++i) Ut[i] = U[i] + dt * W[i];
    if (!qm_finite(Ut, n)) diverged = 1;
  }

  if (diverged) {
    /* Start the iterate again from hover and let zeta_aux fly meanwhile. */
    for (int i = 0; i < n; ++i) { U[i] = hover[i % 3]; W[i] = 0.0; }
    for (int j = 0; j < 3; ++j) { out[QO_U + j] = zc[j]; out[QO_USTAR + j] = NAN; }
    out[QO_FALLBACK] = 3;
  } else {
    /* Fraction to the boundary: an input whose step would leave the box
     * moves only a fraction tau of its remaining distance, so the barrier
     * (and a forward difference around it) never sees an iterate at the edge. */
    const double tau = set[QS_TAU];
    for (int i = 0; i < n; ++i) {
      int j = i % 3;
      if (barrier) {
        double lo = umin[j] + margin[j], hi = umax[j] - margin[j];
        if (Ut[i] > hi) Ut[i] = U[i] + tau * (hi - U[i]);
        else if (Ut[i] < lo) Ut[i] = U[i] + tau * (lo - U[i]);
        U[i] = qm_clip(Ut[i], lo, hi);
      } else {
        U[i] = Ut[i];
      }
    }
    double ustar[3];
    for (int j = 0; j < 3; ++j) ustar[j] = qm_clip(U[j], umin[j], umax[j]);
    /* Lyapunov contraction check (Algorithm 2, lines 9-10): V = 0.5 s's, and
     * Vdot(u) = s' (u/m - g e3 - a_r - u_nom/m) is affine in u. */
    double vdot_s = 0.0, vdot_z = 0.0;
    for (int j = 0; j < 3; ++j) {
      double base = -ar[j] - unom[j] / m - (j == 2 ? g0 : 0.0);
      vdot_s += s[j] * (ustar[j] / m + base);
      vdot_z += s[j] * (zc[j] / m + base);
    }
    double Vv = 0.5 * qm_dot(s, s, 3);
    int use_zeta = 0;
    if (lyap == 1 || (lyap == 2 && Vv > set[QS_VMIN])) use_zeta = vdot_s > vdot_z;
    for (int j = 0; j < 3; ++j) {
      out[QO_USTAR + j] = ustar[j];
      out[QO_U + j] = use_zeta ? zc[j] : ustar[j];
    }
    out[QO_FALLBACK] = use_zeta ? 1 : 0;
    out[QO_V] = Vv;
    out[QO_VDOT_STAR] = vdot_s;
    out[QO_VDOT_ZETA] = vdot_z;
  }
  for (int j = 0; j < 3; ++j) {
    out[QO_ZETA + j] = zc[j];
    uprev[j] = out[QO_U + j];
    cint[j] += unom[j] / m * dt; /* the sliding surface's integral runs whichever law flies */
  }
  out[QO_ITERS] = iters;
  out[QO_GMRES_RES] = gres;

done:
  clock_gettime(CLOCK_MONOTONIC, &t_end);
  out[QO_KERNEL_NS] = (double)(t_end.tv_sec - t_start.tv_sec) * 1e9 + (double)(t_end.tv_nsec - t_start.tv_nsec);
  return 0;
}

/* One-argument entry point: ctx = {set, in, st, out, w, iw}. */
CASADI_SYMBOL_EXPORT int qm_update_ctx(void** ctx) {
  return qm_update((const double*)ctx[0], (const double*)ctx[1], (double*)ctx[2], (double*)ctx[3],
                   (double*)ctx[4], (casadi_int*)ctx[5]);
}
