//@ Template: head of <prefix>.c of an export (quadmpc.engine.export_c.controller_c).
//@ @name@ markers are filled by quadmpc.engine.export_c.fill; these //@ lines are dropped.
/*
 * @prefix@.c - @ABOUT@
 * Exported by quadmpc: the general C/GMRES engine's per-stage CasADi functions
 * and loops (the same C the Python fused controller runs), then the API of
 * @prefix@.h. Do not edit; export again instead.
 */
#include <math.h>
#include "@prefix@.h"

#define casadi_real @prefix@_real
#define casadi_int int
