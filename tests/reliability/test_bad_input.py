"""Bad input anywhere: one red line naming the fix, exit code 2, nothing written, refused before work."""

from __future__ import annotations

import time

import numpy as np
import pytest
import torch

from pixnav_cli.config import PixnavConfig
from pixnav_cli.data.writer import TrajectoryWriter
from tests.policy.synthetic import make_store
from tests.reliability.helpers import SMALL, assert_refused, error_line, pixnav


def one_line(res, *fragments: str) -> str:
    """A CliRunner result: exit code 2 and exactly one error line holding every fragment."""
    assert res.exit_code == 2, f"exit {res.exit_code}: {res.output[-1500:]}\n{res.exception!r}"
    assert "Traceback" not in res.output
    lines = [ln for ln in res.output.splitlines() if ln.startswith("error:")]
    assert len(lines) == 1, res.output
    for frag in fragments:
        assert frag in lines[0], f"{frag!r} not in {lines[0]!r}"
    return lines[0]


@pytest.fixture(scope="module")
def store(tmp_path_factory):
    return make_store(tmp_path_factory.mktemp("s") / "s.zarr", 6, seed=0, min_len=3, max_len=6)


# -- config values ----------------------------------------------------------------------------------------
@pytest.mark.parametrize(("setting", "fragment"), [
    ("gen.max_geodesic_m=.inf", "finite number"),
    ("camera.hfov_deg=.nan", "finite number"),
    ("gen.camera_height_range_m=[0.4,.inf]", "finite number"),
    ("gen.workers=true", "gen.workers='true'"),
    ("train.lr=false", "train.lr='false'"),
    ("robot.backend.url=ws://h:9090", "add --set robot.backend.type=... (sim, create3, ros2)"),
    ("no_such.key=1", "unknown config key"),
])
def test_bad_config_values(cli, runner, setting, fragment):
    one_line(runner.invoke(cli, ["--set", setting, "config", "show"]), fragment)


@pytest.mark.parametrize("args, fragment", [
    (["gen", "--episodes", "-1"], "gen.episodes=-1 (from --episodes)"),
    (["eval", "--level", "9-10"], "fix the value of --level"),
    (["--set", "gen.episodes=5", "gen", "--episodes", "0"], "fix the value of --episodes"),  # the flag wins over --set
    (["eval", "--task", "objectnav", "--planner", "foo", "--policy", "expert"], "unknown --planner 'foo': use one of llm, prior, random"),
    (["eval", "--task", "planner", "-n", "0"], "planner_panoramas=0 (from --episodes)"),  # a key not named like its flag
    (["plan", "--sim-seed", "-5", "--target", "bed", "--planner", "prior"], "fix the value of --sim-seed"),
])
def test_a_bad_flag_value_names_the_flag_not_a_set_that_it_would_override(cli, runner, args, fragment, tmp_path):
    line = one_line(runner.invoke(cli, [*args, "--out", str(tmp_path / "x.zarr")] if "gen" in args else args), fragment)
    assert "--set" not in line
    assert not (tmp_path / "x.zarr").exists()


def test_config_folder_instead_of_file(cli, runner, tmp_path):
    one_line(runner.invoke(cli, ["--config", str(tmp_path), "config", "show"]), "is a folder: give a YAML file")


# -- outputs that cannot be written -------------------------------------------------------------------------
def test_scene_out_is_a_file(cli, runner, tmp_path):
    f = tmp_path / "afile.txt"
    f.write_text("keep me")
    one_line(runner.invoke(cli, ["scene", "--out", str(f)]), "is a file, not a folder")
    assert f.read_text() == "keep me"


def test_eval_report_under_a_file_is_refused_before_any_episode(cli, runner, tmp_path):
    (tmp_path / "afile").write_text("x")
    t0 = time.monotonic()
    one_line(runner.invoke(cli, ["eval", "--policy", "heuristic", "-n", "50", "--report", str(tmp_path / "afile" / "r.json")]),
             "--report", "which is a file")
    assert time.monotonic() - t0 < 20  # no episode ran


def test_sweep_grid_checked_before_the_baseline(cli, runner, tmp_path):
    t0 = time.monotonic()
    one_line(runner.invoke(cli, ["sweep-camera", "--policy", "heuristic", "-n", "50", "--height", "0.48", "--height", "0",
                                 "--report", str(tmp_path / "s.json")]), "bad --height 0", "> 0.05")
    assert time.monotonic() - t0 < 20 and not (tmp_path / "s.json").exists()


# -- stores and runs ---------------------------------------------------------------------------------------
def test_info_of_an_empty_store(cli, runner, tmp_path):
    TrajectoryWriter.create(tmp_path / "e.zarr", PixnavConfig(), split="train").close()
    res = runner.invoke(cli, ["data", "info", str(tmp_path / "e.zarr")])
    assert res.exit_code == 0 and "no frames yet" in res.output and "kB/frame" not in res.output


def test_train_with_an_empty_val_store_is_refused_before_the_first_step(cli, runner, store, tmp_path):
    TrajectoryWriter.create(tmp_path / "empty.zarr", PixnavConfig(), split="val").close()
    one_line(runner.invoke(cli, ["train", "--data", str(store), "--val", str(tmp_path / "empty.zarr"), "--preset", "tiny",
                                 "--steps", "3", "--out", str(tmp_path / "run")]), "holds no episodes")
    assert not (tmp_path / "run" / "metrics.jsonl").exists()


@pytest.fixture
def run(cli, runner, store, tmp_path):
    """A finished 2-step tiny run to resume."""
    out = tmp_path / "run"
    res = runner.invoke(cli, ["--set", "train.checkpoint_interval=1", "train", "--data", str(store), "--preset", "tiny",
                              "--steps", "2", "--batch-size", "2", "--out", str(out)])
    assert res.exit_code == 0, res.output
    return out


def test_resume_with_a_truncated_training_state(cli, runner, store, run):
    state = run / "last.optim.pt"
    state.write_bytes(state.read_bytes()[:100])
    one_line(runner.invoke(cli, ["train", "--data", str(store), "--out", str(run), "--resume", "--steps", "4"]),
             "last.optim.pt is damaged", "--force")


def test_resume_with_the_training_state_of_another_preset(cli, runner, store, run, tmp_path):
    other = tmp_path / "small"
    res = runner.invoke(cli, ["--set", "model.d_model=64", "--set", "model.n_head=2", "train", "--data", str(store), "--preset",
                              "tiny", "--steps", "1", "--batch-size", "2", "--out", str(other)])
    assert res.exit_code == 0, res.output
    (run / "last.optim.pt").write_bytes((other / "last.optim.pt").read_bytes())
    one_line(runner.invoke(cli, ["train", "--data", str(store), "--out", str(run), "--resume", "--steps", "4"]),
             "training state of another model")


def test_resume_refuses_flags_it_would_ignore(cli, runner, store, run):
    one_line(runner.invoke(cli, ["train", "--data", str(store), "--out", str(run), "--resume", "--preset", "small"]),
             "--preset cannot change it")
    one_line(runner.invoke(cli, ["--set", "train.lr=0.1", "train", "--data", str(store), "--out", str(run), "--resume"]),
             "--set cannot change it")
    one_line(runner.invoke(cli, ["train", "--data", str(store), "--out", str(run), "--resume", "--force"]),
             "--resume and --force contradict")


def test_a_truncated_training_state_loads_nothing(tmp_path):
    """The weights travel with the optimizer in last.optim.pt, loaded with weights_only (no code runs)."""
    from pixnav_cli.policy.train import save_training_state

    model = torch.nn.Linear(2, 2)
    opt = torch.optim.AdamW(model.parameters())
    sched = torch.optim.lr_scheduler.LambdaLR(opt, lambda s: 1.0)
    save_training_state(tmp_path / "last", model, opt, sched, 7, 1.5, {"loss": 1.0})
    state = torch.load(tmp_path / "last.optim.pt", weights_only=True)
    assert state["step"] == 7 and set(state["model"]) == {"weight", "bias"}
    np.testing.assert_array_equal(state["model"]["weight"].numpy(), model.weight.detach().numpy())


# -- planner and robot inputs -----------------------------------------------------------------------------
def test_unknown_target_refused_where_only_ground_truth_reads_it(cli, runner):
    one_line(runner.invoke(cli, ["plan", "--sim-seed", "0", "--target", "spaceship", "--planner", "prior"]),
             "unknown target 'spaceship'", "bed")


def test_unknown_target_is_free_text_for_models():
    from pixnav_cli.config.planner import PlannerConfig
    from pixnav_cli.planner.pipeline import check_target

    assert "free text" in check_target("red mug", PlannerConfig(), "images")
    assert check_target("tv monitor", PlannerConfig(), "images") is None


def test_dry_run_replays_a_video_without_the_robot(tmp_path, store):
    """`drive --robot ros2|create3 --dry-run` with a video needs no robot, SDK or network."""
    import cv2

    from pixnav_cli.policy.checkpoint import save_checkpoint
    from pixnav_cli.policy.model import PixNavPolicy, PixNavSizes

    cfg = PixnavConfig.model_validate({"model": {"preset": "tiny"}})
    save_checkpoint(tmp_path / "m", PixNavPolicy(PixNavSizes.from_section(cfg.model)), cfg, {"step": 0})
    video = tmp_path / "walk.avi"
    w = cv2.VideoWriter(str(video), cv2.VideoWriter_fourcc(*"MJPG"), 5, (160, 120))
    for i in range(6):
        w.write(np.full((120, 160, 3), 30 * i, np.uint8))
    w.release()
    for robot in ("ros2", "create3"):
        proc = pixnav("drive", "--robot", robot, "--camera", str(video), "--policy", str(tmp_path / "m.safetensors"),
                      "--pixel", "80,60", "--dry-run", "--max-steps", "3", "--json")
        assert proc.returncode == 0, proc.stderr[-1500:]
        assert '"dry_run": true' in proc.stdout


def test_gen_with_more_workers_than_work_finishes(tmp_path):
    """Many workers for two episodes: a hang in pool shutdown used to keep this from returning."""
    proc = pixnav("gen", "--episodes", "2", "--workers", "6", "--out", str(tmp_path / "s.zarr"), sets=SMALL, timeout=240)
    assert proc.returncode == 0, proc.stderr[-1500:]


def test_gen_bad_out_is_one_line(tmp_path):
    (tmp_path / "afile").write_text("x")
    assert_refused(pixnav("gen", "--episodes", "1", "--out", str(tmp_path / "afile"), sets=SMALL), "already exists")
    line = error_line(pixnav("gen", "--episodes", "1", "--out", str(tmp_path / "afile" / "x.zarr"), sets=SMALL))
    assert "is a file, not a directory" in line
