"""Stores on object storage, against a real S3-compatible server on 127.0.0.1 (moto's standalone server):
generate, kill, resume, verify, train, damage, a second writer, a lost lease."""

import os
import subprocess
import sys
import threading
import time

import numpy as np
import pytest
import zarr

from pixnav_cli.data.generate import generate
from pixnav_cli.data.inspect import verify_store
from pixnav_cli.data.location import S3Lease, store_location
from pixnav_cli.data.store import DATA_FIELDS, META_FIELDS, TrajectoryStore
from pixnav_cli.errors import StoreError
from tests.data.test_generate import SMALL, interrupt_creation, small_cfg
from tests.procs import kill_once_committed

ARRAYS = [f"data/{n}" for n in DATA_FIELDS] + [f"meta/{n}" for n in META_FIELDS] + ["meta/episode_ends"]


@pytest.fixture(scope="module")
def local8(tmp_path_factory):
    path = tmp_path_factory.mktemp("s3ref") / "ref.zarr"
    generate(small_cfg("gen.episodes=8"), path)
    return path


def assert_same(local, url):
    a = TrajectoryStore.open(local)
    b = TrajectoryStore.open(url)
    assert b.num_episodes == a.num_episodes
    for k in ARRAYS:
        rows = a.num_frames if k.startswith("data/") else a.num_episodes
        np.testing.assert_array_equal(a.read(k, slice(0, rows)), b.read(k, slice(0, rows)), err_msg=k)
    assert a.attrs["fingerprint"] == b.attrs["fingerprint"] and a.attrs["committed_episodes"] == b.attrs["committed_episodes"]


def test_generate_on_s3_equals_local_and_verifies(s3_env, local8):
    url = f"s3://{s3_env}/runs/train.zarr"
    stats = generate(small_cfg("gen.episodes=8"), url)
    assert stats.episodes == 8
    assert_same(local8, url)
    store = TrajectoryStore.open(url)
    assert verify_store(store).ok and store.disk_bytes() > 0 and str(store.path) == url
    # plain zarr reads it too (the layout needs no pixnav)
    root = zarr.open_group(store_location(url).zarr_store(read_only=True), mode="r")
    assert root["data/rgb"].shape[0] == store.num_frames


def test_resume_on_s3_after_a_real_kill(s3_env, local8):
    url = f"s3://{s3_env}/killed.zarr"
    sets = sum((["--set", s] for s in SMALL), []) + ["--set", "gen.flush_frames=1"]
    cmd = [sys.executable, "-m", "pixnav_cli", *sets, "gen", "--episodes", "8", "--out", url]
    env = {**os.environ, "PYTHONUNBUFFERED": "1"}
    done = kill_once_committed(cmd, url, at_least=2, env=env)
    assert done < 8, "the run finished before it could be killed; the test needs a bigger run"
    # the killed writer's lease is still there; its holder is a dead process on this host, so it is taken over
    res = subprocess.run([*cmd, "--resume"], capture_output=True, text=True, env=env)
    assert res.returncode == 0, res.stderr
    assert_same(local8, url)


def test_a_second_writer_is_refused_and_a_lapsed_lease_is_taken_over(s3_env):
    url = f"s3://{s3_env}/leased.zarr"
    loc = store_location(url)
    first = S3Lease(loc, lease_s=1.5).acquire()
    try:
        with pytest.raises(StoreError, match="is being written by pid"):
            S3Lease(loc, lease_s=1.5).acquire()
        with first._mutex:  # the first writer hangs: no renewal for longer than its lease
            time.sleep(2.0)
            second = S3Lease(loc, lease_s=1.5).acquire()  # a live holder on this host, but its lease lapsed
        deadline = time.time() + 5
        while first._lost is None and time.time() < deadline:  # its next renewal finds the lease gone
            time.sleep(0.1)
        with pytest.raises(StoreError, match="lost its lease"):
            first.check()
        second.check()
        second.release()
        assert not loc.fs.exists(second.key)  # released: the next writer gets it at once
    finally:
        first.release()


def test_a_writer_that_lost_its_lease_commits_nothing(s3_env):
    from pixnav_cli.data.writer import TrajectoryWriter

    url = f"s3://{s3_env}/lost.zarr"
    cfg = small_cfg("gen.episodes=2")
    generate(cfg, url)
    writer = TrajectoryWriter.resume(url)
    writer.lock._lost = "another writer took the lease over"  # what the renewal thread records
    rec = TrajectoryStore.open(url).read_episode(0)
    writer._buffer.append(rec)
    with pytest.raises(StoreError, match="lost its lease"):
        writer.flush()
    writer.lock.release()
    assert TrajectoryStore.open(url).num_episodes == 2


def test_damage_on_s3_is_refused(s3_env):
    import boto3

    url = f"s3://{s3_env}/damaged.zarr"
    generate(small_cfg("gen.episodes=2"), url)
    boto3.client("s3").put_object(Bucket=s3_env, Key="damaged.zarr/data/rgb/c/0/0/0/0", Body=b"not a chunk")
    store = TrajectoryStore.open(url)
    with pytest.raises(StoreError, match="chunk data/rgb/c/0/0/0/0 is damaged"):
        store.read_episode(0)
    assert [k for _, k, _ in store.scan_chunks()] == ["c/0/0/0/0"]


def test_train_reads_an_s3_store(s3_env, tmp_path):
    from pixnav_cli.config import load_config
    from pixnav_cli.policy.train import train_policy

    url = f"s3://{s3_env}/t.zarr"
    generate(small_cfg("gen.episodes=3"), url)
    cfg = load_config(None, ["model.preset=tiny", "train.steps=2", "train.batch_size=2", "train.val_interval=0",
                             "train.log_interval=1", "train.logger=none", "train.checkpoint_interval=2"])
    summary = train_policy(cfg, [url], tmp_path / "run", val=url)
    assert summary.step == 2 and summary.last.exists()


def test_cli_messages_for_object_storage(s3_env, runner, cli):
    res = runner.invoke(cli, ["data", "info", f"s3://{s3_env}-missing/x.zarr"])
    assert res.exit_code == 2 and "no dataset at" in res.output
    res = runner.invoke(cli, ["gen", "--episodes", "1", "--out", f"s3://{s3_env}-missing/x.zarr"])
    assert res.exit_code == 2 and "does not exist: create it (aws s3 mb" in res.output
    res = runner.invoke(cli, ["data", "info", "gs://bucket/x.zarr"])
    assert res.exit_code == 2 and "gs:// is not supported" in res.output


def test_concurrent_readers_while_writing(s3_env):
    """A reader sees only committed episodes while a writer appends (the commit record is one PUT)."""
    url = f"s3://{s3_env}/live.zarr"
    cfg = small_cfg("gen.episodes=6", "gen.flush_frames=1")
    seen: list[int] = []
    errors: list[Exception] = []
    stop = threading.Event()

    def read() -> None:
        while not stop.is_set():
            try:
                s = TrajectoryStore.open(url)
                n = s.num_episodes
                if n:
                    s.read_episode(n - 1)
                seen.append(n)
            except StoreError as exc:
                if not any(m in str(exc) for m in ("no dataset", "not a pixnav", "holds no episodes yet", "missing arrays")):
                    errors.append(exc)
            time.sleep(0.05)

    t = threading.Thread(target=read)
    t.start()
    try:
        generate(cfg, url)
    finally:
        stop.set()
        t.join()
    assert not errors, errors[:1]
    assert seen == sorted(seen)


def test_resume_on_s3_restarts_a_store_whose_creation_was_interrupted(s3_env, local8, monkeypatch):
    url = f"s3://{s3_env}/half.zarr"
    interrupt_creation(monkeypatch, small_cfg("gen.episodes=8"), url)
    with pytest.raises(StoreError, match="holds no episodes yet"):
        TrajectoryStore.open(url)
    generate(small_cfg("gen.episodes=8"), url, resume=True)
    assert_same(local8, url)
