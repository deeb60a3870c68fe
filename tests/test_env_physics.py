"""The environment's stability class and episode end against ``CraneModel.simulate``.

The env is driven by a scripted action sequence; its operating history (``operating_values`` at
every period boundary, constant acceleration within a period as documented) is replayed through
``CraneModel.simulate`` with the same crane, start state and RK4 substep. The paper's criterion is
then applied substep by substep to the model's own ground deflections, and the class of a control
period is the largest number of supports lifted at the same substep: computed here from the model's
history, not from the env's kernels.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import gymnasium as gym
import numpy as np
import pytest

import crane_env  # noqa: F401  (registers the ids)
from crane_env.physics import CraneModel, CraneParams, OperatingProfile

DT = 0.1
C_L = 1e7
C_T = 1e7
#: full-rate slew from 60 deg to 300 deg through the front: S0 lifts in the front-left sector, S3 in
#: the front-right one, and near 180 deg the lift passes from one to the other
SLEW_OPTIONS = {"start_angle": math.radians(60.0), "goal_angle": math.radians(300.0),
                "boom_angle": math.radians(45.0), "boom_length": 12.0}


@dataclass(frozen=True)
class ConstantAcceleration(OperatingProfile):
    """Operating values moving with constant acceleration from (u0, ud0): one control period."""

    u0: tuple = (0.0,) * 6
    ud0: tuple = (0.0,) * 6
    udd: tuple = (0.0,) * 6

    def evaluate(self, t):
        t = np.asarray(t, dtype=float)[..., None]
        u0, ud0, a = (np.asarray(v) for v in (self.u0, self.ud0, self.udd))
        return u0 + ud0 * t + 0.5 * a * t * t, ud0 + a * t, np.broadcast_to(a, t.shape[:-1] + (6,)).copy()


class History:
    """The model's run over consecutive periods: state, ground deflections, forces, class per substep."""

    def __init__(self, n_sub):
        self.state, self.xi, self.forces, self.stability = [], [], [], []
        self.n_sub = n_sub


def replay(load_mass, n_steps):
    """Run the env for n_steps full-slew periods (or until it ends); replay its operating history
    period by period through ``CraneModel.simulate``, each period starting from the model's own end
    state of the period before. Returns the env's infos and flags, the model's per-substep
    histories (first row: the start) and the env."""
    # every randomised quantity pinned, so the env's RK4 substep is the model's automatic one
    env = gym.make("TruckCrane/Slew-v0", load_mass_range=(load_mass, load_mass),
                   bearing_rigidity_range=(C_L, C_L), ground_stiffness_range=(C_T, C_T),
                   task_distribution={"min_support_share": 0.0})
    _, info0 = env.reset(seed=0, options=SLEW_OPTIONS)
    base = env.unwrapped
    model = CraneModel(CraneParams().replace(load_mass=info0["load_mass"], bearing_rigidity=C_L,
                                             ground_stiffness=C_T))
    x = base.state
    xs, xis, fs, cls = [x], [model.ground_deflection(x[:5])], [model.support_forces(x[:5], x[5:])], [0]
    infos, flags = [], []
    for _ in range(n_steps):
        u, ud = base.operating_values
        _, reward, term, trunc, info = env.step(np.array([1.0, 0.0, 0.0, 0.0], dtype=np.float32))
        ud1 = base.operating_values[1]
        period = ConstantAcceleration(u0=tuple(u), ud0=tuple(ud), udd=tuple((ud1 - ud) / DT))
        res = model.simulate(period, DT, x0=x)
        x = res.state[-1]
        xs.extend(res.state[1:])
        xis.extend(res.xi[1:])
        fs.extend(res.forces[1:])
        cls.extend(res.stability[1:])
        infos.append(info)
        flags.append((reward, term, trunc))
        if term or trunc:
            break
    res = History(model.substeps_per_period)
    res.state, res.xi, res.forces, res.stability = (np.array(v) for v in (xs, xis, fs, cls))
    return infos, flags, res, model.substeps_per_period, base


@pytest.mark.parametrize("load_mass, tips_at", [(4550.0, None), (4700.0, 97)])
def test_period_class_is_the_most_supports_lifted_at_one_substep_of_the_model(load_mass, tips_at):
    infos, flags, res, ns, base = replay(load_mass, 130)
    n = len(infos)
    assert res.stability.shape[0] == n * ns + 1
    w = base.config.rewards
    split = []
    for k, (info, (_reward, term, trunc)) in enumerate(zip(infos, flags, strict=True)):
        rows = slice(k * ns + 1, (k + 1) * ns + 1)  # the substep ends of period k
        lifted = res.xi[rows] <= 0.0
        expected = min(int(lifted.sum(axis=1).max()), 2)
        assert int(res.stability[rows].max()) == expected  # the model's own criterion agrees
        assert info["stability_class"] == expected, k
        assert info["stability"] == ("stable", "conditionally_stable", "unstable")[expected]
        assert term == (expected == 2) and not trunc
        assert info["reward_stability"] == {0: 0.0, 1: -w.conditional_stability_cost * DT,
                                            2: -w.tip_over_cost}[expected]
        # the record since reset: each support's minimum ground deflection, the worst class
        np.testing.assert_allclose(info["min_xi"], res.xi[: (k + 1) * ns + 1].min(axis=0), rtol=0, atol=1e-12)
        worst = int(res.stability[: (k + 1) * ns + 1].max())
        assert info["worst_stability"] == ("stable", "conditionally_stable", "unstable")[worst]
        if expected < 2:
            np.testing.assert_allclose(info["support_forces"], res.forces[(k + 1) * ns], rtol=1e-9, atol=1e-6)
        if lifted.any(axis=0).sum() >= 2 and expected == 1:
            split.append(k)
    # the history has a period in which two different supports lift at different substeps: counting
    # the supports lifted at any time of the period would have made it a tip-over
    assert split, "no period with different supports lifted at different substeps"
    if tips_at is None:
        assert n == 130 and infos[-1]["worst_stability"] == "conditionally_stable"
    else:
        assert n == tips_at + 1 and infos[-1]["stability"] == "unstable"
