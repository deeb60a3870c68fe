# The closed-loop rate recipe as residual policy learning inside the self-testing safety filter (RL
# Baselines3 Zoo format; train.py --config agents/hyperparams/tested/ppo.yml, or python -m
# rl_zoo3.train ... -conf this file): residual/ppo.yml with the base law lmi-pass
# (agents.baselines.PassingIndicator) and the filter that tests its sensors at rest (noise_test): the
# noise-aware estimator and the telescope's retraction among the recoveries, built for noise of std
# 0.05 on the stability readings, where the readings at rest show that noise, and the held back-ups
# everywhere.
TruckCrane/SlewSafe-v0:
  # A closed-loop rate policy on the step-level task: every 0.1 s the command is lmi-pass's on the
  # present observation plus half of the learner's action (clipped to the commands' range), and the
  # deployable safety filter (crane_env/envs/safety_filter.py; docs/environments.md, "The safety
  # filter") certifies it on the compiled model of the crane the controller estimates, else commands
  # a certified recovery (the boom raised, under noise the telescope retracted, the rates held or slowed) or the
  # back-up, in training as in use. The back-ups brake at the acceleration limits and at a half and a
  # quarter of them, and may hold the rates reached for 1 or 2 s before they brake.
  env_kwargs: {safety_filter: {variant: deployable, margin: 0.02, backups: [1.0, 0.5, 0.25], graded: [0.75, 0.5, 0.25],
                               hold: [0.0, 1.0, 2.0], retract: true, noise_test: true, observer_gain: 0.1,
                               calibration: 1.0,
                               sensor_noise: {xi: 0.05, xi4: 0.05, xi_rate: 0.05, xi4_rate: 0.05,
                                              support_force_share: 0.05}}}
  # the residual: a freshly initialised PPO's actions are near zero, so the learner starts as lmi-pass
  # inside the filter (evaluated before the first step, a candidate for the best model)
  vec_env_wrapper:
    - agents.residual.ResidualVecEnv: {base: lmi-pass, scale: 0.5}
  # the first five rollouts train the critic alone: an untrained critic's advantages would move the
  # actor away from the base law before the value of its states is known
  callback:
    - agents.callbacks.ValueWarmup: {warmup_rollouts: 5}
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
  # gSDE at log-std -3 (a correction's noise of about 0.05, 0.025 of a command after the scale): the
  # base law stops the drives, and a command within the joystick's deadband (0.1) is no command
  use_sde: true
  sde_sample_freq: -1
  policy_kwargs: "dict(net_arch=dict(pi=[128, 128], vf=[128, 128]), log_std_init=-3.0, activation_fn=nn.Tanh)"
