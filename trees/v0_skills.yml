# The chain that made the shipped v0 skills and flat baselines in sb3_skilltree/pretrained/ (docs/results.md):
#   python -m sb3_skilltree train-tree trees/v0_skills.yml --eval-episodes 20 --export sb3_skilltree/pretrained
# Every walker runs on flat ground; every jumper fine-tunes its walker on single boxes of drawn height. The shipped
# files stay as published: retrained on another CPU, the same seeds give other weights.
name: v0_skills
description: the walk/jump pairs of the demo and of steps_tall, and flat DDPG on the steps course
roots: [walk, jump, flat_ddpg_steps, flat_ddpg_steps_meta_budget, walk_small, jump_small, walk_tiny, jump_tiny,
        walk_mid, jump_mid, walk_mid_s1, jump_mid_s1, walk_mid_s2, jump_mid_s2]
nodes:
  # The demo's pair: walk 80k, then jump fine-tuned from it for 60k.
  walk: &walk
    algorithm: ddpg
    course: SkillTree/CheetahWalk-v0
    env_kwargs: {terminate_when_flipped: true, flip_penalty: 20.0}
    hyperparams: ddpg
    steps: 80000
    seed: 0
  jump: &jump
    algorithm: ddpg
    course: SkillTree/CheetahBox-v0
    env_kwargs: {box_height: null, terminate_when_flipped: true, flip_penalty: 20.0}
    hyperparams: ddpg
    overrides: {learning_starts: 1000}
    init_from: walk
    steps: 60000
    seed: 0
  # Flat DDPG on the steps course at the tree's whole budget (80k + 60k + <= 40k), and at the meta-controller's
  # 40k alone (the same run's first 40k steps: nothing in the run depends on its length).
  flat_ddpg_steps: &flat
    algorithm: ddpg
    course: SkillTree/CheetahSteps-v0
    env_kwargs: {terminate_when_flipped: true, flip_penalty: 20.0}
    hyperparams: ddpg
    steps: 180000
    seed: 0
  flat_ddpg_steps_meta_budget: {<<: *flat, steps: 40000}
  # steps_tall's small (40k + 20k) and tiny (20k + 10k) trees.
  walk_small: {<<: *walk, steps: 40000}
  jump_small: {<<: *jump, init_from: walk_small, steps: 20000}
  walk_tiny: {<<: *walk, steps: 20000}
  jump_tiny: {<<: *jump, init_from: walk_tiny, steps: 10000}
  # steps_tall's mid trees (60k + 10k) on skill seeds 0, 1 and 2.
  walk_mid: {<<: *walk, steps: 60000}
  jump_mid: {<<: *jump, init_from: walk_mid, steps: 10000}
  walk_mid_s1: {<<: *walk, steps: 60000, seed: 1}
  jump_mid_s1: {<<: *jump, init_from: walk_mid_s1, steps: 10000, seed: 1}
  walk_mid_s2: {<<: *walk, steps: 60000, seed: 2}
  jump_mid_s2: {<<: *jump, init_from: walk_mid_s2, steps: 10000, seed: 2}
