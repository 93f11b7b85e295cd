# trees/steps_v1.yml on seed 1, every node (the skill seeds of the steps_v1 experiment, docs/results.md), shipped as
# pretrained walk_v1_s1 and jump_v1_s1:
#   python -m sb3_skilltree train-tree trees/steps_v1_s1.yml --eval-episodes 20 --export DIR --export-nodes walk_v1 jump_v1
# then DIR/walk_v1.skill.pt -> walk_v1_s1.skill.pt, DIR/jump_v1.skill.pt -> jump_v1_s1.skill.pt. The nodes' notes: trees/steps_v1.yml.
name: steps_v1_s1
description: a fast walker and a jumper for tall boxes, for SkillTree/CheetahSteps-v1
roots: [walk_v1, jump_v1]
nodes:
  walk:
    algorithm: ddpg
    course: SkillTree/CheetahWalk-v0
    env_kwargs: {terminate_when_flipped: true, flip_penalty: 20.0}
    hyperparams: ddpg
    steps: 80000
    seed: 1
  walk_v1:
    algorithm: ddpg
    course: SkillTree/CheetahWalk-v0
    env_kwargs: {terminate_when_flipped: true, flip_penalty: 20.0}
    hyperparams: ddpg
    init_from: walk
    overrides: {learning_starts: 1000}
    steps: 220000
    seed: 1
  walk_low:
    algorithm: ddpg
    course: SkillTree/CheetahSteps-v1
    env_kwargs: {num_low: 4, num_tall: 0, flip_penalty: 20.0, low_height_range: [0.10, 0.25], first_box: 3.0,
                 max_steps: 250, max_episode_steps: 250}
    hyperparams: ddpg
    init_from: walk
    overrides: {learning_starts: 1000}
    steps: 100000
    seed: 1
  jump_window:
    algorithm: ddpg
    course: SkillTree/CheetahSteps-v1
    env_kwargs: {flip_penalty: 50.0, tall_length: 0.5, low_height_range: [0.10, 0.25], first_box: 3.0,
                 max_steps: 250, max_episode_steps: 250}
    hyperparams: ddpg
    start_from: {skill: walk_low, distance: [0.5, 2.5], min_height: 0.4, hand_back_past: 1.5, max_steps: 60}
    overrides: {learning_starts: 5000}
    steps: 150000
    seed: 1
  jump_long_boxes:
    algorithm: ddpg
    course: SkillTree/CheetahSteps-v1
    env_kwargs: {tall_length: 0.8, reward_mode: jump, flip_penalty: 50.0, low_height_range: [0.10, 0.25], first_box: 3.0,
                 max_steps: 250, max_episode_steps: 250}
    hyperparams: ddpg
    init_from: jump_window
    start_from: {skill: walk_low, distance: [0.5, 2.5], min_height: 0.4, hand_back_past: 1.5, max_steps: 60}
    overrides: {learning_starts: 1000}
    steps: 150000
    seed: 1
  jump_v1:
    algorithm: ddpg
    course: SkillTree/CheetahSteps-v1
    env_kwargs: {reward_mode: jump, flip_penalty: 100.0}
    hyperparams: ddpg
    init_from: jump_long_boxes
    start_from: {skill: walk_v1, distance: [3.0, 4.0], min_height: 0.4, hand_back_past: 2.0, max_steps: 70}
    overrides: {learning_starts: 1000, learning_rate: 0.0001, noise_type: normal, noise_std: 0.05}
    steps: 100000
    seed: 1
