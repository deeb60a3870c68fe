"""Warm start by behaviour cloning with DAgger: an SB3 actor-critic policy copies a demonstrator.

Why: on ``TruckCrane/Slew-v0`` a policy only earns the success bonus once it has stopped within
0.5 deg with every drive below 1 % of its rate limit; exploring from scratch, PPO rarely gets there
(19 % success after 13 M steps). A closed-loop demonstrator (:class:`agents.baselines.BrakingFeedback`)
succeeds in every episode, so the policy first learns to do what it does and PPO then fine-tunes
with the environment's own reward.

How (``behaviour_clone``):

1. run the demonstrator for ``episodes`` episodes in the training environment and record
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

Settings come from the config's ``callback:`` entry (``agents/hyperparams/ppo.yml``), which names
:class:`agents.callbacks.BehaviourCloning` with :class:`PretrainConfig`'s fields as its arguments;
train.py and ``python -m rl_zoo3.train`` build that callback alike, and it runs the steps above at
the start of ``model.learn``.
"""

from __future__ import annotations

import math
import time
from dataclasses import asdict, dataclass, field, fields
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

    def __post_init__(self) -> None:
        from agents.baselines import BASELINES

        if self.expert not in BASELINES:
            raise ValueError(f"pretrain.expert = {self.expert!r}; allowed: {', '.join(BASELINES)}")
        if not isinstance(self.expert_kwargs, dict):
            raise ValueError(f"pretrain.expert_kwargs = {self.expert_kwargs!r} must be a mapping")
        for name in ("episodes", "epochs", "batch_size"):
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
            if progress is not None:
                progress.update(1)
    stats = {"episodes": done_eps, "success_rate": successes / done_eps, "tip_rate": tips / done_eps}
    return np.concatenate(obs_list), np.concatenate(act_list), stats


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


def behaviour_clone(model, expert, cfg: PretrainConfig, progress: bool = True) -> dict[str, Any]:
    """Clone ``expert`` (SB3-style ``predict`` on raw observations) into ``model``'s policy with
    DAgger; returns the statistics of every stage (also written to the run folder by train.py)."""
    import torch
    from stable_baselines3.common.policies import ActorCriticPolicy

    if not isinstance(model.policy, ActorCriticPolicy):
        raise ValueError(f"pretrain needs an actor-critic policy with a Gaussian mean ({', '.join(SUPPORTED_ALGOS)}),"
                         f" not {type(model.policy).__name__}")
    t0 = time.perf_counter()
    venv, norm = _raw_env(model)
    total = cfg.episodes + cfg.dagger_rounds * cfg.dagger_episodes
    bar = None
    if progress:
        from tqdm.auto import tqdm

        bar = tqdm(total=total, desc="behaviour cloning (episodes)", unit="ep")
    rng = np.random.default_rng(model.seed)
    noise = cfg.noise_std
    obs, actions, stats = collect(venv, expert, cfg.episodes, progress=bar, noise=noise, rng=rng)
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
    rounds = [{"stage": "demonstrator", **stats, "samples": int(obs.shape[0]),
               "loss": fit_policy(model, obs, actions, norm, cfg, optimizer)}]

    def learner(o):
        x = o if norm is None else norm.normalize_obs(o)
        a, _ = model.predict(x, deterministic=True)
        return a

    for k in range(cfg.dagger_rounds):
        stage(f"DAgger round {k + 1}: learner episodes")
        o2, a2, stats = collect(venv, expert, cfg.dagger_episodes, learner=learner, progress=bar, noise=noise,
                                rng=rng)
        obs, actions = np.concatenate([obs, o2]), np.concatenate([actions, a2])
        stage(f"fitting {obs.shape[0]} samples")
        rounds.append({"stage": f"dagger {k + 1} (learner before refit)", **stats, "samples": int(obs.shape[0]),
                       "loss": fit_policy(model, obs, actions, norm, cfg, optimizer)})
    if bar is not None:
        bar.close()
    return {"config": cfg.to_dict(), "rounds": rounds, "seconds": time.perf_counter() - t0}


def actor_parameters(policy):
    """The parameters that produce actions (everything but the critic's own layers)."""
    return [p for n, p in policy.named_parameters()
            if not n.startswith(("mlp_extractor.value_net", "value_net"))]


def value_warmup_callback(warmup_rollouts: int):
    """An SB3 callback that freezes the actor for the updates after the first ``warmup_rollouts``
    rollouts (``agents.callbacks.ValueWarmup``)."""
    from agents.callbacks import ValueWarmup

    return ValueWarmup(warmup_rollouts)
