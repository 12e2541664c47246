"""Per-episode camera randomisation, version-1 stores, and DAgger relabelling (`gen --relabel-with`)."""

import numpy as np
import pytest
import zarr

from pixnav_cli.actions import Action
from pixnav_cli.config import load_config, with_overrides
from pixnav_cli.data.generate import episode_camera, generate
from pixnav_cli.data.inspect import verify_store
from pixnav_cli.data.relabel import executed_actions
from pixnav_cli.data.store import TrajectoryStore
from pixnav_cli.errors import CheckpointError, ConfigError, StoreError
from pixnav_cli.policy.checkpoint import save_checkpoint
from pixnav_cli.policy.dagger import CHECKPOINT_LEARNER
from pixnav_cli.policy.dataset import EpisodeDataset

SMALL = ["scene.max_rooms=4", "gen.episodes_per_house=4", "gen.houses=3", "gen.max_geodesic_m=3.5", "gen.workers=1"]
RANDOM_CAMERA = ["gen.camera_height_range_m=[0.4,1.3]", "gen.camera_hfov_range_deg=[60,100]"]


def small_cfg(*extra: str):
    return load_config(None, SMALL + list(extra))


@pytest.fixture(scope="module")
def random_camera_store(tmp_path_factory):
    path = tmp_path_factory.mktemp("cam") / "s.zarr"
    assert generate(small_cfg("gen.episodes=5", *RANDOM_CAMERA), path).episodes == 5
    return path


def test_each_episode_draws_its_camera_and_the_labels_use_it(random_camera_store):
    store = TrajectoryStore.open(random_camera_store)
    heights, fovs = store.meta("camera_height_m"), store.meta("camera_hfov_deg")
    assert np.all((heights >= 0.4) & (heights <= 1.3)) and np.all((fovs >= 60) & (fovs <= 100))
    assert len(set(heights.round(3))) == 5
    rep = verify_store(store)  # track labels are projections with each episode's own camera
    assert rep.ok, rep.violations


def test_camera_draw_is_its_own_stream():
    fixed, rand = small_cfg(), small_cfg(*RANDOM_CAMERA)
    assert episode_camera(fixed, 3) == fixed.camera
    assert episode_camera(rand, 3) == episode_camera(rand, 3) != episode_camera(rand, 4)


def test_a_bad_range_names_the_setting():
    with pytest.raises(ConfigError, match="gen.camera_height_range_m"):
        small_cfg("gen.camera_height_range_m=[1.3,0.4]")


def test_a_version_1_store_reads_with_its_config_camera_and_is_not_extended(tmp_path):
    path = tmp_path / "v1.zarr"
    generate(small_cfg("gen.episodes=2"), path)
    root = zarr.open_group(str(path), mode="r+")
    for name in ("camera_height_m", "camera_hfov_deg"):
        del root[f"meta/{name}"]
    root.attrs["version"] = 1
    store = TrajectoryStore.open(path)
    np.testing.assert_allclose(store.meta("camera_height_m"), [0.88, 0.88])
    assert store.read_episode(0).camera_hfov_deg is None
    assert verify_store(store).ok
    with pytest.raises(StoreError, match="version 1"):
        generate(small_cfg("gen.episodes=4"), path, resume=True)


def test_executed_actions_of_expert_episodes_are_their_actions(random_camera_store):
    store = TrajectoryStore.open(random_camera_store)
    for i in range(store.num_episodes):
        rec = store.read_episode(i)
        done = executed_actions(rec.pose, rec.collided)
        np.testing.assert_array_equal(done[:-1], rec.action[:-1])
        assert done[-1] == -1


@pytest.fixture(scope="module")
def learner(tmp_path_factory):
    """An untrained tiny checkpoint: the learner drives badly, which is what DAgger is for."""
    import torch

    from pixnav_cli.policy.model import PixNavPolicy, PixNavSizes  # torch

    cfg = with_overrides(small_cfg(), **{"model.preset": "tiny", "model.prev_action": True, "model.early_fusion": True})
    torch.manual_seed(0)
    stem = tmp_path_factory.mktemp("learner") / "ckpt"
    save_checkpoint(stem, PixNavPolicy(PixNavSizes.from_section(cfg.model)).eval(), cfg, {"step": 0})
    return str(stem) + ".safetensors"


def test_dagger_store_labels_the_learners_states_with_the_expert(learner, tmp_path):
    path = tmp_path / "dagger.zarr"
    cfg = small_cfg("gen.episodes=4", f"gen.relabel_with={learner}", "gen.relabel_beta=0.3", "gen.max_steps=24")
    assert generate(cfg, path, learner=CHECKPOINT_LEARNER).episodes == 4
    store = TrajectoryStore.open(path)
    assert store.attrs["relabel"]["beta"] == 0.3 and len(store.attrs["relabel"]["sha256"]) == 64
    rep = verify_store(store)
    assert rep.ok, rep.violations
    for i in range(store.num_episodes):
        rec = store.read_episode(i)
        stops = np.flatnonzero(rec.action == Action.STOP)
        assert len(stops) <= 1 and (not len(stops) or stops[0] == rec.length - 1)
        assert rec.truncated or rec.action[-1] == Action.STOP
        assert np.all(rec.distance >= 0)
    ds = EpisodeDataset(path, max_steps=64)  # the learner's wrong Stops, for train.wrong_stop_weight
    for i in range(store.num_episodes):
        rec, marks = store.read_episode(i), ds[i]["wrong_stop"]
        wrong = rec.truncated and rec.length < 24  # ended by the learner's Stop, not by gen.max_steps
        assert marks.tolist() == [False] * (rec.length - 1) + [wrong] and ds.wrong_stop[i] == wrong
    # a resume without the learner (or with another one) is refused
    with pytest.raises(StoreError, match="different config"):
        generate(small_cfg("gen.episodes=6", "gen.relabel_beta=0.3", "gen.max_steps=24"), path, resume=True, learner=CHECKPOINT_LEARNER)


def test_a_missing_learner_is_refused_before_any_work(tmp_path):
    with pytest.raises(CheckpointError):
        generate(small_cfg("gen.episodes=2", f"gen.relabel_with={tmp_path / 'none.safetensors'}"), tmp_path / "d.zarr",
                 learner=CHECKPOINT_LEARNER)
    assert not (tmp_path / "d.zarr").exists()


def test_relabelling_without_a_learner_source_is_refused_before_any_work(tmp_path, learner):
    """data/ cannot load a checkpoint itself (it sits below policy/): a caller that names a learner in the
    config but passes no source gets a one-line fix, and no store."""
    with pytest.raises(ConfigError, match="learner=pixnav_cli.policy.dagger.CHECKPOINT_LEARNER"):
        generate(small_cfg("gen.episodes=2", f"gen.relabel_with={learner}"), tmp_path / "d.zarr")
    assert not (tmp_path / "d.zarr").exists()
