"""The physical limit of a slewing episode: a per-episode optimal-control reference (``oracle``).

Knowing the episode's crane data (load, bearing rigidity, ground stiffness, start and goal poses:
``episode_parameters`` of the environment), the oracle finds by trajectory optimisation *on the model
itself* the shortest manoeuvre of a documented family that reaches the goal with no support ever
lifted (``variant="clean"``), or with at most one lifted and never two (``variant="one-lift"``).
The clean variant takes a ``margin``: the smallest support force over the manoeuvre must stay at or
above ``margin`` times a quarter of the crane's weight (0, the default: no support lifted; 0.05: every
support keeps 5 % of an even share), the reserve a cautious operator keeps; what it costs in time and
in how many episodes still have such a manoeuvre is ``tools/oracle_margins.py``'s measurement
(``docs/training.md``).

**The manoeuvre family** is :mod:`crane_env.control.manoeuvre`'s (six numbers in [0, 1]: bring the
load in by luffing up, slew, luff back down, each drive on a smooth rest-to-rest plan), the same one
that a policy of the manoeuvre-level environment ``TruckCrane/SlewSafeManoeuvre-v0`` chooses from.

**The optimiser**: per episode an initial design (the plain full-rate slew, bring-in manoeuvres of
several heights and timings, random ones), then CMA-ES (the ``cma`` package, box-bounded, started
from the design's best) over the six numbers. Every generation of every episode is simulated in one
batch of the compiled batched environment (:class:`crane_env.envs.vector.TruckCraneVectorEnv`, reset
to each episode's crane with ``reset`` options), many episodes at once. The objective is the time of
success of a feasible manoeuvre; an infeasible one scores the time limit plus penalties for lifted
time, tipping and failing, so that the search is led towards feasibility; a batch stops once every
manoeuvre is done or slower than its episode's best so far. Where no feasible manoeuvre is found the
result says so (``feasible=False``, time NaN), never a time.

:class:`OraclePolicy` (``--policy oracle`` / ``oracle-one-lift`` of ``evaluate.py``) plans at the start
of every episode and then replays its best manoeuvre in the evaluated environment; because the
single and the batched environment step bit for bit alike and the command law (``ManoeuvreLaw``) is the same
arithmetic for one crane or many, the replay reproduces the planned time exactly (tested).

The family is hand-written: :mod:`agents.oracle_free` (``--policy oracle-free``) starts from this
oracle's best and searches free-form rate profiles, the limit without the family.
"""

from __future__ import annotations

import math
import time
from dataclasses import dataclass
from typing import Any

import numpy as np

from crane_env.control.manoeuvre import N_PARAMS, Manoeuvre, ManoeuvreReplay
from crane_env.envs.setup import episode_options
from crane_env.physics.validation import number

VARIANTS = ("clean", "one-lift")


@dataclass(frozen=True)
class OracleResult:
    """The best manoeuvre found for one episode."""

    feasible: bool
    time: float  # [s] time of success of the best feasible manoeuvre (NaN when infeasible)
    manoeuvre: Manoeuvre | None
    worst_stability: int  # of the best manoeuvre (0, 1, 2; -1 when infeasible)
    evaluations: int  # manoeuvres simulated
    compute_time: float  # [s] wall time of the optimisation
    variant: str
    #: the smallest support force over the best manoeuvre [share of W / 4] (NaN when infeasible)
    min_support_share: float = math.nan
    #: the margin the search required (share of W / 4; 0: no support lifted)
    margin: float = 0.0

    def record(self) -> dict:
        return {"feasible": self.feasible, "time": self.time if self.feasible else None,
                "manoeuvre": None if self.manoeuvre is None else self.manoeuvre.array().tolist(),
                "worst_stability": self.worst_stability, "evaluations": self.evaluations,
                "compute_time": self.compute_time, "variant": self.variant,
                "min_support_share": self.min_support_share if self.feasible else None, "margin": self.margin}


def simulate(vec_env, options: list[dict], z, cutoff=None) -> dict[str, np.ndarray]:
    """Run manoeuvre z[i] (n, 6) of the episode ``options[i]`` on crane i of the batched env (n =
    num_envs), :func:`crane_env.control.flight.fly` from a reset to those episodes. ``cutoff``
    (n,) [s]: stop once every crane is done or past its cutoff (a crane past it counts as unfinished).
    Per crane: success, time [s], worst class, lifted periods (``lifted``), the smallest support force
    as a share of W / 4 (``min_share``)."""
    from crane_env.control.flight import fly

    z = np.atleast_2d(z)
    N = vec_env.num_envs
    if z.shape[0] != N or len(options) != N:
        raise ValueError(f"simulate needs one manoeuvre and one episode per crane ({N}), got {z.shape[0]}, "
                         f"{len(options)}")
    vec_env.reset(options={key: np.array([o[key] for o in options]) for key in options[0]})
    out = fly(vec_env, z, cutoff)
    return {"success": out["success"], "time": out["time"], "worst": out["worst"], "lifted": out["lifted_periods"],
            "min_share": out["min_support_share"]}


def _score(sim, variant, time_limit, margin: float = 0.0) -> np.ndarray:
    """Time of success of feasible manoeuvres; the time limit plus penalties for the others (a clean
    manoeuvre short of the margin: 100 s per unit of share it lacks, so that the search is led up)."""
    if variant == "clean":
        ok = sim["success"] & (sim["worst"] == 0) & (sim["min_share"] >= margin)
    else:
        ok = sim["success"] & (sim["worst"] < 2)
    t = np.where(np.isnan(sim["time"]), time_limit, sim["time"])
    penalty = time_limit + 0.5 * sim["lifted"] + 100.0 * (sim["worst"] == 2) + 50.0 * ~sim["success"]
    if margin > 0.0:
        penalty = penalty + 100.0 * np.maximum(margin - sim["min_share"], 0.0)
    return np.where(ok, t, penalty + t)


def check_margin(margin, variant: str) -> float:
    """The oracle's ``margin`` (module doc) as a float: in [0, 1), and 0 unless the variant is clean."""
    m = number("oracle margin (a share of W/4)", margin, 0.0, 1.0, hi_open=True)
    if m > 0.0 and variant != "clean":
        raise ValueError(f"oracle margin = {m} needs the clean variant (a lifted support carries nothing); "
                         f"the {variant!r} variant takes margin 0 only")
    return m


def initial_design(n: int, rng: np.random.Generator) -> np.ndarray:
    """(n, 6): the plain full-rate slew, bring-in manoeuvres of several heights, timings, luff rates and
    luff accelerations, random ones."""
    fixed = [[1.0, 0.0, 0.0, 0.0, 1.0, 1.0], [1.0, 1.0, 1.0, 0.0, 1.0, 1.0], [1.0, 0.5, 1.0, 0.0, 1.0, 1.0],
             [1.0, 1.0, 0.5, 0.5, 1.0, 0.3], [0.6, 0.8, 0.7, 0.3, 0.5, 1.0], [1.0, 0.3, 0.3, 0.3, 1.0, 1.0],
             [0.8, 0.6, 0.5, 0.5, 0.3, 0.5], [1.0, 0.8, 0.8, 0.8, 1.0, 1.0], [1.0, 0.6, 0.2, 0.9, 1.0, 0.3],
             [1.0, 0.9, 0.2, 0.9, 0.6, 0.3], [0.5, 1.0, 1.0, 0.0, 0.2, 0.0], [0.3, 1.0, 1.0, 0.0, 0.0, 0.0]]
    fixed = np.array(fixed[:n])
    return np.concatenate([fixed, rng.random((max(n - len(fixed), 0), N_PARAMS))])


@dataclass(frozen=True)
class OracleSettings:
    """Effort of the search per episode: an initial design, then CMA-ES generations."""

    initial: int = 24  # manoeuvres of the initial design (module doc)
    popsize: int = 12  # CMA-ES population
    generations: int = 10  # CMA-ES generations
    sigma: float = 0.2  # CMA-ES initial step (the box is [0, 1]^6)
    episodes_per_batch: int = 32  # episodes searched together in one batch of cranes

    @property
    def evaluations(self) -> int:
        return self.initial + self.popsize * self.generations


def _search_batch(env_for, chunk, zs, cutoff, best, variant, limit, margin):
    """Simulate the manoeuvres zs[e] (m_e, 6) of every episode e of ``chunk`` in one batch; update
    ``best[e]`` (score, manoeuvre, worst class, smallest support share); returns the scores per episode."""
    m = [z.shape[0] for z in zs]
    sim = simulate(env_for(sum(m)), [o for o, k in zip(chunk, m, strict=True) for _ in range(k)],
                   np.concatenate(zs), np.repeat(cutoff, m))
    scores = _score(sim, variant, limit, margin)
    out, i0 = [], 0
    for e, k in enumerate(m):
        s = scores[i0 : i0 + k]
        j = int(np.argmin(s))
        if s[j] < best[e][0]:
            best[e] = (float(s[j]), zs[e][j].copy(), int(sim["worst"][i0 + j]), float(sim["min_share"][i0 + j]))
        out.append(s)
        i0 += k
    return out


def plan_episodes(setup, episodes: list[dict], variant: str = "clean", settings: OracleSettings | None = None,
                  seed: int = 0, progress=None, margin: float = 0.0) -> list[OracleResult]:
    """The oracle (module doc) of every episode in ``episodes`` (``episode_parameters`` of an env
    built on ``setup``), searched together: each generation of every episode's CMA-ES
    (``cma.CMAEvolutionStrategy``, box-bounded) is one batch of the compiled batched env.
    ``margin``: the clean variant's reserve of support force (module doc). ``progress(done, total)``
    after each chunk of episodes."""
    import cma

    from crane_env.envs.vector import TruckCraneVectorEnv

    if variant not in VARIANTS:
        raise ValueError(f"oracle variant = {variant!r}; allowed: {', '.join(VARIANTS)}")
    if not setup.task_type.slews:
        raise ValueError(f"the oracle plans slews, not the task {setup.task!r}")
    margin = check_margin(margin, variant)
    st = settings or OracleSettings()
    limit = setup.config.time_limit
    results: list[OracleResult] = []
    rng = np.random.default_rng(seed)
    envs: dict[int, TruckCraneVectorEnv] = {}

    def env_for(n):
        if n not in envs:
            envs[n] = TruckCraneVectorEnv(num_envs=n, autoreset_mode="Disabled", setup=setup)
        return envs[n]

    for a in range(0, len(episodes), st.episodes_per_batch):
        chunk = [episode_options(p) for p in episodes[a : a + st.episodes_per_batch]]
        E = len(chunk)
        t0 = time.perf_counter()
        best = [(math.inf, None, -1, math.nan) for _ in range(E)]

        design = [initial_design(st.initial, rng) for _ in range(E)]
        _search_batch(env_for, chunk, design, np.full(E, limit), best, variant, limit, margin)
        strategies = []
        for e in range(E):
            x0 = initial_design(st.initial, rng)[0] if best[e][1] is None else best[e][1]
            strategies.append(cma.CMAEvolutionStrategy(
                np.clip(x0, 0.05, 0.95), st.sigma,
                {"bounds": [0.0, 1.0], "popsize": st.popsize, "seed": int(rng.integers(1, 2**31)), "verbose": -9}))
        for _ in range(st.generations):
            asked = [np.array(es.ask()) for es in strategies]
            cutoff = np.array([min(b[0], limit) for b in best])  # a slower manoeuvre cannot win
            scores = _search_batch(env_for, chunk, asked, cutoff + setup.config.dt, best, variant, limit, margin)
            for es, x, s in zip(strategies, asked, scores, strict=True):
                es.tell(list(x), list(s))
        dt_batch = (time.perf_counter() - t0) / E
        for score, z, worst, share in best:
            feasible = score < limit
            results.append(OracleResult(feasible=feasible, time=score if feasible else math.nan,
                                        manoeuvre=Manoeuvre(*map(float, z)) if z is not None else None,
                                        worst_stability=worst if feasible else -1, evaluations=st.evaluations,
                                        compute_time=dt_batch, variant=variant,
                                        min_support_share=share if feasible else math.nan, margin=margin))
        if progress is not None:
            progress(len(results), len(episodes))
    return results


#: the manoeuvre replayed where a plan has none (a slow plain slew: the oracle found nothing to fly)
FALLBACK_MANOEUVRE = (0.3, 1.0, 1.0, 0.0, 0.0, 0.0)


class PlannedPolicy:
    """SB3-style policy that plans each episode from its crane data (``episode_parameters``) at its
    first step, then replays the plan period by period; :meth:`prepare` (the subclass's) plans many
    episodes at once (much faster: one batch) and keeps them by their crane data, ``_replay_of`` makes
    the replay of a result. ``results``: the results of the episodes played, in order."""

    def __init__(self, env, what: str):
        base = getattr(env, "unwrapped", env)
        if getattr(base, "setup", None) is None:
            raise ValueError(f"{what} needs a crane_env environment")
        self.base = base
        self.results: list = []
        self._planned: dict[tuple, Any] = {}
        self._replay = None

    @staticmethod
    def _key(params: dict) -> tuple:
        return tuple(np.round(np.r_[params["load_mass"], params["bearing_rigidity"], params["ground_stiffness"],
                                    params["u_start"], params["u_goal"]], 12))

    def _keep(self, episodes: list[dict], results: list) -> list:
        for p, r in zip(episodes, results, strict=True):
            self._planned[self._key(p)] = r
        return results

    def prepare(self, episodes: list[dict], progress=None) -> list:
        raise NotImplementedError

    def _replay_of(self, result):
        raise NotImplementedError

    @property
    def last(self):
        return self.results[-1] if self.results else None

    def predict(self, observation, state=None, episode_start=None, deterministic: bool = True):
        start = episode_start is not None and bool(np.asarray(episode_start).any())
        if start or self._replay is None:
            params = self.base.episode_parameters
            key = self._key(params)
            if key not in self._planned:
                self.prepare([params])
            res = self._planned[key]
            self.results.append(res)
            self._replay = self._replay_of(res)
        return self._replay.command(), state


class OraclePolicy(PlannedPolicy):
    """The family oracle as a policy: plans every episode at its first step (:func:`plan_episodes`),
    then replays the best manoeuvre. Where no feasible manoeuvre exists it replays the least
    infeasible one and :attr:`last` says ``feasible=False``."""

    def __init__(self, env, variant: str = "clean", settings: OracleSettings | None = None, margin: float = 0.0):
        super().__init__(env, "the oracle")
        if variant not in VARIANTS:
            raise ValueError(f"oracle variant = {variant!r}; allowed: {', '.join(VARIANTS)}")
        if not self.base.setup.task_type.slews:
            raise ValueError(f"the oracle plans slews, not the task {self.base.setup.task!r}")
        self.variant = variant
        self.margin = check_margin(margin, variant)
        self.name = "oracle" if variant == "clean" else "oracle-one-lift"
        self.settings = settings or OracleSettings()

    def prepare(self, episodes: list[dict], progress=None) -> list[OracleResult]:
        """Plan the episodes ``episodes`` (``episode_parameters``) in one batched search."""
        return self._keep(episodes, plan_episodes(self.base.setup, episodes, self.variant, self.settings,
                                                  progress=progress, margin=self.margin))

    def _replay_of(self, res: OracleResult) -> ManoeuvreReplay:
        z = res.manoeuvre.array() if res.manoeuvre is not None else np.array(FALLBACK_MANOEUVRE)
        return ManoeuvreReplay(self.base, z)
