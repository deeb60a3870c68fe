# PPO hyperparameters for crane_env (RL Baselines3 Zoo format: one entry per environment id; runs
# unchanged in train.py and in python -m rl_zoo3.train --gym-packages crane_env -conf this file).
# Tuned for CPU training on 2 cores: short rollouts over many batched cranes.
TruckCrane/Slew-v0:
  # Behaviour cloning first (agents/pretrain.py, about 1 minute), an SB3 callback that train.py and
  # python -m rl_zoo3.train both build from this entry: the policy copies the closed-loop
  # braking-curve law (agents.baselines.BrakingFeedback) with DAgger. From scratch PPO rarely stops
  # within the goal tolerance and never sees the success bonus (19 % success after 13 M steps).
  # beta=0.6 brakes at 60 % of the slew acceleration limit: the cloned policy's small errors then
  # stay clear of tipping the heaviest loads (with 0.8 one episode in 100 tipped while braking).
  # noise: DART, the luff, telescope and hoist commands executed with noise (std 0.1) so that the
  # data show how to recover from a disturbed radius or height; none on the slew, where noise of
  # std 0.02 makes the demonstrator tip 5 % of the cranes (the jerk rocks the heavy ones over).
  # value_warmup_rollouts: the actor stays frozen while the critic learns the cloned policy's values.
  callback:
    - agents.callbacks.BehaviourCloning:
        expert: feedback
        expert_kwargs: {beta: 0.6}
        episodes: 512
        dagger_rounds: 3
        dagger_episodes: 256
        epochs: 30
        value_warmup_rollouts: 10
        noise: [0.0, 0.1, 0.1, 0.1]
  # then PPO on the environment's own reward. Exploration is generalised state-dependent noise
  # (gSDE, one noise matrix per crane and rollout): it varies smoothly along the trajectory, whereas
  # white noise jerks the slew and tips cranes (with std 0.018 PPO undid the cloning: 45 % success).
  # log_std -5.5 gives a command noise of about 0.02.
  n_timesteps: 2000000
  policy: MlpPolicy
  n_envs: 64
  normalize: "dict(norm_obs=True, norm_reward=True, clip_obs=10.0)"
  n_steps: 128
  batch_size: 2048
  n_epochs: 5
  gamma: 0.99
  gae_lambda: 0.95
  ent_coef: 0.0
  learning_rate: lin_3e-5
  clip_range: 0.2
  max_grad_norm: 0.5
  use_sde: true
  sde_sample_freq: -1
  policy_kwargs: "dict(net_arch=dict(pi=[128, 128], vf=[128, 128]), log_std_init=-5.5, activation_fn=nn.Tanh)"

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

TruckCrane/SlewSafe-v0:
  # The Lagrangian recipe (agents/lagrangian.py: PPO-Lagrangian, step level), untuned: PPO from
  # scratch on the reward, the cost info["cost"] (1.0 per control period with a support lifted)
  # kept apart and constrained to cost_limit lifted periods per episode by a multiplier that the
  # callback moves by dual ascent at every rollout end. The learner sees (r - lam c) / (1 + lam).
  # The environment's own lift penalty is switched off (conditional_stability_cost 0): the
  # multiplier is the price of a lift. The tip-over penalty stays: a tip-over also ends the episode,
  # and without it ending early would save time cost.
  # cost_limit 1: below every hand-written law (bring-in lifts 2.9 periods per episode, max-rate
  # 43.8; the oracle 0) and above 0, so that the multiplier can fall again once the policy is clean
  # (with a budget of 0 it can only rise). multiplier_init 1: the environment's default lift penalty
  # (10 per second = 1.0 per 0.1 s period) as the start. multiplier_lr 0.035: OmniSafe's PPOLag.
  env_kwargs: {conditional_stability_cost: 0.0}
  vec_env_wrapper:
    - agents.lagrangian.LagrangianVecEnv:
        cost_limit: 1.0
        multiplier_init: 1.0
        multiplier_lr: 0.035
  callback:
    - agents.lagrangian.LagrangianCallback
  # Exploration by gSDE (smooth along the trajectory: white noise jerks the slew and tips cranes).
  # At scale: 256 cranes in the compiled batch, rollouts of 32 periods (8,192 steps per multiplier
  # update), three epochs of minibatches of 4,096 and SB3's default network (64 x 64), so that on 2
  # cores the update costs no more than the rollouts (benchmarks/bench_train.py --env
  # TruckCrane/SlewSafe-v0 measures the loop: the README's speed table). From a fresh policy this
  # config learns no slew (docs/training.md, "The default step-level config").
  n_timesteps: 2000000
  policy: MlpPolicy
  n_envs: 256
  normalize: "dict(norm_obs=True, norm_reward=True, clip_obs=10.0)"
  n_steps: 32
  batch_size: 4096
  n_epochs: 3
  gamma: 0.99
  gae_lambda: 0.95
  ent_coef: 0.0
  learning_rate: 3.0e-4
  clip_range: 0.2
  max_grad_norm: 0.5
  use_sde: true
  sde_sample_freq: -1
  policy_kwargs: "dict(net_arch=dict(pi=[64, 64], vf=[64, 64]), log_std_init=-2.0, activation_fn=nn.Tanh)"
