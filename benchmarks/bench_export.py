"""Exported C controller: µs per update beside the in-Python fused kernel; Cortex-M7 code and RAM size.

    python benchmarks/bench_export.py --N 5 10 15 --json build/reports/bench_export.json

For every N: the export of ``improved`` (k_max = 5, double) is compiled with
the flags of the fused kernel (``-O3``) into a timing driver that flies the
lissajous closed loop against the point-mass plant and reads the monotonic
clock around each ``qmpc_update`` (the driver reads the clock, the controller
does not); in the same run the Python fused controller flies the same loop
and its records give the time inside the native update (``kernel_ns``, also
read around the C update, inside the library). Medians over all updates of
all repeats. The fused kernel evaluates the reference samples inside its
update (the engine's stage program); the export's caller fills ``p_stage``
itself, so the table also gives the exported update plus the driver's own
filling of ``p_stage`` (closed-form lissajous). The Cortex-M7 build (``arm-none-eabi-gcc -O2 -mcpu=cortex-m7
-mthumb -mfloat-abi=hard -mfpu=fpv5-d16``) of the N = 10 export gives
``.text``/``.data``/``.bss`` and the state struct ``sizeof(qmpc_t)``.

Targets (docs/export.md, "Measured"): exported N = 10 update within 1.1x of the fused kernel;
flash (.text + .data) <= 64 KiB and state + workspace <= 16 KiB at N = 10.
"""

from __future__ import annotations

import argparse
import json
import sys
import tempfile
from pathlib import Path

import numpy as np

from quadmpc.engine import crossbuild
from quadmpc.quadrotor.controllers import ControllerConfig, make_controller
from quadmpc.engine.export import ExportSettings
from quadmpc.quadrotor.export import LISSAJOUS_SAMPLES_C, export_controller
from quadmpc.engine.io import atomic_write_text
from quadmpc.quadrotor.plants import PointMassPlant
from quadmpc.quadrotor.references import Lissajous
from quadmpc.quadrotor.sim import simulate

# Timing driver: the example's closed loop without printing, clock read around each update.
DRIVER = r"""
#define _POSIX_C_SOURCE 199309L
#include <stdio.h>
#include <stdlib.h>
#include <time.h>
#include <math.h>
#include "qmpc.h"
""" + LISSAJOUS_SAMPLES_C + r"""int main(int argc, char** argv) {
  static qmpc_t ctrl;
  static qmpc_real ps[QMPC_NREF];
  long steps = strtol(argv[1], 0, 10), k;
  int j;
  double x[6] = {0.1, 0.01, 0.01, 0, 0, 0};
  qmpc_real xr[6], u[3];
  struct timespec a0, a, b;
  (void)argc;
  qmpc_init(&ctrl);
  for (j = 0; j < 6; ++j) xr[j] = (qmpc_real)x[j];
  samples(0, ps);
  qmpc_reset(&ctrl, 0, xr, ps, 0);
  for (k = 0; k < steps; ++k) {
    double t = k * QMPC_DT;
    for (j = 0; j < 6; ++j) xr[j] = (qmpc_real)x[j];
    clock_gettime(CLOCK_MONOTONIC, &a0);
    samples(t, ps);
    clock_gettime(CLOCK_MONOTONIC, &a);
    qmpc_update(&ctrl, (qmpc_real)t, xr, ps, u, 0);
    clock_gettime(CLOCK_MONOTONIC, &b);
    printf("%.0f %.0f\n", (double)(b.tv_sec - a.tv_sec) * 1e9 + (double)(b.tv_nsec - a.tv_nsec),
           (double)(b.tv_sec - a0.tv_sec) * 1e9 + (double)(b.tv_nsec - a0.tv_nsec));
    for (j = 0; j < 3; ++j) { /* exact point mass over one period (constant input) */
      double acc = (double)u[j] / 1.12 - (j == 2 ? 9.81 : 0.0);
      x[j] += QMPC_DT * x[3 + j] + 0.5 * QMPC_DT * QMPC_DT * acc;
      x[3 + j] += QMPC_DT * acc;
    }
  }
  return 0;
}
"""


def bench(horizons, duration: float, repeat: int, workdir: Path) -> dict:
    """Run the benchmark; returns the report dict (see the module docstring)."""
    rows = []
    steps = int(round(duration / 0.1))
    m7 = None
    for N in horizons:
        cfg = ControllerConfig(name="improved", horizon=N, kmax=5)
        folder = workdir / f"export-n{N}"
        res = export_controller(cfg, folder, ExportSettings())
        (folder / "bench.c").write_text(DRIVER)
        exe = workdir / f"bench-n{N}"
        crossbuild.link_executable("host", [folder / "qmpc.c", folder / "bench.c"], exe, flags=("-O3",), strict=False)
        c_ns, c_ref_ns, py_kernel_ns, py_step_ns = [], [], [], []
        for _ in range(repeat):  # interleaved, so drift of the shared machine hits both alike
            out = np.array([[float(v) for v in line.split()] for line in
                            crossbuild.run_executable("host", exe, [str(steps)]).splitlines()])
            c_ns += list(out[:, 0])
            c_ref_ns += list(out[:, 1])
            ctrl = make_controller(cfg)
            sim = simulate(ctrl, Lissajous(), PointMassPlant(), duration=duration)
            py_kernel_ns += list(np.asarray(sim.records.solver_ns, dtype=float))
            py_step_ns += list(np.asarray(sim.records.update_ns, dtype=float))
        row = {
            "N": N,
            "export_median_us": float(np.median(c_ns)) / 1e3,
            "export_p99_us": float(np.percentile(c_ns, 99)) / 1e3,
            "export_with_samples_median_us": float(np.median(c_ref_ns)) / 1e3,
            "fused_kernel_median_us": float(np.median(py_kernel_ns)) / 1e3,
            "fused_step_median_us": float(np.median(py_step_ns)) / 1e3,
            "state_bytes": res.state_bytes,
        }
        row["ratio_export_over_kernel"] = row["export_median_us"] / row["fused_kernel_median_us"]
        row["ratio_with_samples_over_kernel"] = row["export_with_samples_median_us"] / row["fused_kernel_median_us"]
        rows.append(row)
        if N == 10 and crossbuild.missing_reason("cortex-m7") is None:
            obj = workdir / "qmpc-m7.o"
            crossbuild.compile_object("cortex-m7", folder / "qmpc.c", obj, flags=("-O2",))
            s = crossbuild.section_sizes("cortex-m7", obj)
            m7 = {"N": 10, "text": s.text, "data": s.data, "bss": s.bss, "flash": s.flash,
                  "state_bytes": res.state_bytes, "ram": res.state_bytes + s.bss + s.data}
            single = export_controller(cfg, workdir / "export-n10-f32", ExportSettings(precision="float32"))
            crossbuild.compile_object("cortex-m7", single.path / "qmpc.c", obj, flags=("-O2",))
            s = crossbuild.section_sizes("cortex-m7", obj)
            m7["float32"] = {"text": s.text, "data": s.data, "bss": s.bss, "flash": s.flash,
                             "state_bytes": single.state_bytes}
    return {"updates_per_run": steps, "repeat": repeat, "rows": rows, "cortex_m7": m7,
            "targets": {"ratio_n10_max": 1.1, "flash_max_bytes": 65536, "ram_max_bytes": 16384}}


def markdown(report: dict) -> str:
    lines = ["| N | exported update median µs | p99 µs | + filling p_stage µs | fused kernel median µs | "
             "export / kernel | (+ p_stage) / kernel | fused step() µs | state bytes |",
             "|---|---|---|---|---|---|---|---|---|"]
    for r in report["rows"]:
        lines.append(f"| {r['N']} | {r['export_median_us']:.2f} | {r['export_p99_us']:.2f} | "
                     f"{r['export_with_samples_median_us']:.2f} | {r['fused_kernel_median_us']:.2f} | "
                     f"{r['ratio_export_over_kernel']:.2f} | {r['ratio_with_samples_over_kernel']:.2f} | "
                     f"{r['fused_step_median_us']:.2f} | {r['state_bytes']} |")
    m7 = report["cortex_m7"]
    if m7:
        f = m7["float32"]
        lines += ["", "| Cortex-M7, N = 10 | .text | .data | .bss | flash | state (RAM) |", "|---|---|---|---|---|---|",
                  f"| double | {m7['text']} | {m7['data']} | {m7['bss']} | {m7['flash']} | {m7['state_bytes']} |",
                  f"| float32 | {f['text']} | {f['data']} | {f['bss']} | {f['flash']} | {f['state_bytes']} |"]
    return "\n".join(lines) + "\n"


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--N", type=int, nargs="+", default=[5, 10, 15])
    ap.add_argument("--duration", type=float, default=30.0, help="flight per run, s")
    ap.add_argument("--repeat", type=int, default=3)
    ap.add_argument("--json", type=Path, default=None, help="write the report as JSON")
    args = ap.parse_args(argv)
    if crossbuild.missing_reason("host"):
        print(crossbuild.missing_reason("host"), file=sys.stderr)
        return 1
    with tempfile.TemporaryDirectory(prefix="bench-export-") as tmp:
        report = bench(args.N, args.duration, args.repeat, Path(tmp))
    print(markdown(report), end="")
    if args.json:
        args.json.parent.mkdir(parents=True, exist_ok=True)
        atomic_write_text(args.json, json.dumps(report, indent=2) + "\n")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
