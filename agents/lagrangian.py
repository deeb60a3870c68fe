"""A constrained (Lagrangian) learner for Stable-Baselines3: PPO-Lagrangian as a ``VecEnvWrapper`` and a
callback, the two pieces that RL Baselines3 Zoo builds from a config's ``vec_env_wrapper:`` and
``callback:`` keys (and ``train.py`` from the same file)::

    TruckCrane/SlewSafe-v0:
      vec_env_wrapper:
        - agents.lagrangian.LagrangianVecEnv:
            cost_limit: 1.0        # budget: expected cost per episode
            multiplier_init: 1.0
            multiplier_lr: 0.035
      callback:
        - agents.lagrangian.LagrangianCallback

The constrained problem is: maximise the expected return subject to the expected episode cost
``J_c = E[sum_t info["cost"]_t] <= cost_limit`` (Safety-Gymnasium's convention: the environment keeps
the per-step cost in ``info["cost"]``, apart from the reward; for crane_env a cost of 1.0 is a
control period with a support lifted, so the budget is in lifted periods per episode). Its
Lagrangian relaxation is learned by alternating two steps, as OmniSafe's ``PPOLag`` does:

* **primal** (the wrapper): every step, the learner is given ``(r - lam c) / (1 + lam)`` (or
  ``r - lam c`` with ``rescale=False``) with the multiplier ``lam`` of that moment. The division by
  ``1 + lam`` (OmniSafe's PPO-Lag) keeps the learning signal a convex combination of the reward and
  the negative cost, so its scale stays that of the larger of the two however large ``lam`` grows:
  ``VecNormalize``'s running return statistics (and PPO's step size) then need not follow ``lam``;
* **dual** (the callback, at every rollout end): the mean cost of the episodes completed since the
  last update ``J_c`` moves the multiplier by projected gradient ascent,
  ``lam <- max(0, lam + multiplier_lr * (J_c - cost_limit))``: it rises while the measured episode
  cost exceeds the budget and falls (to no lower than 0) while it is below. A rollout in which no
  episode ended leaves ``lam`` as it was (nothing was measured).

Where it sits, and what is reported:

* **inside** ``VecNormalize``: the wrapper reads the raw reward and cost, and the normalisation
  sees (and scales) the Lagrangian reward the learner trains on. train.py's stack is
  ``VecNormalize(LagrangianVecEnv(VecMonitor(batch)))``, the Zoo's
  ``VecNormalize(LagrangianVecEnv(DummyVecEnv([Monitor(env), ...])))``;
* **outside** the monitor: ``rollout/ep_rew_mean`` and the periodic evaluation's returns are the
  environment's own return, the cost is reported beside it (the safe-RL convention). The
  evaluation environment gets a wrapper of its own too (SB3 walks both wrapper chains together to
  copy the normalisation statistics); its multiplier is never updated and its returns are not read
  (the evaluation reads the monitor's), so the best model is chosen on the environment's return.

The callback logs to SB3's logger (hence TensorBoard), at every rollout end:
``lagrangian/multiplier`` (after the update: the value the next rollout trains with),
``lagrangian/episode_cost`` (``J_c``: mean cost of the episodes completed in the rollout, only when
some were), ``lagrangian/budget``, and the *training totals* since the run began, the cost of safe
exploration: ``lagrangian/total_cost`` (crane_env: lifted control periods), ``lagrangian/total_tipovers``
(episodes that ended unstable: ``info["worst_stability"]`` or ``info["stability"]`` ``"unstable"``, or
``info["tipped"]``), ``lagrangian/total_episodes`` and ``lagrangian/cost_rate`` (total cost over total
steps of training: Safety Gym's cost rate).

The state (multiplier, budget, totals, the costs of episodes completed since the last update) lives
in one place, the wrapper's :attr:`LagrangianVecEnv.state`, a plain dict. The callback finds the
wrapper in the training env's wrapper chain (``unwrap_vec_wrapper``, whoever built the env) and
hands the same dict to the model as the attribute :data:`STATE_ATTR`, so every ``model.save`` (SB3
saves a model's attributes; train.py's checkpoints, the Zoo's checkpoints, the final model) stores
its current values. A run continued from a saved model (``train.py --resume``, the Zoo's ``-i``)
takes the saved multiplier and totals back at the start of training; the budget and learning rate
are the config's.

The dual step follows the on-policy rollouts of PPO; an off-policy learner (SAC, TD3) would keep
rewards of older multipliers in its replay buffer.
"""

from __future__ import annotations

import math
from typing import Any

import numpy as np
from stable_baselines3.common.callbacks import BaseCallback
from stable_baselines3.common.vec_env import VecEnv, VecEnvWrapper, unwrap_vec_wrapper

#: the model attribute that carries the Lagrangian state into every saved model
STATE_ATTR = "lagrangian_state"
#: the fields of the state restored when a run is continued (the budget and rate are the config's)
RESTORED = ("multiplier", "total_cost", "total_steps", "total_episodes", "total_tipovers", "pending_costs")


def _non_negative(name: str, value) -> float:
    if isinstance(value, bool) or not isinstance(value, (int, float)) or not math.isfinite(value) or value < 0:
        raise ValueError(f"LagrangianVecEnv: {name} must be a finite number >= 0, got {value!r}")
    return float(value)


def tipped(info: dict[str, Any]) -> bool:
    """An episode that ended in ``info`` tipped the crane: its worst (or last) stability is
    ``"unstable"``, or the info says ``tipped`` (the manoeuvre-level environment)."""
    return bool(info.get("tipped", False)) or "unstable" in (info.get("worst_stability"), info.get("stability"))


class LagrangianVecEnv(VecEnvWrapper):
    """The learner's reward ``(r - lam c) / (1 + lam)`` (``r - lam c`` without ``rescale``), the cost ``c``
    read from every step's ``info[cost_key]``, and the bookkeeping of episode costs for the
    multiplier's update (:meth:`update_multiplier`, called by :class:`LagrangianCallback`).

    ``cost_limit``: the budget, expected cost per episode (>= 0); ``multiplier_init``: the starting
    ``lam`` (>= 0); ``multiplier_lr``: the dual step size (>= 0; 0 keeps ``lam`` fixed, a plain
    penalty). Observations, dones and infos pass through unchanged; a step whose info lacks the cost
    or holds a non-finite one raises ``ValueError``.
    """

    def __init__(self, venv: VecEnv, cost_limit: float = 1.0, multiplier_init: float = 1.0,
                 multiplier_lr: float = 0.035, rescale: bool = True, cost_key: str = "cost"):
        if not isinstance(rescale, bool):
            raise ValueError(f"LagrangianVecEnv: rescale must be true or false, got {rescale!r}")
        if not isinstance(cost_key, str) or not cost_key:
            raise ValueError(f"LagrangianVecEnv: cost_key must be an info key (a string), got {cost_key!r}")
        budget = _non_negative("cost_limit", cost_limit)
        lam = _non_negative("multiplier_init", multiplier_init)
        lr = _non_negative("multiplier_lr", multiplier_lr)
        super().__init__(venv)
        self.rescale = rescale
        self.cost_key = cost_key
        #: everything that is saved with a model (plain Python values; see STATE_ATTR)
        self.state: dict[str, Any] = {
            "multiplier": lam, "cost_limit": budget, "multiplier_lr": lr, "rescale": rescale,
            "total_cost": 0.0, "total_steps": 0, "total_episodes": 0, "total_tipovers": 0,
            "pending_costs": [],  # costs of the episodes completed since the last update
        }
        self._running = np.zeros(self.num_envs)

    # -- the state ---------------------------------------------------------------------------
    @property
    def multiplier(self) -> float:
        """The current ``lam``: the weight of the cost in the reward the learner sees."""
        return self.state["multiplier"]

    @property
    def cost_limit(self) -> float:
        """The budget: expected cost per episode."""
        return self.state["cost_limit"]

    @property
    def episode_costs(self) -> tuple[float, ...]:
        """The costs of the episodes completed since the last update, in order of completion."""
        return tuple(self.state["pending_costs"])

    @property
    def running_costs(self) -> np.ndarray:
        """(num_envs,) the cost so far of each environment's current episode."""
        return self._running.copy()

    def load_state(self, saved: dict[str, Any]) -> None:
        """Continue from a saved state (:data:`RESTORED` fields: multiplier, totals, pending
        episode costs); the budget and the step size stay this wrapper's."""
        missing = [k for k in RESTORED if k not in saved]
        if missing:
            raise ValueError(f"LagrangianVecEnv: a saved Lagrangian state lacks {', '.join(missing)}")
        lam = _non_negative("the saved multiplier", saved["multiplier"])
        self.state.update({k: saved[k] for k in RESTORED}, multiplier=lam,
                          pending_costs=[float(c) for c in saved["pending_costs"]])

    # -- the dual step ------------------------------------------------------------------------
    def update_multiplier(self) -> float | None:
        """One dual step on the episodes completed since the last one: ``lam <- max(0, lam + lr *
        (J_c - cost_limit))`` with ``J_c`` their mean cost, returned (None, and ``lam`` unchanged,
        if none completed)."""
        costs = self.state["pending_costs"]
        if not costs:
            return None
        jc = float(np.mean(costs))
        s = self.state
        s["multiplier"] = max(0.0, s["multiplier"] + s["multiplier_lr"] * (jc - s["cost_limit"]))
        s["pending_costs"] = []
        return jc

    # -- VecEnv --------------------------------------------------------------------------------
    def reset(self):
        self._running[:] = 0.0  # episodes cut short by a reset are not completed ones
        return self.venv.reset()

    def step_wait(self):
        obs, rewards, dones, infos = self.venv.step_wait()
        costs = np.empty(self.num_envs)
        for i, info in enumerate(infos):
            c = info.get(self.cost_key) if isinstance(info, dict) else None
            if c is None:
                raise ValueError(f"LagrangianVecEnv: the info of environment {i} has no {self.cost_key!r} "
                                 "entry (the environment must keep its per-step cost in info, "
                                 "Safety-Gymnasium's convention)")
            costs[i] = float(c)
        if not np.isfinite(costs).all():
            raise ValueError(f"LagrangianVecEnv: non-finite cost {costs.tolist()} in info[{self.cost_key!r}]")
        s = self.state
        lam = s["multiplier"]
        shaped = rewards - lam * costs
        if self.rescale:
            shaped = shaped / (1.0 + lam)
        self._running += costs
        s["total_cost"] += float(costs.sum())
        s["total_steps"] += self.num_envs
        for i in np.flatnonzero(dones):
            s["pending_costs"].append(float(self._running[i]))
            s["total_episodes"] += 1
            s["total_tipovers"] += int(tipped(infos[i]))
            self._running[i] = 0.0
        return obs, shaped.astype(np.asarray(rewards).dtype, copy=False), dones, infos


def find_lagrangian(env: VecEnv | None) -> LagrangianVecEnv:
    """The :class:`LagrangianVecEnv` in ``env``'s wrapper chain; ``ValueError`` if there is none."""
    found = unwrap_vec_wrapper(env, LagrangianVecEnv) if env is not None else None
    if found is None:
        raise ValueError("LagrangianCallback needs a LagrangianVecEnv in the training env's wrapper chain "
                         "(vec_env_wrapper: agents.lagrangian.LagrangianVecEnv in the config)")
    return found


class LagrangianCallback(BaseCallback):
    """At every rollout end, the dual step of the :class:`LagrangianVecEnv` in the training env
    (:meth:`LagrangianVecEnv.update_multiplier`), and its values logged under ``lagrangian/``
    (see the module docstring). At the start of training it hands the wrapper's state to the model
    (:data:`STATE_ATTR`, saved with it), after taking back the state of a model that was saved with
    one (a resumed or continued run)."""

    def __init__(self, verbose: int = 0):
        super().__init__(verbose)
        self.wrapper: LagrangianVecEnv | None = None

    def _on_training_start(self) -> None:
        self.wrapper = find_lagrangian(self.training_env)
        saved = getattr(self.model, STATE_ATTR, None)
        if isinstance(saved, dict) and saved is not self.wrapper.state:
            self.wrapper.load_state(saved)
            if self.verbose:
                print(f"Lagrangian multiplier {self.wrapper.multiplier:.4g} taken from the saved model")
        setattr(self.model, STATE_ATTR, self.wrapper.state)

    def _on_rollout_end(self) -> None:
        w = self.wrapper
        jc = w.update_multiplier()
        s = w.state
        rec = self.logger.record
        rec("lagrangian/multiplier", s["multiplier"])
        if jc is not None:
            rec("lagrangian/episode_cost", jc)
        rec("lagrangian/budget", s["cost_limit"])
        rec("lagrangian/total_cost", s["total_cost"])
        rec("lagrangian/total_tipovers", s["total_tipovers"])
        rec("lagrangian/total_episodes", s["total_episodes"])
        rec("lagrangian/cost_rate", s["total_cost"] / max(s["total_steps"], 1))

    def _on_step(self) -> bool:
        return True
