#!/usr/bin/env bash
# Reproduce the shipped `pretrained` skill from nothing (docs/policy.md, "Model card"): expert data with
# camera randomisation, behaviour cloning, one DAgger round, fine-tuning, and the evaluation on val.
# Every stage resumes: rerun the same command after an interruption and it continues where it stopped
# (a store with `gen --resume`, a run with `train --resume`); finished stages are skipped.
# Sizes can be changed through the environment (the defaults are the shipped run's).
set -euo pipefail
cd "$(dirname "$0")/.."
PIX=${PIX:-.venv/bin/pixnav}
OUT=${PRETRAINED_OUT:-pretrained-out}
CFG=configs/pretrained.yaml
EPISODES=${EPISODES:-12000}       # expert episodes
BC_STEPS=${BC_STEPS:-3000}        # behaviour-cloning steps
DAGGER=${DAGGER:-2000}            # DAgger episodes driven by the BC model
BETA=${BETA:-0.3}                 # chance a DAgger step executes the expert's action
FT_STEPS=${FT_STEPS:-800}         # fine-tuning steps on expert + DAgger data
WORKERS=${WORKERS:-2}
export OMP_NUM_THREADS=${OMP_NUM_THREADS:-2}
mkdir -p "$OUT"
step() { printf '\n\033[1m== %s\033[0m\n' "$*" >&2; }

train() {  # train RUN_DIR STEPS [pixnav train args...]: start the run, or resume it if it was interrupted
  local run=$1 steps=$2; shift 2
  if [ -f "$run/last.json" ] && .venv/bin/python -c "import json,sys; sys.exit(json.load(open('$run/last.json'))['meta']['step'] < $steps)"; then
    return  # finished
  fi
  if [ -f "$run/last.safetensors" ]; then
    $PIX train --out "$run" --resume "$@"
  else
    $PIX --config $CFG "${SETS[@]}" train --out "$run" --steps "$steps" --force "$@"
  fi
}

step "1/5 expert data: $EPISODES train episodes (random camera heights and FOVs) + 300 val episodes"
$PIX --config $CFG gen --episodes "$EPISODES" --workers "$WORKERS" --out "$OUT/train.zarr" --resume
$PIX gen --split val --seed 1 --episodes 300 --workers "$WORKERS" --out "$OUT/val.zarr" --resume

step "2/5 behaviour cloning: $BC_STEPS steps"
SETS=()
train "$OUT/bc" "$BC_STEPS" --data "$OUT/train.zarr" --val "$OUT/val.zarr"

step "3/5 DAgger: the BC model drives $DAGGER episodes, the expert labels every state it visits"
$PIX --config $CFG gen --relabel-with "$OUT/bc/best.safetensors" --beta "$BETA" --seed 1000 --episodes "$DAGGER" \
  --workers "$WORKERS" --out "$OUT/dagger1.zarr" --resume

step "4/5 fine-tune on expert + DAgger data: $FT_STEPS steps"
SETS=(--set "train.init_from=$OUT/bc/best.safetensors" --set train.warmup_steps=50 --set train.lr=0.001)
train "$OUT/ft1" "$FT_STEPS" --data "$OUT/train.zarr" --data "$OUT/dagger1.zarr" --val "$OUT/val.zarr"

step "5/5 evaluate on val (strict, 100 episodes per level): the model, the BC model before DAgger, the heuristic"
evaluate() {  # evaluate POLICY REPORT: skipped when the report exists
  [ -f "$2" ] || $PIX eval --policy "$1" --episodes 100 --workers "$WORKERS" --report "$2"
}
evaluate "$OUT/ft1/best.safetensors" "$OUT/eval-pretrained.json"
evaluate "$OUT/bc/best.safetensors" "$OUT/eval-bc.json"
evaluate heuristic "$OUT/eval-heuristic.json"
echo "the model: $OUT/ft1/best.safetensors (ship it as src/pixnav_cli/assets/pretrained.safetensors)"
