#!/usr/bin/env bash
# Issue #29's frozen-features lever (not in the paper; docs/results.md, "A depth estimator in front of the RGB-D
# skill"), from the lever stores of scripts/levers.sh and the RGB-D skill of scripts/rgbd-system.sh:
#   1. a depth estimator (pixnav_cli.policy.monodepth) trained on the rendered depth of the three training stores,
#      then frozen
#   2. the RGB-D system of rgbd-system.sh with its depth planes from the estimator run on each RGB frame
#      (model.runner.depth_estimator): RGB in, no depth camera; strict val evaluation, no fine-tuning
#   3. the RGB-D skill fine-tuned $STEPS more steps on the estimator's planes of the same stores (so it trains on
#      what it sees), evaluated the same way
#   LEVER_OUT=DIR scripts/rgb-depthnet.sh
# Resumable: rerun it and finished stages are skipped. One thread per process.
source "$(dirname "$0")/lib.sh"
OUT=${LEVER_OUT:-lever-out}
CFG=configs/pretrained.yaml
STEPS=${STEPS:-2000}
EST_STEPS=${EST_STEPS:-6000}
EVAL_EPISODES=${EVAL_EPISODES:-500}
SKILL="$OUT/rgbd-dagger"
EST="$OUT/depthnet/best.safetensors"
SYSTEM=(--set model.runner.walk_from_depth=true --set model.runner.stop_handover_fraction=0.5
        --set model.runner.walk_bump_stop=3 --set model.runner.walk_within_m=2.5)
STORES=(--data "$OUT/train.zarr" --data "$OUT/dagger.zarr" --data "$OUT/dagger-rgbd.zarr" --val "$OUT/val.zarr")

step "1/3 a depth estimator on the training stores' rendered depth ($EST_STEPS steps)"
[ -f "$OUT/depthnet/done.json" ] || $PYTHON scripts/depth_estimator.py "$OUT/depthnet" --train "$OUT/train.zarr" \
  --train "$OUT/dagger.zarr" --train "$OUT/dagger-rgbd.zarr" --val "$OUT/val.zarr" --steps "$EST_STEPS" \
  --depth-cache "$SKILL/depth-labels"

step "2/3 the RGB-D system with estimated depth on val (strict, $EVAL_EPISODES per level)"
[ -f "$OUT/eval-500-depthnet-system.json" ] || $PIX "${SYSTEM[@]}" --set model.runner.depth_estimator="$EST" \
  eval --policy "$SKILL/best.safetensors" --episodes "$EVAL_EPISODES" --workers "$WORKERS" \
  --report "$OUT/eval-500-depthnet-system.json"

step "3/3 the RGB-D skill fine-tuned $STEPS steps on the estimator's planes, then the same evaluation"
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
echo "done: $OUT/eval-500-depthnet-*.json"
