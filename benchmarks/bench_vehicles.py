"""The derived settings (quadmpc.quadrotor.derive) on several vehicles on rotorpy (a script, not a test).

Flies the paper's lissajous on the rotorpy plant (rotorpy's ``cmd_ctatt``
attitude loop, aerodynamics on, no wind) with these vehicles:

================  =============================================================  ==========
vehicle           what                                                           role
================  =============================================================  ==========
paper             the paper vehicle on rotorpy (``RotorpyVehicle()``, 1.12 kg)     reference
hummingbird       rotorpy's stock ``hummingbird_params.quad_params`` (0.5 kg)    fitted on
crazyflie         rotorpy's stock ``crazyflie_params.quad_params`` (30 g,        fitted on
                  τ_m = 72 ms)
scaled-5kg        the stock hummingbird scaled physically (length λ, Froude       fitted on
                  time λ^½) to 5 kg                                              (ζ_aux rule)
crazyflie-2kg     the stock crazyflie scaled the same way to 2 kg (τ_m 145 ms)   fitted on
                                                                                 (ζ_aux rule)
scaled-250g       the stock hummingbird scaled to 0.25 kg                        held out
crazyflie-300g    the stock crazyflie scaled to 0.3 kg                           held out
================  =============================================================  ==========

and these controllers (N = 10, k_max = 5), each built as ``quadmpc track --plant rotorpy --vehicle V
--preset offset-free`` builds it (every setting derived from the vehicle: mass, inertia, force box, R and ρ,
ζ_aux's gains, the filter's lag, drag and thrust limit):

=================  ===========================================================
label              configuration
=================  ===========================================================
cgmres             ``preset_config("offset-free", plant, "cgmres")``
improved           the same with the strict Lyapunov check
smc                ζ_aux alone at the preset's 100 Hz:
                   ``ControllerConfig(name="smc", rate=100, vehicle=vehicle)``
                   (the paper's k1 = k2 = 4 in the vehicle's scale, its box)
rotorpy-se3        rotorpy's SE3 controller at 1 kHz (its default gains)
=================  ===========================================================

Per run: status, RMSE and max error after 5 s (mm), whether it diverged, the
share of inner steps after 5 s with a rotor command clipped to a speed limit,
ζ_aux's share of updates. ``--json`` writes the numbers.

Usage::

    .venv/bin/python benchmarks/bench_vehicles.py [--duration 30] [--vehicles paper hummingbird ...]
        [--controllers cgmres ...] [--reference lissajous|figure8|circle] [--aux-leak 0]
        [--json build/reports/bench_vehicles.json]
"""

from __future__ import annotations

import argparse
import dataclasses
import json
import time

import numpy as np

from quadmpc.engine.io import atomic_write_text, strict_json
from quadmpc.quadrotor.controllers import ControllerConfig, make_controller
from quadmpc.quadrotor.params import VehicleParams
from quadmpc.quadrotor.plant_factory import make_plant
from quadmpc.quadrotor.presets import OFFSET_FREE, preset_config
from quadmpc.quadrotor.references import Circle, Figure8, Lissajous
from quadmpc.quadrotor.sim import simulate
from quadmpc.quadrotor.vehicle import force_box, vehicle_from_name, vehicle_of

VEHICLES = ("paper", "hummingbird", "crazyflie", "scaled-5kg", "crazyflie-2kg", "scaled-250g", "crazyflie-300g")
CONTROLLERS = ("cgmres", "improved", "smc", "rotorpy-se3")
#: The vehicles the derivation's one fitted rule (ζ_aux's attitude factor) was chosen on; the others are held out.
FITTED = ("hummingbird", "crazyflie", "scaled-5kg", "crazyflie-2kg")
#: The errors are taken after this time, s.
SETTLE = 5.0
#: The references flown (``--reference``): the paper's lissajous, and two fast paths on which the preset was
#: checked: a figure eight at up to 3.1 m/s and 0.52 g, a circle of 1.5 m at 3 m/s (ω = 2 rad/s).
REFERENCES = {"lissajous": Lissajous(), "figure8": Figure8(amplitude=(2.0, 1.0), omega=1.1),
              "circle": Circle(radius=1.5, omega=2.0)}


def from_quad_params(qp: dict):
    """(VehicleParams, RotorpyVehicle) of a rotorpy ``quad_params`` dict (no products of inertia)."""
    from quadmpc.quadrotor.rotorpy.vehicle import RotorpyVehicle

    arm = float(np.linalg.norm(qp["rotor_pos"]["r1"]))
    params = VehicleParams(mass=qp["mass"], inertia=(qp["Ixx"], qp["Iyy"], qp["Izz"]))
    vehicle = RotorpyVehicle(
        arm_length=arm, rotor_radius=qp.get("rotor_radius", 0.4 * arm), k_eta=qp["k_eta"], k_m=qp["k_m"],
        rotor_speed_min=float(qp["rotor_speed_min"]), rotor_speed_max=float(qp["rotor_speed_max"]),
        c_d=(qp["c_Dx"], qp["c_Dy"], qp["c_Dz"]), k_d=qp["k_d"], k_z=qp["k_z"], k_h=qp["k_h"],
        k_flap=qp["k_flap"], tau_m=qp["tau_m"], kp_att=float(qp["kp_att"]), kd_att=float(qp["kd_att"]))
    return params, vehicle


def scaled(params: VehicleParams, vehicle, mass: float):
    """A vehicle geometrically similar to ``(params, vehicle)`` of another mass (kg).

    Length λ = (m/m0)^(1/3); Froude similarity (the same thrust-to-weight, time ∝ λ^½): inertia ∝ m L²
    (λ⁵), rotor speeds ∝ λ^(−½), thrust coefficient ∝ m/ω² (λ⁴), yaw-moment coefficient ∝ k_eta L (λ⁵),
    rotor drag coefficients ∝ m/ω (λ^3.5, the same drag acceleration), frame drag and translational lift
    ∝ area (λ²), motor time constant ∝ λ^½, attitude gains kp ∝ 1/λ, kd ∝ λ^(−½).
    """
    lam = (mass / params.mass) ** (1.0 / 3.0)
    new_params = VehicleParams(mass=mass, gravity=params.gravity, inertia=tuple(i * lam**5 for i in params.inertia))
    new_vehicle = dataclasses.replace(
        vehicle, arm_length=vehicle.arm_length * lam, rotor_radius=vehicle.rotor_radius * lam,
        k_eta=vehicle.k_eta * lam**4, k_m=vehicle.k_m * lam**5,
        rotor_speed_min=vehicle.rotor_speed_min * lam**-0.5, rotor_speed_max=vehicle.rotor_speed_max * lam**-0.5,
        c_d=tuple(c * lam**2 for c in vehicle.c_d), k_d=vehicle.k_d * lam**3.5, k_z=vehicle.k_z * lam**3.5,
        k_h=vehicle.k_h * lam**2, tau_m=vehicle.tau_m * lam**0.5, kp_att=vehicle.kp_att / lam,
        kd_att=vehicle.kd_att * lam**-0.5)
    return new_params, new_vehicle


def vehicle(name: str):
    """The :class:`~quadmpc.quadrotor.vehicle.Vehicle` of a name of :data:`VEHICLES`."""
    if name in ("paper", "hummingbird", "crazyflie"):
        return vehicle_from_name(name)
    from rotorpy.vehicles.crazyflie_params import quad_params as crazyflie
    from rotorpy.vehicles.hummingbird_params import quad_params as hummingbird

    base, mass = {"crazyflie-2kg": (crazyflie, 2.0), "crazyflie-300g": (crazyflie, 0.3),
                  "scaled-250g": (hummingbird, 0.25), "scaled-5kg": (hummingbird, 5.0)}[name]
    return dataclasses.replace(vehicle_of(*scaled(*from_quad_params(base), mass)), name=name)


def controller(label: str, veh, plant, reference, aux_leak: float | None = None):
    """The controller of ``label`` for the nominal rotorpy ``plant`` flying ``veh`` along ``reference``
    (``aux_leak``: ζ_aux's washout rate in 1/s of the C/GMRES controllers, None = the preset's)."""
    from quadmpc.quadrotor.rotorpy.adapter import RotorpySE3

    if label == "rotorpy-se3":
        ctrl = RotorpySE3(reference, params=veh.params, vehicle=veh.require_rotors(), dt=1e-3)
    elif label == "smc":
        ctrl = make_controller(ControllerConfig(name="smc", rate=OFFSET_FREE["rate"], vehicle=veh,
                                                reference=reference))
    else:
        extra = {} if aux_leak is None else {"aux_leak": aux_leak}
        ctrl = make_controller(preset_config("offset-free", plant, name=label, reference=reference, **extra))
    return ctrl


def fly(ctrl, stepper, duration: float, reference=REFERENCES["lissajous"]) -> dict:
    """One flight: errors after :data:`SETTLE` (mm), divergence, rotor-limit share after it, ζ_aux share."""
    early: dict = {}

    def progress(k: int, _K: int) -> None:
        if not early and k * ctrl.dt >= SETTLE - 1e-9:
            early.update(stepper.run_info())

    result = simulate(ctrl, reference, stepper, duration=duration, progress=progress)
    late = result.t >= SETTLE
    err = np.linalg.norm(result.x[late, 0:3] - result.ref_p[late], axis=1)
    total = result.info.get("plant_run") or {}
    n_all, n_early = total.get("inner_steps", 0), early.get("inner_steps", 0)
    share = float("nan")
    if early and n_all > n_early:
        share = (total["rotor_saturation_share"] * n_all - early["rotor_saturation_share"] * n_early) / (n_all - n_early)
    diverged = result.status.value != "ok" or err.size == 0 or not np.all(np.isfinite(err))
    return {
        "status": result.status.value,
        "diverged": bool(diverged),
        "t_end_s": float(result.t[-1]),
        "rmse_after_5s_mm": float(1e3 * np.sqrt(np.mean(err**2))) if err.size and not diverged else float("nan"),
        "max_after_5s_mm": float(1e3 * err.max()) if err.size and not diverged else float("nan"),
        "rotor_limit_share_after_5s": share,
        "fallback_rate": float(result.metrics()["fallback_rate"]),
    }


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--duration", type=float, default=30.0)
    parser.add_argument("--vehicles", nargs="+", default=list(VEHICLES), choices=VEHICLES)
    parser.add_argument("--controllers", nargs="+", default=list(CONTROLLERS), choices=CONTROLLERS)
    parser.add_argument("--wind", default="none", choices=("none", "constant", "dryden"),
                        help="rotorpy's wind: none, constant 2 m/s along x, or Dryden (mean 2 m/s, σ (1, 1, 0.5) m/s)")
    parser.add_argument("--seed", type=int, default=0, help="the Dryden seed")
    parser.add_argument("--mass-scale", type=float, default=1.0,
                        help="the flown vehicle's mass and inertia × this; the controllers keep the nominal model")
    parser.add_argument("--reference", default="lissajous", choices=tuple(REFERENCES),
                        help="the path flown (REFERENCES)")
    parser.add_argument("--aux-leak", type=float, default=None,
                        help="ζ_aux's washout rate (1/s) of cgmres and improved; default the preset's (ω_d), 0 = the paper's law")
    parser.add_argument("--json", default=None, help="write the numbers here")
    args = parser.parse_args()

    from quadmpc.quadrotor.rotorpy.wind import WindSpec

    wind = {"none": WindSpec(), "constant": WindSpec(kind="constant", mean=(2.0, 0.0, 0.0)),
            "dryden": WindSpec(kind="dryden", mean=(2.0, 0.0, 0.0), sigma=(1.0, 1.0, 0.5), seed=args.seed)}[args.wind]

    reference = REFERENCES[args.reference]
    report: dict = {"reference": args.reference, "reference_key": reference.key(), "duration_s": args.duration, "settle_s": SETTLE, "wind": wind.to_dict(),
                    "mass_scale": args.mass_scale, "aux_leak": args.aux_leak, "fitted_on": list(FITTED), "vehicles": {}, "results": {}}
    t0 = time.perf_counter()
    for vname in args.vehicles:
        veh = vehicle(vname)
        plant = make_plant("rotorpy", veh, 0.01)
        config = preset_config("offset-free", plant)
        box = force_box(veh)
        report["vehicles"][vname] = {
            "vehicle": veh.to_dict(), "thrust_max_N": veh.thrust_max, "hover_N": veh.hover_force,
            "force_lag_s": config.estimator.lag, "u_min_N": list(box[0]), "u_max_N": list(box[1]),
            "drag_Ns_per_m": list(config.estimator.drag), "R": list(config.R), "rho": config.rho,
            "smc_k1_k2": [config.smc_gains.k1, config.smc_gains.k2],
            "fitted": vname in FITTED,
        }
        flown = dataclasses.replace(plant.with_vehicle(veh.scaled(args.mass_scale, args.mass_scale)), wind=wind)
        steppers = {0.01: flown.compile()}
        report["results"][vname] = {}
        for label in args.controllers:
            ctrl = controller(label, veh, plant, reference, args.aux_leak)
            dt = round(ctrl.dt, 12)
            if dt not in steppers:
                steppers[dt] = dataclasses.replace(flown, outer_dt=dt, thrust="projected").compile()
            row = fly(ctrl, steppers[dt], args.duration, reference)
            report["results"][vname][label] = row
            print(f"{vname:14s} {label:12s} {row['status']:>9s} {row['rmse_after_5s_mm']:8.2f} "
                  f"({row['max_after_5s_mm']:.1f}) mm  rotor limit {100 * row['rotor_limit_share_after_5s']:.2f} %  "
                  f"ζ_aux {100 * row['fallback_rate']:.0f} %  t_end {row['t_end_s']:.2f} s", flush=True)
    print(f"{time.perf_counter() - t0:.0f} s wall")
    if args.json:
        atomic_write_text(args.json, json.dumps(strict_json(report), indent=2) + "\n")


if __name__ == "__main__":
    main()
