"""An example's report: every solver flown on one example, the cost ratios to IPOPT, the files written."""

from __future__ import annotations

import dataclasses
import math
from typing import Any

from quadmpc.engine.closed_loop import DEFAULT_SOLVERS, SOLVERS, settings_dict

__all__ = ["EXAMPLE_OUTPUTS", "ExampleReport", "run_example", "write_example"]


@dataclasses.dataclass(frozen=True, eq=False)
class ExampleReport:
    """Runs of one example with one or more solvers (same OCP, same plant, same run).

    Attributes
    ----------
    name : str
        Example name.
    settings : object
        The example's settings dataclass.
    results : dict of str -> ExampleResult
        By solver, in the order flown.
    metrics : dict of str -> dict
        The example's own metrics by solver.
    """

    name: str
    settings: Any
    results: dict
    metrics: dict

    @property
    def ok(self) -> bool:
        """Every run reached its planned duration."""
        return all(r.ok for r in self.results.values())

    def cost_ratios(self) -> dict:
        """Closed-loop cost of each solver over IPOPT's (when IPOPT ran), e.g. ``{"cgmres": 1.004}``."""
        if "ipopt" not in self.results:
            return {}
        ref = self.results["ipopt"].cost
        return {k: (r.cost / ref if ref else math.nan) for k, r in self.results.items() if k != "ipopt"}

    def cost_ratio_notes(self) -> dict:
        """Why a cost ratio is no win, by solver: a run (or IPOPT's) that exceeded a constraint past its
        tolerance bought its cost with the violation, e.g. ``{"cgmres": "violates h[0] by 0.149"}``."""
        if "ipopt" not in self.results:
            return {}
        ref = self.results["ipopt"]
        notes = {}
        for k, r in self.results.items():
            if k == "ipopt":
                continue
            parts = [f"{who} {run.summary()['worst_constraint']} by {run.max_violation:.4g}"
                     for who, run in (("violates", r), ("ipopt violates", ref)) if run.violates]
            if parts:
                notes[k] = "; ".join(parts) + ": not comparable"
        return notes

    def summary(self) -> dict:
        """JSON-ready summary: per solver the run's scalars and the example's metrics, the cost ratios (and
        :meth:`cost_ratio_notes` for the ratios of runs that violate a constraint)."""
        return {"example": self.name, "settings": settings_dict(self.settings),
                "runs": {k: {**r.summary(), "metrics": self.metrics[k], "info": r.info}
                         for k, r in self.results.items()},
                "cost_ratio_to_ipopt": self.cost_ratios(), "cost_ratio_notes": self.cost_ratio_notes()}


def run_example(name: str, solvers=None, settings=None, ipopt=None, engine=None, **changes) -> ExampleReport:
    """Fly example ``name`` with each of ``solvers`` (default :data:`DEFAULT_SOLVERS`: the engine and IPOPT).

    ``changes`` replace fields of the example's default settings (e.g.
    ``duration=2.0, horizon=20``) and are validated by them before anything runs.
    """
    from quadmpc.examples import load

    module = load(name)
    solvers = tuple(DEFAULT_SOLVERS if solvers is None else solvers)
    for s in solvers:
        if s not in SOLVERS:
            raise ValueError(f"solver must be one of {SOLVERS}, got {s!r}")
    if not solvers:
        raise ValueError(f"solvers must name at least one of {SOLVERS}")
    s = settings if settings is not None else module.default_settings()
    if changes:
        s = s.replace(**changes)
    results, metrics = {}, {}
    for solver in dict.fromkeys(solvers):
        r = module.simulate(s, solver=solver, ipopt=ipopt, engine=engine)
        results[solver] = r
        metrics[solver] = module.metrics(r, s)
    return ExampleReport(name=name, settings=s, results=results, metrics=metrics)


#: Files ``write_example`` writes (glob patterns, for cleaning a reused folder).
EXAMPLE_OUTPUTS = ("*.png", "*.json")


def write_example(report: ExampleReport, out) -> list:
    """Write ``<name>.png`` (the example's figure, every solver) and ``<name>.json`` (whole runs) into ``out``.

    The folder appears complete or not at all (:func:`quadmpc.engine.io.staged_directory`).
    Returns the paths written.
    """
    import json
    from pathlib import Path

    from quadmpc.examples import load
    from quadmpc.engine.io import staged_directory, strict_json

    module = load(report.name)
    out = Path(out)
    fig = module.figure(list(report.results.values()), report.settings)
    data = report.summary()
    data["runs_full"] = {k: r.to_dict() for k, r in report.results.items()}
    with staged_directory(out, clean=EXAMPLE_OUTPUTS) as stage:
        fig.savefig(stage / f"{report.name}.png", dpi=110)
        (stage / f"{report.name}.json").write_text(json.dumps(strict_json(data), indent=1, allow_nan=False) + "\n")
    return [out / f"{report.name}.png", out / f"{report.name}.json"]
