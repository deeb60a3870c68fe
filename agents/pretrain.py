"""Warm start by behaviour cloning with DAgger: an SB3 actor-critic policy copies a demonstrator.

Why: on ``TruckCrane/Slew-v0`` a policy only earns the success bonus once it has stopped within
0.5 deg with every drive below 1 % of its rate limit; exploring from scratch, PPO rarely gets there
(19 % success after 13 M steps). A closed-loop demonstrator (:class:`agents.baselines.BrakingFeedback`)
succeeds in every episode, so the policy first learns to do what it does and PPO then fine-tunes
with the environment's own reward.

How (``behaviour_clone``):

1. run the demonstrator for ``episodes`` episodes and record
   (raw observation, demonstrator action); with ``noise`` (DART, Laskey et al. 2017) the executed
   commands carry Gaussian noise while the recorded labels stay clean, so that the data also
   covers disturbed states and how the demonstrator recovers from them;
2. set the VecNormalize observation statistics from these observations (the policy then sees its
   inputs as PPO will feed them);
3. fit the mean of the policy's Gaussian to the demonstrator's actions (mean squared error, Adam);
4. DAgger (Ross et al. 2011): ``dagger_rounds`` times, run the *learner* (deterministic) for
   ``dagger_episodes`` episodes, label the states it visits with the demonstrator's actions, add
   them to the data set and fit again, so that the policy also knows what to do off the
   demonstrator's path.

Then the value warm-up (in :class:`agents.callbacks.BehaviourCloning`, or ``ValueWarmup`` alone)
keeps the actor frozen for the first ``value_warmup_rollouts`` PPO rollouts, so that the critic
learns the cloned policy's values before its advantages move the actor (otherwise the first
updates, driven by an untrained critic, undo the cloning).

Where the episodes run: in crane_env's compiled batch of ``collect_envs`` cranes
(:func:`collection_env`: the vector entry point of the training environment's id, with its
arguments), whatever VecEnv the caller trains on (the Zoo trains on a DummyVecEnv of single cranes,
train.py on the compiled batch). :class:`agents.callbacks.BehaviourCloning` finds the id and the
arguments on the training environment (its ``spec``, as ``gymnasium.make`` sets it) or is given them
(train.py passes its config's); an environment it cannot identify is collected on as it is, uncached.

The demonstrator's episodes (stage 1) are cached on disk (:func:`demonstrations`): one ``.npz`` file
per key, the key being the demonstrator and its arguments, the environment (id and full keyword
arguments), the seed, the settings that shape the data (``episodes``, ``noise``, ``collect_envs``)
and a digest of the code that produces them (the ``crane_env`` package, ``agents/baselines.py`` and
this module), so that a second run with the same settings (the trials of an ``-optimize`` sweep, a
second training) reads them instead of stepping the cranes again. The DAgger rounds depend on the
learner and are never cached. The folder is ``$CRANE_ENV_CACHE/demos`` when ``CRANE_ENV_CACHE`` is set
(``CRANE_ENV_CACHE=off``: no cache), else ``$XDG_CACHE_HOME/crane_env/demos``, else
``~/.cache/crane_env/demos`` (:func:`cache_dir`). A file is written to a temporary name and renamed
(two processes writing the same key both write the same data); a file that does not hold what its
key says (unreadable, truncated, another key, wrong shapes, non-finite values) is ignored with one
line on stderr and rewritten. An unseeded model (the Zoo's ``-optimize`` trials are unseeded) collects
with seed 0, so that every trial of a sweep clones from the same demonstrations.

Settings come from the config's ``callback:`` entry (``agents/hyperparams/ppo.yml``), which names
:class:`agents.callbacks.BehaviourCloning` with :class:`PretrainConfig`'s fields as its arguments;
train.py and ``python -m rl_zoo3.train`` build that callback alike, and it runs the steps above at
the start of ``model.learn``.
"""

from __future__ import annotations

import hashlib
import json
import math
import os
import sys
import time
from dataclasses import asdict, dataclass, field, fields
from pathlib import Path
from typing import Any

import numpy as np

#: algorithms whose policy has a Gaussian mean that can be fitted (SB3's ActorCriticPolicy)
SUPPORTED_ALGOS = ("ppo",)
#: floor of the observation variance taken from the demonstrations (observations are scaled to
#: order one by the environment, so a std of 1e-3 is far below any entry that carries information)
MIN_OBS_VAR = 1e-6


@dataclass(frozen=True)
class PretrainConfig:
    """Behaviour cloning settings (episode counts are per collection, over all parallel cranes)."""

    expert: str = "feedback"  # name of a baseline (agents.baselines.BASELINES)
    expert_kwargs: dict[str, Any] = field(default_factory=dict)  # its constructor's arguments after env
    episodes: int = 512  # demonstrator episodes
    dagger_rounds: int = 2
    dagger_episodes: int = 256  # learner episodes per DAgger round
    epochs: int = 30  # passes over the data set per fit
    batch_size: int = 1024
    learning_rate: float = 1e-3  # Adam, for the cloning only
    value_warmup_rollouts: int = 10  # PPO rollouts with the actor frozen
    #: std of the Gaussian noise on the executed commands (DART), one per drive or one for all
    noise: float | list[float] = 0.0
    #: cranes stepped side by side in the compiled batch while collecting (episodes are counted as
    #: they end, so the data also depend on it)
    collect_envs: int = 64
    #: keep the VecNormalize observation statistics of the demonstrations through the training that
    #: follows (else the rollouts update them, and the cloned policy's inputs drift with them)
    freeze_obs_normalization: bool = False

    def __post_init__(self) -> None:
        from agents.baselines import BASELINES

        if self.expert not in BASELINES:
            raise ValueError(f"pretrain.expert = {self.expert!r}; allowed: {', '.join(BASELINES)}")
        if not isinstance(self.expert_kwargs, dict):
            raise ValueError(f"pretrain.expert_kwargs = {self.expert_kwargs!r} must be a mapping")
        for name in ("episodes", "epochs", "batch_size", "collect_envs"):
            v = getattr(self, name)
            if not (isinstance(v, int) and not isinstance(v, bool) and v >= 1):
                raise ValueError(f"pretrain.{name} = {v!r} must be an integer >= 1")
        for name in ("dagger_rounds", "dagger_episodes", "value_warmup_rollouts"):
            v = getattr(self, name)
            if not (isinstance(v, int) and not isinstance(v, bool) and v >= 0):
                raise ValueError(f"pretrain.{name} = {v!r} must be an integer >= 0")
        noise = self.noise if isinstance(self.noise, list) else [self.noise]
        if len(noise) not in (1, 4) or not all(isinstance(v, (int, float)) and not isinstance(v, bool)
                                               and math.isfinite(v) and v >= 0 for v in noise):
            raise ValueError(f"pretrain.noise = {self.noise!r} must be a number >= 0 or a list of 4 (one per drive)")
        if not isinstance(self.freeze_obs_normalization, bool):
            raise ValueError(f"pretrain.freeze_obs_normalization = {self.freeze_obs_normalization!r} must be true "
                             "or false")
        lr = self.learning_rate
        if not (isinstance(lr, (int, float)) and not isinstance(lr, bool) and math.isfinite(lr) and lr > 0):
            raise ValueError(f"pretrain.learning_rate = {lr!r} must be a number > 0")

    @classmethod
    def from_mapping(cls, data: dict[str, Any]) -> PretrainConfig:
        if not isinstance(data, dict):
            raise ValueError(f"pretrain must be a mapping of {', '.join(f.name for f in fields(cls))}")
        known = {f.name for f in fields(cls)}
        unknown = sorted(set(data) - known)
        if unknown:
            raise ValueError(f"unknown pretrain field(s) {unknown}; allowed: {', '.join(sorted(known))}")
        return cls(**data)

    def to_dict(self) -> dict[str, Any]:
        return asdict(self)

    @property
    def noise_std(self) -> np.ndarray:
        """(4,) noise std per drive."""
        return np.broadcast_to(np.asarray(self.noise, dtype=float), (4,)).copy()

    def make_expert(self, env):
        """The demonstrator on ``env`` (a crane_env environment); ValueError on bad arguments."""
        from agents.baselines import BASELINES

        try:
            return BASELINES[self.expert](env, **self.expert_kwargs)
        except TypeError as e:
            raise ValueError(f"pretrain.expert_kwargs {self.expert_kwargs!r} for {self.expert}: {e}") from None


def _raw_env(model):
    """(the VecEnv under VecNormalize, the VecNormalize or None) of an SB3 model."""
    norm = model.get_vec_normalize_env()
    return (norm.venv if norm is not None else model.get_env()), norm


#: arguments of an environment that do not change its episodes (left out of the batch and the key)
_NOT_THE_ENV = ("render_mode", "autoreset_mode", "render_envs", "num_envs", "vectorization_mode")


def env_description(env_id: str, env_kwargs: dict[str, Any] | None = None) -> dict[str, Any] | None:
    """{"id", "kwargs"} of a crane_env id whose spec has a vector entry point (the compiled batch), its
    kwargs being the registered ones updated with ``env_kwargs`` (so that the same
    environment is described alike whether the arguments came from ``gymnasium.make``'s spec or from a
    config); None for any other id."""
    import gymnasium as gym

    from crane_env.envs import ENV_IDS

    if env_id not in ENV_IDS:
        return None
    spec = gym.spec(env_id)
    if spec.vector_entry_point is None:
        return None
    kwargs = {**spec.kwargs, **(env_kwargs or {})}
    return {"id": env_id, "kwargs": {k: v for k, v in kwargs.items() if k not in _NOT_THE_ENV}}


def env_of(venv) -> dict[str, Any] | None:
    """:func:`env_description` of an SB3 VecEnv from its first environment's ``spec`` (the spec that
    ``gymnasium.make`` sets, e.g. on the Zoo's DummyVecEnv of single cranes), or None."""
    try:
        spec = venv.get_attr("spec", [0])[0]
    except (AttributeError, IndexError):
        return None
    if spec is None or not getattr(spec, "id", None):
        return None
    return env_description(spec.id, dict(spec.kwargs))


def collection_env(env: dict[str, Any], n_envs: int):
    """An SB3 VecEnv of ``n_envs`` cranes of ``env`` (:func:`env_description`) in one compiled batch:
    ``gymnasium.make_vec`` of its vector entry point, in ``SAME_STEP`` autoreset mode, wrapped in
    ``crane_env.envs.SB3VecEnv``."""
    import gymnasium as gym
    from gymnasium.vector import AutoresetMode

    from crane_env.envs import SB3VecEnv

    batch = gym.make_vec(env["id"], num_envs=n_envs, vectorization_mode="vector_entry_point",
                         autoreset_mode=AutoresetMode.SAME_STEP, **env["kwargs"])
    return SB3VecEnv(batch)


def stage_seed(seed: int, stage: int) -> int:
    """The environment seed of a collection stage (0: the demonstrator, k: DAgger round k), derived
    from the run's seed (disjoint from the seeds of the run's training and evaluation episodes)."""
    return int(np.random.SeedSequence([int(seed), 7919, int(stage)]).generate_state(1, dtype=np.uint32)[0])


def collect(venv, expert, episodes: int, learner=None, progress=None, noise=None,
            rng: np.random.Generator | None = None) -> tuple[np.ndarray, np.ndarray, dict]:
    """Run ``episodes`` episodes on the SB3 VecEnv ``venv`` (raw observations) with the demonstrator
    or, if given, with ``learner(obs) -> actions``, plus Gaussian ``noise`` (std per drive, from
    ``rng``) on the executed commands; return (observations, demonstrator actions, stats).
    """
    from .evaluate import episode_outcome

    obs_list, act_list = [], []
    done_eps = successes = tips = 0
    obs = venv.reset()
    while done_eps < episodes:
        labels, _ = expert.predict(obs, deterministic=True)
        labels = np.asarray(labels, dtype=np.float32)
        obs_list.append(np.array(obs, dtype=np.float32))
        act_list.append(labels)
        executed = labels if learner is None else np.asarray(learner(obs), dtype=np.float32)
        if noise is not None and np.any(noise > 0):
            executed = np.clip(executed + rng.normal(size=executed.shape) * noise, -1.0, 1.0).astype(np.float32)
        obs, _, dones, infos = venv.step(executed)
        for i in np.flatnonzero(dones):
            success, tipped, _ = episode_outcome(infos[i])
            done_eps += 1
            successes += success
            tips += tipped
            if progress is not None and done_eps <= episodes:  # cranes that end together overshoot
                progress.update(1)
    stats = {"episodes": done_eps, "success_rate": successes / done_eps, "tip_rate": tips / done_eps}
    return np.concatenate(obs_list), np.concatenate(act_list), stats


# ------------------------------------------------------------------------------------------------
# the cache of the demonstrator's episodes
# ------------------------------------------------------------------------------------------------
#: version of the cache files' layout (part of every key)
CACHE_FORMAT = 1
#: value of CRANE_ENV_CACHE that turns the cache off
CACHE_OFF = "off"


def cache_dir() -> Path | None:
    """The folder of cached demonstrations: ``$CRANE_ENV_CACHE/demos`` (None when it is ``off``),
    else ``$XDG_CACHE_HOME/crane_env/demos``, else ``~/.cache/crane_env/demos``."""
    root = os.environ.get("CRANE_ENV_CACHE")
    if root is not None and root.strip().lower() == CACHE_OFF:
        return None
    if not root:
        root = str(Path(os.environ.get("XDG_CACHE_HOME") or Path.home() / ".cache") / "crane_env")
    return Path(root).expanduser() / "demos"


_DIGEST: str | None = None


def code_digest() -> str:
    """sha256 of the code that produces the demonstrations (every module of ``crane_env``,
    ``agents/baselines.py`` and this module): an edit of any of them makes every key new."""
    global _DIGEST
    if _DIGEST is None:
        import crane_env

        digest = hashlib.sha256()
        package = Path(crane_env.__file__).resolve().parent
        here = Path(__file__).resolve().parent
        files = [*sorted(package.rglob("*.py")), here / "baselines.py", here / "pretrain.py"]
        for p in files:
            digest.update(p.name.encode())
            digest.update(p.read_bytes())
        _DIGEST = digest.hexdigest()
    return _DIGEST


def demonstration_key(cfg: PretrainConfig, env: dict[str, Any], seed: int) -> str:
    """The cache key (canonical JSON) of the demonstrator's episodes of ``cfg`` on ``env``."""
    key = {"format": CACHE_FORMAT, "expert": cfg.expert, "expert_kwargs": cfg.expert_kwargs, "env": env,
           "seed": int(seed), "episodes": cfg.episodes, "noise": cfg.noise_std.tolist(),
           "collect_envs": cfg.collect_envs, "code": code_digest()}
    return json.dumps(key, sort_keys=True, default=repr)


def cache_file(key: str, folder: Path) -> Path:
    return folder / f"{hashlib.sha256(key.encode()).hexdigest()[:40]}.npz"


def read_demonstrations(path: Path, key: str, obs_size: int, act_size: int
                        ) -> tuple[np.ndarray, np.ndarray, dict] | str | None:
    """(observations, actions, stats) of a cache file that holds ``key``'s data, None when there is
    no file, or the reason (one line) why the file is refused."""
    import zipfile

    if not path.exists():
        return None
    try:
        with np.load(path, allow_pickle=False) as f:
            stored_key, obs, actions = str(f["key"]), f["obs"], f["actions"]
            stats = json.loads(str(f["stats"]))
    except (OSError, ValueError, KeyError, EOFError, zipfile.BadZipFile) as e:
        return f"unreadable ({type(e).__name__}: {e})"
    if stored_key != key:
        return "it holds another key"
    if obs.dtype != np.float32 or obs.ndim != 2 or obs.shape[1] != obs_size or obs.shape[0] < 1:
        return f"observations of dtype {obs.dtype} and shape {obs.shape}, expected float32 (n, {obs_size})"
    if actions.dtype != np.float32 or actions.shape != (obs.shape[0], act_size):
        want = (obs.shape[0], act_size)
        return f"actions of dtype {actions.dtype} and shape {actions.shape}, expected float32 {want}"
    if not (np.all(np.isfinite(obs)) and np.all(np.isfinite(actions))):
        return "non-finite values"
    if not (isinstance(stats, dict) and {"episodes", "success_rate", "tip_rate"} <= set(stats)):
        return "no statistics of its episodes"
    return obs, actions, stats


def write_demonstrations(path: Path, key: str, obs: np.ndarray, actions: np.ndarray, stats: dict) -> None:
    """The cache file of ``key``, written to a temporary name and renamed."""
    from .io import atomic_save

    def save(tmp):
        with open(tmp, "wb") as f:
            np.savez(f, key=np.array(key), obs=obs, actions=actions, stats=np.array(json.dumps(stats)))

    path.parent.mkdir(parents=True, exist_ok=True)
    atomic_save(save, path)


def demonstrations(venv, expert, cfg: PretrainConfig, seed: int, env: dict[str, Any] | None = None,
                   progress=None) -> tuple[np.ndarray, np.ndarray, dict, str]:
    """The demonstrator's ``cfg.episodes`` episodes on the SB3 VecEnv ``venv`` (seeded with
    :func:`stage_seed` of ``seed``), with the executed commands' DART noise: (observations,
    demonstrator actions, stats, where from). With ``env`` (:func:`env_description` of ``venv``) they
    are read from the cache when it holds them (no environment step) and written to it otherwise; the
    last item says which ("cache FILE", "collected, cached in FILE", "collected")."""
    folder = cache_dir() if env is not None else None
    path = key = None
    if folder is not None:
        key = demonstration_key(cfg, env, seed)
        path = cache_file(key, folder)
        found = read_demonstrations(path, key, venv.observation_space.shape[0], venv.action_space.shape[0])
        if isinstance(found, tuple):
            if progress is not None:
                progress.update(cfg.episodes)
            return (*found, f"cache {path}")
        if isinstance(found, str):
            print(f"behaviour cloning: ignoring the demonstration cache file {path} ({found}); collecting "
                  "again and rewriting it", file=sys.stderr)
    venv.seed(stage_seed(seed, 0))
    obs, actions, stats = collect(venv, expert, cfg.episodes, progress=progress, noise=cfg.noise_std,
                                  rng=np.random.default_rng([int(seed), 0]))
    if path is None:
        return obs, actions, stats, "collected"
    try:
        write_demonstrations(path, key, obs, actions, stats)
    except OSError as e:
        print(f"behaviour cloning: cannot write the demonstration cache {path} ({e}); not cached", file=sys.stderr)
        return obs, actions, stats, "collected"
    return obs, actions, stats, f"collected, cached in {path}"


def fit_policy(model, obs: np.ndarray, actions: np.ndarray, norm, cfg: PretrainConfig, optimizer) -> float:
    """Fit the policy's action mean to ``actions`` (MSE); returns the last epoch's mean loss."""
    import torch

    x = obs if norm is None else norm.normalize_obs(obs)
    X = torch.as_tensor(np.asarray(x, dtype=np.float32))
    Y = torch.as_tensor(np.asarray(actions, dtype=np.float32))
    policy = model.policy
    policy.set_training_mode(True)
    loss_sum = 0.0
    for _ in range(cfg.epochs):
        perm = torch.randperm(X.shape[0])
        loss_sum, batches = 0.0, 0
        for i in range(0, X.shape[0], cfg.batch_size):
            idx = perm[i : i + cfg.batch_size]
            mean = policy.get_distribution(X[idx]).distribution.mean
            loss = ((mean - Y[idx]) ** 2).mean()
            optimizer.zero_grad()
            loss.backward()
            optimizer.step()
            loss_sum += loss.item()
            batches += 1
        loss_sum /= batches
    policy.set_training_mode(False)
    return loss_sum


def behaviour_clone(model, expert, cfg: PretrainConfig, progress: bool = True, venv=None,
                    env: dict[str, Any] | None = None) -> dict[str, Any]:
    """Clone ``expert`` (SB3-style ``predict`` on raw observations) into ``model``'s policy with
    DAgger; returns the statistics of every stage (also written to the run folder by train.py).

    The episodes run on ``venv`` (an SB3 VecEnv of raw observations, e.g. :func:`collection_env`;
    default: the model's own environment under its VecNormalize), each stage seeded from the model's
    seed (0 when it has none) by :func:`stage_seed`; with ``env`` (:func:`env_description` of
    ``venv``) the demonstrator's episodes go through the cache (:func:`demonstrations`)."""
    import torch
    from stable_baselines3.common.policies import ActorCriticPolicy

    if not isinstance(model.policy, ActorCriticPolicy):
        raise ValueError(f"pretrain needs an actor-critic policy with a Gaussian mean ({', '.join(SUPPORTED_ALGOS)}),"
                         f" not {type(model.policy).__name__}")
    import numba

    # the caller's CPU threads (the Zoo's --num-threads, train.py's --threads): the compiled batch's
    # parallel loops run on as many (more wait for each other on a busy machine), and torch keeps
    # them (numba's OpenMP layer sets the OpenMP thread count that torch shares; with numba's count,
    # 2 here, torch ran several times slower on a busy machine than with the Zoo's 1)
    threads, numba_threads = torch.get_num_threads(), numba.get_num_threads()
    numba.set_num_threads(max(1, min(threads, numba.config.NUMBA_NUM_THREADS)))
    torch.set_num_threads(threads)
    try:
        return _behaviour_clone(model, expert, cfg, progress, venv, env, threads)
    finally:
        numba.set_num_threads(numba_threads)
        torch.set_num_threads(threads)


class LogLines:
    """A progress bar for output that is not a terminal: a line on the ``agents.train`` logger at
    every stage (``set_postfix_str``), at the end and every ``LOG_INTERVAL`` seconds between::

        behaviour cloning: 256/512 episodes | fitting 195584 samples | 66 s
    """

    def __init__(self, total: int, desc: str):
        from .callbacks import LOG_INTERVAL, progress_logger

        self.total, self.n, self.desc, self.postfix = int(total), 0, desc, ""
        self.log, self.interval = progress_logger(), LOG_INTERVAL
        self.t0 = self.t_last = time.perf_counter()

    def update(self, n: int = 1) -> None:
        self.n += n
        if time.perf_counter() - self.t_last >= self.interval:
            self._line()

    def set_postfix_str(self, text: str) -> None:
        self.postfix = text
        self._line()

    def close(self) -> None:
        self.postfix = "done"
        self._line()

    def _line(self) -> None:
        self.t_last = now = time.perf_counter()
        stage = f" | {self.postfix}" if self.postfix else ""
        self.log.info(f"{self.desc}: {self.n}/{self.total} episodes{stage} | {now - self.t0:.0f} s")


def _behaviour_clone(model, expert, cfg: PretrainConfig, progress: bool, venv, env, threads: int) -> dict[str, Any]:
    import torch

    t0 = time.perf_counter()
    own, norm = _raw_env(model)
    venv = own if venv is None else venv
    seed = 0 if model.seed is None else int(model.seed)
    total = cfg.episodes + cfg.dagger_rounds * cfg.dagger_episodes
    bar = None
    if progress and sys.stderr.isatty():
        from tqdm.auto import tqdm

        bar = tqdm(total=total, desc="behaviour cloning (episodes)", unit="ep")
    elif progress:  # a file, a pipe, a cluster job: lines, not a redrawn bar
        bar = LogLines(total, "behaviour cloning")
    noise = cfg.noise_std

    def keep_threads():
        # numba's OpenMP pool, started by the compiled batch's first parallel step, sets the OpenMP
        # thread count that torch shares
        if torch.get_num_threads() != threads:
            torch.set_num_threads(threads)

    obs, actions, stats, source = demonstrations(venv, expert, cfg, seed, env=env, progress=bar)
    keep_threads()
    if norm is not None and norm.norm_obs:
        norm.obs_rms.mean = obs.mean(axis=0).astype(np.float64)
        # entries that never vary in the demonstrations (e.g. the radius task of a pure slew) would
        # otherwise be scaled up by 1e4, and round-off or a disturbance in them would swamp the input
        norm.obs_rms.var = np.maximum(obs.var(axis=0).astype(np.float64), MIN_OBS_VAR)
        norm.obs_rms.count = float(obs.shape[0])
    optimizer = torch.optim.Adam(model.policy.parameters(), lr=cfg.learning_rate)

    def stage(text):
        if bar is not None:
            bar.set_postfix_str(text)

    stage(f"fitting {obs.shape[0]} samples")
    rounds = [{"stage": "demonstrator", **stats, "samples": int(obs.shape[0]), "source": source,
               "loss": fit_policy(model, obs, actions, norm, cfg, optimizer)}]

    def learner(o):
        keep_threads()
        x = o if norm is None else norm.normalize_obs(o)
        a, _ = model.predict(x, deterministic=True)
        return a

    for k in range(cfg.dagger_rounds):
        stage(f"DAgger round {k + 1}: learner episodes")
        venv.seed(stage_seed(seed, k + 1))
        o2, a2, stats = collect(venv, expert, cfg.dagger_episodes, learner=learner, progress=bar, noise=noise,
                                rng=np.random.default_rng([seed, k + 1]))
        keep_threads()
        obs, actions = np.concatenate([obs, o2]), np.concatenate([actions, a2])
        stage(f"fitting {obs.shape[0]} samples")
        rounds.append({"stage": f"dagger {k + 1} (learner before refit)", **stats, "samples": int(obs.shape[0]),
                       "loss": fit_policy(model, obs, actions, norm, cfg, optimizer)})
    if bar is not None:
        bar.close()
    return {"config": cfg.to_dict(), "rounds": rounds, "seconds": time.perf_counter() - t0,
            "collected_on": f"{venv.num_envs} cranes of {type(venv).__name__}"}


def actor_parameters(policy):
    """The parameters that produce actions (everything but the critic's own layers)."""
    return [p for n, p in policy.named_parameters()
            if not n.startswith(("mlp_extractor.value_net", "value_net"))]


def value_warmup_callback(warmup_rollouts: int):
    """An SB3 callback that freezes the actor for the updates after the first ``warmup_rollouts``
    rollouts (``agents.callbacks.ValueWarmup``)."""
    from agents.callbacks import ValueWarmup

    return ValueWarmup(warmup_rollouts)
