"""Learned perception: frame sets (labels, resume, refusals), the training loop (a resumed run equals an
uninterrupted one), metrics on hand-made arrays, checkpoints, and the perceiver, grounder and offline
fallback that use it."""

from __future__ import annotations

import json
from pathlib import Path

import numpy as np
import pytest
import torch

from pixnav_cli.config import load_config
from pixnav_cli.errors import InputError
from pixnav_cli.segmentation import frames as F
from pixnav_cli.segmentation.metrics import confusion, detections, iou
from pixnav_cli.segmentation.model import CLASSES, SegNet, read_segmenter, save_segmenter
from pixnav_cli.sim.semantics import category_id

SMALL = ["scene.min_rooms=3", "scene.max_rooms=3"]


@pytest.fixture(scope="module")
def small_frames(tmp_path_factory):
    mp = pytest.MonkeyPatch()
    mp.setattr(F, "SHARD_FRAMES", 6)
    mp.setattr(F, "HOUSES_PER_SHARD", 2)
    root = tmp_path_factory.mktemp("frames")
    cfg = load_config(sets=SMALL)
    F.render_frame_set(cfg, root / "train", "train", 12, houses=3)
    F.render_frame_set(cfg, root / "val", "val", 6, houses=2)
    yield root, cfg, mp
    mp.undo()


def test_frames_carry_floor_and_object_labels(small_frames):
    root, _, _ = small_frames
    rgb, label, meta = F.load_frame_set(root / "train")
    assert rgb.shape == (12, 120, 160, 3) and label.shape == (12, 120, 160) and meta["shards"] == 2
    assert label.max() <= F.FLOOR_CLASS and (label == F.FLOOR_CLASS).mean() > 0.05
    assert len(set(np.unique(label)) - {0, F.FLOOR_CLASS}) >= 2  # some objects in sight


def test_a_missing_shard_is_rendered_again_identically_and_other_settings_are_refused(small_frames):
    root, cfg, _ = small_frames
    shard = root / "train" / "shard-00001.npz"
    with np.load(shard) as d:
        before = d["label"].copy()
    shard.unlink()
    F.render_frame_set(cfg, root / "train", "train", 12, houses=3)
    with np.load(shard) as d:
        assert np.array_equal(d["label"], before)
    with pytest.raises(InputError, match="other settings"):
        F.render_frame_set(cfg, root / "train", "train", 12, houses=4)
    (root / "junk").mkdir()
    (root / "junk" / "x.txt").write_text("x")
    with pytest.raises(InputError, match="not empty"):
        F.render_frame_set(cfg, root / "junk", "train", 6, houses=3)
    with pytest.raises(InputError, match="not a frame set"):
        F.load_frame_set(root / "junk")


def test_a_resumed_training_run_ends_with_the_weights_of_an_uninterrupted_one(small_frames, tmp_path):
    from pixnav_cli.segmentation.train import train_segmenter

    root, _, _ = small_frames
    torch.set_num_threads(1)
    kw = {"steps": 4, "batch": 2, "eval_every": 2, "log": lambda s: None}
    straight = train_segmenter(root / "train", root / "val", tmp_path / "a", **kw)

    def killed(line):  # the process dies right after the checkpoint of step 2
        raise KeyboardInterrupt

    with pytest.raises(KeyboardInterrupt):
        train_segmenter(root / "train", root / "val", tmp_path / "b", **{**kw, "log": killed})
    with open(tmp_path / "b" / "metrics.jsonl", "a") as f:  # and a row of a step it never checkpointed
        f.write(json.dumps({"step": 3, "loss": 1.0}) + "\n")
    resumed = train_segmenter(root / "train", root / "val", tmp_path / "b", **kw)
    a, b = torch.load(tmp_path / "a" / "last.pt", weights_only=False), torch.load(tmp_path / "b" / "last.pt", weights_only=False)
    assert a["step"] == b["step"] == 4
    assert all(torch.equal(a["model"][k], b["model"][k]) for k in a["model"])
    rows = [json.loads(r) for r in (tmp_path / "b" / "metrics.jsonl").read_text().splitlines()]
    assert [r["step"] for r in rows] == [2, 4]
    assert read_segmenter(straight)[1]["step"] in (2, 4) and resumed.exists()
    (tmp_path / "c").mkdir()  # killed after logging its first row, before its first checkpoint: starts over
    (tmp_path / "c" / "metrics.jsonl").write_text(json.dumps({"step": 2, "loss": 9.0}) + "\n")
    train_segmenter(root / "train", root / "val", tmp_path / "c", **kw)
    assert [json.loads(r)["step"] for r in (tmp_path / "c" / "metrics.jsonl").read_text().splitlines()] == [2, 4]



def test_a_fine_tune_starts_from_the_given_weights_and_refuses_another_width(small_frames, tmp_path):
    from pixnav_cli.segmentation.train import train_segmenter

    root, _, _ = small_frames
    torch.manual_seed(3)
    start = save_segmenter(tmp_path / "start.safetensors", SegNet(width=8), {})
    kw = {"steps": 1, "batch": 2, "eval_every": 1, "width": 8, "lr": 1e-9, "log": lambda s: None}
    tuned = train_segmenter(root / "train", root / "val", tmp_path / "tuned", init=start, **kw)
    a, b = read_segmenter(start)[0].state_dict(), read_segmenter(tuned)[0].state_dict()
    conv = "stem.0.weight"  # a weight (not a BatchNorm statistic): lr 1e-9 leaves it where it started
    assert torch.allclose(a[conv], b[conv], atol=1e-6)
    assert read_segmenter(tuned)[1]["init"]["path"] == str(start)
    with pytest.raises(InputError, match="width-8 segmenter: train with width=8"):
        train_segmenter(root / "train", root / "val", tmp_path / "other", init=start, **{**kw, "width": 16})


def test_iou_and_detections_on_hand_made_labels():
    truth = np.zeros((2, 4, 4), np.uint8)
    truth[0, :2, :2] = 1  # 4 px of class 1 in view 0
    pred = truth.copy()
    pred[0, 0, 0] = 0  # one missed pixel
    pred[1, :1, :] = 1  # 4 px of class 1 where there is none (view 1)
    per = iou(confusion(pred, truth, 3))
    assert per[1] == pytest.approx(3 / 8)
    assert np.isnan(per[2])
    det = detections(pred, truth, [1], min_pixels=3)
    assert det[1].tolist() == [1, 1, 0]  # found in view 0, a false one in view 1, none missed


def test_a_checkpoint_that_is_not_a_segmenter_is_refused_with_the_fix(tmp_path):
    from pixnav_cli.policy.checkpoint import resolve_checkpoint

    with pytest.raises(InputError, match="make perception"):
        read_segmenter(resolve_checkpoint("pretrained"))
    (tmp_path / "bad.safetensors").write_bytes(b"not a file")
    with pytest.raises(InputError, match="make perception"):
        read_segmenter(tmp_path / "bad.safetensors")
    from safetensors.torch import save_file

    good = save_segmenter(tmp_path / "good.safetensors", SegNet(width=4), {})
    from safetensors import safe_open

    with safe_open(str(good), "pt") as f:
        header, tensors = f.metadata(), {k: f.get_tensor(k) for k in f.keys()}  # noqa: SIM118
    save_file(tensors, str(tmp_path / "size.safetensors"), metadata={**header, "input_size": "[80"})
    with pytest.raises(InputError, match="damaged segmenter header.*make perception"):
        read_segmenter(tmp_path / "size.safetensors")
    save_file({k: v for k, v in tensors.items() if k != "head.weight"}, str(tmp_path / "part.safetensors"), metadata=header)
    with pytest.raises(InputError, match="damaged segmenter header or weights"):
        read_segmenter(tmp_path / "part.safetensors")


def test_a_checkpoint_keeps_its_input_size_and_labels_frames_at_their_own_size(tmp_path):
    from pixnav_cli.segmentation.model import predict

    path = save_segmenter(tmp_path / "s.safetensors", SegNet(width=4, input_size=(160, 120)), {})
    model, _ = read_segmenter(path)
    assert model.input_size == (160, 120)
    seen = []
    model.register_forward_pre_hook(lambda m, args: seen.append(tuple(args[0].shape[-2:])))
    with torch.no_grad():
        out = predict(model, np.zeros((2, 90, 120, 3), np.uint8))
    assert seen == [(120, 160)] and out.shape == (2, 90, 120)


def test_the_seen_threshold_sweep_trades_precision_for_recall():
    from pixnav_cli.segmentation.metrics import seen_threshold_sweep

    bed = category_id("bed")
    truth = np.zeros((3, 10, 10), np.uint8)
    truth[0, :6] = bed  # 60 px of bed in view 0; none in views 1 and 2
    pred = truth.copy()
    pred[1, :2] = bed  # a 20 px false bed in view 1
    pred[2, :5] = bed  # a 50 px false bed in view 2
    sweep = seen_threshold_sweep(pred, truth, [10, 30, 55, 70], truth_pixels=30)
    rows = {r["min_pixels"]: (r["tp"], r["fp"], r["fn"]) for r in sweep["rows"]}
    assert rows == {10: (1, 2, 0), 30: (1, 1, 0), 55: (1, 0, 0), 70: (0, 0, 1)}
    assert sweep["best"] == 55


class PaintedSegmenter:
    """Labels every image with one fixed label map (our own stand-in for a trained network)."""

    def __init__(self, label: np.ndarray):
        self.label = label

    def labels(self, rgb):
        return self.label


def painted(monkeypatch, label):
    import pixnav_cli.segmentation.model as model

    monkeypatch.setattr(model, "load_segmenter", lambda configured="": PaintedSegmenter(label))


def test_learned_perception_lists_what_the_segmenter_sees_and_infers_the_room(monkeypatch):
    from pixnav_cli.planner.perception import LearnedPerceiver, infer_room, summarize
    from pixnav_cli.planner.types import Panorama, View

    label = np.full((120, 160), F.FLOOR_CLASS, np.uint8)
    label[10:40, 10:60] = category_id("bed")  # 1500 px
    label[0:5, 0:5] = category_id("toilet")  # 25 px: below planner.learned_min_pixels
    painted(monkeypatch, label)
    cfg = load_config().planner
    view = View(angle_deg=0.0, rgb=np.zeros((120, 160, 3), np.uint8))
    cap = LearnedPerceiver(cfg, None).caption(0, view)
    assert cap.source == "learned" and cap.record.objects == ["bed"] and cap.record.room_type == "bedroom"
    assert summarize([cap], Panorama(views=[view]), cfg, None).views[0].objects == ["bed"]
    assert infer_room([]) == "unknown" and infer_room(["toilet"]) == "bathroom"


def test_learned_grounding_finds_the_target_and_the_floor(monkeypatch):
    from pixnav_cli.config.planner import LearnedGroundingConfig
    from pixnav_cli.planner.grounding import LearnedGrounder
    from pixnav_cli.planner.types import View

    label = np.zeros((120, 160), np.uint8)
    label[80:, :] = F.FLOOR_CLASS
    label[20:50, 100:140] = category_id("sofa")
    painted(monkeypatch, label)
    g = LearnedGrounder(LearnedGroundingConfig(), load_config().planner, None)
    view = View(angle_deg=0.0, rgb=np.zeros((120, 160, 3), np.uint8))
    hit = g.locate(view, "sofa")
    x, y = hit.pixel
    assert label[y, x] == category_id("sofa") and hit.source == "mask"
    assert g.locate(view, "bed") is None and g.locate(view, "lamp") is None
    fx, fy = g.floor(view).pixel
    assert label[fy, fx] == F.FLOOR_CLASS


def test_no_server_means_learned_perception_and_the_prior_planner_said_in_one_line(tmp_path):
    from pixnav_cli.planner.pipeline import offline_fallback

    ckpt = save_segmenter(tmp_path / "s.safetensors", SegNet(width=4), {})
    cfg = load_config(sets=[f"planner.segmenter={ckpt}"]).planner
    run, note = offline_fallback(cfg, "images")
    assert (run.perception, run.type) == ("learned", "prior") and "learned perception" in note and "\n" not in note
    assert offline_fallback(cfg, "images", keep_type=True)[0].type == "llm"
    sim, note = offline_fallback(cfg, "sim")
    assert (sim.perception, sim.type) == ("auto", "prior") and "learned" not in note
    served = load_config(sets=[f"planner.segmenter={ckpt}", "planner.llm.base_url=http://127.0.0.1:9/v1",
                               "planner.llm.model=m"]).planner
    assert offline_fallback(served, "images") == (served, None)
    missing = load_config(sets=[f"planner.segmenter={tmp_path / 'none.safetensors'}"]).planner
    assert offline_fallback(missing, "images")[0].perception == "auto"  # no segmenter: the old answer stands


def test_plan_on_an_image_with_no_server(tmp_path):
    import cv2
    from typer.testing import CliRunner

    from pixnav_cli.cli.main import app

    ckpt = save_segmenter(tmp_path / "s.safetensors", SegNet(width=4), {})
    img = tmp_path / "v.png"
    cv2.imwrite(str(img), np.full((120, 160, 3), 128, np.uint8))
    res = CliRunner().invoke(app, ["--set", f"planner.segmenter={ckpt}", "plan", str(img), "--target", "bed", "--json"])
    assert res.exit_code == 0, res.output
    assert "no model server configured: learned perception" in res.output
    result = json.loads(res.stdout[res.stdout.index("{"):])
    assert result["perception"] == "learned" and result["planner"] == "prior" and result["grounding"] == "learned"
    assert len(CLASSES) == 18


def test_the_shipped_segmenter_loads_and_runs_the_offline_plan(tmp_path):
    """The file in the package is a segmenter for these classes, and `plan IMAGE` with no server uses it."""
    import importlib.util

    import cv2
    from typer.testing import CliRunner

    from pixnav_cli.cli.main import app
    from pixnav_cli.segmentation.model import SHIPPED

    spec = importlib.util.spec_from_file_location("perception_recipe", Path(__file__).parents[1] / "scripts" / "perception.py")
    recipe = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(recipe)
    _, frames, steps, _, size, _ = recipe.STAGES[-1]  # the file is what the recipe's last stage makes
    model, meta = read_segmenter(SHIPPED)
    assert SHIPPED.stat().st_size < 10_000_000 and meta["train_split"] == "train" and meta["steps"] == steps
    assert model.input_size == tuple(size) and meta["train_frames"] == recipe.FRAMES[frames][1]
    img = tmp_path / "v.png"
    cv2.imwrite(str(img), np.full((120, 160, 3), 128, np.uint8))
    res = CliRunner().invoke(app, ["plan", str(img), "--target", "bed", "--json"])
    assert res.exit_code == 0, res.output
    assert json.loads(res.stdout[res.stdout.index("{"):])["perception"] == "learned"
