"""The physical limit of a slewing episode, free-form: the optimal-control reference ``oracle-free``.

The family oracle (:mod:`agents.oracle`, ``--policy oracle``) finds per episode the shortest clean
manoeuvre of the six-number family of :mod:`crane_env.control.manoeuvre`: its time measures the
best *choice inside the family*. ``oracle-free`` measures the best slew the crane allows: per
episode, knowing the crane's data, the shortest rate profile of the slew and the luff within the
drives' rate and acceleration limits with no support lifted.

**The plan** is :mod:`crane_env.control.freeform`'s: both drives' rates at every control period,
the family oracle's best manoeuvre stretched over the plan's duration plus a piecewise-linear free
part through ``knots`` knots per drive (normalised time), made feasible by construction (rates and
rate changes within the limits, rest to rest, the slew covering the goal distance: the duration is
the fewest periods in which it does, the luff back at the goal's boom angle, the boom within its
position limits), then the family's slow correction. Telescope and hoist stay at rest: the slewing
tasks' goals keep the start's boom and rope lengths.

**The search** (direct shooting): first the family oracle (:func:`agents.oracle.plan_episodes`, or
its results given), then per episode CMA-ES (the ``cma`` package, box [-1, 1] per knot) over the
2 x ``knots`` free values, started at zero, which is the family's best manoeuvre itself. Every
generation of every episode is one batch of the compiled batched environment
(:class:`crane_env.envs.vector.TruckCraneVectorEnv`, reset to each episode's crane), many episodes
at once; a batch stops once every plan is done or slower than its episode's best so far. The
objective is the family oracle's: the time of success of a clean plan, else the time limit plus
penalties for lifted time, tipping and failing (:func:`agents.oracle._score`). **The result is the
faster of the family's best manoeuvre and the free-form best** (``winner``), so it is never slower
than the family oracle on the same episode; ``family_over_free`` (the family's time over it) is
what the hand-written family costs.

:class:`OracleFreePolicy` (``--policy oracle-free`` of ``evaluate.py``) plans at the start of every
episode and replays the winner in the evaluated environment. The single and the batched environment
step alike bit for bit and the plan's commands are the same numbers in both (rounded to float32),
so the replay reproduces the planned time exactly (tested).
"""

from __future__ import annotations

import math
import time
from dataclasses import dataclass, field

import numpy as np

from crane_env.control.flight import fly_plan
from crane_env.control.freeform import FreeformLaw, FreeformReplay, family_rates, plan
from crane_env.control.manoeuvre import Manoeuvre, ManoeuvreReplay
from crane_env.envs.setup import episode_options
from crane_env.physics.validation import number

from .oracle import FALLBACK_MANOEUVRE, OracleResult, OracleSettings, PlannedPolicy, _score, plan_episodes

#: who won an episode: the free-form search or the family's best manoeuvre (ties go to the family)
WINNERS = ("free-form", "family")
#: the least knots per drive of the free-form oracle
MIN_KNOTS = 10


@dataclass(frozen=True)
class FreeSettings:
    """Effort of the free-form search per episode (after the family oracle's, ``family``)."""

    knots: int = 10  # knots per drive (slew, luff)
    popsize: int = 12  # CMA-ES population
    generations: int = 60  # CMA-ES generations (fewer where an episode reaches ``bound``)
    sigma: float = 0.08  # CMA-ES initial step (a share of the rate limit; the box is [-1, 1] per knot)
    episodes_per_batch: int = 16  # episodes searched together in one batch of cranes
    family: OracleSettings = field(default_factory=OracleSettings)

    def __post_init__(self):
        number("FreeSettings.knots", self.knots, MIN_KNOTS, 1000, integer=True)
        number("FreeSettings.popsize", self.popsize, 2, 10_000, integer=True)
        number("FreeSettings.generations", self.generations, 0, 100_000, integer=True)
        number("FreeSettings.sigma", self.sigma, 1e-6, 1.0)
        number("FreeSettings.episodes_per_batch", self.episodes_per_batch, 1, 100_000, integer=True)
        if not isinstance(self.family, OracleSettings):
            raise TypeError(f"FreeSettings.family must be an OracleSettings, got {type(self.family).__name__}")

    @property
    def evaluations(self) -> int:
        """The most plans simulated per episode by the free-form search (:func:`initial_knots` included)."""
        return 6 + self.popsize * self.generations


@dataclass(frozen=True)
class OracleFreeResult:
    """The free-form oracle of one episode: the faster of the family's best and the free-form best."""

    feasible: bool
    time: float  # [s] time of success of the winner (NaN when neither is clean)
    winner: str  # "free-form" or "family" (WINNERS)
    rates: np.ndarray | None  # (2, N + 1) [rad/s] the free-form plan (crane_env.control.freeform), None if family
    knots: np.ndarray | None  # (2 K,) the free-form plan's knots (None when the family won)
    family: OracleResult  # the family oracle of the same episode
    worst_stability: int  # of the winner (0; -1 when infeasible)
    min_support_share: float  # the smallest support force over the winner [share of W / 4] (NaN when infeasible)
    evaluations: int  # plans simulated by the free-form search of this episode
    compute_time: float  # [s] wall time of the free-form search (the family's is family.compute_time)
    #: [s] the time of the slew at the drives' limits throughout (no plan's slew is shorter)
    bound: float = math.nan
    #: [s] the best time: the family's, after the first plans (:func:`initial_knots`) and after each
    #: CMA-ES generation (NaN until clean; the same to the end once at ``bound``)
    history: tuple[float, ...] = ()

    @property
    def family_over_free(self) -> float:
        """The family oracle's time over this one (>= 1; NaN when either has no clean manoeuvre)."""
        if not (self.feasible and self.family.feasible):
            return math.nan
        return self.family.time / self.time

    def record(self) -> dict:
        return {"feasible": self.feasible, "time": self.time if self.feasible else None, "winner": self.winner,
                "family_time": self.family.time if self.family.feasible else None,
                "family_over_free": self.family_over_free if self.feasible and self.family.feasible else None,
                "plan_periods": None if self.rates is None else int(self.rates.shape[1] - 1),
                "knots": None if self.knots is None else self.knots.tolist(),
                "manoeuvre": None if self.family.manoeuvre is None else self.family.manoeuvre.array().tolist(),
                "worst_stability": self.worst_stability,
                "min_support_share": self.min_support_share if self.feasible else None,
                "evaluations": self.evaluations, "compute_time": self.compute_time,
                "family_compute_time": self.family.compute_time, "bound": self.bound,
                "history": [None if math.isnan(t) else t for t in self.history]}


def fly_plans(vec, options: list[dict], plans: list[np.ndarray], cutoff=None) -> dict[str, np.ndarray]:
    """Fly free-form plan ``plans[i]`` (rates (2, N + 1)) of the episode ``options[i]`` on crane i of the
    batched env ``vec`` (autoreset disabled, n = num_envs) from a reset to those episodes, until every
    crane is done or past its ``cutoff`` (n,) [s] (:func:`crane_env.control.flight.fly_plan`). Per
    crane, as :func:`agents.oracle.simulate`: success, time [s], worst class, lifted periods
    (``lifted``), the smallest support force as a share of W / 4 (``min_share``)."""
    n = vec.num_envs
    if len(plans) != n or len(options) != n:
        raise ValueError(f"fly_plans needs one plan and one episode per crane ({n}), got {len(plans)}, {len(options)}")
    vec.reset(options={key: np.array([o[key] for o in options]) for key in options[0]})
    law = FreeformLaw(vec.config, vec.episode_parameters["u_goal"][:, :2], plans)
    out = fly_plan(vec, law.commands, cutoff)
    return {"success": out["success"], "time": out["time"], "worst": out["worst"], "lifted": out["lifted_periods"],
            "min_share": out["min_support_share"]}


def initial_knots(base: np.ndarray, knots: int) -> np.ndarray:
    """(6, 2 knots) the first plans tried on the base profile ``base`` (2, M + 1) (the family's best
    manoeuvre: :func:`crane_env.control.freeform.family_rates`): zero (that manoeuvre itself); its
    slew raised by a quarter of the rate limit, and to the limit; its drives *sharpened*, each
    raised to its peak between its ramps (the projection then ramps at the acceleration limit):
    the slew, the slew and the luff, and the slew at its limit with the luff sharpened."""
    s = np.linspace(0.0, 1.0, knots)
    at = np.linspace(0.0, 1.0, base.shape[1])
    slew, luff = np.interp(s, at, base[0]), np.interp(s, at, base[1])
    sharp_slew = np.where(slew > 0.0, slew.max() - slew, 0.0)
    sharp_luff = np.where(luff > 0.0, max(luff.max(), 0.0) - luff,
                          np.where(luff < 0.0, min(luff.min(), 0.0) - luff, 0.0))
    x = np.zeros((6, 2 * knots))
    x[1, :knots] = 0.25
    x[2, :knots] = 1.0
    x[3, :knots] = sharp_slew
    x[4, :knots], x[4, knots:] = sharp_slew, sharp_luff
    x[5, :knots], x[5, knots:] = 1.0, sharp_luff
    return np.clip(x, -1.0, 1.0)


def _check_setup(setup):
    if not setup.task_type.slews:
        raise ValueError(f"the free-form oracle plans slews, not the task {setup.task!r}")


class _Search:
    """The free-form search of one chunk of episodes: the best plan per episode so far and its history."""

    def __init__(self, setup, env_for, episodes, family, knots):
        cfg, params = setup.config, setup.params
        self.cfg, self.params, self.env_for, self.limit = cfg, params, env_for, cfg.time_limit
        self.episodes, self.family = episodes, family
        self.options = [episode_options(p) for p in episodes]
        self.bases = []
        for p, r in zip(episodes, family, strict=True):
            z = r.manoeuvre.array() if r.manoeuvre is not None else np.array(FALLBACK_MANOEUVRE)
            self.bases.append(family_rates(cfg, params, p["u_start"], p["u_goal"], z))
        # the plan to beat (the family's best first); the time of the slew at its limits throughout
        # (no plan's slew covers its distance in fewer periods: an episode there is done)
        self.best = [{"score": self._family_time(e), "time": self._family_time(e), "rates": None}
                     for e in range(len(episodes))]
        self.history = [[self._family_time(e)] for e in range(len(episodes))]
        self.count = [0] * len(episodes)
        full = np.r_[np.ones(knots), np.zeros(knots)]
        self.bound = [(plan(cfg, params, p["u_start"], p["u_goal"], full)[0].shape[1] - 1) * cfg.dt
                      for p in episodes]

    def _family_time(self, e) -> float:
        r = self.family[e]
        return r.time if r.feasible else math.inf

    def open(self, e) -> bool:
        """Whether episode e may still improve (its best slower than the slew at its limits)."""
        return self.best[e]["time"] > self.bound[e] + 1e-9

    def run(self, xs: list[np.ndarray]) -> list[np.ndarray]:
        """Simulate the knots xs[e] (m_e, 2K) of every episode e (m_e may be 0) in one batch; update
        the best plans; returns the scores per episode."""
        cfg, limit = self.cfg, self.limit
        made = [[plan(cfg, self.params, p["u_start"], p["u_goal"], x, b) for x in x_e]
                for p, b, x_e in zip(self.episodes, self.bases, xs, strict=True)]
        m = [len(pl) for pl in made]
        self.count = [c + k for c, k in zip(self.count, m, strict=True)]
        out = [np.zeros(0) for _ in m]
        if sum(m):
            cutoff = np.repeat([min(b["time"], limit) + cfg.dt for b in self.best], m)
            sim = fly_plans(self.env_for(sum(m)), [o for o, k in zip(self.options, m, strict=True) for _ in range(k)],
                            [q for pl in made for q, _ in pl], cutoff)
            # a tie-break within a control period: the slew's duration in continuous time (a plan whose
            # slew needs a fraction of a period less ranks first), so that CMA-ES sees a slope
            spare = np.array([span - (q.shape[1] - 1) * cfg.dt if math.isfinite(span) else 0.0
                              for pl in made for q, span in pl])
            scores = _score(sim, "clean", limit) + 0.5 * spare
            i0 = 0
            for e, k in enumerate(m):
                sc = scores[i0 : i0 + k]
                if k:
                    j = int(np.argmin(sc))
                    if sc[j] < self.best[e]["score"]:
                        i = i0 + j
                        ok = bool(sim["success"][i] and sim["worst"][i] == 0)
                        self.best[e] = {"score": float(sc[j]), "time": float(sim["time"][i]) if ok else math.inf,
                                        "rates": made[e][j][0], "knots": np.array(xs[e][j], float),
                                        "worst": int(sim["worst"][i]), "share": float(sim["min_share"][i])}
                out[e] = sc
                i0 += k
        for e, h in enumerate(self.history):
            h.append(min(self.best[e]["time"], self._family_time(e)))
        return out

    def result(self, e, compute_time) -> OracleFreeResult:
        b, f = self.best[e], self.family[e]
        free = b["rates"] is not None and b["time"] < self._family_time(e) - 1e-9
        if free:
            feasible, t, worst, share = True, b["time"], b["worst"], b["share"]
        else:
            feasible, t, worst, share = f.feasible, f.time, f.worst_stability, f.min_support_share
        return OracleFreeResult(
            feasible=feasible, time=t if feasible else math.nan, winner=WINNERS[0] if free else WINNERS[1],
            rates=b["rates"] if free else None, knots=b["knots"] if free else None, family=f,
            worst_stability=worst if feasible else -1, min_support_share=share if feasible else math.nan,
            evaluations=self.count[e], compute_time=compute_time, bound=self.bound[e],
            history=tuple(h if math.isfinite(h) else math.nan for h in self.history[e]))


def plan_episodes_free(setup, episodes: list[dict], settings: FreeSettings | None = None, seed: int = 0,
                       progress=None, family: list[OracleResult] | None = None) -> list[OracleFreeResult]:
    """The free-form oracle (module doc) of every episode in ``episodes`` (``episode_parameters`` of an
    env built on ``setup``). ``family``: the clean family oracle's results of the same episodes
    (:func:`agents.oracle.plan_episodes`; None: searched here with ``settings.family`` and ``seed``).
    Each generation of every episode's CMA-ES is one batch of the compiled batched env; an episode
    whose best plan slews at the drives' limits throughout (``bound``) is not searched further.
    ``progress(done, total)`` after each chunk of episodes."""
    import cma

    from crane_env.envs.vector import TruckCraneVectorEnv

    _check_setup(setup)
    st = settings or FreeSettings()
    if family is None:
        family = plan_episodes(setup, episodes, "clean", st.family, seed=seed)
    if len(family) != len(episodes):
        raise ValueError(f"family results must be one per episode ({len(episodes)}), got {len(family)}")
    if any(r.variant != "clean" or r.margin != 0.0 for r in family):
        raise ValueError("the free-form oracle starts from the clean family oracle (variant 'clean', margin 0)")
    K = st.knots
    rng = np.random.default_rng(seed + 1)
    envs: dict[int, TruckCraneVectorEnv] = {}

    def env_for(n):
        if n not in envs:
            envs[n] = TruckCraneVectorEnv(num_envs=n, autoreset_mode="Disabled", setup=setup)
        return envs[n]

    results: list[OracleFreeResult] = []
    for a in range(0, len(episodes), st.episodes_per_batch):
        t0 = time.perf_counter()
        search = _Search(setup, env_for, episodes[a : a + st.episodes_per_batch],
                         family[a : a + st.episodes_per_batch], K)
        E = len(search.episodes)
        search.run([initial_knots(b, K) for b in search.bases])
        strategies = [cma.CMAEvolutionStrategy(np.zeros(2 * K), st.sigma,
                                               {"bounds": [-1.0, 1.0], "popsize": st.popsize,
                                                "seed": int(rng.integers(1, 2**31)), "verbose": -9})
                      for _ in range(E)]
        for _ in range(st.generations):
            live = [search.open(e) for e in range(E)]
            if not any(live):
                break
            asked = [np.array(es.ask()) if on else np.zeros((0, 2 * K))
                     for es, on in zip(strategies, live, strict=True)]
            scores = search.run(asked)
            for es, x, sc, on in zip(strategies, asked, scores, live, strict=True):
                if on:
                    es.tell(list(x), list(sc))
        dt_batch = (time.perf_counter() - t0) / E
        results += [search.result(e, dt_batch) for e in range(E)]
        if progress is not None:
            progress(len(results), len(episodes))
    return results


class OracleFreePolicy(PlannedPolicy):
    """The free-form oracle as a policy: plans every episode at its first step
    (:func:`plan_episodes_free`), then replays the winner (the free-form plan, or the family's
    manoeuvre where that was as fast). Where no clean plan exists it replays the family's least
    infeasible manoeuvre and :attr:`last` says ``feasible=False``."""

    name = "oracle-free"

    def __init__(self, env, settings: FreeSettings | None = None):
        super().__init__(env, "the free-form oracle")
        _check_setup(self.base.setup)
        self.settings = settings or FreeSettings()
        self.prepared: list[OracleFreeResult] = []  # of the last prepare()

    def prepare(self, episodes: list[dict], progress=None, family: list[OracleResult] | None = None,
                seed: int = 0) -> list[OracleFreeResult]:
        """Plan the episodes ``episodes`` (``episode_parameters``) in one batched search; ``family``:
        the clean family oracle's results of these episodes, when already planned."""
        self.prepared = self._keep(episodes, plan_episodes_free(self.base.setup, episodes, self.settings, seed=seed,
                                                                progress=progress, family=family))
        return self.prepared

    def _replay_of(self, res: OracleFreeResult):
        if res.rates is not None:
            return FreeformReplay(self.base, res.rates)
        m = res.family.manoeuvre
        return ManoeuvreReplay(self.base, m.array() if isinstance(m, Manoeuvre) else np.array(FALLBACK_MANOEUVRE))
