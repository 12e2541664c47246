"""Coarse depth as an auxiliary target (model.depth_head): labels rendered at the stored poses, their cache, the
head grown from a checkpoint without it, and a training run that uses them."""

import json
import re

import numpy as np
import pytest
import torch

from pixnav_cli.config import load_config, with_overrides
from pixnav_cli.config.policy import RunnerOptions
from pixnav_cli.errors import InputError
from pixnav_cli.policy import depth
from pixnav_cli.policy.dataset import EpisodeDataset, collate_episodes
from tests.policy.test_train import _grown_from_a_checkpoint_without


@pytest.fixture(scope="module")
def sim_store(tmp_path_factory):
    """Three expert episodes in a small procedural house, with the recipe's varying camera."""
    from pixnav_cli.data.generate import generate

    cfg = load_config(None, ["scene.max_rooms=4", "gen.episodes_per_house=4", "gen.houses=2", "gen.max_geodesic_m=3.5",
                             "gen.workers=1", "gen.episodes=3", "gen.camera_height_range_m=[0.5,1.2]",
                             "gen.camera_hfov_range_deg=[70,100]"])
    path = tmp_path_factory.mktemp("depth") / "s.zarr"
    generate(cfg, path)
    return path


def test_log_depth_grid_averages_log_metres_over_blocks_and_clips_the_range():
    d = np.ones((24, 32), np.float32)
    d[:12, :16] = np.e  # top-left quarter
    d[0, 31] = 1e-6  # nearer than DEPTH_MIN_M: clipped
    g = depth.log_depth_grid(d, (2, 2))
    assert g.shape == (2, 2) and np.isclose(g[0, 0], 1.0) and np.isclose(g[1, 1], 0.0)
    assert np.isclose(g[0, 1], np.log(depth.DEPTH_MIN_M) / (12 * 16))


def test_labels_are_the_episode_camera_rendered_at_the_stored_pose(sim_store, tmp_path):
    from pixnav_cli.data.store import TrajectoryStore
    from pixnav_cli.sim.camera import AgentPose
    from pixnav_cli.sim.render_ray import renderer_for
    from pixnav_cli.sim.scenes import load_scene

    ds = EpisodeDataset(sim_store, max_steps=64)
    labels = depth.depth_labels(ds, tmp_path)
    assert labels.shape == (int(ds.lengths.sum()), *depth.LABEL_SIZE) and labels.dtype == np.float16
    cfg, house = ds.config, int(TrajectoryStore.open(sim_store).meta("house_index")[0])
    e = 0 if ds.camera[0, 0] != ds.camera[-1, 0] else len(ds) - 1
    cam = cfg.camera.model_copy(update={"height_m": float(ds.camera[e, 0]), "hfov_deg": float(ds.camera[e, 1])})
    full = cfg.model_copy(update={"camera": cam})
    renderer = renderer_for(load_scene(full, full.scene.split, house), full)
    try:  # at the camera's own 160x120, each 10x10 block's mean log depth: the same picture as the 32x24 labels
        for t in range(int(ds.starts[e]), int(ds.starts[e] + ds.lengths[e])):
            truth = depth.log_depth_grid(renderer.render(AgentPose(*map(float, ds.pose[t])), semantic=False).depth)
            row = t - int(ds.starts[e]) + int(ds.lengths[:e].sum())
            assert np.median(np.abs(labels[row].astype(np.float32) - truth)) < 0.1
            assert np.corrcoef(labels[row].ravel(), truth.ravel())[0, 1] > 0.9
    finally:
        renderer.close()
    assert "depth_log" not in ds[e]  # labels travel only once attached
    ds.attach_depth(labels)
    assert ds[e]["depth_log"].shape == (ds.lengths[e], *depth.LABEL_SIZE)


def test_the_cache_is_read_when_it_matches_and_rendered_again_when_it_does_not(sim_store, tmp_path, monkeypatch):
    ds = EpisodeDataset(sim_store, max_steps=64)
    first = depth.depth_labels(ds, tmp_path)
    (cache,) = tmp_path.glob("depth-labels-s.zarr-*.npy")
    monkeypatch.setattr(depth, "render_depth_labels", lambda *a, **k: pytest.fail("a matching cache was rendered again"))
    assert np.array_equal(depth.depth_labels(ds, tmp_path), first)
    fewer = EpisodeDataset(sim_store, max_steps=64, episodes=2)  # another cut of the store: another key
    monkeypatch.setattr(depth, "render_depth_labels", lambda path, ends, pose, camera, rows: np.zeros((len(rows), 12, 16), np.float16))
    assert len(depth.depth_labels(fewer, tmp_path)) == int(fewer.lengths.sum())
    cache.write_bytes(b"not an array")  # damaged: rendered again, never read as zeros or a crash
    logged = []
    assert depth.depth_labels(ds, tmp_path, logged.append).shape == first.shape
    assert any("does not match" in line for line in logged)


def test_a_store_with_no_scene_is_refused_with_the_fix(stores):
    ds = EpisodeDataset(stores[0], max_steps=64)
    with pytest.raises(InputError, match="model.depth_head=false"):
        depth.depth_labels(ds, None)


def test_the_head_grows_from_a_checkpoint_without_it_and_only_adds_its_loss(tiny_cfg, stores, tmp_path):
    from pixnav_cli.policy.train import policy_loss

    cfg, batch, a, b = _grown_from_a_checkpoint_without("model.depth_head", tiny_cfg, stores, tmp_path)
    n = int(batch["valid"].sum())
    assert b["depth_log"].shape == (n, 6, 8)  # the tiny preset's 64x48 input: a stride-8 grid of 8x6
    batch["depth_log"] = torch.full((*batch["valid"].shape, *depth.LABEL_SIZE), 1.0)
    base, _ = policy_loss(a, batch, cfg.train, 160, 120)
    loss, m = policy_loss(b, batch, cfg.train, 160, 120)
    assert loss > base and m["depth_l1"] > 0
    exact = dict(b, depth_log=torch.ones_like(b["depth_log"]))  # a perfect prediction adds nothing
    torch.testing.assert_close(policy_loss(exact, batch, cfg.train, 160, 120)[0], base)
    padded = collate_episodes([dict(EpisodeDataset(stores[0], max_steps=64)[i], depth_log=np.ones((n, 12, 16), np.float32)[:1])
                               for i in range(2)])
    assert padded["depth_log"].shape[:2] == padded["valid"].shape


def test_training_with_depth_renders_it_once_into_the_run(sim_store, tiny_cfg, tmp_path):
    from pixnav_cli.policy.train import train_policy

    cfg = with_overrides(tiny_cfg, **{"model.depth_head": True, "model.depth_input": True, "train.steps": 2})
    train_policy(cfg, sim_store, tmp_path / "run", val=sim_store)
    rows = [json.loads(line) for line in (tmp_path / "run" / "metrics.jsonl").read_text().splitlines()]
    assert any("depth_l1" in r for r in rows) and all(np.isfinite(r["loss"]) for r in rows if "loss" in r)
    caches = sorted(p.name.split("-")[1] for p in (tmp_path / "run" / "depth-labels").glob("*.npy"))
    assert caches == ["input", "labels"]  # train and val are one store here: one file of each


# ----------------------------------------------------------------------------------------------------
# model.depth_input (the pretrained-rgbd lever)


def _rgbd(tiny_cfg, seed=0):
    from pixnav_cli.policy.model import PixNavPolicy, PixNavSizes

    cfg = with_overrides(tiny_cfg, **{"model.depth_input": True, "model.early_fusion": True, "model.goal_mask": "gaussian"})
    torch.manual_seed(seed)
    model = PixNavPolicy(PixNavSizes.from_section(cfg.model))
    g = torch.Generator().manual_seed(seed + 1)
    rgb = torch.randint(0, 255, (1, 12, 120, 160, 3), dtype=torch.uint8, generator=g)
    depth_m = 0.3 + 5 * torch.rand(1, 12, 120, 160, generator=g)
    with torch.no_grad():  # non-trivial BatchNorm statistics, so eval-mode encoders are exercised for real
        model.train()(rgb[:, 0], torch.tensor([[37.0, 81.0]]), rgb, depth_m=depth_m)
    return cfg, model.eval(), rgb, depth_m


def test_depth_planes_change_the_outputs_and_the_runner_equals_the_full_forward(tiny_cfg):
    from pixnav_cli.policy.runner import PolicyRunner

    cfg, model, rgb, depth_m = _rgbd(tiny_cfg)
    gp = torch.tensor([[37.0, 81.0]])
    with torch.no_grad():
        full = model(rgb[:, 0], gp, rgb, depth_m=depth_m)
        farther = model(rgb[:, 0], gp, rgb, depth_m=depth_m * 3)
    assert not torch.allclose(full["action_logits"], farther["action_logits"])
    runner = PolicyRunner(model, cfg, options=RunnerOptions(forbid_ahead_after_collision=False))
    with pytest.raises(InputError, match="depth frames"):
        runner.reset(rgb[0, 0].numpy(), (37.0, 81.0))
    with pytest.raises(InputError, match="one depth value per pixel"):
        runner.reset(rgb[0, 0].numpy(), (37.0, 81.0), first_depth=np.ones((60, 80), np.float32))
    runner.reset(rgb[0, 0].numpy(), (37.0, 81.0), first_depth=depth_m[0, 0].numpy())
    probs = [runner.step(f, depth=d).probs for f, d in zip(rgb[0].numpy(), depth_m[0].numpy(), strict=True)]
    np.testing.assert_allclose(np.stack(probs), torch.softmax(full["action_logits"][0], -1).numpy(), atol=1e-5)


def test_walk_from_depth_moves_the_walk_to_the_measured_goal_and_leaves_the_models_input(tiny_cfg):
    from pixnav_cli import odometry
    from pixnav_cli.errors import ConfigError
    from pixnav_cli.policy.runner import PolicyRunner

    cfg, model, rgb, depth_m = _rgbd(tiny_cfg)
    first = depth_m[0, 0].numpy().copy()
    first[80:83, 36:39] = 1.5  # the goal pixel's neighbourhood measures 1.5 m
    runs = {}
    for on in (False, True):
        runner = PolicyRunner(model, cfg, options=RunnerOptions(walk_from_depth=on))
        runner.reset(rgb[0, 0].numpy(), (37.0, 81.0), first_depth=first)
        runs[on] = (runner, [runner.step(f, depth=d).probs for f, d in zip(rgb[0].numpy(), depth_m[0].numpy(), strict=True)])
    floor, measured = runs[False][0], runs[True][0]
    np.testing.assert_allclose(measured.walker.reckoner.goal, odometry.goal_from_depth((37.0, 81.0), first, cfg.camera.hfov_deg))
    assert measured.walker.range0 != floor.walker.range0 and measured.walker.range0 == pytest.approx(np.hypot(*measured.walker.reckoner.goal))
    np.testing.assert_array_equal(measured.reckoner.goal, floor.reckoner.goal)  # the model's input: the floor guess
    np.testing.assert_allclose(np.stack(runs[True][1]), np.stack(runs[False][1]), atol=1e-6)
    np.testing.assert_allclose(measured.reckoner.xy, measured.walker.reckoner.xy)  # both integrate the same actions
    rgb_only = PolicyRunner(model, tiny_cfg, options=RunnerOptions(walk_from_depth=True))
    rgb_only.model.cfg.depth_input = False
    try:
        with pytest.raises(ConfigError, match="heuristic-depth"):
            rgb_only.reset(rgb[0, 0].numpy(), (37.0, 81.0))
    finally:
        rgb_only.model.cfg.depth_input = True


def test_an_rgbd_model_grown_from_an_rgb_checkpoint_starts_with_its_outputs(tiny_cfg, tmp_path):
    from pixnav_cli.policy.checkpoint import save_checkpoint
    from pixnav_cli.policy.model import PixNavPolicy, PixNavSizes
    from pixnav_cli.policy.train import _load_init

    cfg, _, rgb, depth_m = _rgbd(tiny_cfg)
    rgb_cfg = with_overrides(cfg, **{"model.depth_input": False})
    torch.manual_seed(0)
    old = PixNavPolicy(PixNavSizes.from_section(rgb_cfg.model)).eval()
    grown = PixNavPolicy(PixNavSizes.from_section(cfg.model)).eval()
    _load_init(grown, str(save_checkpoint(tmp_path / "rgb", old, rgb_cfg)), cfg)
    gp = torch.tensor([[37.0, 81.0]])
    with torch.no_grad():
        a, b = old(rgb[:, 0], gp, rgb), grown(rgb[:, 0], gp, rgb, depth_m=depth_m)
    torch.testing.assert_close(a["action_logits"], b["action_logits"])
    assert grown.obs_encoder.conv1.weight.shape[1] == 8 and grown.goal_encoder.conv1.weight.shape[1] == 5


def test_depth_frames_are_the_models_reduction_of_the_full_frame(sim_store, tmp_path):
    from pixnav_cli.data.store import TrajectoryStore
    from pixnav_cli.sim.camera import AgentPose
    from pixnav_cli.sim.render_ray import renderer_for
    from pixnav_cli.sim.scenes import load_scene

    ds = EpisodeDataset(sim_store, max_steps=64, episodes=1)
    frames = depth.depth_frames(ds, (48, 64), tmp_path)
    assert frames.shape == (int(ds.lengths[0]), 48, 64) and frames.dtype == np.float16
    cam = ds.config.camera.model_copy(update={"height_m": float(ds.camera[0, 0]), "hfov_deg": float(ds.camera[0, 1])})
    cfg = ds.config.model_copy(update={"camera": cam})
    renderer = renderer_for(load_scene(cfg, cfg.scene.split, int(TrajectoryStore.open(sim_store).meta("house_index")[0])), cfg)
    try:
        full = renderer.render(AgentPose(*map(float, ds.pose[1])), semantic=False).depth
    finally:
        renderer.close()
    np.testing.assert_allclose(frames[1].astype(np.float32), depth.small_depth(full, (48, 64)), rtol=2e-3)
    ds.attach_depth(frames=frames)
    item = ds[0]
    assert item["depth_m"].shape == (len(item["action"]), 48, 64) and "depth_log" not in item
    assert collate_episodes([item])["depth_m"].shape == (1, len(item["action"]), 48, 64)


def test_an_rgbd_checkpoint_is_evaluated_with_depth_and_refused_by_drive(tiny_cfg, tmp_path, runner, cli):
    from pixnav_cli.errors import ConfigError
    from pixnav_cli.policy.checkpoint import save_checkpoint
    from pixnav_cli.policy.registry import make_policy
    from pixnav_cli.robot.session import _check_before_connecting

    cfg, model, _, _ = _rgbd(tiny_cfg)
    path = save_checkpoint(tmp_path / "rgbd", model, cfg)
    report = tmp_path / "r.json"
    result = runner.invoke(cli, ["eval", "--policy", str(path), "--episodes", "1", "--level", "1-3", "--houses", "1",
                                 "--max-steps", "4", "--report", str(report)])
    assert result.exit_code == 0, result.output
    assert json.loads(report.read_text())["policy"]["config"]["model"]["depth_input"] is True
    for name in (str(path), "heuristic-depth", "heuristic-map"):  # a robot streams RGB only: refused before connecting
        with pytest.raises(ConfigError, match=f"--policy {re.escape(name)} takes depth frames.*no depth source"):
            _check_before_connecting(cfg, make_policy(name, cfg), None)
