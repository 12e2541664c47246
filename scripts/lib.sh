# Sourced by the pipeline scripts (pretrained.sh, levers.sh, rgbd-system.sh): strict mode, the repository root as
# the working directory, the tools, one torch thread per process, a stage heading, and the "already trained" test.
set -euo pipefail
cd "$(dirname "${BASH_SOURCE[0]}")/.."
PIX=${PIX:-.venv/bin/pixnav}
PYTHON=${PYTHON:-.venv/bin/python}
export OMP_NUM_THREADS=${OMP_NUM_THREADS:-1}  # one torch thread per process: two fight over two cores
WORKERS=${WORKERS:-2}
step() { printf '\n\033[1m== %s\033[0m\n' "$*" >&2; }
trained() {  # trained RUN_DIR STEPS: whether the run in RUN_DIR has written its checkpoint at step STEPS or later
  [ -f "$1/last.json" ] && "$PYTHON" -c "import json, sys; sys.exit(json.load(open(sys.argv[1]))['meta']['step'] < int(sys.argv[2]))" \
    "$1/last.json" "$2"
}
