# PPO hyperparameters for crane_env (RL Baselines3 Zoo format: one entry per environment id).
# Tuned for CPU training on 2 cores: short rollouts over many batched cranes.
TruckCrane/Slew-v0:
  # about 10 minutes on this 2-core machine (~22,000 steps/s with the compiled batch)
  n_timesteps: 13000000
  policy: MlpPolicy
  n_envs: 64
  normalize: "dict(norm_obs=True, norm_reward=True, clip_obs=10.0)"
  # training episodes end at 40 s (the max-rate slew takes ~16 s), a lift-off costs 1/s rather
  # than 10/s and success pays 100, so that exploring through the weak sector is not punished
  # before success has ever been seen; evaluation uses the environment's defaults
  env_kwargs: "dict(conditional_stability_cost=1.0, success_bonus=100.0, time_limit=40.0)"
  n_steps: 128
  batch_size: 2048
  n_epochs: 5
  gamma: 0.99
  gae_lambda: 0.95
  ent_coef: 0.0
  learning_rate: lin_3e-4
  clip_range: 0.2
  max_grad_norm: 0.5
  policy_kwargs: "dict(net_arch=dict(pi=[128, 128], vf=[128, 128]), log_std_init=-2.0, activation_fn=nn.Tanh)"

TruckCrane/PickAndPlace-v0:
  n_timesteps: 1000000
  policy: MlpPolicy
  n_envs: 32
  normalize: "dict(norm_obs=True, norm_reward=True, clip_obs=10.0)"
  n_steps: 256
  batch_size: 1024
  n_epochs: 5
  gamma: 0.99
  gae_lambda: 0.95
  learning_rate: 3.0e-4
  policy_kwargs: "dict(net_arch=dict(pi=[64, 64], vf=[64, 64]), log_std_init=-1.0, activation_fn=nn.Tanh)"
