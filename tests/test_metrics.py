"""Every metric of the evaluation by value (issue 14): scripted episodes whose right answers are
worked out by hand below (a clean success, a success with a support lifted, a tip-over and a
time-out), run through the one evaluation loop (agents.evaluate.run_episode) and its summary; and
the same numbers from evaluate.py and python -m agents.evaluate on real episodes."""

from __future__ import annotations

import json
import math
import sys
from pathlib import Path
from types import SimpleNamespace

import numpy as np
import pytest

import agents.baselines
import agents.evaluate as ae
import crane_env.envs.observation

ROOT = Path(__file__).resolve().parents[1]
if str(ROOT) not in sys.path:
    sys.path.insert(0, str(ROOT))

import evaluate as ev  # noqa: E402  (the command line)

DT = 0.1
BOUND = 10.0  # [s] the actuator-limited lower bound of every scripted episode


def _script(steps: int, classes: dict[int, int], success: bool, truncated: bool, min_xi, max_tilt: float,
            reward: float, last_reward: float | None = None):
    """Per step (reward, terminated, truncated, info): the stability class of period k is
    ``classes.get(k, 0)``; the running min_xi and max_tilt reach their episode values at the end."""
    out, worst = [], 0
    for k in range(1, steps + 1):
        cls = classes.get(k, 0)
        worst = max(worst, cls)
        end = k == steps
        info = {"stability_class": cls, "cost": 1.0 if cls >= 1 else 0.0,
                "worst_stability": ("stable", "conditionally_stable", "unstable")[worst],
                "is_success": success and end, "time": round(k * DT, 10),
                "min_xi": np.array(min_xi) if end else np.full(4, 0.01), "max_tilt": max_tilt if end else 0.0}
        r = last_reward if end and last_reward is not None else reward
        out.append((r, end and not truncated, end and truncated, info))
    return out


#: four episodes, seeds 0..3
SCRIPTS = {
    # clean: 30 periods, nothing lifted, success at 3.0 s
    0: _script(30, {}, True, False, [0.004, 0.003, 0.005, 0.006], 0.010, 1.0),
    # lifted only: 40 periods, one support lifted in periods 10..14, success at 4.0 s
    1: _script(40, {k: 1 for k in range(10, 15)}, True, False, [-0.001, 0.002, 0.004, 0.005], 0.020, 0.5),
    # tipped: one support lifted in periods 17..19, two in the last (20): terminated, no success
    2: _script(20, {17: 1, 18: 1, 19: 1, 20: 2}, False, False, [-0.05, -0.01, 0.02, 0.03], 0.080, 1.0, -200.0),
    # unsuccessful: 50 periods, time limit, nothing lifted
    3: _script(50, {}, False, True, [0.002, 0.003, 0.004, 0.005], 0.015, 0.2),
}
#: the residual oscillation the (stubbed) settle window measures after each success
RESIDUAL = {0: 0.001, 1: 0.003}


class ScriptedCrane:
    """Stands for a crane_env environment: reset(seed) starts script ``seed``."""

    def __init__(self):
        self.unwrapped = self
        self.config = SimpleNamespace(dt=DT)
        self.operating_values = (np.zeros(6), np.zeros(6))
        self.settled: list[int] = []

    def reset(self, seed):
        self.seed, self.k = seed, 0
        return np.zeros(42, dtype=np.float32), {"load_mass": 1000.0 + seed, "stability_class": 0}

    def step(self, action):
        r, term, trunc, info = SCRIPTS[self.seed][self.k]
        self.k += 1
        return np.zeros(42, dtype=np.float32), r, term, trunc, info


class Still:
    def predict(self, obs, state=None, episode_start=None, deterministic=True):
        return np.zeros(4), state


@pytest.fixture()
def episodes(monkeypatch):
    env = ScriptedCrane()

    def settle(base, seconds, on_step=None):
        assert seconds == 5.0
        base.settled.append(base.seed)
        return RESIDUAL[base.seed]

    monkeypatch.setattr(ae, "settle", settle)
    monkeypatch.setattr(agents.baselines, "lower_bound_time", lambda env, obs: BOUND)
    monkeypatch.setattr(crane_env.envs.observation, "decode_observation",
                        lambda obs, config: {"utilisation": np.float32(0.5)})
    eps = ae.run_episodes(env, Still(), 4, seed=0)
    assert env.settled == [0, 1]  # the settle window follows the successes only
    return eps


def test_each_scripted_episode_gives_its_hand_worked_record(episodes):
    clean, lifted, tipped, timeout = episodes
    rows = [(e.success, e.tipped, e.lifted, e.worst_stability, e.steps, e.cond_steps, e.end_time,
             e.completion_time, e.min_xi, e.max_abs_xi4, e.residual_xi4) for e in episodes]
    assert rows == [
        (True, False, False, 0, 30, 0, 3.0, 3.0, 0.003, 0.010, 0.001),
        (True, False, True, 1, 40, 5, 4.0, 4.0, -0.001, 0.020, 0.003),
        (False, True, True, 2, 20, 3, 2.0, None, -0.05, 0.080, None),
        (False, False, False, 0, 50, 0, 5.0, None, 0.002, 0.015, None),
    ]
    assert [e.episode_return for e in episodes] == pytest.approx([30.0, 20.0, 19.0 - 200.0, 10.0])
    assert [e.bound_ratio for e in episodes] == [pytest.approx(0.3), pytest.approx(0.4), None, None]
    assert [e.load_mass for e in episodes] == [1000.0, 1001.0, 1002.0, 1003.0]
    assert [e.utilisation for e in episodes] == [0.5] * 4
    assert [(e.index, e.seed) for e in episodes] == [(0, 0), (1, 1), (2, 2), (3, 3)]
    assert tipped.record()["completion_time"] is None and timeout.record()["bound_ratio"] is None


def test_the_summary_of_the_scripted_episodes_is_the_hand_worked_one(episodes):
    got = ae.summarize(episodes).to_dict()
    assert got == {
        "episodes": 4,
        "success_rate": 0.5,  # clean, lifted
        "tip_over_rate": 0.25,  # tipped
        "lift_rate": 0.5,  # lifted, tipped
        "conditionally_stable_share": pytest.approx(8 / 140),  # (5 + 3) of 30 + 40 + 20 + 50 periods
        "completion_time_mean": pytest.approx(3.5),
        "completion_time_p95": pytest.approx(3.95),  # 3.0 + 0.95 * (4.0 - 3.0)
        "bound_ratio_mean": pytest.approx(0.35),  # (0.3 + 0.4) / 2
        "lower_bound_mean": 10.0,
        "min_xi_mean": pytest.approx((0.003 - 0.001 - 0.05 + 0.002) / 4),
        "min_xi_min": -0.05,
        "max_abs_xi4_mean": pytest.approx((0.010 + 0.020 + 0.080 + 0.015) / 4),
        "max_abs_xi4_max": 0.080,
        "residual_xi4_mean": pytest.approx(0.002),
        "residual_xi4_p95": pytest.approx(0.0029),  # 0.001 + 0.95 * 0.002
        "mean_return": pytest.approx((30.0 + 20.0 - 181.0 + 10.0) / 4),
        "clean_success_rate": 0.25,  # clean only (lifted succeeded with a lift)
        "mean_cost": pytest.approx((0 + 5 + 4 + 0) / 4),  # lifted periods: 10..14; 17..19 and the tipping 20
        "oracle_ratio_mean": None,  # no oracle times attached
        "oracle_infeasible": None,
        "oracle_free_ratio_mean": None,
        "filter_interventions_mean": None,  # no safety filter
        "filter_ground_error_mean": None,
        "filter_bearing_error_mean": None,
    }


def test_without_a_success_the_success_metrics_are_undefined(episodes):
    s = ae.summarize(episodes[2:])
    assert (s.success_rate, s.tip_over_rate, s.lift_rate) == (0.0, 0.5, 0.5)
    d = s.to_dict()
    for key in ("completion_time_mean", "completion_time_p95", "bound_ratio_mean", "residual_xi4_mean",
                "residual_xi4_p95", "oracle_ratio_mean", "oracle_free_ratio_mean"):
        assert d[key] is None, key
    from agents.report import metrics_table

    row = metrics_table({"p": d}).splitlines()[-1]
    cells = [c.strip() for c in row.strip("|").split("|")]
    assert cells.count("-") == 7  # undefined: "-" in the table (the oracle ratios without the oracles too)


def test_a_paired_comparison_counts_by_hand(episodes):
    clean, lifted, tipped, timeout = episodes
    shares = ae.decision_matters([lifted, tipped, clean, timeout], [clean, clean, tipped, lifted])
    assert shares == {"fast_lifts_or_tips": 0.5, "fast_tips": 0.25, "careful_succeeds_without_lift": 0.5,
                      "fast_fails_careful_clean": 0.5}


def test_a_crane_held_at_its_static_equilibrium_has_no_residual_oscillation():
    import gymnasium as gym

    env = gym.make("TruckCrane/Slew-v0")
    env.reset(seed=0)
    assert ae.settle(env.unwrapped, 2.0) < 1e-9  # [rad]: reset puts the crane at rest in equilibrium


def test_the_residual_of_a_tilt_displaced_from_equilibrium_is_the_displacement():
    """Hand answer: a crane at rest at its static equilibrium, its bearing tilt xi4 displaced by
    1 mrad and released with zero commands, oscillates about the static tilt with decaying
    amplitude, so the largest |xi4 - xi4_static| of the window is the displacement itself; the
    next window, 5 s later, holds less (damped) but not nothing."""
    import gymnasium as gym

    env = gym.make("TruckCrane/Slew-v0")
    env.reset(seed=1)
    env.unwrapped.engine.X[0, 4] += 1e-3  # the state rows of the environment core
    assert ae.settle(env.unwrapped, 5.0) == pytest.approx(1e-3, rel=1e-9)
    assert 1e-5 < ae.settle(env.unwrapped, 5.0) < 0.5e-3


def test_evaluate_py_and_agents_evaluate_report_the_same_numbers(capsys):
    assert ev.main(["--policy", "max-rate", "--policy", "paper", "--episodes", "2", "--seed", "5", "--json",
                    "--no-progress"]) == 0
    from_script = json.loads(capsys.readouterr().out)
    assert ae.main(["--policies", "max-rate", "limit_profile", "--episodes", "2", "--seed", "5", "--json"]) == 0
    lines = [json.loads(ln) for ln in capsys.readouterr().out.splitlines()]
    assert [d.pop("policy") for d in lines] == ["max-rate", "max-rate"]
    summary, _ = ae.evaluate(None, episodes=2, seed=5, policy_factory=agents.baselines.BASELINES["max-rate"])
    want = {k: v for k, v in from_script["max-rate"].items() if k != "source"}
    assert lines[0] == lines[1] == summary.to_dict() == want
    assert all(math.isfinite(v) for v in want.values() if v is not None)


def test_agents_evaluate_refuses_an_unknown_baseline_in_one_line(capsys):
    assert ae.main(["--policies", "paper", "no-such", "--episodes", "1"]) == 2
    captured = capsys.readouterr()
    assert captured.out == ""  # refused before any episode
    assert captured.err.strip().splitlines() == [
        "python -m agents.evaluate: error: unknown baseline 'no-such'; allowed: paper, max-rate, shaped, "
        "bring-in, feedback, lmi, lmi-keep, lmi-pass"]
