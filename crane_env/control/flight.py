"""Flying open-loop plans on a batch of cranes: each crane's plan commanded period by period until every
crane is done (or past its cutoff), and what the flight did to the crane's stability.

Used by the manoeuvre-level environment (one manoeuvre per episode,
:mod:`crane_env.envs.manoeuvre_env`) and by the optimal-control references (``agents.oracle``): the
same arithmetic for one crane or many, so a plan searched in a batch replays exactly in a single
environment.
"""

from __future__ import annotations

import numpy as np

from .manoeuvre import ManoeuvreLaw


def fly_plan(vec, commands, cutoff=None) -> dict[str, np.ndarray]:
    """Fly ``commands(k, theta1, theta2) -> (n, 4)`` (the commands of control period k for cranes at
    slew angles theta1 and boom angles theta2) on every crane of ``vec`` (a batched environment with
    autoreset disabled, just reset) until every crane is done, or past its ``cutoff`` (n,) [s] (a crane
    past it counts as unfinished: time NaN). Per crane: success, time [s] (of the end), worst stability
    class, lifted periods (control periods with a support lifted: the sum of the step-level
    ``info["cost"]``) and lifted time [s], the smallest support force over the flight as a share of
    W / 4 (``min_support_share``), and the observation at its end (``obs``)."""
    n = vec.num_envs
    cutoff = np.full(n, np.inf) if cutoff is None else np.asarray(cutoff, float)
    done = np.zeros(n, bool)
    out = {"success": np.zeros(n, bool), "time": np.full(n, np.nan), "worst": np.zeros(n, np.int64),
           "lifted_periods": np.zeros(n), "min_support_share": np.full(n, np.inf)}
    quarter_weight = vec.weights / 4.0
    dt = vec.config.dt
    for k in range(vec.config.max_steps):
        u, _ = vec.operating_values
        info = vec.advance(commands(k, u[:, 0], u[:, 1]))
        live = ~done
        out["worst"][live] = np.maximum(out["worst"][live], info["stability_class"][live])
        out["lifted_periods"][live] += info["cost"][live]
        share = info["support_forces"].min(axis=1) / quarter_weight
        out["min_support_share"] = np.where(live, np.minimum(out["min_support_share"], share),
                                            out["min_support_share"])
        end = live & (info["terminated"] | info["truncated"])
        out["success"][end] = info["is_success"][end]
        out["time"][end] = info["time"][end]
        done |= end
        if np.all(done | ((k + 1) * dt > cutoff)):
            break
    out["lifted_time"] = out["lifted_periods"] * dt
    out["obs"] = vec.observations()  # a finished crane keeps its last state (advance)
    return out


def fly(vec, z: np.ndarray, cutoff=None) -> dict[str, np.ndarray]:
    """Fly manoeuvre z[i] (n, 6) of the family of :mod:`crane_env.control.manoeuvre` on crane i of
    ``vec`` (:func:`fly_plan`; the plan from each crane's drawn start to its goal pose)."""
    drawn = vec.episode_parameters
    law = ManoeuvreLaw(vec.config, vec.setup.params, drawn["u_start"][:, :2], drawn["u_goal"][:, :2], z)
    return fly_plan(vec, law.commands, cutoff)
