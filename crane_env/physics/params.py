"""Crane data: one frozen, typed parameter object with units.

Coordinate frame (used everywhere in :mod:`crane_env.physics`): the inertial frame ``O0 x0 y0 z0`` has
its origin at the centre of the support rectangle on the plane of the support points S0..S3 (the
chassis reference plane), ``x`` pointing to the **rear** of the truck (where the boom rests at
``theta1 = 0``), ``y`` to the truck's **right** (as seen from the driver's seat, facing forward),
``z`` **up**: a right-handed set, which the rotations and cross products of the equations assume.
The supports are numbered

* S0 rear left   (x = x_rear,  y = -b)
* S1 front left  (x = x_front, y = -b)
* S2 front right (x = x_front, y = +b)
* S3 rear right  (x = x_rear,  y = +b)

so that slewing from the rear (``theta1 = 0``) in the positive sense (anticlockwise seen from above,
the boom swinging to the truck's right) unloads S0 and S1, the supports the paper plots in its
Fig. 7. The crane is mirror-symmetric about the x-z plane, so the opposite slew gives the same
figures with S3 and S2.

Every field is SI (m, kg, N/m, N m/rad, rad, dimensionless ratios). Each field's metadata holds its
unit, its validity range (wide, physical; a value outside raises ``ValueError`` naming the field) and
the source of the default value. ``docs/model.md`` lists them as a table.

What the ranges promise: every field at either end of its range, the others at their defaults, is a
crane the model simulates (a valid rest state at the paper's slewing pose that stays at rest, an
automatic substep within the cap of :mod:`crane_env.physics.substeps`), unless its own physics
forbids it (too soft a bearing for the default boom and load, a load or counterweight that tips the
crane over: a clear ``ValueError`` where the rest state is solved). The relations between fields
that a range cannot state are checked on construction (:data:`CROSS_FIELD_RULES`); the crane's weight
against the ground and the stiffnesses against the substep cap are checked where the model is built
or solved (``docs/model.md``, "What the ranges allow").
"""

from __future__ import annotations

import dataclasses
import math
from dataclasses import dataclass, field
from typing import Any

from .validation import number

GRAVITY = 9.81
#: shortest distance between the front and the rear axle [m] (the tyre support rectangle)
MIN_WHEELBASE = 1.0
#: least gravitational acceleration [m/s^2] (the lower end of ``gravity``'s range): the supports carry
#: the crane only by its weight, so without gravity there is no rest state
MIN_GRAVITY = 0.1
#: softest ground under a pad [N/m] (the lower end of ``ground_stiffness``'s range): the default crane
#: with the largest load (100 t, over the outrigger centre) sinks 0.20 m, within the rest-state validity
#: of 0.25 m (``statics.MAX_STATIC_DEFLECTION``); at 1e5 N/m the crane without a load sank 0.5 m
MIN_GROUND_STIFFNESS = 1.5e6
#: softest slewing bearing [N m/rad] (the lower end of ``bearing_rigidity``'s range): the default crane with
#: the paper's 3 t at its slewing pose tilts 0.19 rad at rest, within the rest-state validity of 0.25 rad
#: (``statics.MAX_STATIC_TILT``); at 1e5 N m/rad the boom alone tilted past 0.5 rad
MIN_BEARING_RIGIDITY = 2.0e6
#: softest tyre [N/m] (the lower end of ``tyre_stiffness``'s range): the default crane on its tyres with the
#: travel case's 1 t sinks 0.22 m, within the rest-state validity; at 1e5 N/m it sank past it
MIN_TYRE_STIFFNESS = 2.0e5
#: relations between fields checked on construction (a range cannot state them), for the docs
CROSS_FIELD_RULES = (
    "rear_axle_x - front_axle_x >= MIN_WHEELBASE (1 m)",
    "boom_length_max >= boom_base_length",
    "boom_tele_length <= boom_base_length",
    "boom_angle_max > boom_angle_min",
    "rope_length_max > rope_length_min",
    "beam_long_rear_x > beam_long_front_x",
)


def _f(default: float, unit: str, lo: float, hi: float, doc: str) -> Any:
    return field(default=default, metadata={"unit": unit, "range": (lo, hi), "doc": doc})


@dataclass(frozen=True)
class CraneParams:
    """Data of an AD-16-like 16 t truck crane (defaults), with units and validity ranges.

    Construct with keyword arguments to change any value; ``dataclasses.replace`` works too. All
    values are validated on construction: a non-finite value or one outside its range raises
    ``ValueError("<field> = <value> [unit] is outside the allowed range [lo, hi]")``.
    """

    # --- supports (outriggers on the ground) ---------------------------------------------------
    outrigger_half_span_x: float = _f(2.1, "m", 1.0, 4.0, "half the outrigger base along x (base 4.2 m)")
    outrigger_half_span_y: float = _f(2.55, "m", 1.0, 4.0, "half the outrigger base across (base 5.1 m)")
    outrigger_center_x: float = _f(0.0, "m", -2.0, 2.0, "x of the centre of the outrigger rectangle")
    ground_stiffness: float = _f(11.3e6, "N/m", MIN_GROUND_STIFFNESS, 1.0e10, "c_T, ground under one pad")
    outrigger_stiffness: float = _f(150.0e6, "N/m", 1.0e6, 1.0e10, "c_S, axial stiffness of one outrigger")
    support_damping_ratio: float = _f(0.05, "-", 0.0, 0.5, "damping ratio of the support bounce mode")
    # --- supports (tyres, for travel) ------------------------------------------------------------
    tyre_stiffness: float = _f(1.0e6, "N/m", MIN_TYRE_STIFFNESS, 1.0e8, "vertical stiffness of one tyre")
    front_axle_x: float = _f(-3.0, "m", -8.0, 0.0, "x of the front axle (at least 1 m ahead of rear_axle_x)")
    rear_axle_x: float = _f(1.2, "m", 0.0, 8.0, "x of the rear axle (tandem centre; at least 1 m behind front_axle_x)")
    tyre_half_track: float = _f(1.0, "m", 0.5, 2.0, "half the track width")
    tyres_front_per_side: int = _f(1, "-", 1, 8, "tyres at each front contact point")
    tyres_rear_per_side: int = _f(2, "-", 1, 8, "tyres at each rear contact point (twin tyres)")
    # --- chassis (lower assembly) ---------------------------------------------------------------
    chassis_torsional_stiffness: float = _f(3.0e7, "N m/rad", 1.0e5, 1.0e12, "k_t, frame twist front/rear")
    beam_rear_mass: float = _f(900.0, "kg", 10.0, 1.0e4, "transverse beam I (rear outrigger box)")
    beam_front_mass: float = _f(900.0, "kg", 10.0, 1.0e4, "transverse beam II (front outrigger box)")
    beam_long_mass: float = _f(8200.0, "kg", 100.0, 1.0e5, "longitudinal beam III (frame, axles, engine)")
    beam_long_front_x: float = _f(-4.6, "m", -10.0, 0.0, "front end of beam III")
    beam_long_rear_x: float = _f(2.6, "m", 0.0, 10.0, "rear end of beam III")
    driver_cab_mass: float = _f(1500.0, "kg", 0.0, 1.0e4, "driver's cab and travel drive")
    driver_cab_x: float = _f(-4.2, "m", -10.0, 10.0, "x of the driver's cab centre of mass")
    driver_cab_z: float = _f(1.2, "m", 0.0, 5.0, "height of the driver's cab centre of mass")
    # --- upper assembly -------------------------------------------------------------------------
    bearing_x: float = _f(0.9, "m", -4.0, 4.0, "x of the slewing axis (bearing centre)")
    bearing_height: float = _f(1.3, "m", 0.2, 4.0, "height of the bearing plane above the support plane")
    bearing_rigidity: float = _f(5.0e7, "N m/rad", MIN_BEARING_RIGIDITY, 1.0e11,
                                 "c_L, angular rigidity of the slewing ring")
    bearing_damping_ratio: float = _f(0.05, "-", 0.0, 0.5, "damping ratio of the bearing tilt mode (Phi2)")
    upper_mass: float = _f(4000.0, "kg", 100.0, 5.0e4, "operator's cab, working drive and turntable")
    upper_cg_x: float = _f(-0.4, "m", -5.0, 5.0, "upper assembly CoM along the boom direction")
    upper_cg_z: float = _f(0.8, "m", -1.0, 5.0, "upper assembly CoM above the bearing plane")
    upper_gyration_radius: float = _f(1.1, "m", 0.0, 5.0, "radius of gyration of the upper assembly")
    counterweight_mass: float = _f(2010.0, "kg", 0.0, 3.0e4, "counterweight")
    counterweight_x: float = _f(-1.52, "m", -6.0, 0.0, "counterweight CoM along the boom direction")
    counterweight_z: float = _f(0.7, "m", -1.0, 5.0, "counterweight CoM above the bearing plane")
    counterweight_gyration_radius: float = _f(0.6, "m", 0.0, 3.0, "radius of gyration of the counterweight")
    # --- boom -----------------------------------------------------------------------------------
    boom_pivot_x: float = _f(-0.5, "m", -4.0, 4.0, "boom foot pivot A along the boom direction")
    boom_pivot_z: float = _f(1.7, "m", 0.0, 5.0, "boom foot pivot A above the bearing plane")
    boom_base_mass: float = _f(1800.0, "kg", 50.0, 2.0e4, "base section (does not telescope)")
    boom_base_length: float = _f(8.5, "m", 2.0, 30.0, "base section length = fully retracted boom length")
    boom_tele_mass: float = _f(1000.0, "kg", 0.0, 2.0e4, "telescopic sections, lumped")
    boom_tele_length: float = _f(7.5, "m", 1.0, 30.0, "length of the lumped telescopic sections")
    boom_length_max: float = _f(20.0, "m", 2.0, 80.0, "fully extended boom length")
    boom_angle_min: float = _f(0.0, "rad", -0.5, 1.5, "lowest boom angle theta2")
    boom_angle_max: float = _f(math.radians(80.0), "rad", 0.0, 1.6, "highest boom angle theta2")
    rope_length_min: float = _f(1.0, "m", 0.1, 10.0, "shortest distance boom tip - load centre")
    rope_length_max: float = _f(40.0, "m", 1.0, 200.0, "longest distance boom tip - load centre")
    # --- load -----------------------------------------------------------------------------------
    load_mass: float = _f(3000.0, "kg", 0.0, 1.0e5, "hook load (point mass)")
    #: the structural cap of the rated load chart (crane_env.physics.rating.rated_load): the paper's AD-16
    #: is a 16 t crane ("maximum lifting capacities m_q = 16 t"); see docs/rating.md
    rated_capacity: float = _f(16000.0, "kg", 1.0, 1.0e6,
                               "structural rated capacity: no pose is rated for more (rated load = min(85 % of "
                               "tipping, this))")
    gravity: float = _f(GRAVITY, "m/s^2", MIN_GRAVITY, 30.0, "gravitational acceleration")

    def __post_init__(self) -> None:
        for f in dataclasses.fields(self):
            lo, hi = f.metadata["range"]
            whole = f.type in ("int", int)
            value = number(f.name, getattr(self, f.name), lo, hi, unit=f.metadata["unit"], integer=whole)
            object.__setattr__(self, f.name, value)  # numpy scalars become plain floats / ints
        if self.rear_axle_x - self.front_axle_x < MIN_WHEELBASE:
            raise ValueError(
                f"rear_axle_x = {self.rear_axle_x} m must be at least {MIN_WHEELBASE} m behind front_axle_x = "
                f"{self.front_axle_x} m (the tyre supports need a wheelbase)"
            )
        if self.boom_length_max < self.boom_base_length:
            raise ValueError(
                f"boom_length_max = {self.boom_length_max} m must be >= boom_base_length = "
                f"{self.boom_base_length} m"
            )
        if self.boom_tele_length > self.boom_base_length:
            raise ValueError(
                f"boom_tele_length = {self.boom_tele_length} m must be <= boom_base_length = "
                f"{self.boom_base_length} m (the sections nest inside the base section)"
            )
        if self.boom_angle_max <= self.boom_angle_min:
            raise ValueError(
                f"boom_angle_max = {self.boom_angle_max} rad must exceed boom_angle_min = "
                f"{self.boom_angle_min} rad"
            )
        if self.rope_length_max <= self.rope_length_min:
            raise ValueError(
                f"rope_length_max = {self.rope_length_max} m must exceed rope_length_min = "
                f"{self.rope_length_min} m"
            )
        if self.beam_long_rear_x <= self.beam_long_front_x:
            raise ValueError("beam_long_rear_x must be behind (greater than) beam_long_front_x")

    # --- derived quantities -----------------------------------------------------------------------
    @property
    def lower_mass(self) -> float:
        """Mass of the lower assembly (chassis beams and driver's cab) [kg]."""
        return self.beam_rear_mass + self.beam_front_mass + self.beam_long_mass + self.driver_cab_mass

    @property
    def boom_mass(self) -> float:
        """Mass of the telescopic boom [kg]."""
        return self.boom_base_mass + self.boom_tele_mass

    @property
    def total_mass(self) -> float:
        """Mass of the whole crane with its load [kg]."""
        return (
            self.lower_mass
            + self.upper_mass
            + self.counterweight_mass
            + self.boom_mass
            + self.load_mass
        )

    def replace(self, **changes: Any) -> CraneParams:
        """A copy with some fields changed (validated again)."""
        unknown = set(changes) - {f.name for f in dataclasses.fields(self)}
        if unknown:
            raise ValueError(f"unknown crane parameter(s): {sorted(unknown)}")
        return dataclasses.replace(self, **changes)

    def as_dict(self) -> dict[str, float]:
        return dataclasses.asdict(self)

    @classmethod
    def field_table(cls) -> list[tuple[str, Any, str, tuple[float, float], str]]:
        """(name, default, unit, range, doc) for every field, for documentation."""
        return [
            (f.name, f.default, f.metadata["unit"], f.metadata["range"], f.metadata["doc"])
            for f in dataclasses.fields(cls)
        ]


#: The design ranges (docs/model.md section 9) inside which the default data must lie, used by the
#: property tests (random crane data) and by the tuning script. Keys are CraneParams fields.
MODEL_RANGES: dict[str, tuple[float, float]] = {
    "ground_stiffness": (1.5e6, 40.0e6),
    "outrigger_stiffness": (50.0e6, 300.0e6),
    "support_damping_ratio": (0.03, 0.10),
    "bearing_rigidity": (0.5e7, 5.0e7),
    "chassis_torsional_stiffness": (3.0e7, 1.5e8),
    "outrigger_half_span_x": (1.8, 2.3),
    "outrigger_half_span_y": (2.0, 2.6),
    "counterweight_mass": (2000.0, 4000.0),
    "counterweight_x": (-2.5, -1.5),
    "tyre_stiffness": (0.8e6, 1.2e6),
}
