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
  # Walk on flat ground for WALK_STEPS, then fine-tune that runner for JUMP_STEPS on single boxes of drawn height
  # (the jump skill). Arguments: WALK_STEPS JUMP_STEPS SEED WALK_RUN JUMP_RUN (folders under runs/).
  local walk_steps=$1 jump_steps=$2 seed=$3 walk_run=$4 jump_run=$5
  $PY examples/train_skill.py --algo ddpg --env SkillTree/CheetahWalk-v0 --env-kwargs "{$FLIP}" \
    --steps "$walk_steps" --seed "$seed" --out "runs/$walk_run"
  $PY examples/train_skill.py --algo ddpg --env SkillTree/CheetahBox-v0 --env-kwargs "{\"box_height\": null, $FLIP}" \
    --init-from "runs/$walk_run/model.zip" --learning-starts 1000 --steps "$jump_steps" --seed "$seed" --out "runs/$jump_run"
}

export_skill() {
  # Export runs/RUN/model.zip (or MODEL inside it) as the skill NAME. Arguments: RUN NAME [MODEL [--steps N]].
  local run=$1 name=$2 model=${3:-model.zip}
  $PY examples/export_skill.py "runs/$run/$model" --algo DDPG --name "$name" \
    --evaluation "runs/$run/evaluation.json" "${@:4}" --out "$OUT/$name.skill.pt"
}

flat_baseline() {
  # Flat DDPG on the steps course with the tree's whole low-level budget (80k walk + 60k jump + <= 40k meta),
  # and a snapshot at the meta-controller's budget alone.
  $PY examples/train_skill.py --algo ddpg --env SkillTree/CheetahSteps-v0 --env-kwargs "{$FLIP}" \
    --steps 180000 --save-at 40000 --seed 0 --out runs/flat_ddpg_steps_s0
}

mid_walk_then_jump() {
  # The small pair's 80k split differently: walk 60k, jump 10k (and 1000 meta-steps): the steps_tall mid tree,
  # with skill seeds 0, 1 and 2 (the mid_s1 and mid_s2 trees: how much the tree depends on its skills' seed).
  for s in 0 1 2; do
    walk_then_jump 60000 10000 $s walk_ddpg_60k_s$s jump_ddpg_60k10k_s$s
  done
}

# The shipped walk and jump skills (walk 80k, jump 60k).
walk_then_jump 80000 60000 0 walk_ddpg_s0 jump_ddpg_s0 > runs/walk_then_jump.log 2>&1 &
flat_baseline > runs/flat_baseline.log 2>&1 &
wait
# The same recipe at half the training (the steps_tall small tree) and at a quarter (its tiny tree).
walk_then_jump 40000 20000 0 walk_ddpg_40k_s0 jump_ddpg_20k_s0 > runs/small_walk_then_jump.log 2>&1 &
walk_then_jump 20000 10000 0 walk_ddpg_20k_s0 jump_ddpg_10k_s0 > runs/tiny_walk_then_jump.log 2>&1 &
wait
mid_walk_then_jump > runs/mid_walk_then_jump.log 2>&1

export_skill walk_ddpg_s0 walk
export_skill jump_ddpg_s0 jump
export_skill flat_ddpg_steps_s0 flat_ddpg_steps
export_skill flat_ddpg_steps_s0 flat_ddpg_steps_meta_budget model_40000.zip --steps 40000
export_skill walk_ddpg_40k_s0 walk_small
export_skill jump_ddpg_20k_s0 jump_small
export_skill walk_ddpg_20k_s0 walk_tiny
export_skill jump_ddpg_10k_s0 jump_tiny
for s in 0 1 2; do
  suffix=$([ $s = 0 ] && echo "" || echo "_s$s")
  export_skill walk_ddpg_60k_s$s walk_mid$suffix
  export_skill jump_ddpg_60k10k_s$s jump_mid$suffix
done
