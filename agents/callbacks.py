"""Stable-Baselines3 callbacks of a training run, at module level so that they can be imported,
tested alone, and named in a Zoo config's ``callback:`` entry (e.g.
``agents.callbacks.AtomicCheckpoint``)."""

from __future__ import annotations

import time
from pathlib import Path

from stable_baselines3.common.callbacks import BaseCallback, CallbackList, EvalCallback

from .io import atomic_save
from .runs import EVAL_SEED_OFFSET, RunConfig, save_checkpoint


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
        from .pretrain import actor_parameters

        # the update that follows this rollout trains the critic only while warming up
        rollout_steps = self.model.n_steps * self.model.n_envs
        frozen = self.model.num_timesteps <= self.warmup_rollouts * rollout_steps
        for p in actor_parameters(self.model.policy):
            p.requires_grad_(not frozen)

    def _on_training_end(self) -> None:
        from .pretrain import actor_parameters

        for p in actor_parameters(self.model.policy):
            p.requires_grad_(True)

    def _on_step(self) -> bool:
        return True


def run_callbacks(cfg: RunConfig, out: Path, eval_env, prior_seconds: float = 0.0) -> CallbackList:
    """The callbacks of a train.py run: checkpoints, the value warm-up of a pretrained policy, and
    the periodic evaluation that keeps the best model (with its VecNormalize statistics)."""
    out = Path(out)
    cbs: list[BaseCallback] = [AtomicCheckpoint(out, cfg.checkpoint_freq, prior_seconds)]
    if cfg.pretrain and cfg.pretrain.get("value_warmup_rollouts", 0) > 0:
        cbs.append(ValueWarmup(int(cfg.pretrain["value_warmup_rollouts"])))
    if cfg.eval_freq > 0:
        cbs.append(FixedEpisodesEval(
            eval_env, cfg.seed + EVAL_SEED_OFFSET, evaluate_at_start=bool(cfg.pretrain),
            n_eval_episodes=cfg.eval_episodes, eval_freq=max(cfg.eval_freq // cfg.n_envs, 1),
            best_model_save_path=str(out / "best_model"), log_path=str(out / "eval"), deterministic=True,
            verbose=0, callback_on_new_best=SaveVecNormalizeOnBest(out / "best_model")))
    return CallbackList(cbs)
