"""scripts/perception.py (`make perception`), run for real at a thousandth of its size: every frame set and
stage is made, the last stage is the result at the full stage's input size, and a rerun trains nothing."""

import json
import os
import subprocess
import sys
from pathlib import Path

from pixnav_cli.segmentation.model import read_segmenter

SCRIPT = Path(__file__).resolve().parents[1] / "scripts" / "perception.py"


def _run(out: Path) -> str:
    env = {**os.environ, "PERCEPTION_SCALE": "0.001", "OMP_NUM_THREADS": "1"}
    proc = subprocess.run([sys.executable, str(SCRIPT), str(out)], capture_output=True, text=True, env=env, timeout=900)
    assert proc.returncode == 0, proc.stderr[-3000:]
    return proc.stdout


def test_the_recipe_runs_every_stage_and_a_rerun_trains_nothing(tmp_path):
    out = tmp_path / "p"
    first = _run(out)
    assert [ln.split(":")[0] for ln in first.splitlines() if ln.startswith("== stage")] == [
        "== stage base", "== stage tune", "== stage full"]
    model, meta = read_segmenter(out / "best.safetensors")
    assert model.input_size == (160, 120) and meta["init"]["path"] == str(out / "tune" / "best.safetensors")
    report = json.loads((out / "test-report.json").read_text())
    assert report["stages"] == ["base", "tune", "full"] and report["test_split"] == "test"
    before = (out / "best.safetensors").read_bytes()
    again = _run(out)
    assert '"step"' not in again  # no training row: every stage was finished
    assert (out / "best.safetensors").read_bytes() == before
