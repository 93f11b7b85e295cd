#!/usr/bin/env bash
# Reproduce the shipped skills and baselines in sb3_skilltree/pretrained/ (2-core CPU: ~1.5 h with both
# chains running side by side, then ~20 min for the small and tiny pairs side by side and ~40 min for the
# three mid pairs). Every run is seeded; each writes runs/<name>/evaluation.json.
set -euo pipefail
cd "$(dirname "$0")/.."
PY=${PY:-.venv/bin/python}
FLIP='"terminate_when_flipped": true, "flip_penalty": 20.0'
OUT=sb3_skilltree/pretrained
mkdir -p runs "$OUT"

walk_then_jump() {
  # Walk on flat ground, then fine-tune that runner on single boxes of drawn height (the jump skill).
  $PY examples/train_skill.py --algo ddpg --env SkillTree/CheetahWalk-v0 --env-kwargs "{$FLIP}" \
    --steps 80000 --seed 0 --out runs/walk_ddpg_s0
  $PY examples/train_skill.py --algo ddpg --env SkillTree/CheetahBox-v0 --env-kwargs "{\"box_height\": null, $FLIP}" \
    --init-from runs/walk_ddpg_s0/model.zip --learning-starts 1000 --steps 60000 --seed 0 --out runs/jump_ddpg_s0
}

small_walk_then_jump() {
  # The same recipe at half the training (walk 40k, jump 20k): the skills of the steps_tall experiment's small tree.
  $PY examples/train_skill.py --algo ddpg --env SkillTree/CheetahWalk-v0 --env-kwargs "{$FLIP}" \
    --steps 40000 --seed 0 --out runs/walk_ddpg_40k_s0
  $PY examples/train_skill.py --algo ddpg --env SkillTree/CheetahBox-v0 --env-kwargs "{\"box_height\": null, $FLIP}" \
    --init-from runs/walk_ddpg_40k_s0/model.zip --learning-starts 1000 --steps 20000 --seed 0 --out runs/jump_ddpg_20k_s0
}

tiny_walk_then_jump() {
  # And at a quarter (walk 20k, jump 10k): the steps_tall experiment's tiny tree.
  $PY examples/train_skill.py --algo ddpg --env SkillTree/CheetahWalk-v0 --env-kwargs "{$FLIP}" \
    --steps 20000 --seed 0 --out runs/walk_ddpg_20k_s0
  $PY examples/train_skill.py --algo ddpg --env SkillTree/CheetahBox-v0 --env-kwargs "{\"box_height\": null, $FLIP}" \
    --init-from runs/walk_ddpg_20k_s0/model.zip --learning-starts 1000 --steps 10000 --seed 0 --out runs/jump_ddpg_10k_s0
}

mid_walk_then_jump() {
  # The small pair's 80k split differently: walk 60k, jump 10k (and 1000 meta-steps): the steps_tall mid tree,
  # with skill seeds 0, 1 and 2 (the mid_s1 and mid_s2 trees: how much the tree depends on its skills' seed).
  for s in 0 1 2; do
    $PY examples/train_skill.py --algo ddpg --env SkillTree/CheetahWalk-v0 --env-kwargs "{$FLIP}" \
      --steps 60000 --seed $s --out runs/walk_ddpg_60k_s$s
    $PY examples/train_skill.py --algo ddpg --env SkillTree/CheetahBox-v0 --env-kwargs "{\"box_height\": null, $FLIP}" \
      --init-from runs/walk_ddpg_60k_s$s/model.zip --learning-starts 1000 --steps 10000 --seed $s --out runs/jump_ddpg_60k10k_s$s
  done
}

flat_baseline() {
  # Flat DDPG on the steps course with the tree's whole low-level budget (80k walk + 60k jump + <= 40k meta),
  # and a snapshot at the meta-controller's budget alone.
  $PY examples/train_skill.py --algo ddpg --env SkillTree/CheetahSteps-v0 --env-kwargs "{$FLIP}" \
    --steps 180000 --save-at 40000 --seed 0 --out runs/flat_ddpg_steps_s0
}

walk_then_jump > runs/walk_then_jump.log 2>&1 &
flat_baseline > runs/flat_baseline.log 2>&1 &
wait
small_walk_then_jump > runs/small_walk_then_jump.log 2>&1 &
tiny_walk_then_jump > runs/tiny_walk_then_jump.log 2>&1 &
wait
mid_walk_then_jump > runs/mid_walk_then_jump.log 2>&1

$PY examples/export_skill.py runs/walk_ddpg_s0/model.zip --algo DDPG --name walk \
  --evaluation runs/walk_ddpg_s0/evaluation.json --out "$OUT/walk.skill.pt"
$PY examples/export_skill.py runs/jump_ddpg_s0/model.zip --algo DDPG --name jump \
  --evaluation runs/jump_ddpg_s0/evaluation.json --out "$OUT/jump.skill.pt"
$PY examples/export_skill.py runs/flat_ddpg_steps_s0/model.zip --algo DDPG --name flat_ddpg_steps \
  --evaluation runs/flat_ddpg_steps_s0/evaluation.json --out "$OUT/flat_ddpg_steps.skill.pt"
$PY examples/export_skill.py runs/flat_ddpg_steps_s0/model_40000.zip --algo DDPG --name flat_ddpg_steps_meta_budget \
  --evaluation runs/flat_ddpg_steps_s0/evaluation.json --steps 40000 --out "$OUT/flat_ddpg_steps_meta_budget.skill.pt"
$PY examples/export_skill.py runs/walk_ddpg_40k_s0/model.zip --algo DDPG --name walk_small \
  --evaluation runs/walk_ddpg_40k_s0/evaluation.json --out "$OUT/walk_small.skill.pt"
$PY examples/export_skill.py runs/jump_ddpg_20k_s0/model.zip --algo DDPG --name jump_small \
  --evaluation runs/jump_ddpg_20k_s0/evaluation.json --out "$OUT/jump_small.skill.pt"
$PY examples/export_skill.py runs/walk_ddpg_20k_s0/model.zip --algo DDPG --name walk_tiny \
  --evaluation runs/walk_ddpg_20k_s0/evaluation.json --out "$OUT/walk_tiny.skill.pt"
$PY examples/export_skill.py runs/jump_ddpg_10k_s0/model.zip --algo DDPG --name jump_tiny \
  --evaluation runs/jump_ddpg_10k_s0/evaluation.json --out "$OUT/jump_tiny.skill.pt"
for s in 0 1 2; do
  suffix=$([ $s = 0 ] && echo "" || echo "_s$s")
  $PY examples/export_skill.py runs/walk_ddpg_60k_s$s/model.zip --algo DDPG --name walk_mid$suffix \
    --evaluation runs/walk_ddpg_60k_s$s/evaluation.json --out "$OUT/walk_mid$suffix.skill.pt"
  $PY examples/export_skill.py runs/jump_ddpg_60k10k_s$s/model.zip --algo DDPG --name jump_mid$suffix \
    --evaluation runs/jump_ddpg_60k10k_s$s/evaluation.json --out "$OUT/jump_mid$suffix.skill.pt"
done
