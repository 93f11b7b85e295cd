# The walker and the jumper for SkillTree/CheetahSteps-v1, shipped as pretrained walk_v1 and jump_v1:
#   python -m sb3_skilltree train-tree trees/steps_v1.yml --eval-episodes 20 --export sb3_skilltree/pretrained \
#     --export-nodes walk_v1 jump_v1
# walk runs on flat ground; walk_v1 fine-tunes it on v1 courses of low boxes only; jump fine-tunes walk on v1 itself,
# every episode starting after walk's run-up to the first tall box (the hand-over a meta-controller gives it) and
# ending 1.5 m past that box; jump_v1 fine-tunes jump with a larger flip penalty. The jumpers trained on v1's first
# tall boxes, 0.5 m long (v1's are 0.8 m now). Figures: docs/results.md.
name: steps_v1
description: a walker for low boxes and a jumper for tall ones, for SkillTree/CheetahSteps-v1
roots: [walk_v1, jump_v1]
nodes:
  walk:
    algorithm: ddpg
    course: SkillTree/CheetahWalk-v0
    env_kwargs: {terminate_when_flipped: true, flip_penalty: 20.0}
    hyperparams: ddpg
    steps: 80000
    seed: 0
  walk_v1:
    algorithm: ddpg
    course: SkillTree/CheetahSteps-v1
    env_kwargs: {num_low: 4, num_tall: 0, flip_penalty: 20.0}
    hyperparams: ddpg
    init_from: walk
    overrides: {learning_starts: 1000}
    steps: 100000
    seed: 0
  jump:
    algorithm: ddpg
    course: SkillTree/CheetahSteps-v1
    env_kwargs: {tall_length: 0.5, reward_mode: jump, flip_penalty: 20.0}
    hyperparams: ddpg
    init_from: walk
    start_from: {skill: walk, distance: [0.5, 2.5], min_height: 0.4, hand_back_past: 1.5, max_steps: 60}
    overrides: {learning_starts: 1000, noise_std: 0.2}
    steps: 100000
    seed: 0
  jump_v1:
    algorithm: ddpg
    course: SkillTree/CheetahSteps-v1
    env_kwargs: {tall_length: 0.5, reward_mode: jump, flip_penalty: 50.0}
    hyperparams: ddpg
    init_from: jump
    start_from: {skill: walk, distance: [0.5, 2.5], min_height: 0.4, hand_back_past: 1.5, max_steps: 60}
    overrides: {learning_starts: 1000}
    steps: 100000
    seed: 0
