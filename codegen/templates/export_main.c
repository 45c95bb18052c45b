//@ Template: main.c body of a general export: the closed loop against the description's own model.
//@ @name@ markers are filled by quadmpc.engine.export_c.fill; these //@ lines are dropped.

/* ---- example closed loop ------------------------------------------------ */

/* Stage parameters of every update of this flight (row k: stages 0..N at t_k + i*delta). */
static const double example_p_stage[@N_TABLE@] = @TABLE@;

/* The plant: the description's own model x' = f(x, u, p_stage row 0, p_global),
 * classical RK4 with @SUBSTEPS@ steps per period, the input held. */
static void plant_rhs(const double* x, const double* u, const double* ps, const double* pg, double* dx) {
  const casadi_real* arg[@SZ_ARG@];
  casadi_real* res[@SZ_RES@];
  casadi_int iw[@SZ_IW@];
  casadi_real w[@SZ_W@];
  arg[0] = x; arg[1] = u; arg[2] = ps; arg[3] = pg;
  res[0] = dx;
  example_f(arg, res, iw, w, 0);
}

static void plant_period(double* x, const double* u, const double* ps, const double* pg) {
  const double h = @DT@ / @SUBSTEPS@;
  double k1[@NX@], k2[@NX@], k3[@NX@], k4[@NX@], xs[@NX@];
  int s, j;
  for (s = 0; s < @SUBSTEPS@; ++s) {
    plant_rhs(x, u, ps, pg, k1);
    for (j = 0; j < @NX@; ++j) xs[j] = x[j] + (h / 2) * k1[j];
    plant_rhs(xs, u, ps, pg, k2);
    for (j = 0; j < @NX@; ++j) xs[j] = x[j] + (h / 2) * k2[j];
    plant_rhs(xs, u, ps, pg, k3);
    for (j = 0; j < @NX@; ++j) xs[j] = x[j] + h * k3[j];
    plant_rhs(xs, u, ps, pg, k4);
    for (j = 0; j < @NX@; ++j) x[j] = x[j] + (h / 6) * (k1[j] + 2 * k2[j] + 2 * k3[j] + k4[j]);
  }
}

int main(int argc, char** argv) {
  static @prefix@_t ctrl; /* @PREFIX@_SIZEOF bytes; any storage the caller likes */
  static @prefix@_real ps[@N_PS_BUF@];
  const double pg[@N_PG_BUF@] = @P_GLOBAL@;
  @prefix@_status_t st;
  double x[@NX@] = @X0@;
  double u[@NU@];
  @prefix@_real xr[@NX@], ur[@NU@];
  const double dt = @DT@;
  long steps = @STEPS@, k;
  int j;
  if (argc > 1) steps = strtol(argv[1], 0, 10);
  if (steps > @STEPS@) steps = @STEPS@; /* the table of stage parameters covers this flight */
  if (@prefix@_init(&ctrl) != 0) { fprintf(stderr, "@prefix@_init failed\n"); return 1; }
  for (j = 0; j < @NX@; ++j) xr[j] = (@prefix@_real)x[j];
  for (j = 0; j < @N_PS@; ++j) ps[j] = (@prefix@_real)example_p_stage[j];
  if (@prefix@_reset(&ctrl, 0, xr, ps, &st) < 0) { fprintf(stderr, "@prefix@_reset failed\n"); return 1; }
  printf("# reset: %d Newton iterations, ||F|| = %g, converged %d\n", st.newton_iterations,
         (double)st.newton_residual, st.newton_converged);
  printf("# k t x[@NX@] u[@NU@] fallback residual iterations\n");
  for (k = 0; k < steps; ++k) {
    const double t = k * dt;
    for (j = 0; j < @NX@; ++j) xr[j] = (@prefix@_real)x[j];
    for (j = 0; j < @N_PS@; ++j) ps[j] = (@prefix@_real)example_p_stage[k * @N_PS@ + j];
    @prefix@_update(&ctrl, (@prefix@_real)t, xr, ps, ur, &st);
    for (j = 0; j < @NU@; ++j) u[j] = (double)ur[j];
    printf("%ld @FMT@ @X_FMT@ @U_FMT@ %d @FMT@ %d\n", k, t, @X_ARGS@, @U_ARGS@, st.fallback,
           (double)st.residual, st.iterations);
    plant_period(x, u, example_p_stage + k * @N_PS@, pg);
  }
  return 0;
}
