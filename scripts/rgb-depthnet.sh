#!/usr/bin/env bash
# Issue #29's frozen-features lever (not in the paper; docs/results.md, "A depth estimator in front of the RGB-D
# skill"), from the lever stores of scripts/levers.sh and the RGB-D skill of scripts/rgbd-system.sh:
#   1. a depth estimator (pixnav_cli.policy.monodepth) trained on the rendered depth of the three training stores,
#      then frozen
#   2. the RGB-D system of rgbd-system.sh with its depth planes from the estimator run on each RGB frame
#      (model.runner.depth_estimator): RGB in, no depth camera; strict val evaluation, no fine-tuning
#   3. the RGB-D skill fine-tuned $STEPS more steps on the estimator's planes of the same stores (so it trains on
#      what it sees), evaluated the same way
#   4. a DAgger round of $DAGGER episodes driven by that RGB-only system (the estimator and the walk options on: its
#      own states), then $STEPS2 more steps on all four stores, evaluated the same way
#   LEVER_OUT=DIR scripts/rgb-depthnet.sh
# Resumable: rerun it and finished stages are skipped. One thread per process.
source "$(dirname "$0")/lib.sh"
OUT=${LEVER_OUT:-lever-out}
CFG=configs/pretrained.yaml
STEPS=${STEPS:-2000}
STEPS2=${STEPS2:-1500}
DAGGER=${DAGGER:-2000}
EST_STEPS=${EST_STEPS:-6000}
EVAL_EPISODES=${EVAL_EPISODES:-500}
SKILL="$OUT/rgbd-dagger"
EST="$OUT/depthnet/best.safetensors"
SYSTEM=(--set model.runner.walk_from_depth=true --set model.runner.stop_handover_fraction=0.5
        --set model.runner.walk_bump_stop=3 --set model.runner.walk_within_m=2.5)
STORES=(--data "$OUT/train.zarr" --data "$OUT/dagger.zarr" --data "$OUT/dagger-rgbd.zarr" --val "$OUT/val.zarr")

step "1/4 a depth estimator on the training stores' rendered depth ($EST_STEPS steps)"
[ -f "$OUT/depthnet/done.json" ] || $PYTHON scripts/depth_estimator.py "$OUT/depthnet" --train "$OUT/train.zarr" \
  --train "$OUT/dagger.zarr" --train "$OUT/dagger-rgbd.zarr" --val "$OUT/val.zarr" --steps "$EST_STEPS" \
  --depth-cache "$SKILL/depth-labels"

step "2/4 the RGB-D system with estimated depth on val (strict, $EVAL_EPISODES per level)"
[ -f "$OUT/eval-500-depthnet-system.json" ] || $PIX "${SYSTEM[@]}" --set model.runner.depth_estimator="$EST" \
  eval --policy "$SKILL/best.safetensors" --episodes "$EVAL_EPISODES" --workers "$WORKERS" \
  --report "$OUT/eval-500-depthnet-system.json"

step "3/4 the RGB-D skill fine-tuned $STEPS steps on the estimator's planes, then the same evaluation"
RUN="$OUT/depthnet-ft"
if ! trained "$RUN" "$STEPS"; then
  if [ -f "$RUN/last.safetensors" ]; then
    $PIX train --out "$RUN" --resume "${STORES[@]}"
  else
    $PIX --config $CFG --set model.dead_reckoning=true --set model.runner.stop_ahead_steps=2 --set model.runner.handover_after=8 \
      --set train.init_from="$SKILL/best.safetensors" --set train.warmup_steps=50 --set train.lr=0.001 \
      --set model.depth_input=true --set model.runner.depth_estimator="$(cd "$(dirname "$EST")" && pwd -P)/$(basename "$EST")" \
      train --out "$RUN" --steps "$STEPS" --force "${STORES[@]}"
  fi
fi
[ -f "$OUT/eval-500-depthnet-ft-system.json" ] || $PIX "${SYSTEM[@]}" eval --policy "$RUN/best.safetensors" \
  --episodes "$EVAL_EPISODES" --workers "$WORKERS" --report "$OUT/eval-500-depthnet-ft-system.json"

step "4/4 a DAgger round driven by the RGB-only system, then $STEPS2 more steps on all four stores"
LEARNER="$OUT/depthnet-learner.safetensors"
[ -f "$LEARNER" ] || $PYTHON -c "import sys; from pixnav_cli.policy.checkpoint import export_checkpoint as e
print(e(sys.argv[1], sys.argv[2], **{'model.runner.walk_from_depth': True, 'model.runner.stop_handover_fraction': 0.5,
                                     'model.runner.walk_bump_stop': 3}))" "$RUN/best.safetensors" "$LEARNER"
$PIX --config $CFG gen --relabel-with "$LEARNER" --beta 0.3 --seed 4004 --episodes "$DAGGER" --workers "$WORKERS" \
  --out "$OUT/dagger-depthnet.zarr" --resume
RUN2="$OUT/depthnet-dagger"
if ! trained "$RUN2" "$STEPS2"; then
  if [ -f "$RUN2/last.safetensors" ]; then
    $PIX train --out "$RUN2" --resume "${STORES[@]}" --data "$OUT/dagger-depthnet.zarr"
  else
    mkdir -p "$RUN2"  # the estimated planes of the first three stores are computed already: share them
    [ -e "$RUN2/depth-labels" ] || ln -s "$(cd "$RUN" && pwd -P)/depth-labels" "$RUN2/depth-labels"
    $PIX --config $CFG --set model.dead_reckoning=true --set model.runner.stop_ahead_steps=2 --set model.runner.handover_after=8 \
      --set train.init_from="$RUN/best.safetensors" --set train.warmup_steps=50 --set train.lr=0.001 \
      --set model.depth_input=true --set model.runner.depth_estimator="$(cd "$(dirname "$EST")" && pwd -P)/$(basename "$EST")" \
      train --out "$RUN2" --steps "$STEPS2" --force "${STORES[@]}" --data "$OUT/dagger-depthnet.zarr"
  fi
fi
[ -f "$OUT/eval-500-depthnet-dagger-system.json" ] || $PIX "${SYSTEM[@]}" eval --policy "$RUN2/best.safetensors" \
  --episodes "$EVAL_EPISODES" --workers "$WORKERS" --report "$OUT/eval-500-depthnet-dagger-system.json"
echo "done: $OUT/eval-500-depthnet-*.json"
