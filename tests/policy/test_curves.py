"""Training curves: TensorBoard events and W&B (offline) from a real run, `pixnav runs show` on any run."""

from __future__ import annotations

import json

import numpy as np
import pytest

from pixnav_cli.errors import InputError
from pixnav_cli.policy.curves import load_run, plot_runs


def _train(cli, runner, stores, out, *extra):
    train, val = stores
    res = runner.invoke(cli, ["--set", "train.val_interval=2", "--set", "train.log_interval=1", "--set", "train.val_pictures=2",
                              "train", "--data", str(train), "--val", str(val), "--preset", "tiny", "--steps", "4",
                              "--batch-size", "4", "--out", str(out), *extra])
    assert res.exit_code == 0, res.output
    return out


def test_tensorboard_gets_every_metric_and_track_pictures(cli, runner, stores, tmp_path):
    from tensorboard.backend.event_processing.event_accumulator import EventAccumulator

    run = _train(cli, runner, stores, tmp_path / "run", "--logger", "tensorboard")
    events = EventAccumulator(str(run), size_guidance={"images": 0, "scalars": 0})
    events.Reload()
    tags = events.Tags()
    for key in ("loss", "action_ce", "action_acc", "track_px", "track_px_t0", "distance_mae", "lr", "data_wait_frac",
                "frames_per_s", "grad_norm"):
        assert f"train/{key}" in tags["scalars"], key
    for key in ("loss", "action_acc", "track_px"):
        assert f"val/{key}" in tags["scalars"], key
    assert [e.step for e in events.Scalars("train/loss")] == [1, 2, 3, 4]
    assert [e.step for e in events.Scalars("val/loss")] == [2, 4]
    assert {"val/track_episode_0", "val/track_episode_1"} <= set(tags["images"])
    img = events.Images("val/track_episode_0")[-1]
    assert img.width == 6 * 2 * 160 and img.height == 2 * 120
    # the JSON log agrees with the events
    jsonl = [json.loads(ln) for ln in (run / "metrics.jsonl").read_text().splitlines()]
    last = [r for r in jsonl if r["split"] == "train"][-1]
    assert events.Scalars("train/loss")[-1].value == pytest.approx(last["loss"], rel=1e-6)


def test_resume_drops_the_events_of_steps_it_repeats(cli, runner, stores, tmp_path):
    from tensorboard.backend.event_processing.event_accumulator import EventAccumulator

    train, val = stores
    run = _train(cli, runner, stores, tmp_path / "run", "--logger", "tensorboard")
    res = runner.invoke(cli, ["train", "--data", str(train), "--val", str(val), "--out", str(run), "--resume", "--steps", "6"])
    assert res.exit_code == 0, res.output
    events = EventAccumulator(str(run))
    events.Reload()
    assert [e.step for e in events.Scalars("train/loss")] == [1, 2, 3, 4, 5, 6]


def test_wandb_offline_run(cli, runner, stores, tmp_path, monkeypatch):
    pytest.importorskip("wandb")
    monkeypatch.setenv("WANDB_MODE", "offline")
    monkeypatch.setenv("WANDB_SILENT", "true")
    run = _train(cli, runner, stores, tmp_path / "run", "--logger", "wandb")
    offline = list((run / "wandb").glob("offline-run-*"))
    assert len(offline) == 1 and list(offline[0].glob("*.wandb"))
    assert (run / "metrics.jsonl").is_file()


def test_a_logger_asked_for_but_not_installed_is_refused_before_any_step(cli, runner, stores, tmp_path, monkeypatch):
    import importlib.util

    real = importlib.util.find_spec
    monkeypatch.setattr(importlib.util, "find_spec", lambda name, *a: None if name == "wandb" else real(name, *a))
    train, _ = stores
    res = runner.invoke(cli, ["train", "--data", str(train), "--preset", "tiny", "--steps", "2", "--out", str(tmp_path / "r"),
                              "--logger", "wandb"])
    assert res.exit_code == 2 and "pip install 'pixnav-cli[wandb]'" in res.output
    assert not (tmp_path / "r" / "metrics.jsonl").exists()


def test_runs_show_table_and_png(cli, runner, stores, tmp_path):
    a = _train(cli, runner, stores, tmp_path / "a", "--logger", "none")
    b = _train(cli, runner, stores, tmp_path / "b", "--logger", "none", "--seed", "1")
    res = runner.invoke(cli, ["runs", "show", str(a), str(b), "--plot", str(tmp_path / "c.png"), "--json"])
    assert res.exit_code == 0, res.output
    data = json.loads(res.stdout)
    assert [r["run"] for r in data["runs"]] == ["a", "b"] and data["runs"][0]["steps"] == 4
    assert data["runs"][0]["val_best_step"] in (2, 4)
    import cv2

    img = cv2.imread(str(tmp_path / "c.png"))
    assert img is not None and img.shape[1] > 1000 and img.std() > 10  # something is drawn


def test_load_run_refuses_what_is_not_a_run_and_forgives_a_cut_last_line(tmp_path):
    with pytest.raises(InputError, match="no metrics.jsonl"):
        load_run(tmp_path)
    log = tmp_path / "metrics.jsonl"
    log.write_text('{"step": 1, "split": "train", "loss": 2.0}\n{"step": 2, "split": "train", "lo')
    run = load_run(tmp_path)
    assert len(run.train) == 1  # a run killed mid-line
    log.write_text('hello\n{"step": 1, "split": "train", "loss": 2.0}\n')
    with pytest.raises(InputError, match="line 1 is not a metrics record"):
        load_run(tmp_path)
    plot_runs([load_run_ok(tmp_path)], tmp_path / "x.png")


def load_run_ok(tmp_path):
    (tmp_path / "metrics.jsonl").write_text("".join(json.dumps({"step": s, "split": "train", "loss": float(np.exp(-s))}) + "\n"
                                                    for s in range(1, 6)))
    return load_run(tmp_path)
