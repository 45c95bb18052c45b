"""The one vehicle description every part reads: :class:`Vehicle`, its named vehicles and its files.

A :class:`Vehicle` states a quadrotor once: mass, gravity, the inertia matrix
(products of inertia allowed), the thrust range, the linear rotor drag, the
motor time constant, the attitude loop's gains and, for rotorpy's multirotor,
the rotor layout and aerodynamics (:class:`~quadmpc.quadrotor.rotorpy.vehicle.RotorpyVehicle`,
field ``rotors``, :class:`quadmpc.quadrotor.rotors.RotorpyVehicle`). Where rotors are given, the thrust range, the drag, the
motor time constant and the attitude gains are *derived* from them (a value
given beside them must agree), so there is one source of each number.

The plants (:func:`quadmpc.quadrotor.plant_factory.make_plant`) and the
controllers (:func:`quadmpc.quadrotor.presets.preset_config`,
:class:`~quadmpc.quadrotor.controllers.ControllerConfig`) are built from one;
:attr:`Vehicle.params` is the rigid-body view (mass, gravity, the diagonal of
the inertia) the prediction models take, :func:`force_box` the controller's
input box.

Three vehicles have names (:data:`~quadmpc.quadrotor.names.VEHICLE_NAMES`):
``paper`` (the paper's 1.12 kg and inertia on rotorpy's hummingbird rotors,
the vehicle of every paper result; old names ``paper-hummingbird`` and,
without rotorpy's aerodynamics, ``paper-hummingbird-noaero``), and rotorpy's
stock ``hummingbird`` and ``crazyflie``, read from rotorpy's own parameter
modules (rotorpy is imported only for those two). Any other vehicle comes from
rotorpy's ``quad_params`` dictionary (:meth:`Vehicle.from_quad_params`) or a
TOML file (:func:`load_vehicle`, :meth:`Vehicle.to_toml`; the format is in
docs/vehicle.md and ``quadmpc/quadrotor/vehicles/``).
"""

from __future__ import annotations

import dataclasses
import math
from dataclasses import dataclass
from pathlib import Path
from types import MappingProxyType
from typing import Any, ClassVar, Mapping, Optional

import numpy as np

from quadmpc.engine.validation import FieldError, InstanceOf, OrNone, Real, Spec, Text, Vector, check_fields
from quadmpc.quadrotor.names import VEHICLE_ALIASES, VEHICLE_NAMES
from quadmpc.quadrotor.params import MAX_GRAVITY, MAX_INERTIA, MAX_MASS, PAPER_U_MAX, PAPER_U_MIN, VehicleParams
from quadmpc.quadrotor.rotors import RotorpyVehicle, quad_params

__all__ = [
    "REFERENCE_GRAVITY",
    "REFERENCE_MASS",
    "Vehicle",
    "force_box",
    "linear_rotor_drag",
    "load_vehicle",
    "vehicle_from_name",
    "vehicle_from_name_or_file",
    "vehicle_of",
]

#: Mass (kg) and gravity (m/s²) of the vehicle the paper's box (and the preset's numbers) were tuned for: a derived
#: force box is that box in units of the hover force m g (:func:`force_box`).
REFERENCE_MASS = 1.12
REFERENCE_GRAVITY = 9.81

# Thrust and drag values a vehicle may state beside its rotors must agree with the rotors' to this relative
# tolerance (a TOML file written by to_toml prints them with 17 significant digits).
_AGREE_RTOL = 1e-9
_THRUST = Real(lo=0.0, hi=1e6, unit="N")
_GAIN_P = Real(lo=0.0, hi=1e6, lo_open=True, unit="1/s²")
_GAIN_D = Real(lo=0.0, hi=1e4, unit="1/s")
_FORCE = Real(lo=-1e6, hi=1e6, unit="N")
_SCALE = Real(lo=0.0, lo_open=True)


def linear_rotor_drag(mass: float, gravity: float, rotors: RotorpyVehicle) -> tuple[float, float, float]:
    """rotorpy's rotor H-force ``−ω_i diag(k_d, k_d, k_z) v`` summed over 4 rotors at hover speed, N·s/m.

    ``D = 4 ω_hover (k_d, k_d, k_z)`` with ``ω_hover = sqrt(m g / (4 k_eta))`` (body axes ≈ world axes near
    hover): (0.2495, 0.2495, 0.4864) N·s/m for the ``paper`` vehicle.
    """
    w = 4.0 * math.sqrt(mass * gravity / (4.0 * rotors.k_eta))
    return (w * rotors.k_d, w * rotors.k_d, w * rotors.k_z)


def _inertia_matrix(name: str, value: Any) -> tuple:
    """A 3-vector (principal moments) or a 3 × 3 matrix as a symmetric tuple of tuples, kg·m²."""
    moment = Real(lo=-MAX_INERTIA, hi=MAX_INERTIA, unit="kg·m²")
    rows = value
    if isinstance(value, np.ndarray):
        rows = value.tolist()
    if isinstance(rows, (list, tuple)) and len(rows) == 3 and not any(isinstance(r, (list, tuple)) for r in rows):
        diag = Vector(Real(lo=0.0, hi=MAX_INERTIA, lo_open=True, unit="kg·m²"), 3).check(name, rows)
        return tuple(tuple(diag[i] if i == j else 0.0 for j in range(3)) for i in range(3))
    matrix = Vector(Vector(moment, 3), 3).check(name, rows)
    for i in range(3):
        for j in range(i + 1, 3):
            if matrix[i][j] != matrix[j][i]:
                raise FieldError(name, f"{name} must be symmetric (a 3 × 3 matrix of kg·m²), got [{i}][{j}] = "
                                       f"{matrix[i][j]:g} and [{j}][{i}] = {matrix[j][i]:g}")
    lowest = float(np.linalg.eigvalsh(np.array(matrix)).min())
    if not lowest > 0.0:
        raise FieldError(name, f"{name} must be positive definite (principal moments > 0 kg·m²), got a smallest "
                               f"principal moment {lowest:g} kg·m²")
    return matrix


def _agree(owner: str, key: str, given: Optional[float], derived: float, why: str) -> float:
    """``derived``; if ``given`` is set it must agree with it (relative :data:`_AGREE_RTOL`)."""
    if given is not None and abs(given - derived) > _AGREE_RTOL * max(abs(derived), 1e-300):
        raise FieldError(f"{owner}.{key}", f"{owner}.{key} ({given:.17g}) must equal {why} ({derived:.17g}) "
                                           f"or be left out")
    return derived


@dataclass(frozen=True)
class Vehicle:
    """A quadrotor, described once (module docstring).

    Parameters
    ----------
    name : str
        What results and reports call it. Non-empty.
    mass : float
        m, kg. Valid: (0, 1e4].
    inertia : 3 × 3 tuple of tuples of float, or 3 floats
        Inertia matrix about the centre of mass in body axes, kg·m²;
        symmetric and positive definite; products of inertia allowed (only
        the rotorpy plant flies them). Three numbers are the principal
        moments. Each entry in [−1e4, 1e4].
    gravity : float
        g, m/s², along −z of the world. Default 9.81 (rotorpy's). Valid: (0, 100].
    rotors : RotorpyVehicle or None
        Rotor layout, rotor and frame aerodynamics, motor time constant and
        attitude gains (rotorpy's ``quad_params``); needed on the rotorpy
        plant. Default None (a vehicle for quadmpc's own plants).
    thrust_max : float or None
        Largest collective thrust, N; at least the weight ``m g``. Derived
        from the rotors (``Σ k_eta ω_max²``) when given; required without them.
    thrust_min : float or None
        Smallest collective thrust, N, ≥ 0 and below the weight; derived from
        the rotors (``Σ k_eta ω_min²``), else default 0.
    drag : tuple of 3 float or None
        Linear rotor drag D (world x, y, z) near hover, N·s/m, each in
        [0, 100]: derived from the rotors (:func:`linear_rotor_drag`; zero
        with their aerodynamics off), else default (0, 0, 0). quadmpc's own
        plants fly without aerodynamic drag.
    motor_time_constant : float or None
        First-order motor response, s, in [0, 1]: the rotors' ``tau_m``, else
        default 0.
    kp_att, kd_att : float or None
        Attitude-loop gains of rotorpy's ``cmd_ctatt``, 1/s² in (0, 1e6] and
        1/s in [0, 1e4]: the rotors' (``kp_att``, ``kd_att``); without rotors
        None (the own plants' attitude PID is their own).
    u_min, u_max : tuple of 3 float or None
        An explicit force box (world frame, N) for the controllers; None
        (default) derives it (:func:`force_box`). Valid: ``u_min < u_max``,
        each in [−1e6, 1e6]; the box must be one the rotors can produce:
        ``thrust_min <= u_min[2] < m g < u_max[2]`` and ``u_min[2] <
        thrust_max``.
    scaled_from : str or None
        The name of the vehicle this one is a scaled copy of
        (:meth:`scaled`: a model-mismatch plant); default None. Such a copy
        need not hover nor fit its force box (a plant 50 times too heavy is
        an experiment, refused by what it cannot fly), so the thrust and box
        rules above are not applied to it.

    Raises
    ------
    ValueError
        A :class:`~quadmpc.engine.validation.FieldError` naming ``Vehicle.<field>`` and its valid range.
    """

    name: str
    mass: float
    inertia: Any
    gravity: float = 9.81
    rotors: Optional[RotorpyVehicle] = None
    thrust_max: Optional[float] = None
    thrust_min: Optional[float] = None
    drag: Optional[tuple] = None
    motor_time_constant: Optional[float] = None
    kp_att: Optional[float] = None
    kd_att: Optional[float] = None
    u_min: Optional[tuple] = None
    u_max: Optional[tuple] = None
    scaled_from: Optional[str] = None

    #: Valid values of the fields checked on their own (``inertia`` and the derived values are checked after).
    FIELD_SPECS: ClassVar[Mapping[str, Spec]] = MappingProxyType({
        "name": Text(),
        "mass": Real(lo=0.0, hi=MAX_MASS, lo_open=True, unit="kg"),
        "gravity": Real(lo=0.0, hi=MAX_GRAVITY, lo_open=True, unit="m/s²"),
        "rotors": OrNone(InstanceOf(RotorpyVehicle)),
        "thrust_max": OrNone(_THRUST),
        "thrust_min": OrNone(_THRUST),
        "drag": OrNone(Vector(Real(lo=0.0, hi=100.0, unit="N·s/m"), 3)),
        "motor_time_constant": OrNone(Real(lo=0.0, hi=1.0, unit="s")),
        "kp_att": OrNone(_GAIN_P),
        "kd_att": OrNone(_GAIN_D),
        "u_min": OrNone(Vector(_FORCE, 3)),
        "u_max": OrNone(Vector(_FORCE, 3)),
        "scaled_from": OrNone(Text()),
    })

    def __post_init__(self) -> None:
        check_fields(self, **self.FIELD_SPECS)
        inertia = _inertia_matrix("Vehicle.inertia", self.inertia)
        set_ = lambda key, value: object.__setattr__(self, key, value)  # noqa: E731
        set_("inertia", inertia)
        rotors = self.rotors
        if rotors is not None:
            diagonal_products = (inertia[0][1], inertia[1][2], inertia[0][2])
            if tuple(rotors.inertia_products) != diagonal_products:
                if any(rotors.inertia_products):
                    raise FieldError("Vehicle.rotors", "Vehicle.rotors.inertia_products must be those of "
                                     f"Vehicle.inertia {diagonal_products} (or zero), got {rotors.inertia_products}")
                # The rotor part carries the products rotorpy's rigid body flies: one value, the matrix's.
                rotors = dataclasses.replace(rotors, inertia_products=diagonal_products)
                set_("rotors", rotors)
            n = len(rotors.rotor_directions)
            set_("thrust_max", _agree("Vehicle", "thrust_max", self.thrust_max,
                                      n * rotors.k_eta * rotors.rotor_speed_max ** 2, "the rotors' Σ k_eta ω_max²"))
            set_("thrust_min", _agree("Vehicle", "thrust_min", self.thrust_min,
                                      n * rotors.k_eta * rotors.rotor_speed_min ** 2, "the rotors' Σ k_eta ω_min²"))
            drag = linear_rotor_drag(self.mass, self.gravity, rotors) if rotors.aero else (0.0, 0.0, 0.0)
            if self.drag is not None:
                for i in range(3):
                    _agree("Vehicle", f"drag[{i}]", self.drag[i], drag[i], "the rotors' linear drag at hover")
            set_("drag", drag)
            set_("motor_time_constant", _agree("Vehicle", "motor_time_constant", self.motor_time_constant,
                                               rotors.tau_m, "rotors.tau_m"))
            set_("kp_att", _agree("Vehicle", "kp_att", self.kp_att, rotors.kp_att, "rotors.kp_att"))
            set_("kd_att", _agree("Vehicle", "kd_att", self.kd_att, rotors.kd_att, "rotors.kd_att"))
        else:
            if self.thrust_max is None:
                raise FieldError("Vehicle.thrust_max", "Vehicle.thrust_max is missing: a vehicle without rotors "
                                 f"states its largest collective thrust, a finite number >= m g = "
                                 f"{self.hover_force:g} N")
            set_("thrust_min", 0.0 if self.thrust_min is None else self.thrust_min)
            set_("drag", (0.0, 0.0, 0.0) if self.drag is None else self.drag)
            set_("motor_time_constant", 0.0 if self.motor_time_constant is None else self.motor_time_constant)
        weight = self.hover_force
        if self.scaled_from is not None:
            return
        if not self.thrust_max >= weight:
            raise FieldError("Vehicle.thrust_max", f"Vehicle.thrust_max must be >= the weight m g = {weight:g} N "
                             f"(a vehicle that can hover), got {self.thrust_max:g} N")
        if not self.thrust_min < weight:
            raise FieldError("Vehicle.thrust_min", f"Vehicle.thrust_min must be < the weight m g = {weight:g} N, "
                             f"got {self.thrust_min:g} N")
        self._check_box()

    def _check_box(self) -> None:
        if (self.u_min is None) != (self.u_max is None):
            missing = "u_max" if self.u_max is None else "u_min"
            raise FieldError(f"Vehicle.{missing}", f"Vehicle.{missing} is missing: an explicit force box states "
                                                   "both u_min and u_max (N)")
        if self.u_min is None:
            return
        for i in range(3):
            if not self.u_min[i] < self.u_max[i]:
                raise FieldError(f"Vehicle.u_min[{i}]", f"Vehicle.u_min[{i}] must be < u_max[{i}] = "
                                                        f"{self.u_max[i]:g} N, got {self.u_min[i]:g} N")
        lo, hi, weight = self.u_min[2], self.u_max[2], self.hover_force
        if not self.thrust_min <= lo < min(weight, self.thrust_max):
            raise FieldError("Vehicle.u_min[2]", f"Vehicle.u_min[2] must be a force the rotors can produce below "
                             f"the weight: in [thrust_min, m g) = [{self.thrust_min:g}, {weight:g}) N, got {lo:g} N")
        if not hi > weight:
            raise FieldError("Vehicle.u_max[2]", f"Vehicle.u_max[2] must be > the weight m g = {weight:g} N "
                                                 f"(a box in which the vehicle can hover), got {hi:g} N")

    # ------------------------------------------------------------------ derived values
    @property
    def hover_force(self) -> float:
        """The weight ``m g``, N: the thrust that hovers."""
        return self.mass * self.gravity

    @property
    def thrust_to_weight(self) -> float:
        """``thrust_max / (m g)`` (dimensionless, ≥ 1)."""
        return self.thrust_max / self.hover_force

    @property
    def principal_inertia(self) -> tuple[float, float, float]:
        """The principal moments of inertia (eigenvalues of :attr:`inertia`, ascending), kg·m²."""
        return tuple(float(v) for v in np.linalg.eigvalsh(np.array(self.inertia)))

    @property
    def inertia_diagonal(self) -> tuple[float, float, float]:
        """``(Ixx, Iyy, Izz)``, kg·m²."""
        return tuple(self.inertia[i][i] for i in range(3))

    @property
    def has_inertia_products(self) -> bool:
        """Whether an off-diagonal entry of :attr:`inertia` is non-zero."""
        return any(self.inertia[i][j] != 0.0 for i in range(3) for j in range(3) if i != j)

    @property
    def params(self) -> VehicleParams:
        """The rigid-body view the prediction models and quadmpc's own plants take: mass, gravity and the diagonal
        of the inertia."""
        return VehicleParams(mass=self.mass, gravity=self.gravity, inertia=self.inertia_diagonal)

    def require_rotors(self, what: str = "the rotorpy plant") -> RotorpyVehicle:
        """:attr:`rotors`, or a ValueError naming ``Vehicle.rotors`` when the vehicle has none."""
        if self.rotors is None:
            raise FieldError("Vehicle.rotors", f"Vehicle.rotors is missing: {what} needs the vehicle's rotor "
                             f"layout (vehicle {self.name!r} states none; see docs/vehicle.md, [rotors])")
        return self.rotors

    def scaled(self, mass: float = 1.0, inertia: float = 1.0) -> "Vehicle":
        """The same vehicle with mass and inertia multiplied by the given factors (model-mismatch studies).

        Parameters
        ----------
        mass, inertia : float
            Factors on the mass and on every entry of the inertia matrix (dimensionless, finite, > 0).

        Returns
        -------
        Vehicle
            Rotors, thrust range and force box unchanged; the derived drag follows the new hover speed. The
            name says the factors unless both are 1; ``scaled_from`` names the original.
        """
        mass = _SCALE.check("mass", mass)
        inertia = _SCALE.check("inertia", inertia)
        if mass == 1.0 and inertia == 1.0:
            return self
        derived = self.rotors is not None
        return dataclasses.replace(
            self, name=f"{self.name} (mass x{mass:g}, inertia x{inertia:g})", mass=self.mass * mass,
            scaled_from=self.scaled_from or self.name,
            inertia=tuple(tuple(v * inertia for v in row) for row in self.inertia),
            **({"thrust_max": None, "thrust_min": None, "drag": None, "motor_time_constant": None,
                "kp_att": None, "kd_att": None} if derived else {}),
        )

    # ------------------------------------------------------------------ rotorpy's format
    @classmethod
    def from_quad_params(cls, quad_params: Mapping[str, Any], name: str = "custom", *,
                         gravity: float = 9.81) -> "Vehicle":
        """The vehicle of rotorpy's parameter dictionary (``rotorpy.vehicles.hummingbird_params.quad_params``).

        Parameters
        ----------
        quad_params : mapping
            rotorpy's keys: ``mass``, ``Ixx`` … ``Ixz``, ``num_rotors`` (4),
            ``rotor_pos`` (``r1`` … ``r4``, m), ``rotor_directions``,
            ``k_eta``, ``k_m``, ``rotor_speed_min``/``max``, ``tau_m``
            (required); ``c_Dx/y/z``, ``k_d``, ``k_z``, ``k_h``, ``k_flap``,
            ``k_w``, ``k_v``, ``kp_att``, ``kd_att``, ``rotor_radius``,
            ``motor_noise_std`` (0 only: quadmpc's plant has no motor noise)
            optional, with ``rotorpy.vehicles.multirotor.Multirotor``'s
            defaults.
        name : str
            The vehicle's name.
        gravity : float
            m/s²; rotorpy's multirotor uses 9.81.

        Raises
        ------
        ValueError
            Naming ``quad_params['<key>']`` for a missing or invalid entry.
        """
        q = dict(quad_params)
        required = ("mass", "Ixx", "Iyy", "Izz", "Ixy", "Iyz", "Ixz", "num_rotors", "rotor_pos", "rotor_directions",
                    "k_eta", "k_m", "rotor_speed_min", "rotor_speed_max", "tau_m")
        for key in required:
            if key not in q:
                raise FieldError(f"quad_params['{key}']", f"quad_params['{key}'] is missing (rotorpy's multirotor "
                                                          f"reads it; keys of rotorpy.vehicles.hummingbird_params)")
        if q["num_rotors"] != 4 or not isinstance(q["rotor_pos"], Mapping) or len(q["rotor_pos"]) != 4:
            raise FieldError("quad_params['num_rotors']", "quad_params['num_rotors'] must be 4 with four rotor_pos "
                             f"entries (quadmpc flies quadrotors), got {q['num_rotors']!r}")
        if float(q.get("motor_noise_std", 0.0)) != 0.0:
            raise FieldError("quad_params['motor_noise_std']", "quad_params['motor_noise_std'] must be 0 rad/s "
                             "(quadmpc's rotorpy plant has no motor noise)")
        pos = tuple(tuple(float(c) for c in np.asarray(p, dtype=float).reshape(3)) for p in q["rotor_pos"].values())
        directions = tuple(int(d) for d in np.asarray(q["rotor_directions"]).reshape(-1))
        rotors = RotorpyVehicle(
            arm_length=None, rotor_radius=q.get("rotor_radius"), rotor_pos=pos, rotor_directions=directions,
            k_eta=q["k_eta"], k_m=q["k_m"], rotor_speed_min=float(q["rotor_speed_min"]),
            rotor_speed_max=float(q["rotor_speed_max"]),
            c_d=(q.get("c_Dx", 0.0), q.get("c_Dy", 0.0), q.get("c_Dz", 0.0)),
            k_d=q.get("k_d", 0.0), k_z=q.get("k_z", 0.0), k_h=q.get("k_h", 0.0), k_flap=q.get("k_flap", 0.0),
            tau_m=q["tau_m"], kp_att=float(q.get("kp_att", 3000.0)), kd_att=float(q.get("kd_att", 360.0)),
            k_w=float(q.get("k_w", 1.0)), k_v=float(q.get("k_v", 10.0)),
        )
        inertia = ((q["Ixx"], q["Ixy"], q["Ixz"]), (q["Ixy"], q["Iyy"], q["Iyz"]), (q["Ixz"], q["Iyz"], q["Izz"]))
        return cls(name=name, mass=q["mass"], inertia=inertia, gravity=gravity, rotors=rotors)

    def to_quad_params(self) -> dict[str, Any]:
        """rotorpy's parameter dictionary of this vehicle (for ``Multirotor`` and ``SE3Control``).

        Raises
        ------
        ValueError
            If the vehicle has no rotors (:meth:`require_rotors`).
        """
        return quad_params(self.params, self.require_rotors("rotorpy's parameter dictionary"))

    # ------------------------------------------------------------------ records and files
    def to_dict(self) -> dict[str, Any]:
        """JSON-serialisable description (every stated and derived value; stored in results)."""
        out: dict[str, Any] = {
            "name": self.name, "mass": self.mass, "gravity": self.gravity,
            "inertia": [list(row) for row in self.inertia], "thrust_max": self.thrust_max,
            "thrust_min": self.thrust_min, "drag": list(self.drag), "motor_time_constant": self.motor_time_constant,
            "kp_att": self.kp_att, "kd_att": self.kd_att,
        }
        try:
            u_min, u_max = force_box(self)
            out["force_box"] = {"u_min": list(u_min), "u_max": list(u_max), "derived": self.u_min is None}
        except ValueError as exc:  # a scaled copy too heavy to steer is a plant, not a controller's model
            out["force_box"] = {"error": str(exc)}
        if self.rotors is not None:
            out["rotors"] = self.rotors.to_dict()
        return out

    def to_toml(self) -> str:
        """The vehicle as a TOML vehicle file (read back by :func:`load_vehicle` to the same vehicle)."""
        from quadmpc.quadrotor.vehicle_file import vehicle_toml

        return vehicle_toml(self, Vehicle)

    @classmethod
    def from_toml(cls, path: Any) -> "Vehicle":
        """The vehicle of a TOML vehicle file (:func:`load_vehicle`)."""
        return load_vehicle(path)


# ---------------------------------------------------------------------- the force box
def force_box(vehicle: Any, min_thrust_fraction: Optional[float] = None,
              tilt_limit: Optional[float] = None) -> tuple[tuple[float, float, float], tuple[float, float, float]]:
    """The controllers' input box on the world-frame force of a vehicle, N: ``(u_min, u_max)``.

    The one force box of the package. A vehicle's explicit box (``u_min``/``u_max``; the ``paper`` vehicle's is
    the paper's (−8, −8, 2) to (8, 8, 22) N) is returned as stated. Otherwise the paper's box in units of the
    hover force: the paper's box times ``m g / (m_ref g_ref)`` (m_ref = 1.12 kg, g_ref = 9.81 m/s²), that is
    ±0.728 m g sideways (a tilt limit of 36.1° at hover thrust) and 0.182 to 2.002 m g along z; then the z
    bounds kept within ``[thrust_min, thrust_max]`` and the xy bound within ``sqrt(thrust_max² − (m g)²)``
    (the side force that still holds the weight), so that the box asks for no force the rotors cannot give
    along its axes. In accelerations ``u/m`` the box is then the same on every vehicle, which is what makes
    the derived weights (:func:`quadmpc.quadrotor.derive.derived_weights`) one closed-loop behaviour.

    Parameters
    ----------
    vehicle : Vehicle or quadmpc.quadrotor.derive.VehicleLike
        Read for ``mass`` (kg), ``gravity`` (m/s²), ``thrust_max`` (N or None = no limit) and, where it has
        them, ``thrust_min`` (N) and an explicit ``u_min``/``u_max`` (N).
    min_thrust_fraction : float or None
        Least z force as a fraction of the hover force m g, in (0, 1); None = the paper's 2/10.9872 = 0.182.
    tilt_limit : float or None
        Largest tilt at hover thrust, rad, in (0, π/2): the xy bound is ``m g tan(tilt_limit)``; None = the
        paper's ±8 N at 10.9872 N (36.1°).

    Returns
    -------
    (u_min, u_max) : two tuples of 3 float, N
        The reference vehicle (1.12 kg, 9.81 m/s², no thrust limit) gets exactly (−8, −8, 2)–(8, 8, 22).

    Raises
    ------
    ValueError
        ``thrust_max`` at or below the hover force, or a fraction or tilt outside its range.
    """
    explicit = getattr(vehicle, "u_min", None)
    if explicit is not None and min_thrust_fraction is None and tilt_limit is None:
        return tuple(vehicle.u_min), tuple(vehicle.u_max)
    hover = float(vehicle.mass) * float(vehicle.gravity)
    k = hover / (REFERENCE_MASS * REFERENCE_GRAVITY)
    lo = [v * k for v in PAPER_U_MIN]
    hi = [v * k for v in PAPER_U_MAX]
    if min_thrust_fraction is not None:
        lo[2] = Real(lo=0.0, hi=1.0, lo_open=True, hi_open=True).check("min_thrust_fraction",
                                                                      min_thrust_fraction) * hover
    if tilt_limit is not None:
        tilt = Real(lo=0.0, hi=math.pi / 2, lo_open=True, hi_open=True, unit="rad").check("tilt_limit", tilt_limit)
        side = hover * math.tan(tilt)
        lo[0:2], hi[0:2] = [-side, -side], [side, side]
    t_min = getattr(vehicle, "thrust_min", None)
    if t_min:
        lo[2] = max(lo[2], float(t_min))
    t_max = getattr(vehicle, "thrust_max", None)
    if t_max is not None:
        t_max = float(t_max)
        if not t_max > hover:
            raise FieldError("thrust_max", f"thrust_max ({t_max:g} N) must exceed the hover force m g = {hover:g} N "
                                           "for a force box in which the vehicle can steer")
        hi[2] = min(hi[2], t_max)
        side = math.sqrt(t_max * t_max - hover * hover)
        hi[0:2] = [min(h, side) for h in hi[0:2]]
        lo[0:2] = [max(v, -side) for v in lo[0:2]]
    return tuple(lo), tuple(hi)


# ---------------------------------------------------------------------- named vehicles
def _paper(aero: bool = True) -> Vehicle:
    base = VehicleParams()
    return Vehicle(name="paper" if aero else "paper-hummingbird-noaero", mass=base.mass, gravity=base.gravity,
                   inertia=base.inertia, rotors=RotorpyVehicle(aero=aero), u_min=PAPER_U_MIN, u_max=PAPER_U_MAX)


def _rotorpy_stock(name: str) -> Vehicle:
    """rotorpy's own vehicle ``name`` (its ``rotorpy.vehicles.<name>_params.quad_params``)."""
    import importlib

    try:
        module = importlib.import_module(f"rotorpy.vehicles.{name}_params")
    except ImportError:
        raise FieldError("vehicle", f"vehicle {name!r} is rotorpy's own, and rotorpy is not installed: "
                                    "pip install 'quadmpc[rotorpy]'") from None
    return Vehicle.from_quad_params(module.quad_params, name=name)


def vehicle_of(params: VehicleParams, rotors: Optional[RotorpyVehicle] = None) -> Vehicle:
    """The vehicle a plant built from bare :class:`VehicleParams` (and rotorpy's rotor values) flies.

    The ``paper`` vehicle (or its rotorpy variant) when they are the paper's; otherwise a vehicle named ``custom``
    of these values on the given rotors (default the paper vehicle's), with its force box derived
    (:func:`force_box`).
    """
    InstanceOf(VehicleParams).check("params", params)
    rotors = RotorpyVehicle() if rotors is None else InstanceOf(RotorpyVehicle).check("rotors", rotors)
    paper = _paper(aero=rotors.aero)
    if params == paper.params and rotors == paper.rotors:
        return paper
    return Vehicle(name="custom", mass=params.mass, gravity=params.gravity, inertia=params.inertia, rotors=rotors)


def vehicle_from_name(name: str) -> Vehicle:
    """The named vehicle (:data:`~quadmpc.quadrotor.names.VEHICLE_NAMES`, or an old name of
    :data:`~quadmpc.quadrotor.names.VEHICLE_ALIASES`).

    ``paper``: the paper's 1.12 kg and inertia (0.01, 0.0082, 0.0148 kg·m²) on
    rotorpy's hummingbird rotors, arms and gains (0.225 m arms, ω ≤ 707 rad/s:
    19.99 N), with the paper's force box; ``hummingbird``, ``crazyflie``:
    rotorpy's own ``quad_params`` (rotorpy is imported for these two only).

    Raises
    ------
    ValueError
        For an unknown name (the message lists the valid ones); rotorpy missing for its vehicles.
    """
    if name == "paper" or name == "paper-hummingbird":
        return _paper()
    if name == "paper-hummingbird-noaero":
        return _paper(aero=False)
    if name in VEHICLE_NAMES:
        return _rotorpy_stock(name)
    raise FieldError("vehicle", f"vehicle must be one of {', '.join(VEHICLE_NAMES)} (or "
                                f"{', '.join(VEHICLE_ALIASES)}) or a TOML vehicle file (*.toml), got {name!r}")


def vehicle_from_name_or_file(value: Any) -> Vehicle:
    """A :class:`Vehicle` as given, a named vehicle (:func:`vehicle_from_name`) or a TOML file (:func:`load_vehicle`).

    A string ending in ``.toml`` (or naming an existing file) is a file; any other string a name.
    """
    if isinstance(value, Vehicle):
        return value
    if isinstance(value, Path) or (isinstance(value, str) and (value.endswith(".toml") or Path(value).is_file())):
        return load_vehicle(value)
    if not isinstance(value, str):
        raise FieldError("vehicle", f"vehicle must be a Vehicle, a vehicle name or a TOML file, got "
                                    f"{type(value).__name__}")
    return vehicle_from_name(value)


def load_vehicle(path: Any) -> Vehicle:
    """The vehicle of a TOML vehicle file (format: docs/vehicle.md).

    Raises
    ------
    ValueError
        Naming the file and the key (``vehicle file v.toml, key 'mass': ...``) for a missing, unknown or
        invalid entry; a missing or unreadable file.
    """
    from quadmpc.quadrotor.vehicle_file import read_vehicle_file

    return read_vehicle_file(path, Vehicle)
