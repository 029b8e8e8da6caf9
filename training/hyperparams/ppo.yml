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
