//@ Template: main.c head of a general export (before the CasADi-generated model).
//@ @name@ markers are filled by quadmpc.engine.export_c.fill; these //@ lines are dropped.
/*
 * Example for the exported controller @prefix@.h: the closed loop against the
 * description's own model (RK4), printing one line per update
 * (k, t [s], x, u, fallback code, ||F||, GMRES iterations).
 *
 *   cc -std=c99 -O2 @prefix@.c main.c -lm -o example && ./example [updates]
 */
#include <stdio.h>
#include <stdlib.h>
#include "@prefix@.h"

#define casadi_real double
#define casadi_int int
