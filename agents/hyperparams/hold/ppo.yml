# The closed-loop rate recipe inside the soft safety filter with back-ups that hold the rates, cloned
# from the filter-aware load-moment-indicator law (RL Baselines3 Zoo format; train.py --config
# agents/hyperparams/hold/ppo.yml, or python -m rl_zoo3.train ... -conf this file):
# agents/hyperparams/soft/ppo.yml with two changes, the filter's back-ups that hold the rates reached
# for 1 or 2 s before they brake, and the demonstrator lmi-keep (agents.baselines.KeepBoomIndicator:
# lmi that does not lower the boom again while far from the goal, so that it does not undo the
# filter's recoveries).
TruckCrane/SlewSafe-v0:
  # A closed-loop rate policy on the step-level task. The deployable safety filter
  # (crane_env/envs/safety_filter.py: every proposed command certified on the compiled model of the
  # crane the controller estimates, else a certified recovery that raises the boom, else the braking
  # back-up) runs inside the environment in training as in use, so training tips no crane and the
  # policy learns to slew fast where the filter lets it.
  # Warm start: behaviour cloning (with DAgger) of the rule-based load-moment-indicator law `lmi-keep`
  # (the braking-curve slew, slowed and with the load brought in as the indicator's utilisation of
  # the sector ahead rises, the boom not lowered again while far from the goal), a state feedback that
  # DAgger can ask in any state; then PPO with gSDE on
  # the environment's reward (time, progress, lifts and tip-overs, success), where the filter's
  # interventions cost time.
  # the soft filter (docs/environments.md, "The safety filter"): a command is also certified on back-ups
  # that brake at a half and a quarter of the acceleration limits, and a refused crane slows by steps;
  # held back-ups (docs/environments.md, "The safety filter"): braking from where the crane is may lift a
  # support where going on for a second or two before braking does not
  env_kwargs: {safety_filter: {variant: deployable, margin: 0.02, backups: [1.0, 0.5, 0.25], graded: [0.75, 0.5, 0.25],
                               hold: [0.0, 1.0, 2.0]}}
  callback:
    - agents.callbacks.BehaviourCloning:
        expert: lmi-keep
        episodes: 256
        dagger_rounds: 2
        dagger_episodes: 128
        epochs: 20
        value_warmup_rollouts: 5
        collect_envs: 128
        # VecNormalize keeps the demonstrations' observation statistics: updated by the rollouts, they
        # moved the cloned policy's inputs, and PPO's validation success fell from 99 % to 10-17 % in two
        # of three seeds within 250 k steps (in a trial with a longer warm-up, while the actor was frozen)
        freeze_obs_normalization: true
  # 500 k steps: the filter certifies every command on the compiled model, so an environment step
  # costs tens of unfiltered ones (bench_train_ppo_filtered in the README's speed table).
  n_timesteps: 500000
  policy: MlpPolicy
  n_envs: 256
  normalize: "dict(norm_obs=True, norm_reward=True, clip_obs=10.0)"
  n_steps: 32
  batch_size: 4096
  n_epochs: 4
  gamma: 0.99
  gae_lambda: 0.95
  ent_coef: 0.0
  learning_rate: lin_1e-4
  clip_range: 0.2
  max_grad_norm: 0.5
  # gSDE at log-std -5.5 (a command noise of about 0.004), as the Slew-v0 recipe: a larger noise keeps
  # a drive from stopping within the success tolerance (docs/training.md, "What was tried and not kept")
  use_sde: true
  sde_sample_freq: -1
  policy_kwargs: "dict(net_arch=dict(pi=[128, 128], vf=[128, 128]), log_std_init=-5.5, activation_fn=nn.Tanh)"
