# The walker and the jumper for SkillTree/CheetahSteps-v1 (docs/results.md, "Steps-v1: a course that needs a jump"):
#   python -m sb3_skilltree train-tree trees/steps_v1.yml --out runs/trees/steps_v1 --eval-episodes 20
# The jumper fine-tunes the walker on single tall boxes met at running speed: every episode starts after the walker's
# own run-up (start_from), so the hand-over it learns is the one a meta-controller gives it.
name: steps_v1
description: a walker, and a jumper fine-tuned from it on tall boxes reached at speed
roots: [walk, jump]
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
    env_kwargs: {box_height: null, box_height_range: [0.45, 0.65], box_length: 0.5, box_x: 8.0, finish_x: 10.0,
                 terminate_when_flipped: true, flip_penalty: 20.0}
    hyperparams: ddpg
    init_from: walk
    start_from: {skill: walk, distance: [0.5, 2.5], min_height: 0.4, hand_back_past: 1.5, max_steps: 60}
    overrides: {learning_starts: 1000}
    steps: 60000
    seed: 0
