import json
import subprocess
import sys

import numpy as np
import pytest

from pixnav_cli.config import PixnavConfig, with_overrides
from pixnav_cli.data.store import TrajectoryStore
from pixnav_cli.errors import CheckpointError, StoreError
from pixnav_cli.policy.checkpoint import load_checkpoint
from pixnav_cli.policy.train import resume_config, train_policy
from tests.policy.synthetic import make_store


def read_metrics(run, split="train"):
    lines = [json.loads(ln) for ln in (run / "metrics.jsonl").read_text().splitlines()]
    return [m for m in lines if m["split"] == split]


def majority_fraction(path) -> float:
    actions = np.asarray(TrajectoryStore.open(path).root["data/action"][:])
    return float(np.bincount(actions).max() / len(actions))


def test_tiny_model_overfits_a_handful_of_generated_episodes(tiny_cfg, tmp_path):
    """Real expert episodes from `pixnav gen` (small houses): accuracy well above the majority class."""
    from pixnav_cli.config import load_config
    from pixnav_cli.data.generate import generate

    gen_cfg = load_config(None, ["scene.max_rooms=4", "gen.episodes_per_house=4", "gen.houses=3",
                                 "gen.max_geodesic_m=3.5", "gen.workers=1", "gen.episodes=8"])
    store = tmp_path / "gen.zarr"
    assert generate(gen_cfg, store).episodes == 8
    cfg = with_overrides(tiny_cfg, **{"train.steps": 90, "train.checkpoint_interval": 90})
    train_policy(cfg, store, tmp_path / "run")
    logs = read_metrics(tmp_path / "run")
    first, last = np.mean([m["loss"] for m in logs[:5]]), np.mean([m["loss"] for m in logs[-5:]])
    acc, majority = np.mean([m["action_acc"] for m in logs[-5:]]), majority_fraction(store)
    print(f"generated: loss {first:.2f} -> {last:.2f}, action acc {acc:.2f} (majority class {majority:.2f})")
    assert last < 0.2 * first
    assert acc > majority + 0.15


def test_tiny_model_overfits_synthetic_episodes_and_validates(stores, tiny_cfg, tmp_path):
    train, val = stores
    cfg = with_overrides(tiny_cfg, **{"train.steps": 80, "train.checkpoint_interval": 40, "train.val_interval": 40})
    summary = train_policy(cfg, train, tmp_path / "run", val=val)
    logs = read_metrics(tmp_path / "run")
    majority = majority_fraction(train)
    first, last = np.mean([m["loss"] for m in logs[:5]]), np.mean([m["loss"] for m in logs[-5:]])
    acc = np.mean([m["action_acc"] for m in logs[-5:]])
    print(f"loss {first:.2f} -> {last:.2f}, action acc {acc:.2f} (majority class {majority:.2f})")
    assert last < 0.3 * first
    assert acc > max(0.85, majority + 0.15)
    assert summary.step == 80 and summary.best is not None and len(read_metrics(tmp_path / "run", "val")) == 2
    assert {"action_ce", "track_px", "distance_mae", "samples_per_s", "lr"} <= set(logs[-1])
    model, cfg2, meta = load_checkpoint(tmp_path / "run" / "last.safetensors")
    assert meta["step"] == 80 and cfg2 == cfg and meta["params"] == model.num_params()


def test_resume_continues_exactly(stores, tiny_cfg, tmp_path):
    train, _ = stores
    cfg = with_overrides(tiny_cfg, **{"train.steps": 6, "train.checkpoint_interval": 3})
    train_policy(cfg, train, tmp_path / "straight")

    class Killed(Exception):
        pass

    def kill_after_3(step, total, metrics):
        if step == 3:
            raise Killed

    with pytest.raises(Killed):
        train_policy(cfg, train, tmp_path / "resumed", on_step=kill_after_3)
    with pytest.raises(CheckpointError, match="--resume"):
        train_policy(cfg, train, tmp_path / "resumed")  # a fresh start over a run is refused
    summary = train_policy(resume_config(tmp_path / "resumed"), train, tmp_path / "resumed", resume=True)
    assert summary.step == 6
    a, b = read_metrics(tmp_path / "straight"), read_metrics(tmp_path / "resumed")
    assert [m["step"] for m in b] == [1, 2, 3, 4, 5, 6]
    for ma, mb in zip(a, b, strict=True):
        assert ma["loss"] == pytest.approx(mb["loss"], rel=1e-6, abs=1e-7), ma["step"]
        assert ma["lr"] == pytest.approx(mb["lr"], rel=1e-9)


def test_a_store_with_another_camera_resolution_is_refused(tiny_cfg, tmp_path):
    small = with_overrides(PixnavConfig(), **{"camera.width": 80, "camera.height": 60})
    path = make_store(tmp_path / "small.zarr", 2, cfg=small, min_len=2, max_len=3)
    with pytest.raises(StoreError, match=r"80x60 frames.*160x120.*camera.width=80"):
        train_policy(tiny_cfg, path, tmp_path / "run")


def test_cli_train_writes_a_run_and_resume_extends_it(cli, runner, stores, tmp_path):
    train, val = stores
    out = tmp_path / "run"
    args = ["--set", "train.log_interval=1", "train", "--data", str(train), "--val", str(val), "--preset", "tiny",
            "--out", str(out), "--steps", "3", "--batch-size", "4", "--device", "cpu", "--no-fusion", "--json"]
    res = runner.invoke(cli, args)
    assert res.exit_code == 0, res.output
    summary = json.loads(res.stdout)
    assert summary["step"] == 3 and summary["val"]["split"] == "val"
    assert {p.name for p in out.iterdir()} >= {"last.safetensors", "last.json", "last.optim.pt", "best.safetensors", "metrics.jsonl"}
    _, cfg, _ = load_checkpoint(out / "last.safetensors")
    assert cfg.model.preset == "tiny" and cfg.model.use_fusion is False and cfg.train.batch_size == 4
    res = runner.invoke(cli, ["train", "--data", str(train), "--out", str(out), "--resume", "--steps", "5"])
    assert res.exit_code == 0, res.output
    assert "trained 5 steps" in res.stdout
    assert [m["step"] for m in read_metrics(out)] == [1, 2, 3, 4, 5]
    fresh = ["--set", "train.log_interval=1", "train", "--data", str(train), "--preset", "tiny", "--out", str(out), "--steps", "2"]
    res = runner.invoke(cli, fresh)
    assert res.exit_code == 2 and "--force" in res.output  # a run is never overwritten by accident
    res = runner.invoke(cli, [*fresh, "--force"])
    assert res.exit_code == 0, res.output
    assert [m["step"] for m in read_metrics(out)] == [1, 2]
    best = json.loads((out / "best.json").read_text())["meta"]
    assert best["step"] == 2 and "val" not in best  # the old run's best (chosen on --val) is gone


def test_cli_refusal_is_one_red_line(cli, runner, tmp_path):
    res = runner.invoke(cli, ["train", "--data", str(tmp_path / "missing.zarr"), "--out", str(tmp_path / "r")])
    assert res.exit_code == 2 and "pixnav gen" in res.output


def test_help_does_not_import_torch_or_zarr():
    code = "import sys; from pixnav_cli.cli.main import app; import pixnav_cli.cli.train; " \
           "print(sorted(m for m in ('torch', 'zarr', 'safetensors') if m in sys.modules))"
    res = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, check=True)
    assert res.stdout.strip() == "[]"


def test_prefetch_keeps_order_and_hands_on_errors():
    from pixnav_cli.policy.loading import prefetch

    assert list(prefetch(iter(range(7)))) == list(range(7))

    def broken():
        yield 1
        raise ValueError("bad batch")

    it = prefetch(broken())
    assert next(it) == 1
    with pytest.raises(ValueError, match="bad batch"):
        next(it)


def test_init_from_a_checkpoint_without_dead_reckoning_starts_with_the_same_outputs(tiny_cfg, tmp_path):
    import torch

    from pixnav_cli import odometry
    from pixnav_cli.policy.checkpoint import save_checkpoint
    from pixnav_cli.policy.model import PixNavPolicy, PixNavSizes
    from pixnav_cli.policy.train import _load_init

    torch.manual_seed(0)
    old = PixNavPolicy(PixNavSizes.from_section(tiny_cfg.model)).eval()
    path = save_checkpoint(tmp_path / "old", old, tiny_cfg)
    grown_cfg = with_overrides(tiny_cfg, **{"model.dead_reckoning": True})
    grown = PixNavPolicy(PixNavSizes.from_section(grown_cfg.model)).eval()
    _load_init(grown, str(path), grown_cfg)
    rgb = torch.randint(0, 255, (1, 3, 120, 160, 3), dtype=torch.uint8)
    odo = torch.randn(1, 3, odometry.FEATURES)
    with torch.no_grad():
        a = old(rgb[:, 0], torch.tensor([[40.0, 60.0]]), rgb)["action_logits"]
        b = grown(rgb[:, 0], torch.tensor([[40.0, 60.0]]), rgb, odometry=odo)["action_logits"]
    torch.testing.assert_close(a, b)
    # any other difference in the model config is still refused
    other = with_overrides(tiny_cfg, **{"model.dead_reckoning": True, "model.keypoints": 4})
    with pytest.raises(CheckpointError, match="model config differs"):
        _load_init(PixNavPolicy(PixNavSizes.from_section(other.model)), str(path), other)


def test_init_from_a_checkpoint_at_another_input_size_takes_every_weight(tiny_cfg, tmp_path):
    import torch

    from pixnav_cli.policy.checkpoint import save_checkpoint
    from pixnav_cli.policy.model import PixNavPolicy, PixNavSizes
    from pixnav_cli.policy.train import _load_init

    torch.manual_seed(0)
    old = PixNavPolicy(PixNavSizes.from_section(tiny_cfg.model)).eval()
    path = save_checkpoint(tmp_path / "old", old, tiny_cfg)
    big_cfg = with_overrides(tiny_cfg, **{"model.input_width": 96, "model.input_height": 72})
    big = PixNavPolicy(PixNavSizes.from_section(big_cfg.model)).eval()
    _load_init(big, str(path), big_cfg)
    assert big.cfg.input_width == 96 and all(torch.equal(a, b) for a, b in zip(old.state_dict().values(),
                                                                               big.state_dict().values(), strict=True))
    rgb = torch.randint(0, 255, (1, 2, 120, 160, 3), dtype=torch.uint8)
    with torch.no_grad():
        assert big(rgb[:, 0], torch.tensor([[40.0, 60.0]]), rgb)["action_logits"].shape == (1, 2, 6)


def _grown_from_a_checkpoint_without(option: str, tiny_cfg, stores, tmp_path):
    """A model with `option` on, started (train.init_from) from a checkpoint without it, both run on one batch
    -> (cfg, batch, the old model's outputs, the grown model's); the new head is the only thing missing."""
    import torch

    from pixnav_cli.policy.checkpoint import save_checkpoint
    from pixnav_cli.policy.dataset import EpisodeDataset, collate_episodes
    from pixnav_cli.policy.model import PixNavPolicy, PixNavSizes
    from pixnav_cli.policy.train import _load_init, forward_batch

    torch.manual_seed(0)
    old = PixNavPolicy(PixNavSizes.from_section(tiny_cfg.model)).eval()
    path = save_checkpoint(tmp_path / "old", old, tiny_cfg)
    cfg = with_overrides(tiny_cfg, **{option: True})
    grown = PixNavPolicy(PixNavSizes.from_section(cfg.model)).eval()
    _load_init(grown, str(path), cfg)
    batch = collate_episodes([EpisodeDataset(stores[0], max_steps=64)[i] for i in range(4)])
    with torch.no_grad():
        a, b = forward_batch(old, batch), forward_batch(grown, batch)
    torch.testing.assert_close(a["action_logits"], b["action_logits"])  # the head changes no other output
    return cfg, batch, a, b


def test_metric_heads_train_from_simulator_truth_and_grow_from_a_checkpoint_without_them(tiny_cfg, stores, tmp_path):
    import torch

    from pixnav_cli.policy.train import policy_loss

    cfg, batch, a, b = _grown_from_a_checkpoint_without("model.metric_heads", tiny_cfg, stores, tmp_path)
    base, _ = policy_loss(a, batch, cfg.train, 160, 120)
    loss, m = policy_loss(b, batch, cfg.train, 160, 120)
    assert loss > base and m["range_mae_m"] > 0 and "bearing_mse" in m
    # with the true range and bearing as the head's output the term vanishes
    b["goal_range"], b["goal_bearing"] = batch["goal_range"], batch["goal_bearing"]
    same, _ = policy_loss(b, batch, cfg.train, 160, 120)
    torch.testing.assert_close(same, base)


def test_action_between_frames_labels_and_head_grow_from_a_checkpoint_without_them(tiny_cfg, stores, tmp_path):
    import torch

    from pixnav_cli.actions import START_ACTION
    from pixnav_cli.policy.model import between_labels
    from pixnav_cli.policy.train import policy_loss

    prev = torch.tensor([[START_ACTION, 1, 1, 2, 5]])
    bumped = torch.tensor([[False, False, True, False, False]])
    assert between_labels(prev, bumped).tolist() == [[1, 0, 2, 5]]  # a bumped MoveAhead is class 0
    assert between_labels(torch.tensor([[START_ACTION, START_ACTION]]), torch.zeros(1, 2, dtype=torch.bool)).tolist() == [[-1]]
    cfg, batch, a, b = _grown_from_a_checkpoint_without("model.action_between_frames", tiny_cfg, stores, tmp_path)
    T = batch["rgb"].shape[1]
    assert b["between_logits"].shape == (4, T - 1, 6)
    base, _ = policy_loss(a, batch, cfg.train, 160, 120)
    loss, m = policy_loss(b, batch, cfg.train, 160, 120)
    assert loss > base and m["between_ce"] > 0 and 0.0 <= m["between_acc"] <= 1.0
    zero = with_overrides(cfg, **{"train.between_weight": 0.0})
    torch.testing.assert_close(policy_loss(b, batch, zero.train, 160, 120)[0], base)


def test_wrong_stop_weight_counts_the_learners_not_here_labels_more(tiny_cfg, stores):
    import torch
    import torch.nn.functional as F

    from pixnav_cli.policy.dataset import EpisodeDataset, collate_episodes
    from pixnav_cli.policy.train import policy_loss

    batch = collate_episodes([EpisodeDataset(stores[0], max_steps=64)[i] for i in range(4)])
    assert not batch["wrong_stop"].any()  # an expert store has no learner, so no wrong Stops
    torch.manual_seed(0)
    out = {"action_logits": torch.randn(*batch["action"].shape, 6)}
    cfg = with_overrides(tiny_cfg, **{"model.use_tracking": False, "model.use_distance": False})
    heavy = with_overrides(cfg, **{"train.wrong_stop_weight": 5.0})
    plain, _ = policy_loss(out, batch, cfg.train, 160, 120)
    torch.testing.assert_close(policy_loss(out, batch, heavy.train, 160, 120)[0], plain)  # nothing marked: the same
    batch["wrong_stop"][0, 0] = True  # one marked step counts five times in the mean
    valid = batch["valid"]
    ce = F.cross_entropy(out["action_logits"][valid], batch["action"][valid], reduction="none")
    w = torch.ones_like(ce)
    w[0] = 5.0
    torch.testing.assert_close(policy_loss(out, batch, heavy.train, 160, 120)[0], (ce * w).sum() / w.sum())
