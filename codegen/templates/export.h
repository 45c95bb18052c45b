//@ Template: the header <prefix>.h of an export (quadmpc.engine.export_c.header).
//@ @name@ markers are filled by quadmpc.engine.export_c.fill; these //@ lines are dropped.
/*
 * @prefix@.h - @ABOUT@
 * Exported by quadmpc (`quadmpc export`). C99; the controller (@prefix@.c) uses
 * only <math.h>, allocates nothing, never reads a clock and has no
 * file-scope mutable state: everything lives in the caller's @prefix@_t, so any
 * number of controllers can run side by side (one @prefix@_t each).
 *
 * Typical use (one update every @PREFIX@_DT seconds):
 *
 *   static @prefix@_t ctrl;                       @SIZEOF@ bytes (@PREFIX@_SIZEOF)
 *   @prefix@_init(&ctrl);
 *   fill p_stage (rows i = 0..@PREFIX@_N for the times t0 + i*@PREFIX@_DELTA);
 *   @prefix@_reset(&ctrl, t0, x0, p_stage, 0);    initial solution (Newton along the barrier sequence)
 *   every period: fill p_stage for t, then
 *   @prefix@_update(&ctrl, t, x, p_stage, u, &status);   u is always finite and inside the input box
 *
 * Reentrant: the functions touch only the @prefix@_t passed to them.
 */
#ifndef @PREFIX@_H
#define @PREFIX@_H

#ifdef __cplusplus
extern "C" {
#endif

/* Real type of every argument and of the controller's arithmetic. */
typedef @REAL@ @prefix@_real;

#define @PREFIX@_NX @NX@              /* state size */
#define @PREFIX@_NU @NU@              /* input size */
#define @PREFIX@_N @N@              /* horizon (stages) */
#define @PREFIX@_NP_STAGE @NP_STAGE@        /* parameters per stage (one row per stage) */
#define @PREFIX@_NP_GLOBAL @NP_GLOBAL@       /* global parameters */
#define @PREFIX@_NREF ((@PREFIX@_N + 1) * @PREFIX@_NP_STAGE) /* entries of p_stage */
#define @PREFIX@_DT @DT@            /* update period, s */
#define @PREFIX@_DELTA @DELTA@         /* shooting interval: row i of p_stage is for time t + i * @PREFIX@_DELTA, s */

/* Fallback codes of @prefix@_status_t.fallback. */
#define @PREFIX@_FALLBACK_NONE @FALLBACK_NONE@       /* the C/GMRES input was applied */
#define @PREFIX@_FALLBACK_LYAPUNOV @FALLBACK_LYAPUNOV@   /* the Lyapunov check chose the auxiliary law */
#define @PREFIX@_FALLBACK_NONFINITE @FALLBACK_NONFINITE@  /* non-finite state or time: the safe input was applied */
#define @PREFIX@_FALLBACK_DIVERGED @FALLBACK_DIVERGED@   /* residual diverged: the iterate restarts, the auxiliary law flies */

/* Every buffer of one controller: settings, parameters, iterate, outputs, work.
 * Opaque: use the functions below. sizeof(@prefix@_t) == @PREFIX@_SIZEOF (checked at compile time). */
#define @PREFIX@_NREAL_ @NREAL@
#define @PREFIX@_NINT_ @NINT@
#define @PREFIX@_SIZEOF @SIZEOF@
typedef struct {
  @prefix@_real r_[@PREFIX@_NREAL_];
  int i_[@PREFIX@_NINT_];
} @prefix@_t;

/* What one update did (also filled by @prefix@_reset: the newton_* fields). */
typedef struct {
  @prefix@_real u_star[@PREFIX@_NU];     /* C/GMRES input (clipped to the box) */
  @prefix@_real u_aux[@PREFIX@_NU];      /* auxiliary law (clipped to the box) */
  @prefix@_real residual;         /* ||F|| at the start of the update */
  @prefix@_real gmres_residual;   /* GMRES residual estimate */
  @prefix@_real V;                /* Lyapunov function */
  @prefix@_real vdot_star;        /* dV/dt with u_star */
  @prefix@_real vdot_aux;         /* dV/dt with u_aux */
  @prefix@_real tracking_error;   /* the description's tracking error (NaN if none) */
  @prefix@_real delta;            /* shooting interval used, s */
  @prefix@_real newton_residual;  /* ||F|| after the initial Newton solve (@prefix@_reset) */
  int iterations;            /* GMRES iterations */
  int fallback;              /* @PREFIX@_FALLBACK_* */
  int newton_iterations;     /* Newton iterations, all barrier weights (@prefix@_reset) */
  int newton_converged;      /* 1 if the initial solve reached its tolerance (@prefix@_reset) */
} @prefix@_status_t;

/* Load the exported settings and default global parameters. Returns 0 (-1: c is NULL). */
int @prefix@_init(@prefix@_t* c);

/* Replace the global parameters (@PREFIX@_NP_GLOBAL finite values; see README.md). Returns 0, or -1
 * (nothing changed) when a value is not finite. Takes effect at the next reset/update. */
int @prefix@_set_global(@prefix@_t* c, const @prefix@_real* p_global);

/* Initial solution at time t0 (s) and state x0 (@PREFIX@_NX): Newton along the barrier sequence.
 * p_stage: @PREFIX@_NREF values, row i (stride @PREFIX@_NP_STAGE) for time t0 + i*@PREFIX@_DELTA.
 * status may be 0. Returns 0; 1 if the final Jacobian was singular (the first
 * updates then start from a zero rate); -1 on a NULL pointer or a non-finite t0/x0 (nothing done). */
int @prefix@_reset(@prefix@_t* c, @prefix@_real t0, const @prefix@_real* x0, const @prefix@_real* p_stage, @prefix@_status_t* status);

/* One control update at time t (s) with the measured state x (@PREFIX@_NX) and the stage parameters
 * for t (as in @prefix@_reset). Writes the input to apply into u (@PREFIX@_NU): always finite and inside
 * the input box (a non-finite x gives the safe input, fallback @PREFIX@_FALLBACK_NONFINITE).
 * status may be 0. Returns 0 (-1 on a NULL pointer). */
int @prefix@_update(@prefix@_t* c, @prefix@_real t, const @prefix@_real* x, const @prefix@_real* p_stage, @prefix@_real* u, @prefix@_status_t* status);

#ifdef __cplusplus
}
#endif

#endif /* @PREFIX@_H */
