#!/usr/bin/env bash
# Issue #29: the map walk (`--policy heuristic-map`, not in the paper; docs/results.md, "The map walk"), with the
# camera's depth and with depth estimated from RGB:
#   1. stores for a depth estimator: 4,000 expert episodes with the recipe's camera ranges, 300 val episodes,
#      1,500 DAgger episodes driven by the shipped skill (its states near obstacles)
#   2. the estimator (pixnav_cli.policy.monodepth, $EST_STEPS steps), frozen
#   3. strict evaluations, val ($EVAL_EPISODES per level) and test (100 per level, seed 0): heuristic-map with
#      the rendered depth (not RGB only) and with the estimator (RGB only)
#   MAPWALK_OUT=DIR scripts/map-walk.sh
# Resumable: rerun it and finished stages are skipped. One thread per process; about 1 h 45 min on 2 cores (the
# estimator's 15,000 steps take 44 min of one core; EST_STEPS=5000, the first estimator's, gave val 75.6 / 41.8 %).
source "$(dirname "$0")/lib.sh"
OUT=${MAPWALK_OUT:-mapwalk-out}
CFG=configs/pretrained.yaml
EST_STEPS=${EST_STEPS:-15000}
EVAL_EPISODES=${EVAL_EPISODES:-500}
EST="$OUT/depthnet/best.safetensors"
mkdir -p "$OUT"

step "1/3 stores for the depth estimator"
$PIX --config $CFG gen --episodes 4000 --workers "$WORKERS" --out "$OUT/train.zarr" --resume
$PIX gen --split val --seed 1 --episodes 300 --workers "$WORKERS" --out "$OUT/val.zarr" --resume
$PIX --config $CFG gen --relabel-with pretrained --beta 0.3 --seed 4000 --episodes 1500 --workers "$WORKERS" \
  --out "$OUT/dagger.zarr" --resume

step "2/3 the depth estimator ($EST_STEPS steps)"
[ -f "$OUT/depthnet/done.json" ] || $PYTHON scripts/depth_estimator.py "$OUT/depthnet" --train "$OUT/train.zarr" \
  --train "$OUT/dagger.zarr" --val "$OUT/val.zarr" --steps "$EST_STEPS"

step "3/3 heuristic-map on val and test, with rendered and with estimated depth"
for split in val test; do
  n=$EVAL_EPISODES; [ $split = test ] && n=100
  [ -f "$OUT/eval-$split-heuristic-map.json" ] || $PIX eval --policy heuristic-map --split $split --episodes $n \
    --workers "$WORKERS" --report "$OUT/eval-$split-heuristic-map.json"
  [ -f "$OUT/eval-$split-heuristic-map-estimated.json" ] || $PIX --set model.runner.depth_estimator="$EST" \
    eval --policy heuristic-map --split $split --episodes $n --workers "$WORKERS" \
    --report "$OUT/eval-$split-heuristic-map-estimated.json"
done
echo "done: $OUT/eval-*-heuristic-map*.json"
