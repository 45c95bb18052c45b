"""Render the documentation's result tables from the benchmark JSON files in docs/data/.

Every number the README and the documentation pages report comes from a JSON
file that a benchmark command wrote (``quadmpc bench --json``, ``quadmpc
track``'s ``summary.json``, ``quadmpc example --json``, ``benchmarks/*.py
--json``). The pages hold each table between two markers::

    <!-- results:begin NAME -->
    ...generated, never edited by hand...
    <!-- results:end NAME -->

``python docs/tables.py`` rewrites what is between the markers from the JSON
files (``make docs`` runs it); ``python docs/tables.py --check`` changes
nothing and exits 1 when a page differs from what the JSON gives (as
``tests/test_docs_tables.py`` checks). To refresh a table, re-run the command
named above it with ``--json docs/data/...``, then this script.
"""

from __future__ import annotations

import argparse
import json
import re
import sys
from pathlib import Path
from typing import Any, Callable

ROOT = Path(__file__).resolve().parent.parent
DATA = ROOT / "docs" / "data"

def pages(root: Path = ROOT) -> list[Path]:
    """README.md and the Markdown pages under docs/, sorted."""
    return [root / "README.md", *sorted((root / "docs").glob("*.md"))]


MARKER = re.compile(
    r"(?P<begin><!-- results:begin (?P<name>[a-z0-9-]+) -->\n)(?P<body>.*?)(?P<end><!-- results:end (?P=name) -->)",
    re.S,
)


def load(name: str, data: Path = DATA) -> Any:
    """The JSON document ``docs/data/<name>.json``."""
    with open(data / f"{name}.json", encoding="utf-8") as fh:
        return json.load(fh)


# --------------------------------------------------------------------------- formatting
def num(value: Any, digits: int = 2) -> str:
    """A number with ``digits`` decimals; '–' for None."""
    if value is None:
        return "–"
    return f"{float(value):.{digits}f}"


def us(value: Any) -> str:
    """A time in µs: 3 significant digits below 100 µs, whole µs above."""
    if value is None:
        return "–"
    v = float(value)
    if v >= 100:
        return f"{v:.0f}"
    if v >= 10:
        return f"{v:.1f}"
    return f"{v:.2f}"


def mm(metres: Any, digits: int = 2) -> str:
    """A length given in m, printed in mm."""
    return "–" if metres is None else f"{1000.0 * float(metres):.{digits}f}"


def pct(share: Any, digits: int = 1) -> str:
    """A share in [0, 1] printed in %."""
    return "–" if share is None else f"{100.0 * float(share):.{digits}f} %"


def table(header: list[str], rows: list[list[str]]) -> str:
    """A Markdown table."""
    lines = ["| " + " | ".join(header) + " |", "|" + "---|" * len(header)]
    lines += ["| " + " | ".join(r) + " |" for r in rows]
    return "\n".join(lines) + "\n"


def machine_line(machine: dict) -> str:
    """One sentence naming the machine and software of a run."""
    compiler = str(machine.get("compiler", "")).split("|")[-1]
    return (f"{machine['cpu']}, {machine['cores']} cores; Python {machine['python']}, CasADi {machine['casadi']}, "
            f"numpy {machine['numpy']}; {compiler}; {machine['date'][:10]}")


# --------------------------------------------------------------------------- the tables
def render_machine(data: Path) -> str:
    """The machine Table 1 was measured on (``bench.json``)."""
    return f"Measured on: {machine_line(load('bench', data)['machine'])}.\n"


def render_bench(data: Path) -> str:
    """Table 1 (``quadmpc bench --N 5 10 15 --json docs/data/bench.json``)."""
    doc = load("bench", data)
    rows = [[r["controller"], str(r["N"]), us(r["median_us"]), us(r["p99_us"]), us(r["kernel_median_us"]),
             mm(r["rmse_after_5s_m"]), f"{r['ratio_to_ipopt']:.3g}", us(r["paper_us"])] for r in doc["rows"]]
    s = doc["settings"]
    head = (f"{s['plant']} plant, lissajous, {s['duration']:g} s × {s['repeat']} runs per row, "
            f"k_max = {s['kmax']}; update times pooled over the runs.\n\n")
    return head + table(["controller", "N", "median µs", "p99 µs", "kernel µs", "RMSE after 5 s [mm]", "× ipopt",
                         "paper µs (quoted)"], rows)


def _track_runs(data: Path) -> dict:
    return load("track_lissajous", data)["runs"]


def render_track(data: Path) -> str:
    """The headline comparison (``quadmpc track --trajectory lissajous --compare mcgmres ipopt``)."""
    doc = load("track_lissajous", data)
    s = doc["settings"]
    rows = [[name, r["status"], mm(r["rmse_m"], 1), mm(r["rmse_after_5s_m"]), num(r["closed_loop_cost"]),
             pct(r["fallback_rate"]), us(r["median_update_us"]), num(r["sim_wall_s"], 3)]
            for name, r in doc["runs"].items()]
    head = f"{s['plant']} plant, {s['trajectory']}, N = {s['N']}, k_max = {s['kmax']}, {s['duration']:g} s.\n\n"
    return head + table(["controller", "status", "RMSE [mm]", "RMSE after 5 s [mm]", "closed-loop cost",
                         "ζ_aux share", "median update µs", "flight wall s"], rows)


def render_summary(data: Path) -> str:
    """The README's table: the headline flight beside Table 1 at N = 10."""
    runs = _track_runs(data)
    bench = {r["controller"]: r for r in load("bench", data)["rows"] if r["N"] == 10}
    rows = []
    for name, r in runs.items():
        b = bench.get(name)
        rows.append([name, mm(r["rmse_after_5s_m"]), num(r["closed_loop_cost"]),
                     us(b["median_us"]) if b else "–", us(b["paper_us"]) if b else "–"])
    return table(["controller (N = 10)", "RMSE after 5 s, rigid body [mm]", "closed-loop cost",
                  "µs per update (Table 1)", "paper µs (quoted)"], rows)


def render_examples(data: Path) -> str:
    """The engine's examples (``quadmpc example NAME --json docs/data/example_NAME.json``)."""
    rows = []

    def violation(run):
        worst = run["worst_constraint"]
        return "–" if worst is None else f"{run['max_violation']:.3g} ({worst})"

    for name in ("cartpole", "quadrotor", "unicycle", "double_integrator"):
        doc = load(f"example_{name}", data)
        s, c, i = doc["settings"], doc["runs"]["cgmres"], doc["runs"]["ipopt"]
        ratio = f"{doc['cost_ratio_to_ipopt']['cgmres']:.5f}"
        if "cgmres" in doc["cost_ratio_notes"]:
            ratio += " (not comparable: violates)"
        rows.append([f"`{name}`", str(s["horizon"]), f"{s['step']:g}", f"{s['dt']:g}", f"{s['duration']:g}",
                     c["status"], violation(c), violation(i), f"{c['closed_loop_cost']:.6g}",
                     f"{i['closed_loop_cost']:.6g}", ratio, us(c["median_update_us"]), us(i["median_update_us"])])
    return table(["example", "N", "δ [s]", "Δt [s]", "run [s]", "status C/GMRES", "largest violation C/GMRES",
                  "largest violation IPOPT", "cost C/GMRES", "cost IPOPT", "ratio", "C/GMRES µs", "IPOPT µs"], rows)


def render_constraints(data: Path) -> str:
    """Barrier and fb against IPOPT (``benchmarks/bench_constraints.py --ipopt --json``)."""
    rows = []
    for r in load("bench_constraints", data)["rows"]:
        held = (f"{r['speed_excess_m_s']:.3g} m/s" if "speed_excess_m_s" in r
                else ("yes" if r.get("swung_up") else "no"))
        ratio = r.get("cost_ratio_ipopt")
        excess = r.get("iterate_bound_excess")
        rows.append([r["case"], r["solver"], r["status"], f"{r['cost']:.5g}",
                     "–" if ratio is None else f"{ratio:.4f}", held, "–" if excess is None else f"{excess:.3g}", us(r.get("median_update_us"))])
    return table(["case", "solver", "status", "cost", "ratio to IPOPT", "swung up / speed excess",
                  "iterate past the box", "µs per update"], rows)


def render_constraints_examples(data: Path) -> str:
    """The fragile variants of the shipped examples (``benchmarks/bench_constraints.py --examples --json``)."""
    rows = []
    for r in load("bench_constraints_examples", data)["rows"]:
        ratio, h = r.get("cost_ratio_ipopt"), r.get("h_excess")
        rows.append([r["case"], r["solver"], r["status"], f"{r['cost']:.5g}",
                     "–" if ratio is None else f"{ratio:.4f}", "–" if h is None else f"{h:.3g}",
                     us(r.get("median_update_us"))])
    return table(["case", "solver", "status", "cost", "ratio to IPOPT", "largest h", "µs per update"], rows)


def render_cgmres(data: Path) -> str:
    """The pure NMPC (check off) on the point mass (``benchmarks/bench_cgmres.py --N 5 10 15 --json``)."""
    rows = [[str(r["N"]), str(r["kmax"]), r["jvp"], us(r["kernel_us"]), us(r["step_us"]), us(r["python_us"]),
             mm(r["rmse_after_5s_m"]), pct(r["fallback_rate"])] for r in load("bench_cgmres", data)]
    return table(["N", "k_max", "products", "kernel µs", "`step()` µs", "numpy twin µs", "RMSE after 5 s [mm]",
                  "ζ_aux share"], rows)


def render_export(data: Path) -> str:
    """The exported C against the fused kernel (``benchmarks/bench_export.py --N 5 10 15 --json``)."""
    doc = load("bench_export", data)
    rows = [[str(r["N"]), us(r["export_median_us"]), us(r["export_p99_us"]), us(r["export_with_samples_median_us"]),
             us(r["fused_kernel_median_us"]), num(r["ratio_export_over_kernel"]),
             num(r["ratio_with_samples_over_kernel"]), us(r["fused_step_median_us"]), str(r["state_bytes"])]
            for r in doc["rows"]]
    head = f"{doc['updates_per_run']} updates per run, {doc['repeat']} runs.\n\n"
    return head + table(["N", "export median µs", "export p99 µs", "export + filling `p_stage` µs",
                         "fused kernel µs", "export / kernel", "(+ `p_stage`) / kernel", "fused `step()` µs",
                         "state bytes"], rows)


def render_cortex_m7(data: Path) -> str:
    """Sizes of the Cortex-M7 build (same command as :func:`render_export`)."""
    doc = load("bench_export", data)
    m, t = doc["cortex_m7"], doc["targets"]
    rows = [[precision, str(r["text"]), str(r["data"]), str(r["bss"]), str(r["flash"]), str(r["state_bytes"])]
            for precision, r in (("double", m), ("float32", m["float32"]))]
    head = (f"N = {m['N']}; targets: flash ≤ {t['flash_max_bytes']} B, state + workspace ≤ "
            f"{t['ram_max_bytes']} B.\n\n")
    return head + table(["precision", ".text", ".data", ".bss", "flash (.text + .data) B",
                         "`sizeof(qmpc_t)` B"], rows)


def _flight_cell(name: str, r: dict) -> str:
    """RMSE after 5 s (max error after 5 s) in mm, ζ_aux's share for ``improved``, a status other than ok."""
    text = f"{r['rmse_after_5s_mm']:.2f} ({r['max_after_5s_mm']:.1f})"
    if name.startswith("improved"):
        text += f", ζ_aux {100 * r['fallback_rate']:.0f} %"
    if r["status"] != "ok" or r.get("degraded"):
        text += f", **{'degraded' if r['status'] == 'ok' else r['status']}**"
    return text


def render_estimator(data: Path) -> str:
    """Offset-free configurations on rotorpy and the own plant (``benchmarks/bench_estimator.py --json``)."""
    res = load("bench_estimator", data)["results"]
    columns = [k for k in res if "seed" not in k]
    rows = [[name] + [_flight_cell(name, res[c][name]) for c in columns] for name in res[columns[0]]]
    return table(["controller"] + columns, rows)


def render_estimator_seeds(data: Path) -> str:
    """The same benchmark over the Dryden seeds (seed 0 is the ``rotorpy, Dryden`` column)."""
    res = load("bench_estimator", data)["results"]
    seeds = ["rotorpy, Dryden"] + sorted(k for k in res if "seed" in k)
    names = list(res[seeds[1]])
    rows = []
    for name in names:
        vals = [res[s][name]["rmse_after_5s_mm"] for s in seeds]
        rows.append([name] + [num(v) for v in vals] + [num(sum(vals) / len(vals))])
    return table(["controller", "Dryden seed 0"] + [s.split(", ")[-1].replace("Dryden ", "Dryden ") for s in seeds[1:]]
                 + ["mean"], rows)


def render_fast(data: Path) -> str:
    """RMSE after 5 s [mm] on the 1.5 m circle against speed (``benchmarks/bench_fast.py --json``)."""
    doc = load("bench_fast", data)
    speeds = [f"{v:g}" for v in doc["speeds"]]
    rows = []
    for plant, ctrls in doc["results"].items():
        for name, cells in ctrls.items():
            rows.append([plant, name] + [num(cells[v if v in cells else f"{float(v):.1f}"]["rmse_after_5s_mm"])
                                         for v in speeds])
    return table(["plant", "controller"] + [f"{v} m/s" for v in speeds], rows)


def render_rotorpy_inner(data: Path) -> str:
    """rotorpy's attitude loop against quadmpc's on rotorpy (``benchmarks/bench_rotorpy_inner.py --json``)."""
    doc = load("bench_rotorpy_inner", data)
    res = doc["results"]
    winds = list(next(iter(res.values())))
    rows = []
    for name, cells in res.items():
        row = [name]
        for w in winds:
            c = cells[w]
            text = f"{c['rmse_after_5s_mm']:.2f} ({c['max_after_5s_mm']:.1f}), sat. {pct(c['rotor_saturation_share'])}"
            if c["status"] != "ok" or c["degraded"]:
                text += f", **{'degraded' if c['status'] == 'ok' else c['status']}**"
            row.append(text)
        rows.append(row)
    head = f"Dryden: mean over seeds {', '.join(str(s) for s in doc['seeds'])}.\n\n"
    return head + table(["controller [attitude loop]"] + winds, rows)


def render_estimator_drag(data: Path) -> str:
    """The linear rotor drag D of rotorpy's vehicle the estimator benchmark used."""
    d = load("bench_estimator", data)["drag"]
    return "D = (" + ", ".join(f"{v:.4f}" for v in d) + ") N·s/m\n"


#: The committed sweep aggregates (``quadmpc sweep ... --json docs/data/<name>.json``), in table order:
#: on the own rigid plant, and on rotorpy.
SWEEPS = ("sweep_strong_gust_random", "sweep_mass_mismatch", "sweep_mass_mismatch_offset_free")
SWEEPS_ROTORPY = ("sweep_rotorpy_mass_mismatch_preset",)


def _sweep_table(names: tuple, data: Path) -> str:
    rows = []
    for name in names:
        doc = load(name, data)
        spec = doc["spec"]
        label = spec["scenario"] + "".join(f", {opt}" for opt, on in (
            ("offset-free", spec["offset_free"]), ("estimator", spec["estimator"]),
            (f"preset {spec['preset']}", spec["preset"])) if on)
        for ctrl, r in doc["controllers"].items():
            e = r["rmse_after_5s_m"]
            rows.append([label, ctrl, f"{r['successes']}/{r['runs']}", str(r["degraded"]),
                         f"{mm(e['median'])} / {mm(e['p90'])} / {mm(e['worst'])}", pct(r["fallback_rate_mean"])])
            label = ""
    return table(["scenario", "controller", "success", "degraded", "RMSE after 5 s median / p90 / worst [mm]",
                  "ζ_aux share (mean)"], rows)


def render_sweeps(data: Path) -> str:
    """Monte-Carlo campaigns on the own rigid plant (``quadmpc sweep --json``)."""
    return _sweep_table(SWEEPS, data)


def render_sweeps_rotorpy(data: Path) -> str:
    """Monte-Carlo campaigns on rotorpy (``quadmpc sweep --plant rotorpy --json``)."""
    return _sweep_table(SWEEPS_ROTORPY, data)

def render_scaling(data: Path) -> str:
    """µs per update against N with T = Nδ fixed (``benchmarks/bench_scaling.py --problems pointmass --json``)."""
    rows = [[str(r["N"]), f"{1000 * r['step']:g}", f"{1000 * r['dt']:g}", num(r["compile_s"]),
             us(r["engine_median_us"]), us(r["engine_kernel_median_us"]), num(r["ipopt_median_us"] / 1000),
             f"{r['speedup']:.0f} / {r['kernel_speedup']:.0f}", num(r["ipopt_ms_median_us"] / 1000),
             f"{r['speedup_ms']:.0f}", f"{r['cost_ratio']:.4f}", str(r["engine_fallbacks"])]
            for r in load("bench_scaling", data)["rows"]]
    return table(["N", "δ [ms]", "Δt [ms]", "compile s", "`step()` µs", "kernel µs", "condensed IPOPT ms",
                  "× (`step()` / kernel)", "multiple-shooting IPOPT ms", "× (`step()`)", "cost ratio",
                  "fallbacks"], rows)


def render_rotorpy(data: Path) -> str:
    """The registry controllers and rotorpy's SE3 on rotorpy (``benchmarks/bench_rotorpy.py --out``)."""
    doc = load("bench_rotorpy", data)
    winds = (("none", "no wind"), ("constant", "constant wind"), ("dryden", "Dryden (mean of seeds "
             + ", ".join(str(v) for v in doc["dryden_seeds"]) + ")"), ("own_rigid", "own rigid plant"))
    rows = []
    for name, cells in doc["runs"].items():
        row = [name]
        for key, _ in winds:
            c = cells.get(key)
            if c is None:
                row.append("–")
                continue
            text = f"{c['rmse_after_5s_mm']:.2f} ({c['max_error_after_5s_mm']:.1f})"
            if name.startswith("improved"):
                text += f", ζ_aux {100 * c['fallback_rate']:.0f} %"
            bad = [st for st in c["statuses"] if st != "ok"]
            row.append(text + (f", **{', '.join(bad)}**" if bad else ""))
        rows.append(row)
    t = doc["timing"]
    foot = (f"\nPlant alone, wall seconds per simulated second: rotorpy plant {t['rotorpy_plant_wall_per_sim_s']:.4f}, "
            f"own rigid plant {t['rigid_plant_wall_per_sim_s']:.4f}, rotorpy's `Multirotor.step` "
            f"{t['rotorpy_multirotor_step_wall_per_sim_s']:.2f}.\n")
    return table(["controller"] + [label for _, label in winds], rows) + foot


def render_deadline(data: Path) -> str:
    """Deadline statistics of long runs (``quadmpc bench ... --updates --deadline-us --json``)."""
    doc = load("bench_deadline", data)
    s = doc["settings"]
    rows = [[r["controller"], str(r["N"]), str(r["n_updates"]), us(r["median_us"]), us(r["p99_us"]),
             us(r["p999_us"]), us(r["max_us"]), pct(r["over_deadline"], 2)] for r in doc["rows"]]
    head = (f"{s['updates']} updates per run, {s['repeat']} runs per row, deadline {s['deadline_us']:g} µs; "
            f"measured on: {machine_line(doc['machine'])}.\n\n")
    return head + table(["controller", "N", "updates", "median µs", "p99 µs", "p99.9 µs", "max µs",
                         f"share over {s['deadline_us']:g} µs"], rows)


def render_latency(data: Path) -> str:
    """Noisy, late measurements on rotorpy, compensated and not (``benchmarks/bench_latency.py --json``)."""
    doc = load("bench_latency", data)
    seeds = sorted({r["seed"] for r in doc["rows"]})
    rows = []
    for name in doc["controllers"]:
        row = [name]
        for compensated in (True, False):
            cells = []
            for seed in seeds:
                run = next(r["runs"][name] for r in doc["rows"] if r["seed"] == seed and r["compensated"] is compensated)
                cells.append(mm(run["rmse_after_5s_m"]) + ("" if run["status"] == "ok" else f" **{run['status']}**"))
            row.append(" / ".join(cells))
        rows.append(row)
    seed_text = ", ".join(str(s) for s in seeds)
    return table(["controller", f"compensated, seeds {seed_text} [mm]", f"not compensated, seeds {seed_text} [mm]"],
                 rows)
def render_zeta_share(data: Path) -> str:
    """How often ``improved`` flies ζ_aux, by reference and phase (``benchmarks/bench_zeta_share.py --json``)."""
    doc = load("zeta_share", data)
    rows = []
    for r in doc["rows"]:
        phases = [f"{pct(r[f'share_{p}'], 0)} at {mm(r[f'median_error_{p}_m'], 2)} mm"
                  for p in ("approach", "settling", "after_5s")]
        rows.append([r["trajectory"], pct(r["share"]), *phases, num(r["ref_speed_after_5s_max_m_s"], 3)])
    head = (f"`{doc['controller']}`, {doc['plant']} plant, N = {doc['N']}, k_max = {doc['kmax']}, "
            f"{doc['duration_s']:g} s; each phase: the ζ_aux share at the phase's median position error.\n\n")
    return head + table(["reference", "ζ_aux share", "approach (t < 2 s)", "settling (2–5 s)", "after 5 s",
                         "reference speed after 5 s, max [m/s]"], rows)
def _vehicle_cell(r: dict | None) -> str:
    """RMSE after 5 s (max after 5 s) in mm; where it diverged, when."""
    if r is None:
        return "–"
    if r["diverged"]:
        return f"**{r['status']} at {r['t_end_s']:.1f} s**"
    return f"{r['rmse_after_5s_mm']:.2f} ({r['max_after_5s_mm']:.1f})"


_VEHICLE_COLUMNS = ("cgmres", "improved", "smc", "rotorpy-se3")


def render_vehicles(data: Path) -> str:
    """The derived settings on several vehicles (``benchmarks/bench_vehicles.py --json``)."""
    doc = load("bench_vehicles", data)
    rows = []
    for name, v in doc["vehicles"].items():
        role = "reference" if name == "paper" else ("fitted" if v["fitted"] else "held out")
        res = doc["results"][name]
        rows.append([name, f"{v['vehicle']['mass']:g}", role, f"{1e3 * v['force_lag_s']:.1f}"]
                    + [_vehicle_cell(res.get(c)) for c in _VEHICLE_COLUMNS])
    return table(["vehicle", "mass [kg]", "role", "lag [ms]"] + list(_VEHICLE_COLUMNS), rows)


def render_vehicles_paths(data: Path) -> str:
    """The paper vehicle on the fast paths (``benchmarks/bench_vehicles.py --vehicles paper --reference R``)."""
    rows = []
    for ref in ("figure8", "circle"):
        doc = load(f"bench_vehicles_{ref}", data)
        res = doc["results"]["paper"]
        rows.append([f"`{doc['reference_key']}`"] + [_vehicle_cell(res.get(c)) for c in _VEHICLE_COLUMNS])
    return table(["reference"] + list(_VEHICLE_COLUMNS), rows)


RENDERERS: dict[str, Callable[[Path], str]] = {
    "machine": render_machine,
    "bench": render_bench,
    "track": render_track,
    "summary": render_summary,
    "examples": render_examples,
    "constraints": render_constraints,
    "constraints-examples": render_constraints_examples,
    "cgmres": render_cgmres,
    "export": render_export,
    "cortex-m7": render_cortex_m7,
    "estimator": render_estimator,
    "estimator-seeds": render_estimator_seeds,
    "fast": render_fast,
    "rotorpy-inner": render_rotorpy_inner,
    "estimator-drag": render_estimator_drag,
    "sweeps": render_sweeps,
    "scaling": render_scaling,
    "rotorpy": render_rotorpy,
    "deadline": render_deadline,
    "sweeps-rotorpy": render_sweeps_rotorpy,
    "latency": render_latency,
    "zeta-share": render_zeta_share,
    "vehicles": render_vehicles,
    "vehicles-paths": render_vehicles_paths,
}


# --------------------------------------------------------------------------- filling the pages
def fill(text: str, data: Path = DATA) -> str:
    """``text`` with every marked table regenerated from the JSON files in ``data``.

    Raises
    ------
    ValueError
        For a marker naming no known table.
    """

    def one(m: re.Match) -> str:
        name = m.group("name")
        if name not in RENDERERS:
            raise ValueError(f"unknown results table {name!r}; known: {', '.join(sorted(RENDERERS))}")
        return m.group("begin") + RENDERERS[name](data) + m.group("end")

    return MARKER.sub(one, text)


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--check", action="store_true", help="change nothing; exit 1 if a page is not up to date")
    args = ap.parse_args(argv)
    stale = []
    for path in pages():
        text = path.read_text(encoding="utf-8")
        new = fill(text)
        if new != text:
            stale.append(path)
            if not args.check:
                path.write_text(new, encoding="utf-8")
    for path in stale:
        print(f"{'stale' if args.check else 'updated'}: {path.relative_to(ROOT)}", file=sys.stderr)
    return 1 if (args.check and stale) else 0


if __name__ == "__main__":
    sys.exit(main())
