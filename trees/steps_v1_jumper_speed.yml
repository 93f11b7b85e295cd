# The v1 jumper's chain of trees/steps_v1.yml retrained with every node's SB3 model kept (walk_v1 the shipped one),
# its last stage again with seeds 1 and 2 (jump_v1_s1, jump_v1_s2), and two fine-tunes for speed with the dense
# reward instead of the jump reward: jump_fast trains jump_v1's last stage so, jump_v1_dense fine-tunes jump_v1's
# whole model (its critic too) 60k steps more. jump_from_walker fine-tunes the fast walker itself (walk_v1's recipe
# retrained with its model kept, walk_v1_kept) in the last stage's windows, jump_from_walker_gentle and
# jump_from_walker_gentle2 go on as that stage does (lr 1e-4, noise 0.05, flip penalty 100), jump_from_walker_s1
# repeats jump_from_walker with seed 1 and jump_from_walker_s1_gentle goes on from it as jump_from_walker_gentle
# does (at the last stage's seed 0).
#   python -m sb3_skilltree train-tree trees/steps_v1_jumper_speed.yml --eval-episodes 20
# About 5 h on one core, and 3.5 h for walk_v1_kept and the jump_from_walker nodes. Evaluated as the hand-over
# rule's jumper with benchmarks/time_by_region.py --jump FILE; figures in docs/results.md ("Why these skills cannot
# beat flat DDPG by much").
name: steps_v1_jumper_speed
description: the v1 jumper retrained with its models kept, fine-tuned for speed, and fine-tuned from the fast walker
roots: [jump_v1, jump_v1_s1, jump_v1_s2, jump_fast, jump_v1_dense, jump_from_walker_gentle, jump_from_walker_gentle2,
        jump_from_walker_s1_gentle]
nodes:
  walk:
    algorithm: ddpg
    course: SkillTree/CheetahWalk-v0
    env_kwargs: {terminate_when_flipped: true, flip_penalty: 20.0}
    hyperparams: ddpg
    steps: 80000
    seed: 0
  walk_v1: {pretrained: walk_v1}
  walk_low:
    algorithm: ddpg
    course: SkillTree/CheetahSteps-v1
    env_kwargs: {num_low: 4, num_tall: 0, flip_penalty: 20.0, low_height_range: [0.10, 0.25], first_box: 3.0,
                 max_steps: 250, max_episode_steps: 250}
    hyperparams: ddpg
    init_from: walk
    overrides: {learning_starts: 1000}
    steps: 100000
    seed: 0
  jump_window:
    algorithm: ddpg
    course: SkillTree/CheetahSteps-v1
    env_kwargs: {flip_penalty: 50.0, tall_length: 0.5, low_height_range: [0.10, 0.25], first_box: 3.0,
                 max_steps: 250, max_episode_steps: 250}
    hyperparams: ddpg
    start_from: {skill: walk_low, distance: [0.5, 2.5], min_height: 0.4, hand_back_past: 1.5, max_steps: 60}
    overrides: {learning_starts: 5000}
    steps: 150000
    seed: 0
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
    seed: 0
  jump_v1: &last_stage
    algorithm: ddpg
    course: SkillTree/CheetahSteps-v1
    env_kwargs: {reward_mode: jump, flip_penalty: 100.0}
    hyperparams: ddpg
    init_from: jump_long_boxes
    start_from: {skill: walk_v1, distance: [3.0, 4.0], min_height: 0.4, hand_back_past: 2.0, max_steps: 70}
    overrides: {learning_starts: 1000, learning_rate: 0.0001, noise_type: normal, noise_std: 0.05}
    steps: 100000
    seed: 0
  jump_v1_s1: {<<: *last_stage, seed: 1}
  jump_v1_s2: {<<: *last_stage, seed: 2}
  jump_fast: {<<: *last_stage, env_kwargs: {flip_penalty: 100.0}}
  jump_v1_dense: {<<: *last_stage, env_kwargs: {flip_penalty: 100.0}, init_from: jump_v1, steps: 60000}
  walk_v1_kept:
    algorithm: ddpg
    course: SkillTree/CheetahWalk-v0
    env_kwargs: {terminate_when_flipped: true, flip_penalty: 20.0}
    hyperparams: ddpg
    init_from: walk
    overrides: {learning_starts: 1000}
    steps: 220000
    seed: 0
  jump_from_walker: &from_walker
    algorithm: ddpg
    course: SkillTree/CheetahSteps-v1
    env_kwargs: {reward_mode: jump, flip_penalty: 50.0}
    hyperparams: ddpg
    init_from: walk_v1_kept
    start_from: {skill: walk_v1, distance: [3.0, 4.0], min_height: 0.4, hand_back_past: 2.0, max_steps: 70}
    overrides: {learning_starts: 1000, noise_type: normal, noise_std: 0.2}
    steps: 200000
    seed: 0
  jump_from_walker_gentle: {<<: *last_stage, init_from: jump_from_walker}
  jump_from_walker_gentle2: {<<: *last_stage, init_from: jump_from_walker_gentle}
  jump_from_walker_s1: {<<: *from_walker, seed: 1}
  jump_from_walker_s1_gentle: {<<: *last_stage, init_from: jump_from_walker_s1}
