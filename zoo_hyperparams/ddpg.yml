# SB3 DDPG for the courses (rl-zoo3 format; rl-zoo3's MuJoCo block with [256, 256]): docs/results.md
default: &mujoco-defaults
  n_timesteps: !!float 1e6
  policy: 'MlpPolicy'
  learning_starts: 10000
  noise_type: 'normal'
  noise_std: 0.1
  learning_rate: !!float 1e-3
  batch_size: 256
  train_freq: 1
  gradient_steps: 1
  policy_kwargs: "dict(net_arch=[256, 256])"

HalfCheetah-v5: *mujoco-defaults

Pendulum-v1:
  n_timesteps: 20000
  policy: 'MlpPolicy'
  gamma: 0.98
  buffer_size: 200000
  learning_starts: 10000
  noise_type: 'normal'
  noise_std: 0.1
  gradient_steps: 1
  train_freq: 1
  learning_rate: !!float 1e-3
  policy_kwargs: "dict(net_arch=[400, 300])"

# The walking skill (paper Fig 4).
SkillTree/CheetahWalk-v0:
  <<: *mujoco-defaults
  n_timesteps: 80000
  learning_starts: 5000

# The jumping skill (paper Fig 7); train with box_height=None for boxes of every height.
SkillTree/CheetahBox-v0:
  <<: *mujoco-defaults
  n_timesteps: 100000
  learning_starts: 5000

SkillTree/CheetahSlope-v0:
  <<: *mujoco-defaults
  n_timesteps: 100000
  learning_starts: 5000

SkillTree/CheetahSlopeRunUp-v0:
  <<: *mujoco-defaults
  n_timesteps: 100000
  learning_starts: 5000

# The flat baseline on the steps course (paper Fig 10).
SkillTree/CheetahSteps-v0:
  <<: *mujoco-defaults
  n_timesteps: 200000
  learning_starts: 5000
