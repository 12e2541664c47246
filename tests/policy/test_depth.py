"""Coarse depth as an auxiliary target (model.depth_head): labels rendered at the stored poses, their cache, the
head grown from a checkpoint without it, and a training run that uses them."""

import json

import numpy as np
import pytest
import torch

from pixnav_cli.config import load_config, with_overrides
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
    d[0, 31] = 1e-6  # nearer than MIN_M: clipped
    g = depth.log_depth_grid(d, (2, 2))
    assert g.shape == (2, 2) and np.isclose(g[0, 0], 1.0) and np.isclose(g[1, 1], 0.0)
    assert np.isclose(g[0, 1], np.log(depth.MIN_M) / (12 * 16))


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
    assert "depth" not in ds[e]  # labels travel only once attached
    ds.attach_depth(labels)
    assert ds[e]["depth"].shape == (ds.lengths[e], *depth.LABEL_SIZE)


def test_the_cache_is_read_when_it_matches_and_rendered_again_when_it_does_not(sim_store, tmp_path, monkeypatch):
    ds = EpisodeDataset(sim_store, max_steps=64)
    first = depth.depth_labels(ds, tmp_path)
    (cache,) = tmp_path.glob("depth-s.zarr-*.npy")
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
    assert b["depth"].shape == (n, 6, 8)  # the tiny preset's 64x48 input: a stride-8 grid of 8x6
    batch["depth"] = torch.full((*batch["valid"].shape, *depth.LABEL_SIZE), 1.0)
    base, _ = policy_loss(a, batch, cfg.train, 160, 120)
    loss, m = policy_loss(b, batch, cfg.train, 160, 120)
    assert loss > base and m["depth_l1"] > 0
    exact = dict(b, depth=torch.ones_like(b["depth"]))  # a perfect prediction adds nothing
    torch.testing.assert_close(policy_loss(exact, batch, cfg.train, 160, 120)[0], base)
    padded = collate_episodes([dict(EpisodeDataset(stores[0], max_steps=64)[i], depth=np.ones((n, 12, 16), np.float32)[:1])
                               for i in range(2)])
    assert padded["depth"].shape[:2] == padded["valid"].shape


def test_training_with_the_head_renders_labels_once_into_the_run(sim_store, tiny_cfg, tmp_path):
    from pixnav_cli.policy.train import train_policy

    cfg = with_overrides(tiny_cfg, **{"model.depth_head": True, "train.steps": 2})
    train_policy(cfg, sim_store, tmp_path / "run", val=sim_store)
    rows = [json.loads(line) for line in (tmp_path / "run" / "metrics.jsonl").read_text().splitlines()]
    assert any("depth_l1" in r for r in rows) and all(np.isfinite(r["loss"]) for r in rows if "loss" in r)
    assert len(list((tmp_path / "run" / "depth-labels").glob("*.npy"))) == 1  # train and val are one store here
