#!/usr/bin/env bash
# Issue #29's RGB-D system (not RGB only, not in the paper; docs/results.md, "The RGB-D system"), from the lever
# stores of scripts/levers.sh:
#   1. the RGB-D skill: the shipped weights fine-tuned 3,000 steps with model.depth_input (levers.sh's rgbd variant)
#   2. its runner options chosen on train houses: walk_from_depth, stop_handover_fraction 0.5, walk_bump_stop 3,
#      walk_within_m 2.5; strict val evaluation (500 per level) of the system
#   3. a DAgger round of $DAGGER episodes driven by the RGB-D skill itself (walk_from_depth, stop_handover_fraction,
#      walk_bump_stop on: its own states), then $STEPS2 more fine-tuning steps on all three stores, evaluated the same way
#   LEVER_OUT=DIR scripts/rgbd-system.sh
# Resumable: rerun it and finished stages are skipped. One thread per process.
source "$(dirname "$0")/lib.sh"
OUT=${LEVER_OUT:-lever-out}
CFG=configs/pretrained.yaml
DAGGER=${DAGGER:-2000}
STEPS2=${STEPS2:-2000}
EVAL_EPISODES=${EVAL_EPISODES:-500}
WALK=(--set model.runner.walk_from_depth=true --set model.runner.stop_handover_fraction=0.5 --set model.runner.walk_bump_stop=3)
SYSTEM=("${WALK[@]}" --set model.runner.walk_within_m=2.5)

step "1/3 the RGB-D skill: levers.sh's rgbd variant with 3,000 steps in $OUT/rgbd3000"
if ! trained "$OUT/rgbd3000" 3000; then
  mkdir -p "$OUT/rgbd3000"
  if [ -f "$OUT/rgbd3000/last.safetensors" ]; then
    $PIX train --out "$OUT/rgbd3000" --resume --data "$OUT/train.zarr" --data "$OUT/dagger.zarr" --val "$OUT/val.zarr"
  else
    $PIX --config $CFG --set model.dead_reckoning=true --set model.runner.stop_ahead_steps=2 --set model.runner.handover_after=8 \
      --set train.init_from=pretrained --set train.warmup_steps=50 --set train.lr=0.001 --set model.depth_input=true \
      train --out "$OUT/rgbd3000" --steps 3000 --force --data "$OUT/train.zarr" --data "$OUT/dagger.zarr" --val "$OUT/val.zarr"
  fi
fi
step "2/3 the system on val (strict, $EVAL_EPISODES per level)"
[ -f "$OUT/eval-500-rgbd-system.json" ] || $PIX "${SYSTEM[@]}" eval --policy "$OUT/rgbd3000/best.safetensors" \
  --episodes "$EVAL_EPISODES" --workers "$WORKERS" --report "$OUT/eval-500-rgbd-system.json"

step "3/3 a DAgger round driven by the RGB-D skill, then $STEPS2 more steps on all three stores"
LEARNER="$OUT/rgbd-learner.safetensors"
[ -f "$LEARNER" ] || $PYTHON -c "import sys; from pixnav_cli.policy.checkpoint import export_checkpoint as e
print(e(sys.argv[1], sys.argv[2], **{'model.runner.walk_from_depth': True, 'model.runner.stop_handover_fraction': 0.5,
                                     'model.runner.walk_bump_stop': 3}))" "$OUT/rgbd3000/best.safetensors" "$LEARNER"
$PIX --config $CFG gen --relabel-with "$LEARNER" --beta 0.3 --seed 4002 --episodes "$DAGGER" --workers "$WORKERS" \
  --out "$OUT/dagger-rgbd.zarr" --resume
RUN="$OUT/rgbd-dagger"
if ! trained "$RUN" "$STEPS2"; then
  if [ -f "$RUN/last.safetensors" ]; then
    $PIX train --out "$RUN" --resume --data "$OUT/train.zarr" --data "$OUT/dagger.zarr" --data "$OUT/dagger-rgbd.zarr" --val "$OUT/val.zarr"
  else
    mkdir -p "$RUN"  # the depth planes of the first two stores are rendered already: share them
    [ -e "$RUN/depth-labels" ] || ln -s "$(cd "$OUT/rgbd3000" && pwd -P)/depth-labels" "$RUN/depth-labels"
    $PIX --config $CFG --set model.dead_reckoning=true --set model.runner.stop_ahead_steps=2 --set model.runner.handover_after=8 \
      --set train.init_from="$OUT/rgbd3000/best.safetensors" --set train.warmup_steps=50 --set train.lr=0.001 \
      --set model.depth_input=true train --out "$RUN" --steps "$STEPS2" --force \
      --data "$OUT/train.zarr" --data "$OUT/dagger.zarr" --data "$OUT/dagger-rgbd.zarr" --val "$OUT/val.zarr"
  fi
fi
[ -f "$OUT/eval-500-rgbd-dagger.json" ] || $PIX eval --policy "$RUN/best.safetensors" --episodes "$EVAL_EPISODES" \
  --workers "$WORKERS" --report "$OUT/eval-500-rgbd-dagger.json"
[ -f "$OUT/eval-500-rgbd-dagger-system.json" ] || $PIX "${SYSTEM[@]}" eval --policy "$RUN/best.safetensors" \
  --episodes "$EVAL_EPISODES" --workers "$WORKERS" --report "$OUT/eval-500-rgbd-dagger-system.json"
echo "done: $OUT/eval-500-rgbd-*.json"
