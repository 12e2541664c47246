"""Camera sweep: the grid, the rendering really changes, and the command's table, JSON and PNG."""

import json
import re
import sys

import numpy as np

from pixnav_cli.evaluation.episode_set import EpisodeSlot, sample_slot
from pixnav_cli.evaluation.harness import WorldCache
from pixnav_cli.evaluation.sweep import camera_grid, relative_change
from tests.evaluation.conftest import small_cfg
from tests.reliability.helpers import ctrl_c_as_a_terminal_delivers_it


def test_default_grid_is_the_papers_table_2():
    grid = camera_grid(small_cfg())
    assert [(c.height_m, c.hfov_deg) for c in grid] == [(0.88, 79), (0.48, 79), (1.28, 79), (0.88, 60), (0.88, 100)]
    assert [c.baseline for c in grid] == [True, False, False, False, False]
    custom = camera_grid(small_cfg(), heights=[0.48, 0.88], hfovs=[])
    assert [(c.height_m, c.hfov_deg) for c in custom] == [(0.88, 79), (0.48, 79)]  # the baseline is not repeated


def test_relative_change():
    assert relative_change(0.3, 0.6) == -0.5
    assert relative_change(0.3, 0.0) is None and relative_change(None, 0.5) is None


def test_sweeping_the_camera_changes_the_rendered_images_but_not_the_start():
    from pixnav_cli.config import with_overrides

    base = small_cfg()
    firsts, specs = [], []
    for flags in ({}, {"camera.height_m": 0.48}, {"camera.hfov_deg": 100.0}):
        cfg = with_overrides(base, **flags)
        world, spec, first, attempts = sample_slot(cfg, EpisodeSlot("1-3", 0), WorldCache(cfg))
        assert world.cfg.camera.height_m == cfg.camera.height_m
        firsts.append(first.rgb)
        specs.append(spec)
        # the same pose rendered again with this camera gives this camera's image
        assert (world.render(semantic=False, pose=spec.start).rgb == first.rgb).all()
    assert specs[0].start == specs[1].start == specs[2].start and specs[0].house_index == specs[1].house_index
    for i in range(3):
        for j in range(i + 1, 3):
            diff = np.abs(firsts[i].astype(int) - firsts[j].astype(int)).mean()
            assert diff > 5.0, (i, j, diff)


def test_sweep_camera_command_writes_table_json_and_plot(runner, cli, tmp_path):
    import cv2

    report, plot = tmp_path / "sweep.json", tmp_path / "sweep.png"
    result = runner.invoke(cli, ["sweep-camera", "--policy", "random", "--height", "0.48", "--episodes", "2",
                                 "--level", "1-3", "--houses", "2", "--max-steps", "12", "--report", str(report),
                                 "--plot", str(plot)])
    assert result.exit_code == 0, result.output
    assert "0.48" in result.stdout and "0.88" in result.stdout and "SR %" in result.stdout
    assert re.search(r"[+-]\d+%", result.stdout)  # the variation's change from the baseline
    data = json.loads(report.read_text())
    assert data["format"] == "pixnav-sweep" and data["policy"]["name"] == "random"
    assert data["complete"] is True and data["cameras_finished"] == data["cameras_planned"]
    cams = data["cameras"]
    assert [(c["height_m"], c["hfov_deg"], c["baseline"]) for c in cams] == [(0.88, 79.0, True), (0.48, 79.0, False)]
    assert len(cams[1]["episodes"]) == 2 and cams[0]["levels"]["1-3"]["episodes"] == 2
    assert set(cams[1]["relative_to_baseline"]["1-3"]) == {"sr", "spl", "dtg_m"}
    assert cams[0]["relative_to_baseline"]["1-3"]["dtg_m"] == 0.0
    # goal pixels are drawn in each camera's own first frame; starts are shared
    assert cams[0]["episodes"][0]["spec"]["start"] == cams[1]["episodes"][0]["spec"]["start"]
    img = cv2.imread(str(plot))
    assert img is not None and img.shape[0] > 200 and img.shape[1] > 1000
    assert data["protocol"]["max_steps"] == 12 and "camera" not in data["protocol"]


def test_an_unknown_policy_is_refused_before_any_house_is_built(cli, runner, tmp_path):
    res = runner.invoke(cli, ["sweep-camera", "--policy", "no-such-weights", "--height", "0.48",
                              "--report", str(tmp_path / "s.json"), "--plot", str(tmp_path / "s.png")])
    assert res.exit_code == 2 and "unknown policy 'no-such-weights'" in res.output
    assert "cameras:" not in res.output and not (tmp_path / "s.json").exists()


def test_sweep_camera_without_a_policy_flag_runs_the_shipped_skill(runner, cli, tmp_path, monkeypatch):
    monkeypatch.chdir(tmp_path)  # as typed: the report and plot land in the working directory
    result = runner.invoke(cli, ["sweep-camera", "--height", "0.48", "--episodes", "1", "--level", "1-3",
                                 "--houses", "1", "--max-steps", "6"])
    assert result.exit_code == 0, result.output
    data = json.loads((tmp_path / "sweep.json").read_text())
    assert data["policy"]["name"] == "pretrained" and data["policy"]["kind"] == "checkpoint"
    assert data["policy"]["runner_options"]["stop_ahead_steps"] == 2 and (tmp_path / "sweep.png").is_file()


SMALL_SWEEP = ["sweep-camera", "--policy", "random", "--height", "0.48", "--episodes", "2", "--level", "1-3",
               "--houses", "2", "--max-steps", "12"]


def test_the_plan_line_estimates_from_the_measured_rate():
    from pixnav_cli.config import with_overrides
    from pixnav_cli.evaluation.sweep import sweep_plan

    cfg = with_overrides(small_cfg(), **{"eval.episodes": 500, "eval.levels": ["1-3", "3-5"], "eval.workers": 2})
    assert sweep_plan(cfg, camera_grid(cfg, heights=[0.48])) == \
        "2 cameras x 2 levels x 500 episodes = 2,000 episodes, about 10 min at 2 workers"
    one = with_overrides(cfg, **{"eval.workers": 1, "eval.episodes": 1, "eval.levels": ["1-3"]})
    assert sweep_plan(one, camera_grid(one)) == "5 cameras x 1 level x 1 episode = 5 episodes, about 3 s at 1 worker"
    ray = with_overrides(cfg, **{"executor.kind": "ray"})
    assert sweep_plan(ray, camera_grid(ray, heights=[0.48])) == "2 cameras x 2 levels x 500 episodes = 2,000 episodes"


def test_an_interrupted_sweep_keeps_the_cameras_it_finished(runner, cli, tmp_path, monkeypatch):
    """The plan is printed before any episode; the first camera's report and plot are on disk while the second
    runs; Ctrl-C there (KeyboardInterrupt from its evaluation) exits 130 with one line, and both files stay
    valid, holding the baseline, "complete": false."""
    import cv2

    from pixnav_cli.evaluation import sweep as sweep_lib

    report, plot = tmp_path / "sweep.json", tmp_path / "sweep.png"
    real, calls, seen = sweep_lib.evaluate, [], {}

    def evaluate(cfg, policy_name, progress=None):
        calls.append(cfg.camera.height_m)
        sys.stderr.write("EVALUATING\n")
        if len(calls) == 2:
            seen["report"], seen["plot"] = json.loads(report.read_text()), cv2.imread(str(plot))
            raise KeyboardInterrupt
        return real(cfg, policy_name, progress=progress)

    monkeypatch.setattr(sweep_lib, "evaluate", evaluate)
    result = runner.invoke(cli, [*SMALL_SWEEP, "--report", str(report), "--plot", str(plot)])
    assert result.exit_code == 130, result.output
    err = result.stderr
    plan = "plan: 2 cameras x 1 level x 2 episodes = 4 episodes, about 2 s at 1 worker"
    assert plan in err and err.index(plan) < err.index("EVALUATING")
    assert calls == [0.88, 0.48]
    assert seen["report"]["complete"] is False and seen["plot"] is not None  # written as the first camera finished
    stop = [ln for ln in err.splitlines() if ln.startswith("stopped by Ctrl-C")]
    assert stop == [f"stopped by Ctrl-C: rerun the command for the whole sweep ({report} and {plot} keep the 1 of 2 "
                    "cameras that finished: 0.88 m / 79 deg)"], err
    data = json.loads(report.read_text())
    assert data["complete"] is False and data["cameras_finished"] == ["0.88 m / 79 deg"]
    assert data["cameras_planned"] == ["0.88 m / 79 deg", "0.48 m / 79 deg"]
    assert [c["baseline"] for c in data["cameras"]] == [True] and len(data["cameras"][0]["episodes"]) == 2
    img = cv2.imread(str(plot))
    assert img is not None and img.shape[1] > 1000
    assert not list(tmp_path.glob(".*tmp"))  # no temporary file left beside them


def test_the_sweep_bar_shows_its_whole_total_at_80_columns():
    """The numbers keep their digits in an 80-column terminal; a long description gives way instead."""
    import io

    from rich.console import Console

    from pixnav_cli.cli.progress import eval_progress
    from pixnav_cli.evaluation.harness import EvalProgress

    for description in ("sweep", "sweep runs/paper/best/checkpoint-with-a-long-name.safetensors"):
        buf = io.StringIO()
        with eval_progress(Console(file=buf, width=80), description, 2000) as update:
            update(EvalProgress(561, 2000, 250, 179.0))
        line = buf.getvalue().splitlines()[-1]
        assert "561/2000 " in line and "3.13 ep/s" in line and "SR so far 45%" in line and line.endswith(":--"), line
        assert len(line) <= 80


def test_a_real_ctrl_c_during_the_second_camera_exits_130_and_keeps_the_first(tmp_path):
    """A real SIGINT to a `pixnav sweep-camera` process, sent once the first camera's report is on disk."""
    import os
    import signal
    import subprocess
    import time

    report, plot = tmp_path / "sweep.json", tmp_path / "sweep.png"
    cmd = [sys.executable, "-m", "pixnav_cli", *SMALL_SWEEP, "--episodes", "20", "--max-steps", "30",
           "--report", str(report), "--plot", str(plot)]
    env = {**os.environ, "OMP_NUM_THREADS": "1", "COLUMNS": "200", "NO_COLOR": "1"}
    with ctrl_c_as_a_terminal_delivers_it():
        proc = subprocess.Popen(cmd, stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True, env=env)
    try:
        deadline = time.time() + 180
        while not report.exists() and proc.poll() is None and time.time() < deadline:
            time.sleep(0.02)
        proc.send_signal(signal.SIGINT)
        _, err = proc.communicate(timeout=60)
    finally:
        proc.kill()
    assert proc.returncode == 130, err[-2000:]
    assert "Traceback" not in err
    assert [ln for ln in err.splitlines() if ln.startswith("stopped by Ctrl-C: rerun the command for the whole sweep")], err
    data = json.loads(report.read_text())
    assert data["complete"] is False and data["cameras_finished"] == ["0.88 m / 79 deg"]
    assert len(data["cameras"][0]["episodes"]) == 20
