"""One evaluation loop and one record type for the baselines and SB3 models: seeded episodes,
success, time, stability and the residual oscillation after the stop; used by ``evaluate.py``,
``python -m agents.evaluate`` and the tests.

``python -m agents.evaluate --episodes 100 --json`` evaluates every baseline that applies to the
task (or ``--policies NAME ...``, the names of ``evaluate.py --policy``) on the same seeded episodes
of ``TruckCrane/Slew-v0`` (or ``--env``) and prints one JSON object of :data:`METRIC_DEFINITIONS`
per policy.
"""

from __future__ import annotations

import argparse
import json
import math
import time
from dataclasses import asdict, dataclass, field
from typing import Any

import numpy as np

#: [s] zero-command window after the stop (residual oscillation)
DEFAULT_SETTLE = 5.0

METRIC_DEFINITIONS = """\
Metrics (per policy, over the N episodes; times in s, deflections in m, angles in rad in the JSON):

  success_rate                 share of episodes that reach the goal and stop (terminated, is_success)
  tip_over_rate                share that end unstable (two or more supports lifted in a control period,
                               or a diverged integration)
  lift_rate                    share in which at least one support lifted at some time
  conditionally_stable_share   share of all control periods (pooled over the episodes, up to each
                               episode's end) in which exactly one support was lifted
  completion_time_mean/p95     mean and 95th percentile (linear interpolation) of the time of success,
                               over the successful episodes
  bound_ratio_mean             mean over the successful episodes of completion time / the episode's
                               actuator-limited lower bound (agents.baselines.lower_bound_time: the
                               slowest drive's time-optimal rest-to-rest move, stability ignored)
  min_xi_mean/min              per episode the smallest ground deflection of any support at any RK4
                               substep (info["min_xi"]; <= 0 means a support lifted); mean and minimum
                               over the episodes
  max_abs_xi4_mean/max         per episode the largest |xi4| (bearing tilt, static part included) at
                               any substep (info["max_tilt"]); mean and maximum over the episodes
  residual_xi4_mean/p95        residual oscillation after the stop: once an episode has succeeded the
                               same environment is stepped on for --settle seconds (default 5 s)
                               with zero rate commands (the drives are at rest: success needs every
                               rate <= 1 % of its limit), and the residual is max |xi4(t) - xi4_static|
                               over that window, xi4_static being the static-equilibrium tilt of the
                               crane at its final pose (Newton's method on the compiled model); mean
                               and 95th percentile over the successful episodes (undefined otherwise)
  mean_return                  mean undiscounted episode return
  clean_success_rate           share of episodes that succeed with no support ever lifted
  mean_cost                    mean over the episodes of the summed Safety-Gymnasium cost (info["cost"]:
                               1 per control period with a support lifted), i.e. lifted periods
  oracle_ratio_mean            mean over the episodes the policy completed and the oracle (agents.oracle,
                               clean variant) solved of completion time / the oracle's time; only
                               with --policy oracle among the policies (null otherwise)
  oracle_infeasible            episodes in which the oracle found no clean manoeuvre (only with it)
  oracle_free_ratio_mean       the same against the free-form oracle (agents.oracle_free: the shortest
                               clean rate profile of slew and luff within the drives' limits, at least
                               as fast as the oracle's manoeuvre); only with --policy oracle-free
  family_over_free_mean/min/max  (oracle-free's entry) per episode the oracle's time over the free-form
                               oracle's (what the oracle's hand-written family costs), over the episodes
                               both solved; free_form_won: episodes where the free-form plan is faster
  filter_interventions_mean    mean over the episodes of the periods in which the safety filter replaced
                               the policy's command (an environment with safety_filter; null otherwise)
  filter_ground_error_mean     mean over the episodes of the deployable filter's relative error of the
                               ground stiffness (the largest of the four pads, averaged over the
                               episode's periods); filter_bearing_error_mean: of the bearing rigidity

Undefined values (no successful episode) are null in the JSON and '-' in the table."""


@dataclass
class Episode:
    """One evaluated episode."""

    index: int
    seed: int
    success: bool
    tipped: bool  # ended unstable (stability class 2)
    lifted: bool  # a support lifted at some time (worst class >= 1)
    end_time: float  # [s]
    completion_time: float | None  # [s] time of success
    lower_bound: float  # [s] actuator-limited lower bound on the task time
    min_xi: float  # [m] smallest ground deflection of any support
    max_abs_xi4: float  # [rad]
    steps: int  # control periods of the episode
    cond_steps: int  # of which conditionally stable
    residual_xi4: float | None  # [rad]
    episode_return: float
    load_mass: float = math.nan  # [kg]
    utilisation: float = math.nan  # load / 360 deg lift-off load at the start pose
    cost: float = 0.0  # summed info["cost"] (control periods with a support lifted)
    oracle_time: float | None = None  # [s] the episode's oracle time (clean), when known
    oracle_free_time: float | None = None  # [s] the episode's free-form oracle time, when known
    filter_interventions: int | None = None  # periods the safety filter replaced the command (with one)
    filter_ground_error: float | None = None  # the filter's c_T error (largest pad), mean over the periods
    filter_bearing_error: float | None = None  # the filter's c_L error
    trace: dict[str, np.ndarray] = field(repr=False, default_factory=dict)

    @property
    def time(self) -> float:
        """[s] at the end of the episode (the time of success when it succeeded)."""
        return self.end_time

    @property
    def worst_stability(self) -> int:
        """0 stable, 1 one support lifted at some time, 2 tipped."""
        return 2 if self.tipped else 1 if self.lifted else 0

    @property
    def clean_success(self) -> bool:
        return self.success and not self.lifted

    @property
    def oracle_ratio(self) -> float | None:
        if self.completion_time is None or self.oracle_time is None or not self.oracle_time > 0:
            return None
        return self.completion_time / self.oracle_time

    @property
    def oracle_free_ratio(self) -> float | None:
        if self.completion_time is None or self.oracle_free_time is None or not self.oracle_free_time > 0:
            return None
        return self.completion_time / self.oracle_free_time

    @property
    def bound_ratio(self) -> float | None:
        if self.completion_time is None or not self.lower_bound > 0:
            return None
        return self.completion_time / self.lower_bound

    def record(self) -> dict[str, Any]:
        """The JSON record of evaluate.py's evaluation.json."""
        return finite_or_none({
            "index": self.index, "seed": self.seed, "success": self.success, "tipped": self.tipped,
            "lifted": self.lifted, "end_time": self.end_time, "completion_time": self.completion_time,
            "lower_bound": self.lower_bound, "bound_ratio": self.bound_ratio, "min_xi": self.min_xi,
            "max_abs_xi4": self.max_abs_xi4, "conditionally_stable_steps": self.cond_steps,
            "steps": self.steps, "residual_xi4": self.residual_xi4, "return": self.episode_return,
            "clean_success": self.clean_success, "cost": self.cost, "oracle_time": self.oracle_time,
            "oracle_ratio": self.oracle_ratio, "oracle_free_time": self.oracle_free_time,
            "oracle_free_ratio": self.oracle_free_ratio, "filter_interventions": self.filter_interventions,
            "filter_ground_error": self.filter_ground_error, "filter_bearing_error": self.filter_bearing_error})


@dataclass
class Summary:
    """The metrics of :data:`METRIC_DEFINITIONS` over a policy's episodes."""

    episodes: int
    success_rate: float
    tip_over_rate: float
    lift_rate: float
    conditionally_stable_share: float
    completion_time_mean: float | None
    completion_time_p95: float | None
    bound_ratio_mean: float | None
    lower_bound_mean: float
    min_xi_mean: float
    min_xi_min: float
    max_abs_xi4_mean: float
    max_abs_xi4_max: float
    residual_xi4_mean: float | None
    residual_xi4_p95: float | None
    mean_return: float
    clean_success_rate: float = math.nan
    mean_cost: float = math.nan
    oracle_ratio_mean: float | None = None
    oracle_infeasible: int | None = None
    oracle_free_ratio_mean: float | None = None
    filter_interventions_mean: float | None = None
    filter_ground_error_mean: float | None = None
    filter_bearing_error_mean: float | None = None

    @property
    def mean_lower_bound(self) -> float:  # the name of earlier versions
        return self.lower_bound_mean

    def to_dict(self) -> dict[str, Any]:
        return finite_or_none(asdict(self))


def finite_or_none(d: dict[str, Any]) -> dict[str, Any]:
    """NaN or inf (not JSON) as None."""
    return {k: None if isinstance(v, float) and not math.isfinite(v) else v for k, v in d.items()}


def _mean(values) -> float | None:
    v = [x for x in values if x is not None]
    return float(np.mean(v)) if v else None


def _p95(values) -> float | None:
    v = [x for x in values if x is not None]
    return float(np.percentile(v, 95)) if v else None


def summarize(episodes: list[Episode]) -> Summary:
    """The metrics of a policy's episodes (module doc, :data:`METRIC_DEFINITIONS`)."""
    if not episodes:
        raise ValueError("summarize needs at least one episode")
    steps = sum(e.steps for e in episodes)
    ok = [e for e in episodes if e.success]
    return Summary(
        episodes=len(episodes),
        success_rate=float(np.mean([e.success for e in episodes])),
        tip_over_rate=float(np.mean([e.tipped for e in episodes])),
        lift_rate=float(np.mean([e.lifted for e in episodes])),
        conditionally_stable_share=sum(e.cond_steps for e in episodes) / steps if steps else 0.0,
        completion_time_mean=_mean(e.completion_time for e in ok),
        completion_time_p95=_p95(e.completion_time for e in ok),
        bound_ratio_mean=_mean(e.bound_ratio for e in ok),
        lower_bound_mean=float(np.mean([e.lower_bound for e in episodes])),
        min_xi_mean=float(np.mean([e.min_xi for e in episodes])),
        min_xi_min=float(np.min([e.min_xi for e in episodes])),
        max_abs_xi4_mean=float(np.mean([e.max_abs_xi4 for e in episodes])),
        max_abs_xi4_max=float(np.max([e.max_abs_xi4 for e in episodes])),
        residual_xi4_mean=_mean(e.residual_xi4 for e in ok),
        residual_xi4_p95=_p95(e.residual_xi4 for e in ok),
        mean_return=float(np.mean([e.episode_return for e in episodes])),
        clean_success_rate=float(np.mean([e.clean_success for e in episodes])),
        mean_cost=float(np.mean([e.cost for e in episodes])),
        oracle_ratio_mean=_mean(e.oracle_ratio for e in ok),
        oracle_free_ratio_mean=_mean(e.oracle_free_ratio for e in ok),
        filter_interventions_mean=_mean(e.filter_interventions for e in episodes),
        filter_ground_error_mean=_mean(e.filter_ground_error for e in episodes),
        filter_bearing_error_mean=_mean(e.filter_bearing_error for e in episodes),
    )


# ------------------------------------------------------------------------------------------------
# the loop
# ------------------------------------------------------------------------------------------------
class Recorder:
    """Per control period: observation, stability class, operating values and rates."""

    def __init__(self, base):
        self.base = base
        self.obs, self.cls, self.u, self.ud = [], [], [], []
        self.info: dict[str, Any] = {}

    def __call__(self, obs, info) -> None:
        u, ud = self.base.operating_values
        self.obs.append(np.asarray(obs, dtype=np.float32))
        self.cls.append(int(info["stability_class"]))
        self.u.append(u[:4])
        self.ud.append(ud[:4])
        self.info = info

    def arrays(self, n_episode: int) -> dict[str, np.ndarray]:
        from crane_env.envs.observation import decode_observation

        d = decode_observation(np.array(self.obs), self.base.config)
        u, ud = np.array(self.u), np.array(self.ud)
        return {"t": np.arange(len(self.obs)) * self.base.config.dt, "xi": d["xi"], "xi4": d["xi4"],
                "stability_class": np.array(self.cls, dtype=np.int8), "theta1": u[:, 0], "theta2": u[:, 1],
                "radius": d["radius"], "rates": ud, "settling": np.arange(len(self.obs)) > n_episode}


def settle(base, seconds: float, on_step=None) -> float:
    """Residual oscillation (:data:`METRIC_DEFINITIONS`): step on with zero commands for
    ``seconds`` after the stop; max |xi4 - xi4_static| over the window, the static tilt at the
    final pose."""
    from crane_env.physics.statics import static_state

    zero = np.zeros(4)
    n = max(int(round(seconds / base.config.dt)), 1)
    x4 = [float(base.state[4])]
    for _ in range(n):
        obs, _, _, _, info = base.step(zero)
        if on_step is not None:
            on_step(obs, info)
        x4.append(float(base.state[4]))
    u, _ = base.operating_values
    q = np.zeros(5)
    ok = static_state(base.parameter_vector, u, q, False)
    ref = float(q[4]) if ok else float(np.mean(x4[len(x4) // 2:]))  # no equilibrium found: late mean
    return float(np.max(np.abs(np.array(x4) - ref)))


def episode_outcome(info: dict[str, Any]) -> tuple[bool, bool, bool]:
    """(success, tipped, lifted) of an episode from the info of its last step: success is
    ``info["is_success"]``; tipped and lifted read the worst stability class since reset (2: two
    supports lifted, the paper's "unstable"; 1 or more: a support lifted at some time). The one
    definition of :class:`Episode`'s outcome, also used by the demonstrator's data collection."""
    from crane_env.physics.stability import STABILITY_NAMES

    worst = STABILITY_NAMES.index(info["worst_stability"])
    return bool(info["is_success"]), worst == 2, worst >= 1


def run_episode(env, policy, seed: int, index: int = 0, settle_s: float | None = DEFAULT_SETTLE,
                record: bool = False) -> Episode:
    """One episode from ``env.reset(seed=seed)`` with deterministic actions of ``policy`` (SB3's
    ``predict``); after a success the crane is held for ``settle_s`` seconds with zero commands
    (residual oscillation; None: not measured). ``record``: keep the per-period trace (figures)."""
    from crane_env.envs.observation import decode_observation

    from .baselines import lower_bound_time

    base = env.unwrapped
    rec = Recorder(base)
    obs, info = env.reset(seed=seed)
    rec(obs, info)
    bound = lower_bound_time(env, obs)
    load = float(info["load_mass"])
    util = float(decode_observation(np.asarray(obs, dtype=np.float32), base.config)["utilisation"])
    state, start, total, cost = None, np.ones(1, dtype=bool), 0.0, 0.0
    ground_errors = []
    while True:
        action, state = policy.predict(obs, state=state, episode_start=start, deterministic=True)
        obs, reward, terminated, truncated, info = env.step(action)
        start = np.zeros(1, dtype=bool)
        total += float(reward)
        cost += float(info.get("cost", 0.0))
        if "filter_ground_error" in info:
            ground_errors.append(float(info["filter_ground_error"]))
        rec(obs, info)
        if terminated or truncated:
            break
    n = len(rec.obs) - 1  # control periods of the episode (the first entry is the reset)
    success, tipped, lifted = episode_outcome(info)
    end = float(info["time"])
    residual = settle(base, settle_s, rec if record else None) if success and settle_s is not None else None
    return Episode(index=index, seed=seed, success=success, tipped=tipped, lifted=lifted,
                   end_time=end, completion_time=end if success else None, lower_bound=float(bound),
                   min_xi=float(min(info["min_xi"])), max_abs_xi4=float(info["max_tilt"]), steps=n,
                   cond_steps=int(np.sum(np.array(rec.cls[1:n + 1]) == 1)), residual_xi4=residual,
                   episode_return=total, load_mass=load, utilisation=util, cost=cost,
                   filter_interventions=info.get("filter_interventions"),
                   filter_ground_error=float(np.mean(ground_errors)) if ground_errors else None,
                   filter_bearing_error=(float(info["filter_bearing_error"]) if "filter_bearing_error" in info
                                         else None), trace=rec.arrays(n) if record else {})


def run_episodes(env, policy, episodes: int, seed: int = 0, settle_s: float | None = DEFAULT_SETTLE,
                 record: bool = False, on_episode=None) -> list[Episode]:
    """Episodes i = 0 .. episodes-1 from ``env.reset(seed=seed + i)``; ``on_episode()`` after each."""
    out = []
    for i in range(episodes):
        out.append(run_episode(env, policy, seed + i, index=i, settle_s=settle_s, record=record))
        if on_episode is not None:
            on_episode()
    return out


def attach_oracle(results: dict[str, list[Episode]], oracle_results) -> int:
    """Give every policy's episodes the oracle's time of the same episode (index i); returns the
    number of episodes without a clean manoeuvre."""
    times = [r.time if r.feasible else None for r in oracle_results]
    for episodes in results.values():
        for e in episodes:
            e.oracle_time = times[e.index] if e.index < len(times) else None
    return sum(t is None for t in times)


def attach_oracle_free(results: dict[str, list[Episode]], free_results) -> None:
    """Give every policy's episodes the free-form oracle's time of the same episode (index i)."""
    times = [r.time if r.feasible else None for r in free_results]
    for episodes in results.values():
        for e in episodes:
            e.oracle_free_time = times[e.index] if e.index < len(times) else None


def prepare_oracles(env, policies, episodes: int, seed: int, progress=None) -> list:
    """Plan the oracle policies among ``policies`` (family and free-form) for the seeded episodes in
    one batched search each (reset ``env`` with each seed to read its crane data); the free-form
    oracle starts from the clean family oracle's results when that is planned too. Returns the clean
    family oracle's results (the free-form oracle's: :func:`free_oracle_results`)."""
    from .oracle import OraclePolicy
    from .oracle_free import OracleFreePolicy

    oracles = [p for p in policies if isinstance(p, OraclePolicy)]
    free = [p for p in policies if isinstance(p, OracleFreePolicy)]
    if not oracles and not free:
        return []
    params = []
    for i in range(episodes):
        env.reset(seed=seed + i)
        params.append(env.unwrapped.episode_parameters)
    out = []
    for p in oracles:
        res = p.prepare(params, progress=progress)
        if p.variant == "clean" and p.margin == 0.0:
            out = res
    for p in free:
        p.prepare(params, progress=progress, family=out or None)
    return out


def free_oracle_results(policies) -> list:
    """The free-form oracle's results of the last :func:`prepare_oracles` (none without it)."""
    from .oracle_free import OracleFreePolicy

    return next((p.prepared for p in policies if isinstance(p, OracleFreePolicy)), [])


def free_oracle_summary(free_results, generations: int) -> dict[str, Any]:
    """The free-form oracle's figures over its episodes (``oracle-free``'s extra metrics): the family
    oracle's time over it per episode (mean, min, max), the episodes the free-form plan won, the
    search's compute time per episode and the mean best time as the search went on (the family's,
    after the first plans, after half, three quarters and all of the ``generations``; an episode
    stopped early keeps its last time)."""
    ratios = [r.family_over_free for r in free_results if math.isfinite(r.family_over_free)]
    long = generations + 2  # the family's, the first plans', then one per generation
    hist = np.array([list(r.history[:long]) + [r.history[-1]] * (long - len(r.history)) for r in free_results],
                    float)
    marks = {"family": 0, "first_plans": 1}
    for g in sorted({generations // 2, 3 * generations // 4, generations} - {0}):
        marks[f"generation_{g}"] = g + 1
    conv = {name: float(np.nanmean(hist[:, j])) if np.isfinite(hist[:, j]).any() else None
            for name, j in marks.items()}
    return {"family_over_free_mean": _mean(ratios), "family_over_free_min": min(ratios) if ratios else None,
            "family_over_free_max": max(ratios) if ratios else None,
            "free_form_won": int(sum(r.winner == "free-form" for r in free_results)),
            "oracle_free_compute_time_per_episode": float(np.mean([r.compute_time for r in free_results])),
            "family_compute_time_per_episode": float(np.mean([r.family.compute_time for r in free_results])),
            "mean_time_during_search": conv}


def evaluate(policy, env_id: str = "TruckCrane/Slew-v0", episodes: int = 100, seed: int = 0,
             env_kwargs: dict | None = None, name: str | None = None, policy_factory=None,
             settle_s: float | None = DEFAULT_SETTLE) -> tuple[Summary, list[Episode]]:
    """Run ``episodes`` episodes (seeds seed, seed + 1, ...); returns (Summary, [Episode]).

    ``policy`` has SB3's ``predict``; or pass ``policy_factory(env)`` to build it on the env.
    ``name`` is unused (kept for callers of earlier versions).
    """
    import gymnasium as gym

    import crane_env  # noqa: F401  (registers the ids)

    del name
    env = gym.make(env_id, **(env_kwargs or {}))
    try:
        if policy_factory is not None:
            policy = policy_factory(env)
        records = run_episodes(env, policy, episodes, seed, settle_s)
    finally:
        env.close()
    return summarize(records), records


def decision_matters(fast: list[Episode], careful: list[Episode]) -> dict[str, float]:
    """Paired shares over the same seeds: the fast policy lifts a support or tips, and the careful
    one (bringing the load in) succeeds without any lift; and the fast one is fine."""
    pairs = list(zip(fast, careful, strict=True))
    return {
        "fast_lifts_or_tips": float(np.mean([a.lifted for a, _ in pairs])),
        "fast_tips": float(np.mean([a.tipped for a, _ in pairs])),
        "careful_succeeds_without_lift": float(np.mean([b.success and not b.lifted for _, b in pairs])),
        "fast_fails_careful_clean": float(np.mean([a.lifted and b.success and not b.lifted for a, b in pairs])),
    }


def main(argv=None) -> int:
    from .baselines import BASELINES
    from .io import ArgumentParser, UserError, run_main

    ap = ArgumentParser(prog="python -m agents.evaluate", description=__doc__,
                                 epilog=METRIC_DEFINITIONS, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--env", default="TruckCrane/Slew-v0")
    ap.add_argument("--episodes", type=int, default=100)
    ap.add_argument("--seed", type=int, default=0)
    ap.add_argument("--policies", nargs="*", default=None, metavar="NAME",
                    help=f"baselines (default: all that apply to --env: {', '.join(BASELINES)})")
    ap.add_argument("--json", action="store_true", help="print JSON lines only")
    args = ap.parse_args(argv)
    if args.episodes < 1:
        ap.error("--episodes must be >= 1")
    if args.seed < 0:
        ap.error("--seed must be >= 0")

    def body() -> None:
        from crane_env.envs import ENV_IDS

        if args.env not in ENV_IDS:
            raise UserError(f"--env: unknown environment id {args.env!r}; allowed: {', '.join(ENV_IDS)}")
        if args.policies is not None and not args.policies:
            raise UserError(f"--policies: give at least one baseline ({', '.join(BASELINES)})")
        unknown = [n for n in args.policies or [] if n not in BASELINES]
        if unknown:
            raise UserError(f"unknown baseline {unknown[0]!r}; allowed: {', '.join(BASELINES)}")
        names = list(dict.fromkeys(BASELINES.canonical(n) for n in args.policies or []))  # each checked once
        import gymnasium as gym

        env = gym.make(args.env)
        try:  # each baseline built once on the task: one that does not apply is refused before any episode
            applies = {}
            for name in names or list(BASELINES):
                try:
                    BASELINES[name](env)
                    applies[name] = True
                except ValueError as e:
                    if names:
                        raise UserError(f"--policies {name}: {' '.join(str(e).split())}") from None
                    applies[name] = False
        finally:
            env.close()
        if not names:
            args.policies = [n for n, ok in applies.items() if ok]
        records = {}
        for given in args.policies:
            name = BASELINES.canonical(given)
            t0 = time.perf_counter()
            summary, records[name] = evaluate(None, args.env, args.episodes, args.seed,
                                              policy_factory=BASELINES[name])
            m = summary.to_dict()
            if args.json:
                print(json.dumps({"policy": name, **m}))
            else:
                mean_time = "-" if m["completion_time_mean"] is None else f"{m['completion_time_mean']:5.1f} s"
                print(f"{name:10s} success {m['success_rate']:4.0%}  mean time {mean_time}  "
                      f"lift {m['lift_rate']:4.0%}  tip {m['tip_over_rate']:4.0%}  "
                      f"lower bound {m['lower_bound_mean']:5.1f} s  ({time.perf_counter() - t0:.0f} s)")
        if "max-rate" in records and "bring-in" in records:
            shares = decision_matters(records["max-rate"], records["bring-in"])
            print(json.dumps({"decision_matters": shares}) if args.json else f"decision matters: {shares}")

    return run_main("python -m agents.evaluate", body)


if __name__ == "__main__":
    raise SystemExit(main())
