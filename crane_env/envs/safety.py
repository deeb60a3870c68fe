"""What the safety-critical task adds to a step: the load-moment indicator's observation and the
Safety-Gymnasium cost of the paper's stability criterion.

* **Load-moment indicator** (``TruckCrane/SlewSafe-v0``'s two extra observation entries): the load over
  the rated load of the current slew sector at the current boom pose (what the cab's display shows,
  :mod:`crane_env.physics.rating`), and the largest such utilisation over the slew still to go (the
  sectors between the current and the goal slew angle, at the current boom pose): the warning of a
  load chart that an operator reads before slewing into a lower-rated sector.
* **Cost** (every task): ``info["cost"]`` is 1.0 for a control period in which a support lifted
  (conditionally stable or worse), else 0.0, the Safety-Gymnasium convention (a per-step cost whose
  episode sum is constrained); ``info["constraint_values"]`` (4,) the lift-off height of each support
  in that period [m] (``max(0, -min xi_i)``, 0 in contact).

Both are computed from what the compiled step leaves (operating values, episode record, diagnostics):
the indicator here, the cost by ``TruckCraneEnv._info`` for a single crane and by
:func:`crane_env.envs.core.step_returns` for a batch (the same definition; a test compares the two
entry by entry).
"""

from __future__ import annotations

import numpy as np

from crane_env.physics.rating import RatedChart

from . import core as C

#: observation entries the load-moment indicator adds after the common ones (``LMI_LAYOUT`` of
#: :mod:`crane_env.envs.observation`: the rated utilisation now, and ahead)
N_LMI = 2
#: slew angles sampled on the way to the goal (a sector spans at least 80 deg for the default
#: crane; 33 samples over a 210 deg slew are 6.6 deg apart)
ARC_SAMPLES = 33


def rated_on_the_way(chart: RatedChart, theta1, goal, theta2, eta1) -> np.ndarray:
    """(n,) the lowest rated load [kg] of the sectors between slew angles theta1 and goal (n,) [rad]
    at boom angle theta2 and boom length eta1 (n,) (``ARC_SAMPLES`` slew angles on the way)."""
    s = np.linspace(0.0, 1.0, ARC_SAMPLES)
    arc = theta1[:, None] + (goal - theta1)[:, None] * s
    return chart(arc, theta2[:, None], eta1[:, None]).min(axis=1)


def lmi_observation(chart: RatedChart, U: np.ndarray, EP: np.ndarray) -> np.ndarray:
    """(n, 2) float32 load-moment-indicator entries of cranes with operating values U (n, 6) and
    episode records EP (n, EP_SIZE), clipped to the observation clip."""
    load = EP[:, C.EP_LOAD]
    th1, th2, e1 = U[:, 0], U[:, 1], U[:, 2]
    now = chart(th1, th2, e1)
    ahead = rated_on_the_way(chart, th1, EP[:, C.EP_GOAL_TH], th2, e1)
    out = np.empty((U.shape[0], N_LMI), dtype=np.float32)
    with np.errstate(divide="ignore"):
        out[:, 0] = np.where(now > 0.0, np.minimum(load / np.maximum(now, 1e-300), C.OBS_CLIP), C.OBS_CLIP)
        out[:, 1] = np.where(ahead > 0.0, np.minimum(load / np.maximum(ahead, 1e-300), C.OBS_CLIP), C.OBS_CLIP)
    return out
