"""Camera sweep: the grid, the rendering really changes, and the command's table, JSON and PNG."""

import json
import re

import numpy as np

from pixnav_cli.evaluation.episode_set import EpisodeSlot, sample_slot
from pixnav_cli.evaluation.harness import WorldCache
from pixnav_cli.evaluation.sweep import camera_grid, relative_change
from tests.evaluation.conftest import small_cfg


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
