# SAC hyperparameters for crane_env (RL Baselines3 Zoo format).
TruckCrane/Slew-v0:
  n_timesteps: 200000
  policy: MlpPolicy
  n_envs: 8
  normalize: "dict(norm_obs=True, norm_reward=False)"
  learning_rate: 7.3e-4
  buffer_size: 300000
  batch_size: 256
  gamma: 0.99
  tau: 0.02
  train_freq: 8
  gradient_steps: 8
  learning_starts: 5000
  policy_kwargs: "dict(net_arch=[128, 128], log_std_init=-1)"

TruckCrane/PickAndPlace-v0:
  n_timesteps: 200000
  policy: MlpPolicy
  n_envs: 8
  normalize: "dict(norm_obs=True, norm_reward=False)"
  learning_rate: 7.3e-4
  buffer_size: 300000
  batch_size: 256
  gamma: 0.99
  tau: 0.02
  train_freq: 8
  gradient_steps: 8
  learning_starts: 5000
  policy_kwargs: "dict(net_arch=[128, 128], log_std_init=-1)"

TruckCrane/SlewSafeManoeuvre-v0:
  # SlewSafe, one manoeuvre per episode (crane_env.envs.manoeuvre_env): the policy chooses the six
  # numbers of the slewing manoeuvre from the crane at rest, the environment flies it. Every episode is
  # one step, so this is a contextual bandit: SAC with gamma 0 (its critic learns the reward of a
  # manoeuvre in a context), one gradient step per manoeuvre flown (64 per step of the 64 cranes).
  # Manoeuvres slower than 35 s fail in training (time_limit), which keeps a batch short. Budget:
  # 20,480 manoeuvres, about 14 minutes on an idle machine (docs/training.md); evaluated on
  # TruckCrane/SlewSafe-v0 (evaluate.py --env TruckCrane/SlewSafe-v0 --policy RUN).
  env_kwargs: {time_limit: 35.0}
  n_timesteps: 20480
  policy: MlpPolicy
  n_envs: 64
  normalize: "dict(norm_obs=True, norm_reward=False)"
  learning_rate: 1.0e-3
  buffer_size: 100000
  batch_size: 256
  gamma: 0.0
  tau: 0.005
  train_freq: 1
  gradient_steps: 64
  learning_starts: 256
  policy_kwargs: "dict(net_arch=[128, 128])"
