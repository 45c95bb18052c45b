//@ Template: the API of an export, appended after the engine's loops (quadmpc.engine.export_c.api_c).
//@ @name@ markers are filled by quadmpc.engine.export_c.fill; these //@ lines are dropped.

/* ======================================================================= */
/* Exported API (@prefix@.h). Every buffer is a slice of the caller's @prefix@_t.      */

#define @PREFIX@_NMAX_ @NMAX@
#define @PREFIX@_KMAX_ @KMAX@
#define @PREFIX@_O_SET_ 0
#define @PREFIX@_O_IN_ (@PREFIX@_O_SET_ + QE_S_SIZE)
#define @PREFIX@_O_PG_ (@PREFIX@_O_IN_ + QE_I_SIZE)
#define @PREFIX@_O_ST_ (@PREFIX@_O_PG_ + QE_NPG)
#define @PREFIX@_O_OUT_ (@PREFIX@_O_ST_ + QE_ST_SIZE(@PREFIX@_NMAX_))
#define @PREFIX@_O_W_ (@PREFIX@_O_OUT_ + QE_O_SIZE)
#define @PREFIX@_O_END_ (@PREFIX@_O_W_ + QE_WORK_SIZE(@PREFIX@_NMAX_, @PREFIX@_KMAX_))

/* Compile-time proofs that the header's sizes are the engine's (a negative array size otherwise). */
typedef char @prefix@_check_reals_[(@PREFIX@_O_END_ == @PREFIX@_NREAL_) ? 1 : -1];
typedef char @prefix@_check_ints_[(QE_IWORK_SIZE(@PREFIX@_NMAX_) == @PREFIX@_NINT_) ? 1 : -1];
typedef char @prefix@_check_sizeof_[(sizeof(@prefix@_t) == @PREFIX@_SIZEOF) ? 1 : -1];
typedef char @prefix@_check_dims_[(QE_NX == @PREFIX@_NX && QE_NU == @PREFIX@_NU && QE_NPS == @PREFIX@_NP_STAGE && QE_NPG == @PREFIX@_NP_GLOBAL) ? 1 : -1];

/* The settings of the exported configuration (the Python engine's settings vector). */
static const casadi_real @prefix@_settings_[QE_S_SIZE] = @SETTINGS@;
/* Default global parameters. */
static const casadi_real @prefix@_p_global_[QE_NPG] = @P_GLOBAL@;

static void @prefix@_ctx_(@prefix@_t* c, const @prefix@_real* p_stage, qe_ctx* q) {
  casadi_real* r = c->r_;
  q->set = r + @PREFIX@_O_SET_;
  q->in = r + @PREFIX@_O_IN_;
  q->ps = p_stage;
  q->psd = 0;
  q->pg = r + @PREFIX@_O_PG_;
  q->st = r + @PREFIX@_O_ST_;
  q->out = r + @PREFIX@_O_OUT_;
  q->w = r + @PREFIX@_O_W_;
  q->iw = c->i_;
  q->nmax = @PREFIX@_NMAX_;
  q->kmax = @PREFIX@_KMAX_;
  q->prog = 0; /* the caller fills the stage parameters */
  q->pconst = 0;
  q->pwork = 0;
}

static void @prefix@_status_(const casadi_real* out, @prefix@_status_t* s) {
  int j;
  if (!s) return;
  for (j = 0; j < QE_NU; ++j) {
    s->u_star[j] = out[QE_O_USTAR + j];
    s->u_aux[j] = out[QE_O_UAUX + j];
  }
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
}

int @prefix@_init(@prefix@_t* c) {
  int i;
  if (!c) return -1;
  for (i = 0; i < @PREFIX@_NREAL_; ++i) c->r_[i] = 0;
  for (i = 0; i < @PREFIX@_NINT_; ++i) c->i_[i] = 0;
  for (i = 0; i < QE_S_SIZE; ++i) c->r_[@PREFIX@_O_SET_ + i] = @prefix@_settings_[i];
  for (i = 0; i < QE_NPG; ++i) c->r_[@PREFIX@_O_PG_ + i] = @prefix@_p_global_[i];
  return 0;
}

int @prefix@_set_global(@prefix@_t* c, const @prefix@_real* p_global) {
  int i;
  if (!c || !p_global) return -1;
  for (i = 0; i < QE_NPG; ++i) if (!isfinite(p_global[i])) return -1;
  for (i = 0; i < QE_NPG; ++i) c->r_[@PREFIX@_O_PG_ + i] = p_global[i];
  return 0;
}

int @prefix@_reset(@prefix@_t* c, @prefix@_real t0, const @prefix@_real* x0, const @prefix@_real* p_stage, @prefix@_status_t* status) {
  qe_ctx q;
  casadi_real usafe[QE_NU], err;
  const casadi_real* arg[QE_ARG];
  casadi_real* res[QE_RES];
  casadi_int i, j;
  const casadi_int nm = @PREFIX@_NMAX_;
  casadi_real* in;
  int r;
  if (!c || !x0 || !p_stage || !isfinite(t0)) return -1;
  in = c->r_ + @PREFIX@_O_IN_;
  for (j = 0; j < QE_NX; ++j) if (!isfinite(x0[j])) return -1;
  @prefix@_ctx_(c, p_stage, &q);
  for (i = 0; i < QE_ST_SIZE(@PREFIX@_NMAX_); ++i) q.st[i] = 0;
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
  @prefix@_status_(q.out, status);
  return r;
}

int @prefix@_update(@prefix@_t* c, @prefix@_real t, const @prefix@_real* x, const @prefix@_real* p_stage, @prefix@_real* u, @prefix@_status_t* status) {
  qe_ctx q;
  casadi_real* in;
  int j;
  if (!c || !x || !p_stage || !u) return -1;
  in = c->r_ + @PREFIX@_O_IN_;
  @prefix@_ctx_(c, p_stage, &q);
  in[0] = t;
  for (j = 0; j < QE_NX; ++j) in[1 + j] = x[j];
  qe_update(&q);
  for (j = 0; j < QE_NU; ++j) u[j] = q.out[QE_O_U + j];
  @prefix@_status_(q.out, status);
  return 0;
}
