# TD3 hyperparameters in rl-zoo3's format, keyed by env id.
# SAC's shape for 2 CPU cores (training/hyperparams/sac.yml says why): 32 native envs, rl-zoo3's
# Gaussian exploration noise (0.1 of the action range), and two updates per step, because TD3's
# update (256 x 256 nets, batch 256, one torch thread) costs half of SAC's (31 ms vs 60 ms here): the
# same wall per step. With one update per step IntermediateAxis-v0 was not learned in 200k steps
# (return 83.50 on seeds 10000-10019, zero action 88.78); with two it held 20/20 after 80k steps
# (58 s of training; return 278.41 at 200k, 165 s). RESULTS.md has the rows per task.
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
  train_freq: 1
  gradient_steps: 2
  noise_type: 'normal'
  noise_std: 0.1
  policy_kwargs: "dict(net_arch=[256, 256])"

# Every task's entry (issue 25). Where the default reaches the classical controller's success in
# RESULTS.md (seed 0, 200k steps, evaluation seeds 10000+), it is the task's entry. Elsewhere
# `python -m training.sweep --algo td3 --timesteps 200000` (seed 0), 4 trials a task in two rounds,
# each scored on 20 selection-seed episodes (20000+; the classical controller: 20 of 20 on each):
# round 1 SAC's steady shape with TD3's noise 0.1 (lr 6.47e-4, tau 0.01, 4 updates of 64 x 64 nets a
# step, batch 128, the gamma of the task's best SAC trial) and a TPE draw (lr 6.0e-4, batch 256,
# gamma 0.995, 2 updates, noise 0.05); round 2 fast (lr 2e-3, tau 0.02, noise 0.2) and explorative
# (lr 1e-3, tau 0.01, noise 0.3), 4 updates of 64 x 64, batch 128, the same gamma. The entry: the
# trial of the highest success, then return. Only SleepingTop was learned; on the other six tasks
# no trial passed 5 % (SAC's tuned entries: 70-100 % on four of them).
mech_envs/IntermediateAxis-v0: *default
mech_envs/NutationDamping-v0: *default
mech_envs/HeavyTop-v0: *default
mech_envs/SlidingWedge-v0: *default
mech_envs/KeplerTransfer-v0: *default
mech_envs/ThreeBodyStationKeeping-v0: *default
mech_envs/LyapunovOrbit-v0: *default
# ThreeBodyTransfer: not swept (sac.yml says why).
mech_envs/ThreeBodyTransfer-v0: *default

# DzhanibekovFlip: fast 0 % (return 362.02, 91 s); explorative 348.89, round 1 349.39 and 288.36.
mech_envs/DzhanibekovFlip-v0:
  <<: *default
  learning_rate: !!float 2e-3
  batch_size: 128
  gamma: 0.995
  tau: 0.02
  gradient_steps: 4
  noise_std: 0.2
  policy_kwargs: "dict(net_arch=[64, 64])"

# LagrangeTriangle: explorative 0 % (186.80, 94 s); round 1 186.53 and 168.64; fast 56.38.
mech_envs/LagrangeTriangle-v0:
  <<: *default
  learning_rate: !!float 1e-3
  batch_size: 128
  gamma: 0.995
  tau: 0.01
  gradient_steps: 4
  noise_std: 0.3
  policy_kwargs: "dict(net_arch=[64, 64])"

# SphericalPendulum: explorative 5 % (-809.82, 95 s); fast 0 % (-982.65); round 1 -1740.52 and
# -3292.97 (zero action: -1719.79 on the evaluation seeds).
mech_envs/SphericalPendulum-v0:
  <<: *default
  learning_rate: !!float 1e-3
  batch_size: 128
  gamma: 0.98
  tau: 0.01
  gradient_steps: 4
  noise_std: 0.3
  policy_kwargs: "dict(net_arch=[64, 64])"

# Reorientation: fast 0 % (-192.41, 95 s); explorative -230.04; round 1 -260.69 and -277.91. At
# 200k steps (SAC needed 400k).
mech_envs/Reorientation-v0:
  <<: *default
  learning_rate: !!float 2e-3
  batch_size: 128
  gamma: 0.99
  tau: 0.02
  gradient_steps: 4
  noise_std: 0.2
  policy_kwargs: "dict(net_arch=[64, 64])"

# SleepingTop: explorative 100 % (697.98, 94 s); fast 100 % (688.75); round 1 0 % (390.63, 37.15).
mech_envs/SleepingTop-v0:
  <<: *default
  learning_rate: !!float 1e-3
  batch_size: 128
  gamma: 0.99
  tau: 0.01
  gradient_steps: 4
  noise_std: 0.3
  policy_kwargs: "dict(net_arch=[64, 64])"

# SphericalPendulumSwingUp: explorative 0 % (-2269.91, 98 s); fast -2376.28; round 1 -2430.69 and
# -7463.91.
mech_envs/SphericalPendulumSwingUp-v0:
  <<: *default
  learning_rate: !!float 1e-3
  batch_size: 128
  gamma: 0.98
  tau: 0.01
  gradient_steps: 4
  noise_std: 0.3
  policy_kwargs: "dict(net_arch=[64, 64])"

# KeplerRendezvous: round 1's steady shape 0 % (-13.70, 91 s); fast -15.41; explorative -37.80;
# the TPE draw -24.63.
mech_envs/KeplerRendezvous-v0:
  <<: *default
  learning_rate: !!float 6.466e-4
  batch_size: 128
  gamma: 0.999
  tau: 0.01
  gradient_steps: 4
  noise_std: 0.1
  policy_kwargs: "dict(net_arch=[64, 64])"
