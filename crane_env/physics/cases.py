"""The paper's five working operations (section 4) as fixed operating profiles.

The paper states for each case only some of its settings; everything else here is this project's
choice, listed in ``docs/model.md`` and in the report of ``python -m crane_env.paper``:

=============  =================================================================================
case           profile (smooth start / constant rate / smooth stop, see profiles.SmoothRamp)
=============  =================================================================================
slewing        theta1 0 -> 180 deg at 0.0675 rad/s (paper), ramps 2 s; theta2 = 45 deg (paper),
               boom 12.342 m, rope 3 m, load 3 t (paper)
boom_raising   theta2 45 -> 75 deg (start: paper) at 0.08 rad/s, ramps 1 s; theta1 = 0, load 3 t
               (paper)
telescoping    eta1 12.342 -> 16.184 m at 0.25 m/s, ramps 1 s: the start is the paper's (one
               section out) and the second section adds the same 3.842 m as the first; theta2 =
               45 deg, load 3 t
load_lifting   eta2 8 -> 3 m at 0.4 m/s, ramps 0.5 s, the load hanging at rest at the start
               (rope tight, rope force = load weight: paper); theta2 = 45 deg, load 3 t
travel         on tyres, eta3 0 -> 5 m at 1 km/h (paper), ramps 1 s; theta1 = 0, theta2 = 45 deg
               (paper), boom 12.342 m, load 1 t: with 3 t over the rear the steering axle keeps
               under 4 % of the weight and lifts off at the start of travel
=============  =================================================================================

Each case runs on until ``settle`` seconds after the operation stopped. The slewing case runs at
each c_L of the paper's Fig. 6; every other case at c_L = 5e7 Nm/rad (the paper states it for boom
raising only), so that all operations compare at equal rigidity.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

from .params import CraneParams
from .profiles import Hold, OperatingProfile, SmoothRamp

SLEW_RATE_PAPER = 0.0675  # rad/s, the paper's maximum slew rate
BOOM_LENGTH_START = 12.342  # m, one section out (paper)
BOOM_SECTION_STROKE = BOOM_LENGTH_START - 8.5  # m, what one section adds to the 8.5 m base section
BOOM_LENGTH_TWO_OUT = BOOM_LENGTH_START + BOOM_SECTION_STROKE  # 16.184 m, the second section out
THETA2_PAPER = math.radians(45.0)
LOAD_PAPER = 3000.0  # kg
LOAD_TRAVEL = 1000.0  # kg, load on the hook while travelling on tyres (this project's choice)
TRAVEL_SPEED = 1.0 / 3.6  # 1 km/h in m/s
CASE_NAMES = ("slewing", "boom_raising", "telescoping", "load_lifting", "travel")


@dataclass(frozen=True)
class PaperCase:
    """One run of the paper's numerical example: its profile, supports, c_L and duration."""

    case: str
    c_L: float  # bearing rigidity [N m/rad]
    load_mass: float  # [kg]
    supports: str  # "outriggers" or "tyres"
    profile: OperatingProfile
    t_end: float  # [s]

    def params(self, base: CraneParams | None = None) -> CraneParams:
        base = base if base is not None else CraneParams()
        return base.replace(bearing_rigidity=self.c_L, load_mass=self.load_mass)


def paper_profile(case: str, settle: float = 8.0) -> tuple[OperatingProfile, float]:
    """The fixed profile of one of the paper's operations and the run duration [s]."""
    base = dict(theta1=Hold(0.0), theta2=Hold(THETA2_PAPER), eta1=Hold(BOOM_LENGTH_START),
                eta2=Hold(3.0), eta3=Hold(0.0), eta4=Hold(0.0))
    if case == "slewing":
        base["theta1"] = SmoothRamp(0.0, math.pi, SLEW_RATE_PAPER, t_ramp=2.0, t_start=1.0)
    elif case == "boom_raising":
        base["theta2"] = SmoothRamp(THETA2_PAPER, math.radians(75.0), 0.08, t_ramp=1.0, t_start=1.0)
    elif case == "telescoping":
        base["eta1"] = SmoothRamp(BOOM_LENGTH_START, BOOM_LENGTH_TWO_OUT, 0.25, t_ramp=1.0, t_start=1.0)
    elif case == "load_lifting":
        base["eta2"] = SmoothRamp(8.0, 3.0, 0.4, t_ramp=0.5, t_start=1.0)
    elif case == "travel":
        base["eta3"] = SmoothRamp(0.0, 5.0, TRAVEL_SPEED, t_ramp=1.0, t_start=1.0)
    else:
        raise ValueError(f"case = {case!r}; allowed: {', '.join(CASE_NAMES)}")
    prof = OperatingProfile(**base)
    return prof, prof.t_end + settle


def paper_cases(c_L_slewing=(0.5e7, 1.0e7, 5.0e7), c_L_other=5.0e7) -> list[PaperCase]:
    """Every run of the reproduction: slewing at each c_L of Fig. 6, the others at ``c_L_other``."""
    out = []
    for case in CASE_NAMES:
        prof, t_end = paper_profile(case)
        supports = "tyres" if case == "travel" else "outriggers"
        cls = c_L_slewing if case == "slewing" else (c_L_other,)
        for c_L in cls:
            load = LOAD_TRAVEL if case == "travel" else LOAD_PAPER
            out.append(PaperCase(case, float(c_L), load, supports, prof, t_end))
    return out
