# tree_v1's recipe (trees/steps_v1_tree.yml) with the jump option also capped at 40 or 60 low-level steps, so that the
# jumper picked after the last tall box hands back instead of running to its 200-step cap; meta seeds 0-2 each.
#   python -m sb3_skilltree train-tree trees/steps_v1_jump_cap.yml --out runs/trees/steps_v1_jump_cap
#   python benchmarks/hand_over_gates.py --tree runs/trees/steps_v1_jump_cap/*.skill.pt   # figures: docs/results.md
name: steps_v1_jump_cap
description: the v1 tree over walk_v1 and a jump_v1 option capped at 40 or 60 steps, three meta seeds each
roots: [cap40_m0, cap40_m1, cap40_m2, cap60_m0, cap60_m1, cap60_m2]
nodes:
  walk: {pretrained: walk_v1, max_steps: 200, termination: {name: obstacle_within, distance: 3.5, min_height: 0.4}}
  jump40: {pretrained: jump_v1, max_steps: 40, termination: {name: past_obstacle, distance: 1.5, min_height: 0.4}}
  jump60: {pretrained: jump_v1, max_steps: 60, termination: {name: past_obstacle, distance: 1.5, min_height: 0.4}}
  cap40_m0: &tree
    algorithm: dqn
    children: [walk, jump40]
    course: SkillTree/CheetahSteps-v1
    env_kwargs: {reward_mode: task, flip_penalty: 50.0}
    hyperparams: dqn
    option_steps: 200
    include_last_skill: true
    observation_extras: [next_obstacle_distance, next_obstacle_height]
    max_steps: 1000
    steps: 20000
    seed: 0
  cap40_m1: {<<: *tree, seed: 1}
  cap40_m2: {<<: *tree, seed: 2}
  cap60_m0: {<<: *tree, children: [walk, jump60]}
  cap60_m1: {<<: *tree, children: [walk, jump60], seed: 1}
  cap60_m2: {<<: *tree, children: [walk, jump60], seed: 2}
