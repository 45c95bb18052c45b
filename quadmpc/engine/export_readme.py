"""The README.md of an export (:mod:`quadmpc.engine.export`): how to build, call and check it.

Markdown, not C, so it is written here rather than as a template; it states
only what is true of the export beside it (sizes computed for it, its
configuration) and of every export (what quadmpc's tests check).
"""

from __future__ import annotations

import json

from quadmpc.engine.export_c import REAL_FMT, EngineView, sizeof

__all__ = ["readme"]


def readme(view: EngineView, prefix: str, precision: str, about: str, layout: str, measured: str, example: str) -> str:
    """``README.md`` of an export: files, build, memory, API, configuration, and what quadmpc checks.

    Every number in it is computed for this export (``sizeof(<prefix>_t)``
    from the view's buffer sizes, the sizes and the configuration);
    ``measured`` must hold only statements true of every export (what
    quadmpc's tests check) or facts the caller computed for this one;
    ``example`` says what ``main.c`` flies against.
    """
    p, P = prefix, prefix.upper()
    size = sizeof(view, precision)
    real = REAL_FMT[precision][0]
    return f"""# {p}: {about}

Exported by quadmpc (`quadmpc export`). Files:

| file | what |
|---|---|
| `{p}.h` | the API (below), the sizes, the `{p}_real` typedef (`{real}` in this export) |
| `{p}.c` | the controller: the general C/GMRES engine's per-stage CasADi functions and loops — the same C the Python fused controller runs — plus the API |
| `main.c` | example: {example}, one printed line per update |
| `export.json` | what was exported: configuration, sizes, SHA-256 of every file |

## Build

    cc -std=c99 -O2 -c {p}.c                       # the controller alone: C99, only <math.h>
    cc -std=c99 -O2 {p}.c main.c -lm -o example && ./example 100   # the example, 100 updates

Cortex-M7 (hard float), for example:

    arm-none-eabi-gcc -std=c99 -O2 -mcpu=cortex-m7 -mthumb -mfloat-abi=hard -mfpu=fpv5-d16 -c {p}.c

The code allocates nothing, reads no clock and has no file-scope mutable
state; it builds without a diagnostic under `-std=c99 -Wall -Wextra -Werror
-pedantic` with gcc and clang (tested by quadmpc). Link with `-lm`
(`sqrt`, `exp`, `log`, `pow`, … as the model needs).

## Memory

Everything lives in one caller-owned `{p}_t` of `{P}_SIZEOF` = {size} bytes
(`{p}.c` checks at compile time that this is the engine's exact need):
settings, global parameters, the iterate U and its rate, the auxiliary law's
state, the outputs and the work arrays (GMRES basis, Newton Jacobian for the
reset). Put it anywhere (static, stack of a task, a struct of your own); one
`{p}_t` per controller — two controllers never share anything. The stage
parameters are read from the caller's array during the call, never stored.

## API

```c
{p}_t ctrl;  {p}_status_t st;  {p}_real u[{P}_NU];
{p}_init(&ctrl);                                   /* exported settings + default global parameters */
{p}_set_global(&ctrl, p_global);                   /* optional: {P}_NP_GLOBAL values (see below) */
{p}_reset(&ctrl, t0, x0, p_stage, &st);            /* initial solution: Newton along the barrier sequence */
for (;;) {{                                         /* every {P}_DT s */
  /* measure x, fill p_stage for the current t */
  {p}_update(&ctrl, t, x, p_stage, u, &st);        /* u: finite, inside the input box */
}}
```

`p_stage` holds `{P}_N + 1` rows of `{P}_NP_STAGE` values; row `i` is for
time `t + i * {P}_DELTA`. A new trajectory needs no new export: only new
samples.

{layout}

`{p}_update` returns 0 and fills `{p}_status_t` (may be NULL): the C/GMRES
input `u_star`, the auxiliary law `u_aux`, `‖F‖`, GMRES iterations and
residual, `V`, `V̇(u*)`, `V̇(u_aux)`, the tracking error and the fallback code:

| code | meaning |
|---|---|
| 0 `{P}_FALLBACK_NONE` | the C/GMRES input was applied |
| 1 `{P}_FALLBACK_LYAPUNOV` | the Lyapunov check chose the auxiliary law |
| 2 `{P}_FALLBACK_NONFINITE` | non-finite state or time: the safe input was applied |
| 3 `{P}_FALLBACK_DIVERGED` | the residual diverged: the iterate restarts, the auxiliary law flies |

A NaN never reaches `u`. `{p}_reset` returns -1 (and does nothing) on a
NULL pointer or a non-finite `t0`/`x0`, 1 if the final Jacobian was singular.

## Configuration

```json
{json.dumps(view.describe, indent=2, sort_keys=True)}
```

## What quadmpc checks

{measured}
"""
