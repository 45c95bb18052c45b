//@ Template: quadrotor example main.c body: the closed loop against a C copy of the point-mass plant.
//@ @name@ markers are filled by quadmpc.engine.export_c.fill; these //@ lines are dropped.

/* ---- example closed loop ------------------------------------------------ */

/* Per-stage parameters of stage i at t + i*delta: the reference sample. */
static void example_stage_parameters(double t, double delta, @prefix@_real* p_stage) {
  const casadi_real* arg[@SZ_ARG@];
  casadi_real* res[@SZ_RES@];
  casadi_int iw[@SZ_IW@];
  casadi_real w[@SZ_W@];
  casadi_real ti, row[@PREFIX@_NP_STAGE];
  int i, j;
  arg[0] = &ti;
  res[0] = row;
  for (i = 0; i <= @PREFIX@_N; ++i) {
    ti = (casadi_real)(t + i * delta);
    example_stage(arg, res, iw, w, 0);
    for (j = 0; j < @PREFIX@_NP_STAGE; ++j) p_stage[i * @PREFIX@_NP_STAGE + j] = (@prefix@_real)row[j];
  }
}

/* The point-mass plant p' = v, v' = u/m - g e3 (quadmpc.quadrotor.plants.PointMassPlant
 * without disturbances): classical RK4 with the input held over the period. */
static void plant_rhs(const double* x, const double* u, double* dx) {
  const double m = @MASS@, g = @GRAVITY@;
  dx[0] = x[3]; dx[1] = x[4]; dx[2] = x[5];
  dx[3] = u[0] / m; dx[4] = u[1] / m; dx[5] = u[2] / m - g;
}

static void plant_period(double* x, const double* u) {
  const double h = @DT@ / @INNER_STEPS@;
  double k1[6], k2[6], k3[6], k4[6], xs[6];
  int s, j;
  for (s = 0; s < @INNER_STEPS@; ++s) {
    plant_rhs(x, u, k1);
    for (j = 0; j < 6; ++j) xs[j] = x[j] + (h / 2) * k1[j];
    plant_rhs(xs, u, k2);
    for (j = 0; j < 6; ++j) xs[j] = x[j] + (h / 2) * k2[j];
    plant_rhs(xs, u, k3);
    for (j = 0; j < 6; ++j) xs[j] = x[j] + h * k3[j];
    plant_rhs(xs, u, k4);
    for (j = 0; j < 6; ++j) x[j] = x[j] + (h / 6) * (k1[j] + 2 * k2[j] + 2 * k3[j] + k4[j]);
  }
}

int main(int argc, char** argv) {
  static @prefix@_t ctrl; /* @PREFIX@_SIZEOF bytes; any storage the caller likes */
  static @prefix@_real p_stage[(@PREFIX@_N + 1) * @PREFIX@_NP_STAGE];
  @prefix@_status_t st;
  double x[6] = {@X0@};
  double u[3];
  @prefix@_real xr[6], ur[3];
  const double dt = @DT@, t0 = @T0@, delta = @DELTA@;
  long steps = @STEPS@, k;
  int j;
  if (argc > 1) steps = strtol(argv[1], 0, 10);
  if (@prefix@_init(&ctrl) != 0) { fprintf(stderr, "@prefix@_init failed\n"); return 1; }
  for (j = 0; j < 6; ++j) xr[j] = (@prefix@_real)x[j];
  example_stage_parameters(t0, delta, p_stage);
  if (@prefix@_reset(&ctrl, (@prefix@_real)t0, xr, p_stage, &st) < 0) { fprintf(stderr, "@prefix@_reset failed\n"); return 1; }
  printf("# reset: %d Newton iterations, ||F|| = %g, converged %d\n", st.newton_iterations,
         (double)st.newton_residual, st.newton_converged);
  printf("# k t px py pz vx vy vz ux uy uz fallback residual iterations\n");
  for (k = 0; k < steps; ++k) {
    const double t = t0 + k * dt;
    for (j = 0; j < 6; ++j) xr[j] = (@prefix@_real)x[j];
    example_stage_parameters(t, delta, p_stage);
    @prefix@_update(&ctrl, (@prefix@_real)t, xr, p_stage, ur, &st);
    for (j = 0; j < 3; ++j) u[j] = (double)ur[j];
    printf("%ld @FMT@ @FMT@ @FMT@ @FMT@ @FMT@ @FMT@ @FMT@ @FMT@ @FMT@ @FMT@ %d @FMT@ %d\n", k, t, x[0], x[1], x[2],
           x[3], x[4], x[5], u[0], u[1], u[2], st.fallback, (double)st.residual, st.iterations);
    plant_period(x, u);
  }
  return 0;
}
