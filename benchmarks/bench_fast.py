"""Fast tracking: a circle of radius 1.5 m at 0.5–3 m/s (docs/rotorpy.md; a script, not a test).

The paper's lissajous moves at 0.23 m/s at most. This flies a horizontal
circle of radius 1.5 m (centre (0, 0, 0.4) m, ω = v/1.5) for 20 s from the
paper's start (0.1, 0.01, 0.01) m at rest, N = 10, on the own rigid plant
and on rotorpy (no wind), and reports the RMSE after 5 s against the speed:

=====================  =====================================================
label                  configuration
=====================  =====================================================
cgmres (paper)         Δt = δ = 0.1 s, Euler, paper weights (the paper's)
improved (paper)       the same with the strict Lyapunov check
smc                    ζ_aux alone at 10 Hz
cgmres 100 Hz          100 Hz updates, RK4, first interval = Δt, paper weights
cgmres ×10+KF          100 Hz, RK4, first interval = Δt, position weights × 10,
                       + the [p, v, d] Kalman filter (2 rad/s, the plant's
                       lag, drag in the filter, thrust limit): the former
                       "fast" configuration
cgmres preset, no KF   the ``offset-free`` preset (quadmpc.quadrotor.presets) without
                       its filter
cgmres preset          ``preset_config("offset-free", plant)``: 100 Hz, RK4,
                       first interval Δt, position weights × 4, filter
                       4 rad/s, rotor drag in the filter and the prediction
=====================  =====================================================

Writes the figure of error against speed (``--figure``, default
docs/img/fast_tracking.png), the Markdown table (``--out``) and the numbers
(``--json``).

Usage::

    .venv/bin/python benchmarks/bench_fast.py [--speeds 0.5 1 1.5 2 2.5 3] [--figure PNG] [--out MD] [--json JSON]
"""

from __future__ import annotations

import argparse
import dataclasses
import json
import time

import matplotlib

matplotlib.use("Agg")

import matplotlib.pyplot as plt  # noqa: E402

from bench_estimator import FAST, fly  # noqa: E402  (same folder)
from quadmpc.quadrotor.controllers import ControllerConfig  # noqa: E402
from quadmpc.quadrotor.estimation import estimator_for_plant  # noqa: E402
from quadmpc.engine.io import atomic_path, atomic_write_text, strict_json  # noqa: E402
from quadmpc.quadrotor.params import VehicleParams  # noqa: E402
from quadmpc.quadrotor.plants import RigidBodyPlant  # noqa: E402
from quadmpc.quadrotor.presets import preset_config  # noqa: E402
from quadmpc.quadrotor.references import Circle  # noqa: E402

LABELS = ("cgmres (paper)", "improved (paper)", "smc", "cgmres 100 Hz", "cgmres ×10+KF", "cgmres preset, no KF",
          "cgmres preset")


def configs(ref: Circle, plant) -> dict:
    """The configurations flown on the circle ``ref`` for the nominal ``plant``."""
    preset = preset_config("offset-free", plant, reference=ref)
    return {
        "cgmres (paper)": ControllerConfig(name="cgmres", reference=ref),
        "improved (paper)": ControllerConfig(name="improved", reference=ref),
        "smc": ControllerConfig(name="smc", reference=ref),
        "cgmres 100 Hz": ControllerConfig(name="cgmres", reference=ref, rate=100.0, discretization="rk4",
                                          first_interval="update"),
        "cgmres ×10+KF": ControllerConfig(name="cgmres", reference=ref, estimator=estimator_for_plant(plant, 2.0),
                                          **FAST),
        "cgmres preset, no KF": dataclasses.replace(preset, estimator=None),
        "cgmres preset": preset,
    }


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--speeds", type=float, nargs="+", default=[0.5, 1.0, 1.5, 2.0, 2.5, 3.0])
    parser.add_argument("--duration", type=float, default=20.0)
    parser.add_argument("--figure", default="docs/img/fast_tracking.png")
    parser.add_argument("--out", default=None)
    parser.add_argument("--json", default=None)
    args = parser.parse_args()

    from quadmpc.quadrotor.rotorpy.plant import RotorpyPlant
    from quadmpc.quadrotor.rotorpy.vehicle import RotorpyVehicle

    params = VehicleParams()
    vehicle = RotorpyVehicle()
    plants = {"own rigid": RigidBodyPlant(), "rotorpy": RotorpyPlant(params=params, vehicle=vehicle)}
    steppers: dict = {}

    def stepper(plant: str, dt: float):
        key = (plant, round(dt, 12))
        if key not in steppers:
            steppers[key] = (RigidBodyPlant(outer_dt=dt) if plant == "own rigid"
                             else RotorpyPlant(params=params, vehicle=vehicle, outer_dt=dt)).compile()
        return steppers[key]

    results: dict = {p: {label: {} for label in LABELS} for p in plants}
    t0 = time.perf_counter()
    for v in args.speeds:
        ref = Circle(radius=1.5, omega=v / 1.5)
        for plant, nominal in plants.items():
            for label, config in configs(ref, nominal).items():
                row = fly(config, stepper(plant, config.update_period), args.duration)
                results[plant][label][v] = row
                print(f"{v:4.1f} m/s {plant:9s} {label:17s} {row['status']:>4s} {row['rmse_after_5s_mm']:9.2f} mm "
                      f"(max {row['max_after_5s_mm']:.1f}) fallback {100 * row['fallback_rate']:.0f} %", flush=True)

    fig, axes = plt.subplots(1, len(plants), figsize=(11, 4.2), sharey=True)
    for ax, plant in zip(axes, plants):
        for label in LABELS:
            ys = [results[plant][label][v]["rmse_after_5s_mm"] for v in args.speeds]
            ax.semilogy(args.speeds, ys, marker="o", label=label)
        ax.axhline(10.0, color="0.6", lw=0.8, ls="--")
        ax.axhline(30.0, color="0.6", lw=0.8, ls=":")
        ax.set_title(f"circle r = 1.5 m, {plant}")
        ax.set_xlabel("speed [m/s]")
        ax.grid(True, which="both", alpha=0.3)
    axes[0].set_ylabel("RMSE after 5 s [mm]")
    axes[-1].legend(fontsize=8)
    fig.tight_layout()
    with atomic_path(args.figure) as tmp:
        fig.savefig(tmp, dpi=110, format="png")
    plt.close(fig)

    lines = ["| plant | controller | " + " | ".join(f"{v:g} m/s" for v in args.speeds) + " |",
             "|---|---|" + "---|" * len(args.speeds)]
    for plant in plants:
        for label in LABELS:
            cells = [f"{results[plant][label][v]['rmse_after_5s_mm']:.2f}" for v in args.speeds]
            lines.append(f"| {plant} | {label} | " + " | ".join(cells) + " |")
    table = "\n".join(lines)
    print(f"\nRMSE after 5 s in mm, circle r = 1.5 m, {args.duration:g} s, N = 10; {time.perf_counter() - t0:.0f} s wall")
    print(table)
    if args.out:
        atomic_write_text(args.out, table + "\n")
    if args.json:
        atomic_write_text(args.json, json.dumps(strict_json({"speeds": args.speeds, "results": results}), indent=2) + "\n")


if __name__ == "__main__":
    main()
