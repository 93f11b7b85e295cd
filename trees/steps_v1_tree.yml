# A DQN over the shipped v1 walker and jumper whose options end where benchmarks/hand_over_gates.py hands over, on
# the dense or the task reward, seeing the next obstacle's distance and height or not. Figures: docs/results.md.
#   python -m sb3_skilltree train-tree trees/steps_v1_tree.yml --out runs/trees/steps_v1_tree --eval-episodes 20
name: steps_v1_tree
description: a meta-controller over walk_v1 and jump_v1 with termination conditions, on SkillTree/CheetahSteps-v1
roots: [tree, tree_task, tree_obstacles, tree_v1, tree_v1_meta1, tree_v1_meta2]
nodes:
  walk: {pretrained: walk_v1, max_steps: 200, termination: {name: obstacle_within, distance: 3.5, min_height: 0.4}}
  jump: {pretrained: jump_v1, max_steps: 200, termination: {name: past_obstacle, distance: 1.5, min_height: 0.4}}
  tree:
    algorithm: dqn
    children: [walk, jump]
    course: SkillTree/CheetahSteps-v1
    env_kwargs: {flip_penalty: 50.0}
    hyperparams: dqn
    option_steps: 200
    include_last_skill: true
    max_steps: 1000
    steps: 20000
    seed: 0
  tree_task:
    algorithm: dqn
    children: [walk, jump]
    course: SkillTree/CheetahSteps-v1
    env_kwargs: {reward_mode: task, flip_penalty: 50.0}
    hyperparams: dqn
    option_steps: 200
    include_last_skill: true
    max_steps: 1000
    steps: 20000
    seed: 0
  tree_obstacles:
    algorithm: dqn
    children: [walk, jump]
    course: SkillTree/CheetahSteps-v1
    env_kwargs: {flip_penalty: 50.0}
    hyperparams: dqn
    option_steps: 200
    include_last_skill: true
    observation_extras: [next_obstacle_distance, next_obstacle_height]
    max_steps: 1000
    steps: 20000
    seed: 0
  tree_v1:
    algorithm: dqn
    children: [walk, jump]
    course: SkillTree/CheetahSteps-v1
    env_kwargs: {reward_mode: task, flip_penalty: 50.0}
    hyperparams: dqn
    option_steps: 200
    include_last_skill: true
    observation_extras: [next_obstacle_distance, next_obstacle_height]
    max_steps: 1000
    steps: 20000
    seed: 0
  tree_v1_meta1:
    algorithm: dqn
    children: [walk, jump]
    course: SkillTree/CheetahSteps-v1
    env_kwargs: {reward_mode: task, flip_penalty: 50.0}
    hyperparams: dqn
    option_steps: 200
    include_last_skill: true
    observation_extras: [next_obstacle_distance, next_obstacle_height]
    max_steps: 1000
    steps: 20000
    seed: 1
  tree_v1_meta2:
    algorithm: dqn
    children: [walk, jump]
    course: SkillTree/CheetahSteps-v1
    env_kwargs: {reward_mode: task, flip_penalty: 50.0}
    hyperparams: dqn
    option_steps: 200
    include_last_skill: true
    observation_extras: [next_obstacle_distance, next_obstacle_height]
    max_steps: 1000
    steps: 20000
    seed: 2
