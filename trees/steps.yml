# The paper's skill tree (Fig 1): walking and jumping skills, a DQN meta-controller on the steps course.
#   python -m sb3_skilltree train-tree trees/steps.yml
# The jump skill fine-tunes the walker on boxes of drawn height, as the shipped one did (trees/v0_skills.yml).
name: steps
description: walking and jumping skills composed by a DQN meta-controller on randomised steps
root: steps
nodes:
  walk:
    algorithm: ddpg
    course: SkillTree/CheetahWalk-v0
    env_kwargs: {terminate_when_flipped: true, flip_penalty: 20.0}
    hyperparams: ddpg
    steps: 80000
    seed: 0
  jump:
    algorithm: ddpg
    course: SkillTree/CheetahBox-v0
    env_kwargs: {box_height: null, terminate_when_flipped: true, flip_penalty: 20.0}
    hyperparams: ddpg
    init_from: walk
    overrides: {learning_starts: 1000}
    steps: 60000
    seed: 0
  steps:
    algorithm: dqn
    children: [walk, jump]
    course: SkillTree/CheetahSteps-v0
    env_kwargs: {terminate_when_flipped: true, flip_penalty: 20.0}
    hyperparams: dqn
    option_steps: 10
    steps: 4000
    seed: 0
