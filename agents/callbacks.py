"""Stable-Baselines3 callbacks of a training run, at module level so that they can be imported,
tested alone, and named in a Zoo config's ``callback:`` entry (e.g.
``agents.callbacks.BehaviourCloning``, the warm start of ``agents/hyperparams/ppo.yml``)."""

from __future__ import annotations

import json
import logging
import math
import sys
import time
from collections import deque
from pathlib import Path
from types import SimpleNamespace

import numpy as np
from stable_baselines3.common.callbacks import BaseCallback, CallbackList, EvalCallback
from stable_baselines3.common.running_mean_std import RunningMeanStd

from .io import atomic_save, atomic_write_text
from .runs import EVAL_SEED_OFFSET, RunConfig, save_checkpoint, save_model

#: attribute set on a model once its policy has been cloned; SB3 saves it with the model, so a
#: resumed (train.py --resume) or continued (rl_zoo3 -i) run never clones again
CLONED = "behaviour_cloned"


def warming_up(model, rollouts: int) -> bool:
    """The model is within its first ``rollouts`` rollouts (``num_timesteps <= rollouts * n_steps *
    n_envs``: it depends only on the step count, so a resumed run warms up exactly as long)."""
    return model.num_timesteps <= rollouts * model.n_steps * model.n_envs


def freeze_actor(model, frozen: bool) -> None:
    """Freeze (or release) the parameters that produce actions; the critic keeps learning."""
    from .pretrain import actor_parameters

    for p in actor_parameters(model.policy):
        p.requires_grad_(not frozen)


class FrozenRunningMeanStd(RunningMeanStd):
    """SB3's running mean and variance that no longer updates: VecNormalize's observation statistics
    kept as they are (``freeze_obs_normalization``); it pickles with the VecNormalize it belongs to."""

    @classmethod
    def of(cls, rms: RunningMeanStd) -> FrozenRunningMeanStd:
        frozen = cls(shape=rms.mean.shape)
        frozen.mean, frozen.var, frozen.count = rms.mean.copy(), rms.var.copy(), rms.count
        return frozen

    def update(self, arr) -> None:
        return None


class BehaviourCloning(BaseCallback):
    """Warm start by behaviour cloning with DAgger, then a value warm-up (``agents.pretrain``), as an
    SB3 callback that RL Baselines3 Zoo builds from a config's ``callback:`` entry::

        callback:
          - agents.callbacks.BehaviourCloning:
              expert: feedback
              expert_kwargs: {beta: 0.6}
              episodes: 512

    The keyword arguments are the fields of :class:`agents.pretrain.PretrainConfig` (checked here, so a
    bad entry fails before training). At the start of training (``model.learn``) of a model that has
    not been cloned yet, the policy copies the demonstrator on ``collect_envs`` cranes of the training
    environment (its id and arguments, so ``env_kwargs`` apply) stepped in crane_env's compiled batch,
    whatever VecEnv the model trains on (``agents.pretrain.collection_env``; the id and arguments are
    ``env_id``/``env_kwargs`` when given, as train.py does, else read from the training environment's
    ``spec``, as on the Zoo's DummyVecEnv; an environment of neither kind is collected on as it is);
    the demonstrator's episodes are read from the on-disk cache when an earlier run collected them
    (``agents.pretrain.demonstrations``: the trials of a Zoo ``-optimize`` sweep collect them once). The
    VecNormalize observation statistics are set from the demonstrations, the environments are
    reset so that the rollouts start from fresh episodes, and the model is marked (:data:`CLONED`).
    Then the actor stays frozen for the updates of the first ``value_warmup_rollouts`` rollouts
    (``num_timesteps <= value_warmup_rollouts * n_steps * n_envs``) so that the critic learns the
    cloned policy's values first. A run continued with rl_zoo3's ``-i`` (whose step count restarts
    at 0) does not clone again, but does freeze the actor again for those rollouts.

    ``run_dir`` (train.py passes its run folder; unset in the Zoo) also writes ``pretrained/`` (the
    cloned model and its VecNormalize statistics), ``pretrain.json`` (statistics of every stage) and
    a checkpoint at step 0 into that folder. The statistics are kept in :attr:`stats` and logged
    under ``pretrain/`` either way.
    """

    def __init__(self, run_dir: str | Path | None = None, progress: bool = True, env_id: str | None = None,
                 env_kwargs: dict | None = None, **settings):
        super().__init__()
        from .pretrain import PretrainConfig

        self.config = PretrainConfig.from_mapping(settings)
        self.run_dir = Path(run_dir) if run_dir is not None else None
        self.progress = bool(progress)
        self.env_id = env_id
        self.env_kwargs = dict(env_kwargs or {})
        self.stats: dict | None = None

    def _on_training_start(self) -> None:
        if getattr(self.model, CLONED, False):
            return
        from .pretrain import behaviour_clone, collection_env, env_description, env_of

        venv = self.model.get_env()
        env = env_description(self.env_id, self.env_kwargs) if self.env_id else env_of(venv)
        batch = collection_env(env, self.config.collect_envs) if env is not None else None
        # the demonstrator needs the crane data (config, kinematics), not an environment of its own
        setup = (batch if batch is not None else venv).get_attr("setup", [0])[0]
        expert = self.config.make_expert(SimpleNamespace(setup=setup))
        try:
            self.stats = stats = behaviour_clone(self.model, expert, self.config, progress=self.progress,
                                                 venv=batch, env=env)
        finally:
            if batch is not None:
                batch.close()
        setattr(self.model, CLONED, True)
        # the cloning stepped the environments: PPO's rollouts start from fresh episodes
        self.model._last_obs = venv.reset()
        self.model._last_episode_starts = np.ones((venv.num_envs,), dtype=bool)
        norm = self.model.get_vec_normalize_env()
        if norm is not None:
            self.model._last_original_obs = norm.get_original_obs()
            if self.config.freeze_obs_normalization and norm.norm_obs:
                norm.obs_rms = FrozenRunningMeanStd.of(norm.obs_rms)
        last = stats["rounds"][-1]
        for key in ("success_rate", "tip_rate", "loss"):
            self.logger.record(f"pretrain/{key}", last[key])
        self.logger.record("pretrain/seconds", stats["seconds"])
        print(f"behaviour cloning: {last['samples']} samples in {stats['seconds']:.0f} s on {stats['collected_on']}"
              f" (demonstrations: {stats['rounds'][0]['source']}); learner before the last "
              f"refit: success {last['success_rate']:.0%}, tip-over {last['tip_rate']:.0%}", file=sys.stderr)
        if self.run_dir is not None:
            save_model(self.model, self.run_dir / "pretrained")
            atomic_write_text(self.run_dir / "pretrain.json", json.dumps(stats, indent=1))
            save_checkpoint(self.model, self.run_dir, 0, stats["seconds"])  # --resume never repeats it

    def _frozen(self) -> bool:
        return bool(getattr(self.model, CLONED, False)) and warming_up(self.model, self.config.value_warmup_rollouts)

    def _on_rollout_end(self) -> None:
        if self.config.value_warmup_rollouts > 0:
            freeze_actor(self.model, self._frozen())  # the update that follows trains the critic only

    def _on_training_end(self) -> None:
        freeze_actor(self.model, False)

    def _on_step(self) -> bool:
        return True


class AtomicCheckpoint(BaseCallback):
    """Every ``freq`` environment steps: model + VecNormalize into ``out``/checkpoints/, each file
    written to a temporary name first and renamed, then latest.json pointing at them, with the
    training time so far (``prior_seconds`` of earlier processes plus this one's)."""

    def __init__(self, out: str | Path, freq: int, prior_seconds: float = 0.0):
        super().__init__()
        self.out = Path(out)
        self.freq = max(int(freq), 1)
        self.prior_seconds = float(prior_seconds)
        self.last = 0
        self.t0 = time.perf_counter()

    def _on_training_start(self) -> None:
        # a resumed run keeps the checkpoint grid of the interrupted one
        self.last = self.model.num_timesteps - self.model.num_timesteps % self.freq
        self.t0 = time.perf_counter()

    def _on_step(self) -> bool:
        if self.num_timesteps - self.last >= self.freq:
            self.last = self.num_timesteps
            save_checkpoint(self.model, self.out, self.num_timesteps,
                            self.prior_seconds + time.perf_counter() - self.t0)
        return True


class SaveVecNormalizeOnBest(BaseCallback):
    """Called by EvalCallback on a new best model: its VecNormalize statistics beside it."""

    def __init__(self, folder: str | Path):
        super().__init__()
        self.folder = Path(folder)

    def _on_step(self) -> bool:
        venv = self.model.get_vec_normalize_env()
        if venv is not None:
            self.folder.mkdir(parents=True, exist_ok=True)
            atomic_save(venv.save, self.folder / "vecnormalize.pkl")
        return True


class FixedEpisodesEval(EvalCallback):
    """SB3's EvalCallback on the same episodes every time (the evaluation env is reseeded with
    ``eval_seed`` before each evaluation, so the best model is chosen on a fixed validation set,
    whose seeds are disjoint from evaluate.py's 0..N); with ``evaluate_at_start``, also an
    evaluation before the first step of a fresh run (a pretrained policy is a candidate for the
    best model)."""

    def __init__(self, eval_env, eval_seed: int, evaluate_at_start: bool = False, **kwargs):
        super().__init__(eval_env, **kwargs)
        self.eval_seed = int(eval_seed)
        self.evaluate_at_start = evaluate_at_start

    def _on_training_start(self) -> None:
        super()._on_training_start()
        if self.evaluate_at_start and self.model.num_timesteps == 0:
            self._on_step()

    def _on_step(self) -> bool:
        if self.eval_freq > 0 and self.n_calls % self.eval_freq == 0:
            self.eval_env.seed(self.eval_seed)
        return super()._on_step()


class ValueWarmup(BaseCallback):
    """Freezes the actor for the updates after the first ``warmup_rollouts`` rollouts
    (``num_timesteps <= warmup_rollouts * n_steps * n_envs`` of the model: it depends only on the
    step count, so a resumed run freezes exactly as long)."""

    def __init__(self, warmup_rollouts: int):
        super().__init__()
        self.warmup_rollouts = int(warmup_rollouts)

    def _on_rollout_end(self) -> None:
        # the update that follows this rollout trains the critic only while warming up
        freeze_actor(self.model, warming_up(self.model, self.warmup_rollouts))

    def _on_training_end(self) -> None:
        freeze_actor(self.model, False)

    def _on_step(self) -> bool:
        return True


#: seconds between ProgressLog's lines when the output is not a terminal (train.py --log-interval)
LOG_INTERVAL = 60.0
#: episodes of the rolling means in ProgressLog's lines (SB3's own statistics window)
LOG_EPISODES = 100


class _StderrHandler(logging.StreamHandler):
    """A handler that writes to whatever ``sys.stderr`` is at the time of the record."""

    @property
    def stream(self):
        return sys.stderr

    @stream.setter
    def stream(self, value):
        pass


def progress_logger() -> logging.Logger:
    """The ``agents.train`` logger of :class:`ProgressLog`; unless the application configured it, its
    lines go to stderr with a time stamp."""
    log = logging.getLogger("agents.train")
    if not log.handlers:
        handler = _StderrHandler()
        handler.setFormatter(logging.Formatter("%(asctime)s %(message)s", "%Y-%m-%d %H:%M:%S"))
        log.addHandler(handler)
        log.setLevel(logging.INFO)
        log.propagate = False
    return log


def log_interval(value: float | None) -> float:
    """Seconds between ProgressLog's lines: ``value`` (0: none), or by default :data:`LOG_INTERVAL`
    when stderr is not a terminal (a file, a pipe, a cluster job) and none on a terminal (where the
    progress bar shows the same)."""
    if value is None:
        return 0.0 if sys.stderr.isatty() else LOG_INTERVAL
    value = float(value)
    if not (math.isfinite(value) and value >= 0):
        raise ValueError(f"log interval = {value!r} s must be a number >= 0 (0: no log lines)")
    return value


def _duration(seconds: float) -> str:
    seconds = int(round(seconds))
    h, rest = divmod(seconds, 3600)
    m, s = divmod(rest, 60)
    return f"{h} h {m:02d} min" if h else f"{m} min {s:02d} s" if m else f"{s} s"


class ProgressLog(BaseCallback):
    """One line on the ``agents.train`` logger every ``interval`` seconds of training, and one at its
    end, for output that is not a terminal (where the progress bar draws nothing until the end)::

        train: steps 40960/300000 (14 %) | 2150 steps/s | episodes 812 | return -31.5 | success 64 % | left 2 min 00 s

    The episode statistics are means over the last :data:`LOG_EPISODES` episodes that ended (return:
    the environment's own, from VecMonitor's ``info["episode"]``; success: ``info["is_success"]``, or
    ``reached_goal`` on the manoeuvre-level ids); with ``safety`` (SlewSafe) also ``clean success``
    (success with no support ever lifted) and ``cost`` (the episode's summed Safety-Gymnasium cost:
    control periods with a support lifted). Steps per second are those since the previous line; the
    time left is the steps left at the mean rate since training started."""

    def __init__(self, interval: float = LOG_INTERVAL, safety: bool = False):
        super().__init__()
        self.interval = float(interval)
        self.safety = bool(safety)
        self.log = progress_logger()
        self.episodes = 0
        self._window: deque = deque(maxlen=LOG_EPISODES)

    def _on_training_start(self) -> None:
        self.total = int(self.locals.get("total_timesteps", 0))
        self.t0 = self.t_last = time.perf_counter()
        self.start_steps = self.last_steps = self.model.num_timesteps
        self._cost = np.zeros(self.training_env.num_envs)

    def _on_step(self) -> bool:
        infos, dones = self.locals.get("infos"), self.locals.get("dones")
        if infos is not None and dones is not None:
            self._cost += [float(info.get("cost", 0.0)) for info in infos]
            for i in np.flatnonzero(dones):
                self._ended(infos[i], self._cost[i])
                self._cost[i] = 0.0
        now = time.perf_counter()
        if self.interval > 0 and now - self.t_last >= self.interval:
            self._line(now)
        return True

    def _on_training_end(self) -> None:
        self._line(time.perf_counter())

    def _ended(self, info: dict, cost: float) -> None:
        from crane_env.physics.stability import STABILITY_NAMES

        success = bool(info.get("reached_goal", info.get("is_success", False)))
        if "worst_stability" in info:
            worst = STABILITY_NAMES.index(info["worst_stability"])
        else:
            worst = int(info.get("worst_stability_class", 0))
        ret = info.get("episode", {}).get("r", math.nan)
        self._window.append((float(ret), success, success and worst == 0, cost))
        self.episodes += 1

    def _line(self, now: float) -> None:
        steps = self.model.num_timesteps
        rate = (steps - self.last_steps) / max(now - self.t_last, 1e-9)
        parts = [f"steps {steps}/{self.total} ({100 * steps / max(self.total, 1):.0f} %)", f"{rate:.0f} steps/s",
                 f"episodes {self.episodes}"]
        if self._window:
            ret, success, clean, cost = (np.array(v, dtype=float) for v in zip(*self._window, strict=True))
            parts += [f"return {np.nanmean(ret):.1f}" if np.isfinite(ret).any() else "return n/a",
                      f"success {100 * success.mean():.0f} %"]
            if self.safety:
                parts += [f"clean success {100 * clean.mean():.0f} %", f"cost {cost.mean():.2f}"]
        mean_rate = (steps - self.start_steps) / max(now - self.t0, 1e-9)
        left = max(self.total - steps, 0)
        parts.append(f"left {_duration(left / mean_rate)}" if mean_rate > 0 else "left n/a")
        self.log.info("train: " + " | ".join(parts))
        self.t_last, self.last_steps = now, steps


#: the model attribute that keeps the safety totals (saved with every checkpoint, continued on --resume)
SAFETY_TOTALS = "safety_totals"


class SafetyTotals(BaseCallback):
    """What training did to the cranes, the safe-RL training metric: over every training step, the
    control periods with a support lifted (``info["cost"]`` summed; on a manoeuvre-level id each
    manoeuvre's lifted periods), the episodes that ended with the crane tipped over
    (``info["stability"] == "unstable"``, or ``tipped``), and the episodes. Logged as ``safety/*``
    (TensorBoard) and, with ``path``, written to that JSON file at the end of training; kept on the
    model (``SAFETY_TOTALS``) so that a resumed run counts on. The behaviour cloning's own episodes
    (its collection environment) are not training steps: ``pretrain.json`` reports those."""

    KEYS = ("lifted_periods", "tip_overs", "episodes", "steps")

    def __init__(self, path: Path | None = None):
        super().__init__()
        self.path = None if path is None else Path(path)

    def _on_training_start(self) -> None:
        self.totals = dict(getattr(self.model, SAFETY_TOTALS, None) or dict.fromkeys(self.KEYS, 0))

    def _on_step(self) -> bool:
        infos, dones = self.locals.get("infos"), self.locals.get("dones")
        if infos is None or dones is None:
            return True
        t = self.totals
        t["steps"] += len(infos)
        t["lifted_periods"] += int(sum(float(i.get("cost", 0.0)) for i in infos))
        for i in np.flatnonzero(dones):
            info = infos[i]
            t["episodes"] += 1
            t["tip_overs"] += int(bool(info.get("tipped", False)) or info.get("stability") == "unstable")
        setattr(self.model, SAFETY_TOTALS, t)
        return True

    def _on_rollout_end(self) -> None:
        for key in self.KEYS[:3]:
            self.logger.record(f"safety/training_{key}", self.totals[key])

    def _on_training_end(self) -> None:
        if self.path is not None:
            atomic_write_text(self.path, json.dumps(self.totals) + "\n")


def run_callbacks(cfg: RunConfig, out: Path, eval_env, prior_seconds: float = 0.0,
                  progress: bool = True, log_every: float | None = None) -> CallbackList:
    """The callbacks of a train.py run, in this order: checkpoints (first, so that the cloning's time
    counts as training time), the config's ``callback:`` entry (behaviour cloning and value warm-up
    into the run folder, any other callback as the Zoo would build it), the periodic evaluation
    that keeps the best model (with its VecNormalize statistics; a cloned policy, and the base law of a
    residual learner, are evaluated before the first step, candidates for the best model), and the
    periodic log line (:class:`ProgressLog`, every :func:`log_interval` of ``log_every`` seconds)."""
    from crane_env.envs.registry import ENVIRONMENTS

    from .residual import residual_settings
    from .runs import zoo_callbacks

    out = Path(out)
    cbs: list[BaseCallback] = [AtomicCheckpoint(out, cfg.checkpoint_freq, prior_seconds)]
    for cb in zoo_callbacks(cfg, run_dir=out, progress=progress):
        if isinstance(cb, BehaviourCloning):  # the demonstrations are collected on the run's environment
            cb.env_id, cb.env_kwargs = cfg.env_id, dict(cfg.env_kwargs)
        cbs.append(cb)
    if cfg.eval_freq > 0:
        cbs.append(FixedEpisodesEval(
            eval_env, cfg.seed + EVAL_SEED_OFFSET,
            evaluate_at_start=bool(cfg.pretrain) or residual_settings(cfg.vec_env_wrapper) is not None,
            n_eval_episodes=cfg.eval_episodes, eval_freq=max(cfg.eval_freq // cfg.n_envs, 1),
            best_model_save_path=str(out / "best_model"), log_path=str(out / "eval"), deterministic=True,
            verbose=0, callback_on_new_best=SaveVecNormalizeOnBest(out / "best_model")))
    entry = ENVIRONMENTS.get(cfg.env_id)
    safety = entry is not None and entry.task.safety_critical
    if safety:  # the safe-RL training metric, into the run folder
        cbs.append(SafetyTotals(out / "safety_totals.json"))
    interval = log_interval(log_every)
    if interval > 0:
        cbs.append(ProgressLog(interval, safety=safety))
    return CallbackList(cbs)
