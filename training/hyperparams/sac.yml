# SAC hyperparameters in rl-zoo3's format, keyed by env id.
# Shaped for wall time on 2 CPU cores, where an update costs what thousands of env steps do: SAC's
# update (batch 256, torch on one thread) measured 16.4 ms with 256 x 256 nets and 6.8 ms with 64 x 64
# (TD3's 10.3 and 3.4), while a native vector env steps ~10^5 rows/s. rl-zoo3's shape (one env, an
# update per step) ran 18 steps/s: 200k steps would take 3 h. Here 32 native envs share the updates
# of a step: the default 1 (1 update per 32 transitions), the tuned entries 4.
default: &default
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

# Every task's entry (issue 25). Where the default reaches the classical controller's success in
# RESULTS.md (seed 0, 200k steps, evaluation seeds 10000+), it is the task's entry. Elsewhere
# `python -m training.sweep --algo sac --timesteps 200000` (seed 0), each trial scored on 20
# selection-seed episodes (20000+, where the classical controller succeeds in 20 of 20 on each of
# these tasks): the trial of the highest success, then return, unless one as successful is several
# times faster. Two shapes came out of it, both 4 updates per step of 64 x 64 nets, batch 128:
# fast (lr 2e-3, tau 0.02) and steady (lr 6.5e-4, tau 0.01); the default's 1 update of 256 x 256
# nets reached 0 % on each of these tasks (RESULTS.md).
mech_envs/IntermediateAxis-v0: *default
mech_envs/NutationDamping-v0: *default
mech_envs/HeavyTop-v0: *default
mech_envs/SlidingWedge-v0: *default
mech_envs/KeplerTransfer-v0: *default
mech_envs/ThreeBodyStationKeeping-v0: *default
mech_envs/LyapunovOrbit-v0: *default
# SphericalPendulum: the default 95 % in RESULTS.md against the classical controller's 100 %; fast
# at 0.98 reached 95 % on the selection seeds too (-345.78, 168 s), steady at 0.99 0 %: the default kept.
mech_envs/SphericalPendulum-v0: *default
# ThreeBodyTransfer: not swept. PPO learns it only from a cloned reference (its entry in ppo.yml);
# from the reward alone it is open (issue 21); 200k steps are 50 of its episodes of up to 4000.
mech_envs/ThreeBodyTransfer-v0: *default

# DzhanibekovFlip: 4 trials (TPE; the fast shape is its winner, lr 2.076e-3 rounded to 2e-3). 100 %
# in 181 s (return 669.86) at gamma 0.995; 100 % in 738 s (693.87) with 256 x 256 nets and batch
# 512; 0 % for the steady shape at 0.99 and for 2 updates of 256 x 256 at 0.98.
mech_envs/DzhanibekovFlip-v0:
  <<: *default
  learning_rate: !!float 2.076e-3
  batch_size: 128
  gamma: 0.995
  tau: 0.02
  gradient_steps: 4
  policy_kwargs: "dict(net_arch=[64, 64])"

# LagrangeTriangle: fast at 0.995 85 % (return 193.21, 208 s); steady at 0.99 0 % (186.88).
mech_envs/LagrangeTriangle-v0:
  <<: *default
  learning_rate: !!float 2e-3
  batch_size: 128
  gamma: 0.995
  tau: 0.02
  gradient_steps: 4
  policy_kwargs: "dict(net_arch=[64, 64])"

# Reorientation: at 200k fast 0 % (-138.09), steady 5 % (-132.18); at 400k both 100 %: steady
# -89.58 in 342 s, fast -91.38 in 328 s.
mech_envs/Reorientation-v0:
  <<: *default
  n_timesteps: !!float 4e5
  learning_rate: !!float 6.5e-4
  batch_size: 128
  gamma: 0.99
  tau: 0.01
  gradient_steps: 4
  policy_kwargs: "dict(net_arch=[64, 64])"

# SleepingTop: steady at 0.99 100 % (697.18, 169 s); fast at 0.995 95 % (639.26).
mech_envs/SleepingTop-v0:
  <<: *default
  learning_rate: !!float 6.5e-4
  batch_size: 128
  gamma: 0.99
  tau: 0.01
  gradient_steps: 4
  policy_kwargs: "dict(net_arch=[64, 64])"

# SphericalPendulumSwingUp: fast at 0.98 (PPO's gamma) 70 % (-963.99, 177 s); steady at 0.99 0 %.
mech_envs/SphericalPendulumSwingUp-v0:
  <<: *default
  learning_rate: !!float 2e-3
  batch_size: 128
  gamma: 0.98
  tau: 0.02
  gradient_steps: 4
  policy_kwargs: "dict(net_arch=[64, 64])"

# KeplerRendezvous: fast at 0.999 0 % (-7.37, 157 s; the default's -10.65 on the evaluation seeds,
# the classical controller's -0.40); steady at 0.99 0 % (-26.47). Not solved by SAC at 200k.
mech_envs/KeplerRendezvous-v0:
  <<: *default
  learning_rate: !!float 2e-3
  batch_size: 128
  gamma: 0.999
  tau: 0.02
  gradient_steps: 4
  policy_kwargs: "dict(net_arch=[64, 64])"
