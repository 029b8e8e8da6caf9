# TD3 hyperparameters in rl-zoo3's format, keyed by env id.
# SAC's shape for 2 CPU cores (training/hyperparams/sac.yml says why): 32 native envs, rl-zoo3's
# Gaussian exploration noise (0.1 of the action range), and two updates per step, because TD3's
# update (256 x 256 nets, batch 256, one torch thread) costs half of SAC's (31 ms vs 60 ms here): the
# same wall per step. With one update per step IntermediateAxis-v0 was not learned in 200k steps
# (return 83.50 on seeds 10000-10019, zero action 88.78); with two it held 20/20 after 80k steps
# (58 s of training; return 278.41 at 200k, 165 s). RESULTS.md has the rows per task.
default:
  n_envs: 32
  n_timesteps: !!float 2e5
  policy: 'MlpPolicy'
  normalize: "{'norm_obs': True, 'norm_reward': False}"
  learning_rate: !!float 1e-3
  buffer_size: 200000
  batch_size: 256
  learning_starts: 5000
  gamma: 0.99
  train_freq: 1
  gradient_steps: 2
  noise_type: 'normal'
  noise_std: 0.1
  policy_kwargs: "dict(net_arch=[256, 256])"
