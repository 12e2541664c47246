#!/usr/bin/env bash
# Reproduce the shipped `pretrained` skill from nothing (docs/policy.md, "Model card"): expert data with
# camera randomisation, behaviour cloning, three DAgger rounds (the dead-reckoning input is added before the
# third), the evaluation on val, and the packaged file with its two runner options (Stop approach, handover).
# Every stage resumes: rerun the same command after an interruption and it continues where it stopped
# (a store with `gen --resume`, a run with `train --resume`); finished stages are skipped.
# Sizes can be changed through the environment (the defaults are the shipped run's).
source "$(dirname "$0")/lib.sh"
OUT=${PRETRAINED_OUT:-pretrained-out}
CFG=configs/pretrained.yaml
EPISODES=${EPISODES:-12000}       # expert episodes
VAL_EPISODES=${VAL_EPISODES:-300} # validation store (model selection)
BC_STEPS=${BC_STEPS:-3000}        # behaviour-cloning steps
DAGGER=${DAGGER:-2000}            # episodes of DAgger rounds 1 and 2
DAGGER3=${DAGGER3:-1500}          # episodes of DAgger round 3
BETA=${BETA:-0.3}                 # chance a DAgger step executes the expert's action
FT1_STEPS=${FT1_STEPS:-800}       # fine-tuning after round 1
FT_STEPS=${FT_STEPS:-1000}        # every later fine-tuning
STOP_AHEAD=${STOP_AHEAD:-2}       # model.runner.stop_ahead_steps of the shipped file (chosen on val)
HANDOVER=${HANDOVER:-8}           # model.runner.handover_after of the shipped file (chosen on val)
EVAL_EPISODES=${EVAL_EPISODES:-100}
SHIP=${SHIP:-$OUT/pretrained.safetensors}
mkdir -p "$OUT"

train() {  # train RUN_DIR STEPS [pixnav train args...]: start the run, or resume it if it was interrupted
  local run=$1 steps=$2; shift 2
  if trained "$run" "$steps"; then
    return  # finished
  fi
  if [ -f "$run/last.safetensors" ]; then
    $PIX train --out "$run" --resume "$@"
  else
    $PIX --config $CFG "${SETS[@]}" train --out "$run" --steps "$steps" --force "$@"
  fi
}
dagger() {  # dagger LEARNER SEED EPISODES STORE: the learner drives, the expert labels every state it visits
  $PIX --config $CFG gen --relabel-with "$1" --beta "$BETA" --seed "$2" --episodes "$3" --workers "$WORKERS" \
    --out "$4" --resume
}
finetune() {  # finetune FROM RUN_DIR STEPS [--set ...]: fine-tune FROM's weights on the stores in DATA
  local from=$1 run=$2 steps=$3; shift 3
  SETS=(--set "train.init_from=$from" --set train.warmup_steps=50 --set train.lr=0.001 "$@")
  train "$run" "$steps" "${DATA[@]}" --val "$OUT/val.zarr"
}

step "1/8 expert data: $EPISODES train episodes (random camera heights and FOVs) + $VAL_EPISODES val episodes"
$PIX --config $CFG gen --episodes "$EPISODES" --workers "$WORKERS" --out "$OUT/train.zarr" --resume
$PIX gen --split val --seed 1 --episodes "$VAL_EPISODES" --workers "$WORKERS" --out "$OUT/val.zarr" --resume

step "2/8 behaviour cloning: $BC_STEPS steps"
SETS=()
train "$OUT/bc" "$BC_STEPS" --data "$OUT/train.zarr" --val "$OUT/val.zarr"

step "3/8 DAgger round 1: the BC model drives $DAGGER episodes; fine-tune $FT1_STEPS steps on expert + round 1"
dagger "$OUT/bc/best.safetensors" 1000 "$DAGGER" "$OUT/dagger1.zarr"
DATA=(--data "$OUT/train.zarr" --data "$OUT/dagger1.zarr")
finetune "$OUT/bc/best.safetensors" "$OUT/ft1" "$FT1_STEPS"

step "4/8 DAgger round 2: the round-1 model drives $DAGGER episodes; fine-tune $FT_STEPS steps on all three stores"
dagger "$OUT/ft1/best.safetensors" 2000 "$DAGGER" "$OUT/dagger2.zarr"
DATA+=(--data "$OUT/dagger2.zarr")
finetune "$OUT/ft1/best.safetensors" "$OUT/ft2" "$FT_STEPS"

step "5/8 add the dead-reckoned goal input (model.dead_reckoning, starting at zero): $FT_STEPS steps, same stores"
finetune "$OUT/ft2/best.safetensors" "$OUT/ft3" "$FT_STEPS" --set model.dead_reckoning=true

step "6/8 DAgger round 3: that model drives $DAGGER3 episodes; fine-tune $FT_STEPS steps on all four stores"
dagger "$OUT/ft3/best.safetensors" 3000 "$DAGGER3" "$OUT/dagger3.zarr"
DATA+=(--data "$OUT/dagger3.zarr")
finetune "$OUT/ft3/best.safetensors" "$OUT/ft4" "$FT_STEPS" --set model.dead_reckoning=true

step "7/8 package: $OUT/ft4/best with model.runner.stop_ahead_steps=$STOP_AHEAD, handover_after=$HANDOVER -> $SHIP"
$PYTHON -c "import sys; from pixnav_cli.policy.checkpoint import export_checkpoint as e
print(e(sys.argv[1], sys.argv[2], **{'model.runner.stop_ahead_steps': int(sys.argv[3]),
                                     'model.runner.handover_after': int(sys.argv[4])}))" \
  "$OUT/ft4/best.safetensors" "$SHIP" "$STOP_AHEAD" "$HANDOVER"

step "8/8 evaluate on val (strict, $EVAL_EPISODES episodes per level): the packaged skill and the heuristic"
evaluate() {  # evaluate POLICY REPORT: skipped when the report exists
  [ -f "$2" ] || $PIX eval --policy "$1" --episodes "$EVAL_EPISODES" --workers "$WORKERS" --report "$2"
}
evaluate "$SHIP" "$OUT/eval-pretrained.json"
evaluate heuristic "$OUT/eval-heuristic.json"
echo "the skill: $SHIP (ship it as src/pixnav_cli/assets/pretrained.safetensors)"
