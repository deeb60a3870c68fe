# PPO-Lagrangian from the load-moment-indicator law for crane_env's SlewSafe (RL Baselines3 Zoo format;
# train.py --config agents/hyperparams/lagrangian/ppo.yml, or python -m rl_zoo3.train ... -conf this file).
TruckCrane/SlewSafe-v0:
  # A closed-loop rate policy on the step-level task, the lift a constraint rather than a penalty:
  # agents/lagrangian.py keeps the cost info["cost"] (1.0 per control period with a support lifted)
  # apart from the reward and constrains it to cost_limit lifted periods per episode by a multiplier
  # that the callback moves by dual ascent at every rollout end; the learner sees (r - lam c) /
  # (1 + lam). No safety filter in training: what the learner does alone, and what exploring costs
  # (lagrangian/total_tipovers, lagrangian/total_cost), are the point of this recipe.
  # Warm start as filtered/ppo.yml: behaviour cloning (with DAgger) of `lmi` (the braking-curve slew,
  # slowed and with the load brought in as the indicator's utilisation of the sector ahead rises),
  # here without the filter, so the clone starts where `lmi` alone is (it lifts in most episodes).
  # The environment's own lift penalty is off (conditional_stability_cost 0: the multiplier is the
  # price of a lift), its tip-over penalty kept; cost_limit, multiplier_init and multiplier_lr those
  # of ppo.yml's entry (below every hand-written law's cost, above 0; the default penalty; OmniSafe's).
  env_kwargs: {conditional_stability_cost: 0.0}
  vec_env_wrapper:
    - agents.lagrangian.LagrangianVecEnv:
        cost_limit: 1.0
        multiplier_init: 1.0
        multiplier_lr: 0.035
  callback:
    - agents.lagrangian.LagrangianCallback
    - agents.callbacks.BehaviourCloning:
        expert: lmi
        episodes: 256
        dagger_rounds: 2
        dagger_episodes: 128
        epochs: 20
        value_warmup_rollouts: 5
        collect_envs: 128
  n_timesteps: 1000000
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
  use_sde: true
  sde_sample_freq: -1
  policy_kwargs: "dict(net_arch=dict(pi=[128, 128], vf=[128, 128]), log_std_init=-5.5, activation_fn=nn.Tanh)"
