//@ Template: quadrotor example main.c head (before the CasADi-generated reference samples).
//@ @name@ markers are filled by quadmpc.engine.export_c.fill; these //@ lines are dropped.
/*
 * Example for the exported controller @prefix@.h: the closed loop against a C
 * copy of the point-mass plant, printing one line per update
 * (k, t [s], x = [p (m); v (m/s)], u [N], fallback code, ||F||, GMRES iterations).
 *
 *   cc -std=c99 -O2 @prefix@.c main.c -lm -o example && ./example [updates]
 *
 * The reference samples below are CasADi-generated from quadmpc's reference
 * (the controller itself contains none: a new trajectory needs no new export).
 */
#include <stdio.h>
#include <stdlib.h>
#include "@prefix@.h"

#define casadi_real @REAL@
#define casadi_int int
