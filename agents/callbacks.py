"""Stable-Baselines3 callbacks of a training run, at module level so that they can be imported,
tested alone, and named in a Zoo config's ``callback:`` entry (e.g.
``agents.callbacks.BehaviourCloning``, the warm start of ``agents/hyperparams/ppo.yml``)."""

from __future__ import annotations

import json
import sys
import time
from pathlib import Path
from types import SimpleNamespace

import numpy as np
from stable_baselines3.common.callbacks import BaseCallback, CallbackList, EvalCallback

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
    not been cloned yet, the policy copies the demonstrator on the model's own environment (the
    demonstrator reads the crane data of its first environment, so ``env_kwargs`` apply to it),
    the VecNormalize observation statistics are set from the demonstrations, the environments are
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

    def __init__(self, run_dir: str | Path | None = None, progress: bool = True, **settings):
        super().__init__()
        from .pretrain import PretrainConfig

        self.config = PretrainConfig.from_mapping(settings)
        self.run_dir = Path(run_dir) if run_dir is not None else None
        self.progress = bool(progress)
        self.stats: dict | None = None

    def _on_training_start(self) -> None:
        if getattr(self.model, CLONED, False):
            return
        from .pretrain import behaviour_clone

        venv = self.model.get_env()
        # the demonstrator needs the crane data (config, kinematics), not an environment of its own
        expert = self.config.make_expert(SimpleNamespace(setup=venv.get_attr("setup", [0])[0]))
        self.stats = stats = behaviour_clone(self.model, expert, self.config, progress=self.progress)
        setattr(self.model, CLONED, True)
        # the cloning stepped the environments: PPO's rollouts start from fresh episodes
        self.model._last_obs = venv.reset()
        self.model._last_episode_starts = np.ones((venv.num_envs,), dtype=bool)
        norm = self.model.get_vec_normalize_env()
        if norm is not None:
            self.model._last_original_obs = norm.get_original_obs()
        last = stats["rounds"][-1]
        for key in ("success_rate", "tip_rate", "loss"):
            self.logger.record(f"pretrain/{key}", last[key])
        self.logger.record("pretrain/seconds", stats["seconds"])
        print(f"behaviour cloning: {last['samples']} samples in {stats['seconds']:.0f} s; learner before the last "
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


def run_callbacks(cfg: RunConfig, out: Path, eval_env, prior_seconds: float = 0.0,
                  progress: bool = True) -> CallbackList:
    """The callbacks of a train.py run, in this order: checkpoints (first, so that the cloning's time
    counts as training time), the config's ``callback:`` entry (behaviour cloning and value warm-up
    into the run folder, any other callback as the Zoo would build it), and the periodic evaluation
    that keeps the best model (with its VecNormalize statistics; a cloned policy is evaluated before
    the first step, a candidate for the best model)."""
    from .runs import zoo_callbacks

    out = Path(out)
    cbs: list[BaseCallback] = [AtomicCheckpoint(out, cfg.checkpoint_freq, prior_seconds)]
    cbs += zoo_callbacks(cfg, run_dir=out, progress=progress)
    if cfg.eval_freq > 0:
        cbs.append(FixedEpisodesEval(
            eval_env, cfg.seed + EVAL_SEED_OFFSET, evaluate_at_start=bool(cfg.pretrain),
            n_eval_episodes=cfg.eval_episodes, eval_freq=max(cfg.eval_freq // cfg.n_envs, 1),
            best_model_save_path=str(out / "best_model"), log_path=str(out / "eval"), deterministic=True,
            verbose=0, callback_on_new_best=SaveVecNormalizeOnBest(out / "best_model")))
    return CallbackList(cbs)
