#!/usr/bin/env bash
# The main job on a small default: look at a house, generate a small dataset, train a tiny policy,
# evaluate it next to the expert and heuristic baselines, and plan offline in a simulated house.
# Takes ~3-5 minutes on a 2-core laptop (after setup). Outputs land in $DEMO_OUT (default demo-out/).
set -euo pipefail
cd "$(dirname "$0")/.."
PIX=.venv/bin/pixnav
OUT=${DEMO_OUT:-demo-out}
mkdir -p "$OUT"
step() { printf '\n\033[1m== %s\033[0m\n' "$*"; }

step "1/6 a procedural house: $OUT/house7/"
$PIX scene --seed 7 --out "$OUT/house7" --views 3

step "2/6 expert trajectories (200 train + 40 val episodes)"
$PIX gen --episodes 200 --out "$OUT/train.zarr" --force
$PIX gen --episodes 40 --split val --seed 1 --out "$OUT/val.zarr" --force
$PIX data verify "$OUT/train.zarr"
$PIX data show "$OUT/train.zarr" --episode 0 --out "$OUT/episode0.png"

step "3/6 train a tiny PixNav policy"
$PIX train --data "$OUT/train.zarr" --val "$OUT/val.zarr" --preset tiny --steps 300 --out "$OUT/run" --force

step "4/6 evaluate: the shipped pretrained skill and the demo's tiny policy vs expert and heuristic (strict, 20 episodes per level)"
shipped=$(.venv/bin/python -c "from pixnav_cli.policy.checkpoint import pretrained_path as p; print('pretrained' if p('pretrained') else '')")
[ -n "$shipped" ] || echo "(no pretrained weights ship in this version: docs/policy.md, model card)"
for policy in $shipped "$OUT/run/last.safetensors" expert heuristic; do
  name=$(basename "$policy" .safetensors)
  html=()
  [ "$name" = last ] && html=(--html "$OUT/report")  # the demo's own policy gets a page: open report/index.html
  $PIX eval --policy "$policy" --episodes 20 --level 1-3 --level 3-5 --report "$OUT/eval_$name.json" "${html[@]}"
done
$PIX report compare "$OUT/eval_last.json" "$OUT/eval_heuristic.json" --html "$OUT/compare"
$PIX runs show "$OUT/run" --plot "$OUT/curves.png"

step "5/6 offline planning in a simulated house (prior planner, ground-truth perception)"
$PIX plan --sim-seed 7 --target bed --planner prior --out "$OUT/plan.png" --json > "$OUT/plan.json"
# the same on camera images with no server: the shipped learned perception and the prior planner (one note says so)
$PIX plan "$OUT/house7/view_0_rgb.png" --target bed --out "$OUT/plan-images.png" --json > "$OUT/plan-images.json"

step "6/6 done"
echo "outputs in $OUT/: house7/topdown.png, episode0.png, run/, eval_*.json, plan.png, plan-images.png, curves.png"
echo "the evaluation report: $(cd "$OUT" && pwd)/report/index.html (open it in a browser; no server needed)"
echo "tiny policy vs heuristic, episode by episode: $(cd "$OUT" && pwd)/compare/index.html"
echo "the 300-step tiny run is a pipeline check, not a result; the shipped skill is 'pretrained' (docs/policy.md)"
