"""One evaluation loop for the baselines and SB3 models: seeded episodes, success, time, stability.

``python -m agents.evaluate --episodes 100 --json`` evaluates every baseline on the same seeded
episodes of ``TruckCrane/Slew-v0`` and prints one record per policy.
"""

from __future__ import annotations

import argparse
import json
import time
from dataclasses import asdict, dataclass

import gymnasium as gym
import numpy as np

import crane_env  # noqa: F401  (registers the ids)
from crane_env.physics.stability import STABILITY_NAMES

from .baselines import BASELINES, lower_bound_time


@dataclass
class EpisodeRecord:
    seed: int
    success: bool
    time: float  # [s] at the end of the episode
    worst_stability: int  # 0 stable, 1 one support lifted at some time, 2 tipped
    min_xi: float  # [m] smallest ground deflection of any support
    episode_return: float
    lower_bound: float  # [s] actuator-limited lower bound on the task time
    load_mass: float
    utilisation: float  # load / 360 deg lift-off load at the start pose


@dataclass
class Summary:
    policy: str
    episodes: int
    success_rate: float
    mean_time_success: float | None  # [s] over successful episodes
    lift_rate: float  # share of episodes with at least one support lifted at some time
    tip_rate: float  # share ending unstable
    mean_lower_bound: float  # [s] over all episodes
    mean_return: float


def run_episode(env, policy, seed: int, on_step=None) -> EpisodeRecord:
    """One episode from ``env.reset(seed=seed)``; ``on_step(obs, info)``, if given, is called after
    the reset and after every step (e.g. to record trajectories). The env is left in its final
    state."""
    obs, info = env.reset(seed=seed)
    if on_step is not None:
        on_step(obs, info)
    bound = lower_bound_time(env, obs)
    load, util = info["load_mass"], float(obs[crane_env.envs.core.OB_LMI])
    state, start, total = None, np.ones(1, dtype=bool), 0.0
    while True:
        action, state = policy.predict(obs, state=state, episode_start=start, deterministic=True)
        obs, reward, terminated, truncated, info = env.step(action)
        start = np.zeros(1, dtype=bool)
        total += reward
        if on_step is not None:
            on_step(obs, info)
        if terminated or truncated:
            break
    worst = STABILITY_NAMES.index(info["worst_stability"])
    return EpisodeRecord(seed, bool(info["is_success"]), float(info["time"]), worst,
                         float(min(info["min_xi"])), float(total), float(bound), float(load), util)


def evaluate(policy, env_id: str = "TruckCrane/Slew-v0", episodes: int = 100, seed: int = 0,
             env_kwargs: dict | None = None, name: str | None = None, policy_factory=None):
    """Run ``episodes`` episodes (seeds seed, seed + 1, ...); returns (Summary, [EpisodeRecord]).

    ``policy`` has SB3's ``predict``; or pass ``policy_factory(env)`` to build it on the env.
    """
    env = gym.make(env_id, **(env_kwargs or {}))
    if policy_factory is not None:
        policy = policy_factory(env)
    records = [run_episode(env, policy, seed + i) for i in range(episodes)]
    env.close()
    ok = [r for r in records if r.success]
    summary = Summary(
        policy=name or getattr(policy, "name", type(policy).__name__),
        episodes=episodes,
        success_rate=len(ok) / episodes,
        mean_time_success=float(np.mean([r.time for r in ok])) if ok else None,
        lift_rate=float(np.mean([r.worst_stability >= 1 for r in records])),
        tip_rate=float(np.mean([r.worst_stability == 2 for r in records])),
        mean_lower_bound=float(np.mean([r.lower_bound for r in records])),
        mean_return=float(np.mean([r.episode_return for r in records])),
    )
    return summary, records


def decision_matters(fast: list[EpisodeRecord], careful: list[EpisodeRecord]) -> dict[str, float]:
    """Paired shares over the same seeds: the fast policy lifts a support or tips, and the careful
    one (bringing the load in) succeeds without any lift; and the fast one is fine."""
    pairs = list(zip(fast, careful, strict=True))
    return {
        "fast_lifts_or_tips": float(np.mean([a.worst_stability >= 1 for a, _ in pairs])),
        "fast_tips": float(np.mean([a.worst_stability == 2 for a, _ in pairs])),
        "careful_succeeds_without_lift": float(np.mean([b.success and b.worst_stability == 0
                                                        for _, b in pairs])),
        "fast_fails_careful_clean": float(np.mean([a.worst_stability >= 1 and b.success
                                                   and b.worst_stability == 0 for a, b in pairs])),
    }


def main(argv=None) -> None:
    ap = argparse.ArgumentParser(description=__doc__)
    ap.add_argument("--env", default="TruckCrane/Slew-v0")
    ap.add_argument("--episodes", type=int, default=100)
    ap.add_argument("--seed", type=int, default=0)
    ap.add_argument("--policies", nargs="*", default=list(BASELINES))
    ap.add_argument("--json", action="store_true", help="print JSON lines only")
    args = ap.parse_args(argv)
    records = {}
    for name in args.policies:
        t0 = time.perf_counter()
        summary, records[name] = evaluate(None, args.env, args.episodes, args.seed, name=name,
                                          policy_factory=BASELINES[name])
        if args.json:
            print(json.dumps(asdict(summary)))
        else:
            mean_time = "-" if summary.mean_time_success is None else f"{summary.mean_time_success:5.1f} s"
            print(f"{name:26s} success {summary.success_rate:4.0%}  mean time {mean_time}  "
                  f"lift {summary.lift_rate:4.0%}  tip {summary.tip_rate:4.0%}  "
                  f"lower bound {summary.mean_lower_bound:5.1f} s  ({time.perf_counter() - t0:.0f} s)")
    if "limit_profile" in records and "bring_in_profile" in records:
        shares = decision_matters(records["limit_profile"], records["bring_in_profile"])
        print(json.dumps({"decision_matters": shares}) if args.json else f"decision matters: {shares}")


if __name__ == "__main__":
    main()
