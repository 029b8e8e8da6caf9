# PPO hyperparameters in rl-zoo3's format, keyed by env id.
# Shared by `python -m training.train` and `python -m rl_zoo3.train --gym-packages mech_envs`.
default:
  n_envs: 8
  n_timesteps: !!float 3e5
  policy: 'MlpPolicy'
  normalize: true
  n_steps: 256
  batch_size: 256
  gae_lambda: 0.95
  gamma: 0.99
  n_epochs: 10
  learning_rate: !!float 3e-4
  ent_coef: 0.0

mech_envs/IntermediateAxis-v0:
  n_envs: 8
  n_timesteps: !!float 3e5
  policy: 'MlpPolicy'
  normalize: true
  n_steps: 256
  batch_size: 256
  gae_lambda: 0.95
  gamma: 0.99
  n_epochs: 10
  learning_rate: !!float 3e-4
  ent_coef: 0.0

# Pendulum-v1's recipe from rl-zoo3 (short horizon, gSDE exploration), with a wider network: the
# default entry reached 3 % success in 300k steps (3 seeds), this one 10/10 episodes (seed 0).
mech_envs/SphericalPendulum-v0:
  n_envs: 8
  n_timesteps: !!float 3e5
  policy: 'MlpPolicy'
  normalize: true
  n_steps: 512
  batch_size: 256
  gae_lambda: 0.95
  gamma: 0.98
  n_epochs: 10
  learning_rate: !!float 1e-3
  ent_coef: 0.0
  clip_range: 0.2
  use_sde: True
  sde_sample_freq: 4
  policy_kwargs: "dict(log_std_init=-1.0, net_arch=[128, 128])"

# 4000-step episodes: a long horizon (gamma 0.999, lambda 0.98) and longer rollouts.  Measured on
# 10 evaluation episodes (seeds 10000-10009), zero action -1.31: before the Jacobi-constant shaping
# (commit 6a098a5) the default entry at 300k steps returned -19.5 +- 13.7 (3 seeds) and this entry at
# 3M steps -1.22 and -1.38 (2 seeds: it learned to do nothing); with it, RESULTS.md.
mech_envs/ThreeBodyTransfer-v0:
  n_envs: 16
  n_timesteps: !!float 3e6
  policy: 'MlpPolicy'
  normalize: true
  n_steps: 512
  batch_size: 512
  gae_lambda: 0.98
  gamma: 0.999
  n_epochs: 10
  learning_rate: !!float 3e-4
  ent_coef: 0.0
  policy_kwargs: "dict(log_std_init=-1.0, net_arch=[128, 128])"
