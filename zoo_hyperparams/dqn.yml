# DQN meta-controller over frozen skills, with SMDPReplayBuffer set in code (rl-zoo3 format): docs/results.md
default: &meta-defaults
  n_timesteps: 4000
  policy: 'MlpPolicy'
  learning_rate: !!float 5e-4
  buffer_size: 50000
  learning_starts: 200
  batch_size: 64
  gamma: 0.99
  train_freq: 1
  gradient_steps: 1
  target_update_interval: 200
  exploration_fraction: 0.3
  exploration_final_eps: 0.05
  policy_kwargs: "dict(net_arch=[64, 64])"

SkillTree/CheetahSteps-v0: *meta-defaults
SkillTree/CheetahSlope-v0: *meta-defaults
SkillTree/CheetahSlopeRunUp-v0: *meta-defaults
SkillTree/CheetahBox-v0: *meta-defaults
SkillTree/CheetahWalk-v0: *meta-defaults
