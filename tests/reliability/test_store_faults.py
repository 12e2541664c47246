"""Stores under faults: concurrent writers, a seeded loop of kills, damaged chunks of every array,
damaged metadata, read-only paths. Each case checks the exit code, the one-line message, and that no
committed episode changed."""

from __future__ import annotations

import os
import signal
import subprocess
import time

import numpy as np
import pytest
import zarr

from pixnav_cli.config import load_config
from pixnav_cli.data.generate import generate
from pixnav_cli.data.inspect import verify_store
from pixnav_cli.data.lock import WriterLock
from pixnav_cli.data.store import TrajectoryStore
from pixnav_cli.errors import StoreError
from tests.reliability.helpers import (
    ARRAYS,
    SMALL,
    assert_refused,
    assert_same,
    copy_store,
    ctrl_c_as_a_terminal_delivers_it,
    damage,
    gen_cmd,
    pixnav,
    readonly,
    snapshot,
)

EPISODES = 8
CHUNKS = ("gen.chunk_frames=16",)  # small chunks, so every frame array has several


@pytest.fixture(scope="module")
def reference(tmp_path_factory):
    """The store an uninterrupted run makes (small chunks, so arrays have several)."""
    path = tmp_path_factory.mktemp("ref") / "ref.zarr"
    generate(load_config(None, [*SMALL, *CHUNKS, f"gen.episodes={EPISODES}"]), path)
    return path


def _committed(path) -> int:
    try:
        return TrajectoryStore.open(path).num_episodes
    except StoreError:
        return -1


def _held(path) -> bool:
    """True while another process holds the store's writer lock (False before the store exists)."""
    if not path.is_dir():
        return False
    try:
        WriterLock(path).acquire().release()
        return False
    except StoreError as exc:
        assert "being written by" in str(exc), exc
        return True


# -- one writer -------------------------------------------------------------------------------------
def test_writers_started_together_one_wins_and_the_store_is_intact(tmp_path, reference):
    out = tmp_path / "c.zarr"
    cmd = gen_cmd(out, EPISODES, sets=CHUNKS)
    procs = [subprocess.Popen(cmd, stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True) for _ in range(2)]
    results = [(p.wait(timeout=300), *p.communicate()) for p in procs]
    codes = sorted(rc for rc, _, _ in results)
    assert codes == [0, 2], results
    loser = next(err for rc, _, err in results if rc == 2)
    assert "being written by pid" in loser or "already exists" in loser
    assert verify_store(TrajectoryStore.open(out)).ok
    assert_same(snapshot(out), snapshot(reference))


def test_resume_and_force_refused_while_another_writes(tmp_path, reference):
    out = tmp_path / "c.zarr"
    writer = subprocess.Popen(gen_cmd(out, 500, sets=(*CHUNKS, "gen.flush_frames=1")), stdout=subprocess.DEVNULL,
                              stderr=subprocess.DEVNULL)
    try:
        deadline = time.time() + 120
        while time.time() < deadline and not (_held(out) and _committed(out) >= 1):
            time.sleep(0.05)
        for flag in ("--resume", "--force"):
            proc = pixnav("gen", "--episodes", "500", "--out", str(out), flag, sets=[*SMALL, *CHUNKS])
            assert_refused(proc, "is being written by pid", str(writer.pid))
        assert writer.poll() is None, "the writer finished before the test could race it"
    finally:
        writer.kill()
        writer.wait()
    got, ref = snapshot(out), snapshot(reference)  # the committed episodes are the uninterrupted run's
    e = min(len(got["meta/episode_ends"]), EPISODES)
    n = int(ref["meta/episode_ends"][e - 1])
    for k in ref:
        rows = n if k.startswith("data/") else e
        np.testing.assert_array_equal(got[k][:rows], ref[k][:rows], err_msg=k)


def test_a_killed_writer_leaves_no_lock(tmp_path):
    out = tmp_path / "c.zarr"
    writer = subprocess.Popen(gen_cmd(out, EPISODES), stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL)
    deadline = time.time() + 120
    while time.time() < deadline and not _held(out):
        time.sleep(0.05)
    writer.send_signal(signal.SIGKILL)
    writer.wait()
    assert not _held(out)


def test_ctrl_c_with_workers_exits_130_and_keeps_what_was_committed(tmp_path, reference):
    out = tmp_path / "c.zarr"
    env = {**os.environ, "PYTHONFAULTHANDLER": "1"}  # a hang below dumps every thread's stack on SIGABRT
    with ctrl_c_as_a_terminal_delivers_it():
        proc = subprocess.Popen(gen_cmd(out, 500, "--workers", "2", sets=(*CHUNKS, "gen.flush_frames=1")),
                                stdout=subprocess.DEVNULL, stderr=subprocess.PIPE, text=True, env=env)
    deadline = time.time() + 120
    while time.time() < deadline and _committed(out) < 2:
        time.sleep(0.05)
    proc.send_signal(signal.SIGINT)
    try:
        _, err = proc.communicate(timeout=30)  # read stderr while waiting: a full pipe must not block it
    except subprocess.TimeoutExpired:
        proc.send_signal(signal.SIGABRT)
        _, err = proc.communicate(timeout=30)
        pytest.fail(f"gen did not exit within 30 s of Ctrl-C; its stacks:\n{err[-6000:]}")
    assert proc.returncode == 130, err[-2000:]
    assert not _held(out)
    got, ref = snapshot(out), snapshot(reference)
    e = min(len(got["meta/episode_ends"]), EPISODES)
    assert e >= 2
    n = int(ref["meta/episode_ends"][e - 1])
    for k in ref:
        rows = n if k.startswith("data/") else e
        np.testing.assert_array_equal(got[k][:rows], ref[k][:rows], err_msg=k)


def test_resume_force_is_refused_and_changes_nothing(tmp_path, reference):
    out = copy_store(reference, tmp_path / "c.zarr")
    before = snapshot(out)
    proc = pixnav("gen", "--episodes", "2", "--out", str(out), "--resume", "--force", sets=SMALL)
    assert_refused(proc, "--resume and --force contradict")
    assert_same(snapshot(out), before)


def test_resume_with_fewer_episodes_says_so(tmp_path, reference):
    out = copy_store(reference, tmp_path / "c.zarr")
    proc = pixnav("gen", "--episodes", "3", "--out", str(out), "--resume", sets=[*SMALL, *CHUNKS])
    assert proc.returncode == 0, proc.stderr
    assert f"already holds {EPISODES} episodes" in proc.stderr


# -- kills at random points ---------------------------------------------------------------------------
def test_a_seeded_loop_of_kills_resumes_to_the_same_store(tmp_path, reference):
    """Kill `gen --resume` at random points (seeded) four times, then let it finish: after every kill the
    committed episodes are a prefix of the uninterrupted run's, and the end result is identical."""
    rng = np.random.default_rng(13)
    out = tmp_path / "k.zarr"
    ref = snapshot(reference)
    cmd = gen_cmd(out, EPISODES, "--resume", sets=(*CHUNKS, "gen.flush_frames=1"))
    seen = 0
    for _ in range(4):
        proc = subprocess.Popen(cmd, stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL)
        want = seen + int(rng.integers(1, 3))
        deadline = time.time() + 120
        while time.time() < deadline and proc.poll() is None and _committed(out) < want:
            time.sleep(0.02)
        time.sleep(float(rng.uniform(0.0, 0.4)))  # land anywhere: mid-render, mid-write, between commits
        proc.send_signal(signal.SIGKILL)
        proc.wait()
        got = snapshot(out) if _committed(out) >= 0 else None
        if got is not None:
            e = len(got["meta/episode_ends"])
            n = int(got["meta/episode_ends"][-1]) if e else 0
            for k in ref:
                rows = n if k.startswith("data/") else e
                np.testing.assert_array_equal(got[k], ref[k][:rows], err_msg=k)
            seen = e
    done = subprocess.run(cmd, capture_output=True, text=True, timeout=300)
    assert done.returncode == 0, done.stderr[-2000:]
    assert_same(snapshot(out), ref)
    assert verify_store(TrajectoryStore.open(out)).ok


# -- damaged chunks and metadata ------------------------------------------------------------------------
@pytest.mark.parametrize("how", ["delete", "truncate", "flip"])
@pytest.mark.parametrize("array", ARRAYS)
def test_every_damaged_chunk_is_found_and_refused_on_read(tmp_path, reference, array, how):
    out = copy_store(reference, tmp_path / "d.zarr")
    damage(out, array, how)
    try:
        store = TrajectoryStore.open(out)
    except StoreError as exc:  # episode ends are read on open: refused there
        assert array == "meta/episode_ends" and "meta/episode_ends" in str(exc)
        return
    rep = verify_store(store)
    assert not rep.ok and any(f"chunk {array}/c/0" in v for v in rep.violations), rep.violations
    with pytest.raises(StoreError, match=f"chunk {array}/c/0"):
        for i in range(store.num_episodes):
            store.read_episode(i)


@pytest.mark.parametrize("how", ["delete", "truncate", "flip"])
def test_damaged_frames_give_one_line_in_every_command(tmp_path, reference, how):
    out = copy_store(reference, tmp_path / "d.zarr")
    damage(out, "data/rgb", how)
    proc = pixnav("data", "verify", str(out))
    assert proc.returncode == 1 and "chunk data/rgb/c/0/0/0/0 is damaged" in proc.stdout
    assert_refused(pixnav("data", "show", str(out), "-e", "0", "-o", str(tmp_path / "e.png")), "chunk data/rgb/c/0/0/0/0")
    assert not (tmp_path / "e.png").exists()
    assert_refused(pixnav("train", "--data", str(out), "--preset", "tiny", "--steps", "1", "--out", str(tmp_path / "run"),
                          sets=["train.cache_frames=true"]), "chunk data/rgb/c/0/0/0/0")


@pytest.mark.parametrize("file", ["zarr.json", "data/zarr.json", "data/rgb/zarr.json", "meta/episode_ends/zarr.json",
                                  "meta/goal_pixel/zarr.json"])
@pytest.mark.parametrize("how", ["garbage", "truncate"])
def test_damaged_metadata_is_one_line(tmp_path, reference, file, how):
    out = copy_store(reference, tmp_path / "d.zarr")
    f = out / file
    f.write_bytes(b"\xff\xfe garbage" if how == "garbage" else f.read_bytes()[:10])
    with pytest.raises(StoreError, match="is damaged"):
        TrajectoryStore.open(out)
    assert_refused(pixnav("data", "info", str(out)), file, "is damaged")


def test_a_foreign_array_layout_is_refused(tmp_path, reference):
    out = copy_store(reference, tmp_path / "d.zarr")
    root = zarr.open_group(str(out), mode="r+")
    del root["data/track"]
    assert_refused(pixnav("data", "verify", str(out)), "missing arrays data/track")


# -- paths that cannot be written -------------------------------------------------------------------------
def test_out_under_a_regular_file(tmp_path):
    (tmp_path / "afile").write_text("x")
    proc = pixnav("gen", "--episodes", "1", "--out", str(tmp_path / "afile" / "s.zarr"), sets=SMALL)
    assert_refused(proc, "is a file, not a directory")


def test_read_only_directory_and_store_refused_before_any_work(tmp_path, reference):
    ro = tmp_path / "ro"
    ro.mkdir()
    copy_store(reference, ro / "s.zarr")
    before = snapshot(ro / "s.zarr")
    with readonly(ro) as prefix:
        base = gen_cmd(ro / "new.zarr", 1)
        t0 = time.time()
        new = subprocess.run(prefix + base, capture_output=True, text=True, timeout=120)
        assert_refused(new, "is not writable")
        more = gen_cmd(ro / "s.zarr", EPISODES + 4, "--resume", sets=CHUNKS)
        old = subprocess.run(prefix + more, capture_output=True, text=True, timeout=120)
        assert_refused(old, "not writable")
        assert time.time() - t0 < 60  # refused up front, not after generating
    assert_same(snapshot(ro / "s.zarr"), before)
