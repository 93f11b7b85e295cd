# The shipped jump_v1 fine-tuned in its hand-over windows with the course's task reward (progress, +100 per box
# cleared) or the dense reward, instead of the jump reward, to make it faster where the tree runs it. Its file keeps
# only the actor: the fresh critic learns it for 10k steps first (critic_warmup). Figures: docs/results.md.
#   python -m sb3_skilltree train-tree trees/steps_v1_fine_tune.yml --out runs/trees/steps_v1_fine_tune --root jump_task
name: steps_v1_fine_tune
description: jump_v1 fine-tuned in the hand-over windows of SkillTree/CheetahSteps-v1 with the task or dense reward
roots: [jump_task, jump_dense]
nodes:
  walk_v1: {pretrained: walk_v1}
  jump_v1: {pretrained: jump_v1}
  jump_task:
    algorithm: ddpg
    course: SkillTree/CheetahSteps-v1
    env_kwargs: {reward_mode: task, flip_penalty: 100.0}
    hyperparams: ddpg
    init_from: jump_v1
    critic_warmup: 10000
    start_from: {skill: walk_v1, distance: [3.0, 4.0], min_height: 0.4, hand_back_past: 2.0, max_steps: 70}
    overrides: {learning_starts: 1000, learning_rate: 0.0001, noise_type: normal, noise_std: 0.05}
    steps: 60000
    seed: 0
  jump_dense:
    algorithm: ddpg
    course: SkillTree/CheetahSteps-v1
    env_kwargs: {flip_penalty: 100.0}
    hyperparams: ddpg
    init_from: jump_v1
    critic_warmup: 10000
    start_from: {skill: walk_v1, distance: [3.0, 4.0], min_height: 0.4, hand_back_past: 2.0, max_steps: 70}
    overrides: {learning_starts: 1000, learning_rate: 0.0001, noise_type: normal, noise_std: 0.05}
    steps: 60000
    seed: 0
