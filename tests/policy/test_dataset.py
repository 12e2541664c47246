import numpy as np
import pytest
import torch

from pixnav_cli.data.store import TrajectoryStore
from pixnav_cli.errors import StoreError
from pixnav_cli.policy.dataset import EpisodeDataset, SequentialBatches, StepBatchSampler, collate_episodes


def test_episodes_match_the_store_and_labels_are_normalised(stores):
    train, _ = stores
    store = TrajectoryStore.open(train)
    ds = EpisodeDataset(train, max_steps=64)
    assert len(ds) == store.num_episodes == 16
    for i in (0, 7, 15):
        rec, item = store.read_episode(i), ds[i]
        np.testing.assert_array_equal(item["rgb"], rec.rgb)
        np.testing.assert_array_equal(item["action"], rec.action)
        np.testing.assert_allclose(item["track"] * [159, 119], rec.track, rtol=1e-6)
        np.testing.assert_array_equal(item["distance"], rec.distance)
        np.testing.assert_array_equal(item["goal_pixel"], rec.goal_pixel)
    short = EpisodeDataset(train, max_steps=3)
    assert max(len(short[i]["action"]) for i in range(len(short))) == 3 and short.lengths.max() == 3


def test_collate_pads_right_and_marks_valid_steps(stores):
    ds = EpisodeDataset(stores[0], max_steps=64)
    items = [ds[i] for i in range(4)]
    batch = collate_episodes(items)
    lengths = [len(it["action"]) for it in items]
    assert batch["rgb"].shape == (4, max(lengths), 120, 160, 3) and batch["rgb"].dtype == torch.uint8
    assert batch["valid"].sum(1).tolist() == lengths
    assert torch.equal(batch["goal_rgb"], batch["rgb"][:, 0])
    b = int(np.argmin(lengths))
    assert not batch["valid"][b, lengths[b]:].any() and batch["rgb"][b, lengths[b]:].sum() == 0


def test_batch_order_is_a_function_of_seed_and_step():
    a = StepBatchSampler(10, 4, seed=5, start=0, end=6)
    b = StepBatchSampler(10, 4, seed=5, start=3, end=6)
    assert list(a)[3:] == list(b)  # resuming at step 3 sees the same batches
    first_epoch = sum(list(a)[:2], [])
    assert len(set(first_epoch)) == 8  # no repeats inside an epoch
    ranks = [StepBatchSampler(10, 2, seed=5, start=0, end=1, rank=r, world=2).indices(0) for r in (0, 1)]
    assert not set(ranks[0]) & set(ranks[1]) and all(len(r) == 2 for r in ranks)
    assert list(SequentialBatches(5, 2)) == [[0, 1], [2, 3], [4]]


def test_missing_store_names_the_fix(tmp_path):
    with pytest.raises(StoreError, match="pixnav gen"):
        EpisodeDataset(tmp_path / "none.zarr", 64)


def test_the_frame_cache_holds_exactly_what_the_model_would_see(stores, tiny_cfg):
    from pixnav_cli.policy.model import PixNavPolicy, PixNavSizes

    model = PixNavPolicy(PixNavSizes.from_section(tiny_cfg.model)).eval()
    size = (model.cfg.input_height, model.cfg.input_width)
    plain, cached = EpisodeDataset(stores[0], 64), EpisodeDataset(stores[0], 64, cache_size=size)
    for i in (0, 5, 15):
        a, b = plain[i], cached[i]
        assert b["rgb"].shape[1:3] == size and b["goal_rgb"].shape == a["goal_rgb"].shape == (120, 160, 3)
        np.testing.assert_array_equal(b["goal_rgb"], a["goal_rgb"])
        with torch.no_grad():  # the model's own resize of the full frames == the cached frames
            np.testing.assert_array_equal(model._pixels(torch.from_numpy(a["rgb"])).numpy(),
                                          model._pixels(torch.from_numpy(b["rgb"])).numpy())
        for k in ("action", "track", "distance", "prev_action"):
            np.testing.assert_array_equal(a[k], b[k])


def test_previous_actions_and_several_stores(stores):
    from pixnav_cli.actions import START_ACTION
    from pixnav_cli.policy.dataset import ConcatEpisodes

    a, b = EpisodeDataset(stores[0], 64), EpisodeDataset(stores[1], 64)
    item = a[3]
    assert item["prev_action"][0] == START_ACTION
    np.testing.assert_array_equal(item["prev_action"][1:], item["action"][:-1])
    both = ConcatEpisodes([a, b])
    assert len(both) == len(a) + len(b) == 22 and len(both.lengths) == 22
    np.testing.assert_array_equal(both[len(a) + 2]["rgb"], b[2]["rgb"])
    np.testing.assert_array_equal(both[1]["action"], a[1]["action"])


def test_odometry_in_training_is_what_the_runner_computes_on_the_robot(tmp_path):
    """Train/inference parity of model.dead_reckoning on a generated store with collisions: stepping a runner
    through an episode's executed actions and bump flags gives the dataset's features at every step."""
    from pixnav_cli.config import with_overrides
    from pixnav_cli.policy.model import PixNavPolicy, PixNavSizes
    from pixnav_cli.policy.runner import PolicyRunner
    from tests.policy.synthetic import make_store

    path = make_store(tmp_path / "s.zarr", 4, seed=3, min_len=6, max_len=12)
    ds = EpisodeDataset(path, max_steps=64)
    ds.collided[::3] = True  # bumps: a MoveAhead before one did not move
    cfg = with_overrides(ds.config, **{"model.preset": "tiny", "model.dead_reckoning": True, "model.prev_action": True})
    runner = PolicyRunner(PixNavPolicy(PixNavSizes.from_section(cfg.model)).eval(), cfg)
    for i in range(len(ds)):
        item = ds[i]
        s, e = int(ds.starts[i]), int(ds.starts[i]) + len(item["action"])
        collided, done = ds.collided[s:e], ds._executed(s, e)
        camera = cfg.camera.model_copy(update={"height_m": float(ds.camera[i, 0]), "hfov_deg": float(ds.camera[i, 1])})
        runner.reset(item["goal_rgb"], tuple(item["goal_pixel"]), camera=camera)
        for t in range(len(done)):
            frame = item["goal_rgb"]  # the frames do not matter here, only the bookkeeping
            runner.step(frame, collided=bool(collided[t]))
            np.testing.assert_allclose(runner.reckoner.features(), item["odometry"][t], atol=1e-6)
            runner.executed(int(done[t]) if done[t] >= 0 else 0)
        assert np.abs(np.diff(item["odometry"][:, 2])).max() > 0  # the robot did move toward or away from the goal


def test_metric_targets_are_the_goal_range_and_bearing_in_the_robot_frame(stores):
    from pixnav_cli.policy.dataset import goal_metrics

    # a robot at the origin facing +x (yaw 0), then facing +y: a goal at (0, 2) is 90 deg to the left, then ahead
    pose = np.array([[0.0, 0.0, 0.0, 0.0], [0.0, 0.0, np.pi / 2, 0.0], [1.0, 2.0, 0.0, 0.0]], np.float32)
    m = goal_metrics(pose, np.array([0.0, 2.0], np.float32))
    np.testing.assert_allclose(m["goal_range"], [2.0, 2.0, 1.0], atol=1e-6)
    np.testing.assert_allclose(m["goal_bearing"], [[1.0, 0.0], [0.0, 1.0], [0.0, -1.0]], atol=1e-6)  # (sin, cos)
    # the dataset computes them from each step's stored pose and the episode's navigable target
    ds, store = EpisodeDataset(stores[0], max_steps=64), TrajectoryStore.open(stores[0])
    rec, item = store.read_episode(3), ds[3]
    want = np.hypot(*(rec.goal_target[None] - rec.pose[:, :2]).T)
    np.testing.assert_allclose(item["goal_range"], want, rtol=1e-5)
    batch = collate_episodes([ds[i] for i in range(4)])
    assert batch["goal_range"].shape == batch["valid"].shape and batch["goal_bearing"].shape[-1] == 2
