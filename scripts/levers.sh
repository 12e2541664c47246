#!/usr/bin/env bash
# Issue #29's levers, one at a time, each measured on val against the same control (docs/results.md, "Levers").
# Every variant fine-tunes the shipped weights for $STEPS steps on the same stores (an expert store with the
# recipe's camera ranges and one DAgger round driven by the shipped skill), with the shipped runner options;
# the control is that fine-tuning with no lever, so a lever's effect is not confused with more data. Then a
# strict val evaluation on the 500 episodes per level of the shipped file's own report
# (docs/results/eval-500-pretrained.json), and the expert on the same episodes for scripts/stop-steps.py.
#   scripts/levers.sh                 # every variant below, in order
#   VARIANTS="control metric" scripts/levers.sh
# `stopmodule` is not a fine-tuning: it trains a Stop module (scripts/stop_module.py) on the same stores and
# evaluates the shipped weights with model.runner.stop_module; compare it with the shipped file's own report.
# Resumable like make pretrained: rerun it and finished stages are skipped. One thread per process.
source "$(dirname "$0")/lib.sh"
OUT=${LEVER_OUT:-lever-out}
CFG=configs/pretrained.yaml
EPISODES=${EPISODES:-8000}
DAGGER=${DAGGER:-2000}
STEPS=${STEPS:-1000}
EVAL_EPISODES=${EVAL_EPISODES:-500}
VARIANTS=${VARIANTS:-control metric offsets shift res96 stopmodule between depth rgbd wrongstop}
mkdir -p "$OUT"
SHIPPED=(--set model.dead_reckoning=true --set model.runner.stop_ahead_steps=2 --set model.runner.handover_after=8)
FT=(--set train.init_from=pretrained --set train.warmup_steps=50 --set train.lr=0.001)

lever() {  # lever NAME: the --set arguments of one variant (all not in the paper)
  case $1 in
    control) ;;
    metric) echo "--set model.metric_heads=true" ;;        # range and bearing heads from simulator truth
    offsets) echo "--set train.position_offsets=true" ;;   # the step-index shortcut removed
    shift) echo "--set train.random_shift=0.06" ;;         # DrQ/RAD random shift, labels moved alike
    res96) echo "--set model.input_width=96 --set model.input_height=72" ;;  # frames seen at 96x72, not the preset's 64x48
    between) echo "--set model.action_between_frames=true" ;;  # auxiliary: the action between two frames (bumps apart)
    depth) echo "--set model.depth_head=true" ;;           # auxiliary: coarse log depth from the encoder's stride-8 map
    rgbd) echo "--set model.depth_input=true" ;;           # depth as a fourth input plane (a robot with a depth camera)
    wrongstop) echo "--set train.wrong_stop_weight=20" ;;  # the DAgger "not here" labels after a learner's wrong Stop x20
    *) echo "unknown variant $1: use control, metric, offsets, shift, res96, between, depth, rgbd, wrongstop or stopmodule" >&2; exit 2 ;;
  esac
}
train() {  # train RUN_DIR [--set ...]: start the fine-tuning, or resume it
  local run=$1; shift
  if trained "$run" "$STEPS"; then
    return
  fi
  if [ -f "$run/last.safetensors" ]; then
    $PIX train --out "$run" --resume --data "$OUT/train.zarr" --data "$OUT/dagger.zarr" --val "$OUT/val.zarr"
  else
    $PIX --config $CFG "${SHIPPED[@]}" "${FT[@]}" "$@" train --out "$run" --steps "$STEPS" --force \
      --data "$OUT/train.zarr" --data "$OUT/dagger.zarr" --val "$OUT/val.zarr"
  fi
}
evaluate() {  # evaluate POLICY REPORT [--set ...]: skipped when the report exists
  local policy=$1 report=$2; shift 2
  [ -f "$report" ] || $PIX "$@" eval --policy "$policy" --episodes "$EVAL_EPISODES" --workers "$WORKERS" --report "$report"
}

step "data: $EPISODES expert episodes (the recipe's camera ranges), a val store, a DAgger round of $DAGGER driven by the shipped skill"
$PIX --config $CFG gen --episodes "$EPISODES" --workers "$WORKERS" --out "$OUT/train.zarr" --resume
$PIX gen --split val --seed 1 --episodes 300 --workers "$WORKERS" --out "$OUT/val.zarr" --resume
$PIX --config $CFG gen --relabel-with pretrained --beta 0.3 --seed 4000 --episodes "$DAGGER" --workers "$WORKERS" \
  --out "$OUT/dagger.zarr" --resume
evaluate expert "$OUT/eval-500-expert.json"
for v in $VARIANTS; do
  if [ "$v" = stopmodule ]; then  # a separate network, not a fine-tuning: the shipped weights are evaluated with it
    step "stopmodule: train a Stop module on the same stores, then evaluate the shipped skill with model.runner.stop_module"
    $PYTHON scripts/stop_module.py "$OUT/stopmodule" --train "$OUT/train.zarr" --train "$OUT/dagger.zarr" --val "$OUT/val.zarr"
    evaluate pretrained "$OUT/eval-500-stopmodule.json" --set model.runner.stop_module="$OUT/stopmodule/best.safetensors"
    $PYTHON scripts/stop-steps.py "$OUT/eval-500-stopmodule.json" "$OUT/eval-500-expert.json" "$OUT/stop-steps-stopmodule" >/dev/null
    continue
  fi
  step "$v: fine-tune the shipped weights $STEPS steps ($(lever "$v")), then evaluate on val (strict, $EVAL_EPISODES per level)"
  # shellcheck disable=SC2046
  train "$OUT/$v" $(lever "$v")
  evaluate "$OUT/$v/best.safetensors" "$OUT/eval-500-$v.json"
  $PYTHON scripts/stop-steps.py "$OUT/eval-500-$v.json" "$OUT/eval-500-expert.json" "$OUT/stop-steps-$v" >/dev/null
done
echo "done: $OUT/eval-500-*.json"
