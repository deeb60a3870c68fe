# PPO hyperparameters for crane_env (RL Baselines3 Zoo format: one entry per environment id).
# Tuned for CPU training on 2 cores: short rollouts over many batched cranes.
TruckCrane/Slew-v0:
  n_timesteps: 1000000
  policy: MlpPolicy
  n_envs: 32
  normalize: "dict(norm_obs=True, norm_reward=True, clip_obs=10.0)"
  n_steps: 256
  batch_size: 1024
  n_epochs: 5
  gamma: 0.99
  gae_lambda: 0.95
  ent_coef: 0.0
  learning_rate: 3.0e-4
  clip_range: 0.2
  max_grad_norm: 0.5
  policy_kwargs: "dict(net_arch=dict(pi=[64, 64], vf=[64, 64]), log_std_init=-0.5, activation_fn=nn.Tanh)"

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
  policy_kwargs: "dict(net_arch=dict(pi=[64, 64], vf=[64, 64]), log_std_init=-0.5, activation_fn=nn.Tanh)"
