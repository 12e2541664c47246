import numpy as np
import pytest
import zarr

from pixnav_cli.config import PixnavConfig
from pixnav_cli.data.store import EpisodeRecord, TrajectoryStore
from pixnav_cli.data.writer import TrajectoryWriter
from pixnav_cli.errors import StoreError


def make_record(t: int, i: int, h: int = 120, w: int = 160) -> EpisodeRecord:
    rng = np.random.default_rng(i)
    return EpisodeRecord(
        rgb=rng.integers(0, 255, (t, h, w, 3), dtype=np.uint8),
        action=np.r_[np.ones(t - 1), 0].astype(np.int8),
        track=rng.uniform(0, 100, (t, 2)).astype(np.float32),
        track_visible=np.ones(t, bool),
        distance=np.arange(t - 1, -1, -1, dtype=np.int32),
        pose=rng.normal(size=(t, 4)).astype(np.float32),
        collided=np.zeros(t, bool),
        goal_pixel=np.array([80, 60], np.float32),
        goal_point=np.array([1, 2, 0], np.float32),
        goal_target=np.array([1, 2], np.float32),
        geodesic_m=2.5,
        scene_seed=7,
        episode_seed=100 + i,
        episode_index=i,
    )


def test_roundtrip(tmp_path):
    cfg = PixnavConfig()
    with TrajectoryWriter.create(tmp_path / "s.zarr", cfg, split="train", flush_frames=10) as w:
        recs = [make_record(t, i) for i, t in enumerate([3, 7, 5])]
        for r in recs:
            w.append(r)
    store = TrajectoryStore.open(tmp_path / "s.zarr")
    assert store.num_episodes == 3 and store.num_frames == 15
    assert list(store.lengths) == [3, 7, 5]
    got = store.read_episode(1)
    np.testing.assert_array_equal(got.rgb, recs[1].rgb)
    np.testing.assert_array_equal(got.distance, recs[1].distance)
    assert got.episode_seed == 101 and store.config.camera.width == 160
    # plain zarr can read it
    root = zarr.open_group(str(tmp_path / "s.zarr"), mode="r")
    assert root.attrs["format"] == "pixnav-trajectories"
    assert root["data/rgb"].shape == (15, 120, 160, 3)


def test_the_rgb_codec_level_is_the_configured_one(tmp_path):
    from pixnav_cli.config import load_config
    from pixnav_cli.errors import ConfigError

    frames = np.tile(np.arange(160, dtype=np.uint8)[None, :, None], (120, 1, 3))  # compressible, unlike noise
    sizes = {}
    for level in (1, 9):
        cfg = load_config(None, [f"gen.codec_level={level}"])
        with TrajectoryWriter.create(tmp_path / f"l{level}.zarr", cfg, split="train") as w:
            rec = make_record(8, 0)
            rec.rgb[:] = frames
            w.append(rec)
        arr = zarr.open_group(str(tmp_path / f"l{level}.zarr"), mode="r")["data/rgb"]
        assert [c.level for c in arr.metadata.codecs if hasattr(c, "level")] == [level]
        np.testing.assert_array_equal(TrajectoryStore.open(tmp_path / f"l{level}.zarr").read_episode(0).rgb, rec.rgb)
        sizes[level] = arr.nbytes_stored()
    assert sizes[9] < sizes[1]
    with pytest.raises(ConfigError, match="lz4 1-9"):
        load_config(None, ["gen.codec=lz4", "gen.codec_level=12"])


def test_leftovers_of_an_interrupted_append_are_invisible_and_repaired(tmp_path):
    cfg = PixnavConfig()
    with TrajectoryWriter.create(tmp_path / "s.zarr", cfg, split="train") as w:
        w.append(make_record(4, 0))
    root = zarr.open_group(str(tmp_path / "s.zarr"), mode="r+")
    root["data/rgb"].append(np.zeros((3, 120, 160, 3), np.uint8), axis=0)  # a crash before the commit
    root["data/action"].append(np.zeros(3, np.int8), axis=0)
    store = TrajectoryStore.open(tmp_path / "s.zarr")
    assert store.num_frames == 4 and store.has_leftovers()
    w = TrajectoryWriter.resume(tmp_path / "s.zarr")
    assert not w.store.has_leftovers()
    w.append(make_record(2, 1))
    w.close()
    store = TrajectoryStore.open(tmp_path / "s.zarr")
    assert store.num_frames == 6 and root["data/rgb"].shape[0] == 6


def _two_committed(tmp_path):
    with TrajectoryWriter.create(tmp_path / "s.zarr", PixnavConfig(), split="train") as w:
        w.append(make_record(4, 0))
        w.flush()
        w.append(make_record(3, 1))
    return zarr.open_group(str(tmp_path / "s.zarr"), mode="r+")


def test_rows_past_the_commit_count_are_not_committed(tmp_path):
    root = _two_committed(tmp_path)
    root["meta/episode_ends"].append(np.array([9, 12]), axis=0)  # a commit killed before its commit record
    store = TrajectoryStore.open(tmp_path / "s.zarr")
    assert store.num_episodes == 2 and store.has_leftovers()
    w = TrajectoryWriter.resume(tmp_path / "s.zarr")
    w.append(make_record(2, 2))
    w.close()
    assert list(TrajectoryStore.open(tmp_path / "s.zarr").episode_ends) == [4, 7, 9]


def test_a_missing_committed_chunk_of_episode_ends_is_damage(tmp_path):
    root = _two_committed(tmp_path)
    (tmp_path / "s.zarr" / "meta" / "episode_ends" / "c" / "0").unlink()
    with pytest.raises(StoreError, match="chunk meta/episode_ends/c/0 is damaged"):
        TrajectoryStore.open(tmp_path / "s.zarr")
    assert root.attrs["committed_episodes"] == 2


def test_old_stores_a_commit_killed_between_resize_and_chunk_write_is_not_committed(tmp_path):
    """Stores without `committed_episodes`: zarr's append writes the new shape, then the chunk, so a kill
    between them leaves a zero tail, which is an interrupted commit only if frames past it exist."""
    root = _two_committed(tmp_path)
    del root.attrs["committed_episodes"]
    root["meta/episode_ends"].resize((4,))  # alone: no interrupted write explains the zeros
    with pytest.raises(StoreError, match="ends in zeros and no interrupted write"):
        TrajectoryStore.open(tmp_path / "s.zarr")
    for name in ("rgb", "action"):  # a real commit writes its frames first
        arr = root[f"data/{name}"]
        arr.append(np.zeros((2, *arr.shape[1:]), arr.dtype), axis=0)
    assert list(root["meta/episode_ends"][:]) == [4, 7, 0, 0]
    store = TrajectoryStore.open(tmp_path / "s.zarr")
    assert store.num_episodes == 2 and store.num_frames == 7 and store.has_leftovers()


def test_damaged_episode_ends_refused(tmp_path):
    cfg = PixnavConfig()
    with TrajectoryWriter.create(tmp_path / "s.zarr", cfg, split="train") as w:
        w.append(make_record(4, 0))
        w.flush()
        w.append(make_record(3, 1))
    root = zarr.open_group(str(tmp_path / "s.zarr"), mode="r+")
    root["meta/episode_ends"][:] = [4, 3]  # committed rows out of order
    with pytest.raises(StoreError, match="not strictly increasing"):
        TrajectoryStore.open(tmp_path / "s.zarr")


def test_refuses_missing_foreign_and_existing(tmp_path):
    with pytest.raises(StoreError, match="pixnav gen"):
        TrajectoryStore.open(tmp_path / "nope.zarr")
    g = zarr.open_group(str(tmp_path / "foreign.zarr"), mode="w")
    g.attrs["format"] = "something-else"
    with pytest.raises(StoreError, match="not a pixnav trajectory store"):
        TrajectoryStore.open(tmp_path / "foreign.zarr")
    (tmp_path / "notzarr").mkdir()
    (tmp_path / "notzarr" / "x.txt").write_text("hi")
    with pytest.raises(StoreError):
        TrajectoryStore.open(tmp_path / "notzarr")
    with pytest.raises(StoreError, match="--resume"):
        TrajectoryWriter.create(tmp_path / "foreign.zarr", PixnavConfig(), split="train")


def test_corrupt_arrays_refused(tmp_path):
    cfg = PixnavConfig()
    with TrajectoryWriter.create(tmp_path / "s.zarr", cfg, split="train") as w:
        w.append(make_record(4, 0))
    root = zarr.open_group(str(tmp_path / "s.zarr"), mode="r+")
    root["data/rgb"].resize((2, 120, 160, 3))
    with pytest.raises(StoreError, match="corrupt"):
        TrajectoryStore.open(tmp_path / "s.zarr")


def test_bad_record_shape_rejected(tmp_path):
    w = TrajectoryWriter.create(tmp_path / "s.zarr", PixnavConfig(), split="train")
    rec = make_record(3, 0, h=60, w=80)
    with pytest.raises(StoreError, match="rgb"):
        w.append(rec)


def test_a_flush_interrupted_midway_is_redone_cleanly(tmp_path, monkeypatch):
    """Ctrl-C inside a flush, then the `with` block's closing flush: no row is written twice."""
    import zarr.core.array

    w = TrajectoryWriter.create(tmp_path / "s.zarr", PixnavConfig(), split="train")
    w.append(make_record(4, 0))
    w.flush()
    rec = make_record(3, 1)
    w.append(rec)
    real, calls = zarr.core.array.Array.append, []

    def append(self, *a, **k):
        calls.append(self.path)
        if len(calls) == 9:  # all frames and one per-episode array are written
            raise KeyboardInterrupt
        return real(self, *a, **k)

    monkeypatch.setattr(zarr.core.array.Array, "append", append)
    with pytest.raises(KeyboardInterrupt):
        w.flush()
    monkeypatch.setattr(zarr.core.array.Array, "append", real)
    w.append(make_record(2, 2))
    w.close()
    store = TrajectoryStore.open(tmp_path / "s.zarr")
    assert list(store.episode_ends) == [4, 7, 9] and not store.has_leftovers()
    np.testing.assert_array_equal(store.read_episode(1).rgb, rec.rgb)
    assert [int(store.read_episode(i).episode_index) for i in range(3)] == [0, 1, 2]
