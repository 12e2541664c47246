"""`make pretrained` (scripts/pretrained.sh) end to end at toy sizes: every stage runs, a recipe killed in the
middle continues where it stopped when rerun (finished stages are not redone), and the packaged file is a
policy `eval` loads, with the runner options the script sets."""

import json
import os
import signal
import subprocess
import sys
import time
from pathlib import Path

import pytest

from pixnav_cli.data.store import TrajectoryStore
from pixnav_cli.policy.checkpoint import read_header

ROOT = Path(__file__).resolve().parents[2]
SIZES = {"EPISODES": 16, "VAL_EPISODES": 6, "BC_STEPS": 3, "DAGGER": 4, "DAGGER3": 4, "FT1_STEPS": 2, "FT_STEPS": 2,
         "EVAL_EPISODES": 2, "WORKERS": 1}


def _env(out: Path) -> dict:
    bin_ = Path(sys.executable).parent
    return {**os.environ, **{k: str(v) for k, v in SIZES.items()}, "PRETRAINED_OUT": str(out),
            "PIX": str(bin_ / "pixnav"), "PYTHON": sys.executable, "OMP_NUM_THREADS": "1"}


@pytest.mark.slow
def test_the_recipe_runs_and_resumes_after_a_kill(tmp_path):
    out = tmp_path / "out"
    script = [str(ROOT / "scripts" / "pretrained.sh")]
    log = tmp_path / "first.log"
    with log.open("w") as f:  # a file, not a pipe nobody reads while the recipe runs
        proc = subprocess.Popen(["bash", *script], env=_env(out), start_new_session=True, stdout=f, stderr=f)
    deadline = time.monotonic() + 300
    while not (out / "dagger1.zarr").exists() and proc.poll() is None and time.monotonic() < deadline:
        time.sleep(0.1)
    running = proc.poll() is None
    if running:
        # the whole recipe, its pixnav gen and the gen's workers, as a session's end does; wherever in DAgger
        # round 1 it lands (an empty folder, half-made arrays, episodes not yet committed), the rerun goes on
        os.killpg(proc.pid, signal.SIGKILL)
    proc.wait()
    assert running and (out / "dagger1.zarr").exists(), f"not killed in DAgger round 1:\n{log.read_text()[-3000:]}"
    bc_done = (out / "bc" / "last.json").stat().st_mtime_ns

    res = subprocess.run(["bash", *script], env=_env(out), capture_output=True, text=True, timeout=600)
    assert res.returncode == 0, res.stderr[-3000:]
    assert (out / "bc" / "last.json").stat().st_mtime_ns == bc_done  # finished stages are skipped
    for store, n in [("train", SIZES["EPISODES"]), ("val", SIZES["VAL_EPISODES"]), ("dagger1", SIZES["DAGGER"]),
                     ("dagger2", SIZES["DAGGER"]), ("dagger3", SIZES["DAGGER3"])]:
        assert TrajectoryStore.open(out / f"{store}.zarr").num_episodes == n, store  # none lost, none twice
    cfg, meta = read_header(out / "pretrained.safetensors")
    assert (cfg.model.runner.stop_ahead_steps, cfg.model.runner.handover_after) == (2, 8)
    assert cfg.model.dead_reckoning and cfg.model.early_fusion
    for policy in ("pretrained", "heuristic"):
        report = json.loads((out / f"eval-{policy}.json").read_text())
        assert report["protocol"]["split"] == "val"
        assert [lv["episodes"] for lv in report["levels"].values()] == [SIZES["EVAL_EPISODES"]] * 2


@pytest.mark.slow
def test_the_gpu_recipe_runs_in_its_budgets_and_returns_at_most_eight_files(tmp_path):
    """scripts/pretrained-gpu.sh, here on the CPU with seconds for budgets and an empty kit (this venv has
    every package): the stages chain, the probes size the runs, and what comes back fits a device call."""
    out, kit = tmp_path / "out", tmp_path / "kit"
    kit.mkdir()
    budgets = {"GEN_S": 12, "BC_S": 4, "DAGGER_S": 8, "FT_S": 4, "VAL_EPISODES": 6, "EVAL_EPISODES": 2, "WORKERS": 1,
               "MIN_STEPS": 3,
               "PROBE_STEPS": 30}
    env = {**os.environ, **{k: str(v) for k, v in budgets.items()}, "OUT": str(out), "GPU_WORK": str(tmp_path / "work"),
           "KIT": str(kit), "PY": sys.executable}
    res = subprocess.run(["bash", str(ROOT / "scripts" / "pretrained-gpu.sh")], env=env, capture_output=True, text=True,
                         timeout=900)
    assert res.returncode == 0, res.stdout[-3000:] + res.stderr[-3000:]
    files = sorted(p.name for p in out.iterdir())
    assert len(files) <= 8 and {"pretrained.safetensors", "eval-pretrained.json", "eval-heuristic.json", "run.log"} <= set(files)
    cfg, _ = read_header(out / "pretrained.safetensors")
    assert (cfg.model.runner.stop_ahead_steps, cfg.model.runner.handover_after) == (2, 8) and cfg.model.early_fusion
    assert json.loads((out / "train-store.json").read_text())["episodes"] > 0
    assert json.loads((out / "dagger-store.json").read_text())["episodes"] > 0
    assert TrajectoryStore.open(tmp_path / "work" / "dagger1.zarr").attrs["relabel"]  # driven by the BC model
    assert "training works with" in (out / "run.log").read_text()
