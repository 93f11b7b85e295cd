# NAF hyperparameters (rl-zoo3 format, read by sb3_skilltree.hyperparams); reference: docs/naf.md
# docs/naf.md#results (Pendulum-v1)
Pendulum-v1:
  n_timesteps: 15000
  policy: 'MlpPolicy'
  gamma: 0.98
  buffer_size: 200000
  learning_starts: 1000
  batch_size: 256
  learning_rate: !!float 1e-3
  tau: 0.005
  train_freq: 1
  gradient_steps: 1
  noise_type: 'normal'
  noise_std: 0.1
  policy_kwargs: "dict(net_arch=[200, 200])"

# Fallback and the block of the courses not yet measured with the tuned entry: docs/naf.md#on-the-courses
default: &cheetah-defaults
  n_timesteps: !!float 1e6
  policy: 'MlpPolicy'
  gamma: 0.99
  buffer_size: 1000000
  learning_starts: 10000
  batch_size: 256
  learning_rate: !!float 1e-3
  tau: 0.005
  train_freq: 1
  gradient_steps: 1
  noise_type: 'normal'
  noise_std: 0.1
  policy_kwargs: "dict(net_arch=[256, 256])"

# docs/naf.md#results (HalfCheetah-v5; how it was found: docs/naf_tuning_log.md)
HalfCheetah-v5: &cheetah-tuned
  <<: *cheetah-defaults
  gradient_steps: 2
  policy_kwargs: "dict(net_arch=[400, 300], batch_norm=True)"
  env_wrapper:
    - sb3_skilltree.wrappers.ScaleReward:
        scale: 0.1

# HalfCheetah-v5's entry (the walk course is HalfCheetah-v5 plus a terrain scan): docs/naf.md#on-the-courses
SkillTree/CheetahWalk-v0:
  <<: *cheetah-tuned

# The box experiment's NAF fine-tune (level with DDPG in boxes cleared, 4 seeds): docs/naf.md#on-the-courses
SkillTree/CheetahBox-v0:
  <<: *cheetah-tuned
  noise_std: 0.5
  policy_kwargs: "dict(net_arch=[400, 300], batch_norm=True, batch_norm_input=False, n_critics=2, share_trunk=False)"

SkillTree/CheetahSlope-v0:
  <<: *cheetah-defaults

SkillTree/CheetahSlopeRunUp-v0:
  <<: *cheetah-defaults

SkillTree/CheetahSteps-v0:
  <<: *cheetah-defaults
