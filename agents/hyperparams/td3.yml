# TD3 hyperparameters for crane_env (RL Baselines3 Zoo format).
TruckCrane/Slew-v0:
  n_timesteps: 200000
  policy: MlpPolicy
  n_envs: 8
  normalize: "dict(norm_obs=True, norm_reward=False)"
  learning_rate: 1.0e-3
  buffer_size: 300000
  batch_size: 256
  gamma: 0.99
  train_freq: 8
  gradient_steps: 8
  learning_starts: 5000
  policy_kwargs: "dict(net_arch=[256, 256])"
