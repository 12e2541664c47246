#!/usr/bin/env bash
# The main job on a small default. Grows as commands land.
set -euo pipefail
cd "$(dirname "$0")/.."
PIX=.venv/bin/pixnav
OUT=${DEMO_OUT:-demo-out}
mkdir -p "$OUT"
$PIX config show > "$OUT/config.yaml"
echo "demo outputs in $OUT/"
