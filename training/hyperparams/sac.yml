# SAC hyperparameters in rl-zoo3's format, keyed by env id.
# Shaped for wall time on 2 CPU cores, where an update costs what thousands of env steps do: SAC's
# update (256 x 256 nets, batch 256, torch on one thread) measured 60 ms here (TD3's 31 ms), while a
# native vector env steps ~10^5 rows/s. rl-zoo3's shape (one env, an update per step) ran 18 steps/s:
# 200k steps would take 3 h. Here 32 native envs share an update per step (1 update per 32
# transitions): in the benchmark run (RESULTS.md, seed 0) 200k steps took 136-170 s per task and
# reached the classical controller's success on 8 of 10 tasks (not DzhanibekovFlip, LagrangeTriangle).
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
  tau: 0.01
  train_freq: 1
  gradient_steps: 1
  policy_kwargs: "dict(net_arch=[256, 256])"
