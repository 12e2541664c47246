"""Full disks and stop signals on the real CLI (issue #31): exit 2 with one line on a full disk, 130/143/129
with one line on Ctrl-C/SIGTERM/SIGHUP, and nothing committed lost.

A full disk is a real one: a small tmpfs mounted for the test (CI runs as root). Where mounting is not
allowed, RLIMIT_FSIZE stands in for it (a write past the limit fails with EFBIG, as a full disk fails with
ENOSPC); a test that needs a real mount is skipped there.
"""

from __future__ import annotations

import os
import resource
import shutil
import signal
import subprocess
import sys
import time
from contextlib import contextmanager
from pathlib import Path

import pytest

from tests.reliability.helpers import (
    SMALL,
    assert_same,
    ctrl_c_as_a_terminal_delivers_it,
    error_line,
    gen_cmd,
    snapshot,
)


def _mount_tmpfs(path: Path, size_kb: int) -> bool:
    path.mkdir(parents=True, exist_ok=True)
    if os.geteuid() != 0 or not shutil.which("mount"):
        return False
    return subprocess.run(["mount", "-t", "tmpfs", "-o", f"size={size_kb}k", "tmpfs", str(path)],
                          capture_output=True).returncode == 0


@contextmanager
def small_disk(path: Path, size_kb: int):
    """`path` on a disk of `size_kb`: (folder, preexec_fn for the child or None)."""
    if _mount_tmpfs(path, size_kb):
        try:
            yield path, None
        finally:
            subprocess.run(["umount", "-l", str(path)], capture_output=True)
        return

    def limit():  # no mount here: files the child writes may not grow past size_kb
        signal.signal(signal.SIGXFSZ, signal.SIG_IGN)
        resource.setrlimit(resource.RLIMIT_FSIZE, (size_kb * 1024, size_kb * 1024))

    yield path, limit


def _env() -> dict:
    return {**os.environ, "OMP_NUM_THREADS": "1", "COLUMNS": "200", "NO_COLOR": "1"}


def run(cmd: list[str], preexec=None, timeout: float = 300) -> subprocess.CompletedProcess:
    return subprocess.run(cmd, capture_output=True, text=True, timeout=timeout, env=_env(), preexec_fn=preexec)


def cli(*args: str, sets: tuple[str, ...] = ()) -> list[str]:
    return [sys.executable, "-m", "pixnav_cli", *sum((["--set", s] for s in sets), []), *args]


def assert_full(proc: subprocess.CompletedProcess, *fragments: str) -> str:
    """Exit 2 and one error line about the full disk. Also allowed: the space check's warning (where --force
    started the run anyway) and, for a run that got going, its progress bar as it stood (by design: it
    shows how far the run got)."""
    assert proc.returncode == 2, f"rc={proc.returncode}\n{proc.stderr[-2000:]}"
    kept = "\n".join(ln for ln in proc.stderr.splitlines() if not ln.startswith("warning:") and "━" not in ln)
    line = error_line(subprocess.CompletedProcess(proc.args, proc.returncode, proc.stdout, kept))
    assert any(k in line for k in ("no space left", "file-size limit")), line
    for frag in fragments:
        assert frag in line, f"{frag!r} not in {line!r}"
    return line


@pytest.fixture(scope="module")
def reference(tmp_path_factory):
    """An uninterrupted 24-episode store of the small config, flushed every 32 frames."""
    out = tmp_path_factory.mktemp("ref") / "ref.zarr"
    proc = run(gen_cmd(out, 24, sets=("gen.flush_frames=32",)))
    assert proc.returncode == 0, proc.stderr[-2000:]
    return snapshot(out)


@pytest.mark.parametrize("workers,size_kb", [(1, 40), (1, 700), (2, 700)])
def test_gen_on_a_full_disk_is_one_line_and_resumes_identically(tmp_path, reference, workers, size_kb):
    """No episode committed yet (40 kB) or some (700 kB), with one worker and two: exit 2, one line naming
    the store and --resume; after space is freed (the store moved to a bigger disk), --resume makes exactly
    the store an uninterrupted run makes."""
    with small_disk(tmp_path / "disk", size_kb) as (disk, preexec):
        out = disk / "s.zarr"
        cmd = gen_cmd(out, 24, "--workers", str(workers), "--force", sets=("gen.flush_frames=32",))
        proc = run(cmd, preexec)
        line = assert_full(proc, str(out), "--resume")
        committed = 0 if "no episode was committed" in line else None
        moved = shutil.copytree(out, tmp_path / "big" / "s.zarr") if out.exists() else None
    if committed is None:  # some episodes were committed: they are all readable
        assert snapshot(moved)["meta/episode_ends"].size > 0
    resumed = tmp_path / "big" / "s.zarr"
    proc = run(gen_cmd(resumed, 24, "--workers", str(workers), "--resume", sets=("gen.flush_frames=32",)))
    assert proc.returncode == 0, proc.stderr[-2000:]
    assert_same(snapshot(resumed), reference)


def test_gen_refuses_a_store_the_disk_cannot_hold_before_any_work(tmp_path):
    with small_disk(tmp_path / "disk", 200) as (disk, preexec):
        if preexec is not None:
            pytest.skip("needs a real small disk (tmpfs): the free-space check reads the file system")
        out = disk / "s.zarr"
        proc = run(gen_cmd(out, 500), preexec)
        assert proc.returncode == 2
        line = error_line(proc)
        assert "500 more episodes take about" in line and "--force" in line, line
        assert not out.exists()  # nothing half-written


@pytest.fixture(scope="module")
def tiny_store(tmp_path_factory):
    out = tmp_path_factory.mktemp("train") / "t.zarr"
    assert run(gen_cmd(out, 6)).returncode == 0
    return out


def fill(disk: Path, leave_bytes: int) -> None:
    """Take all but `leave_bytes` of the disk's free space."""
    free = shutil.disk_usage(disk).free
    with open(disk / "filler", "wb") as f:
        f.truncate(0)
        f.write(b"\0" * max(0, free - leave_bytes))


@pytest.fixture
def roomy_tmpfs(tmp_path):
    """A 64 MB tmpfs to fill by hand (the tests that need a file system's own free space)."""
    disk = tmp_path / "disk"
    if not _mount_tmpfs(disk, 64 * 1024):
        pytest.skip("needs a tmpfs mount (root): RLIMIT_FSIZE limits one file, not a disk")
    yield disk
    subprocess.run(["umount", "-l", str(disk)], capture_output=True)


def test_train_filling_up_during_a_checkpoint_keeps_the_last_good_one(roomy_tmpfs, tiny_store):
    from pixnav_cli.policy.checkpoint import load_checkpoint

    sets = ("model.preset=tiny", "train.batch_size=2", "train.log_interval=1", "train.checkpoint_interval=2",
            "train.num_workers=0", "train.logger=none")
    run_dir = roomy_tmpfs / "run"
    first = run(cli("train", "--data", str(tiny_store), "--steps", "2", "--out", str(run_dir), sets=sets))
    assert first.returncode == 0, first.stderr[-2000:]
    good = (run_dir / "last.safetensors").read_bytes()
    fill(roomy_tmpfs, 20_000)
    proc = run(cli("train", "--data", str(tiny_store), "--steps", "6", "--out", str(run_dir), "--resume"))
    assert_full(proc, "checkpoint", "--resume")
    assert (run_dir / "last.safetensors").read_bytes() == good  # the last good checkpoint, whole
    load_checkpoint(run_dir / "last.safetensors")
    assert not list(run_dir.glob(".*.tmp"))  # no cut-short temporary file left behind


@pytest.mark.parametrize("extra", ["report", "html", "videos"])
def test_eval_outputs_on_a_full_disk_keep_the_earlier_report(roomy_tmpfs, extra):
    report = roomy_tmpfs / "r.json"
    ok = run(cli("eval", "--policy", "expert", "--episodes", "1", "--report", str(report), sets=tuple(SMALL)))
    assert ok.returncode == 0, ok.stderr[-2000:]
    before = report.read_bytes()
    fill(roomy_tmpfs, 4096)
    target = {"report": ["--report", str(report)], "html": ["--html", str(roomy_tmpfs / "page")],
              "videos": ["--videos", str(roomy_tmpfs / "vids"), "--report", str(report)]}[extra]
    proc = run(cli("eval", "--policy", "expert", "--episodes", "2", *target, sets=tuple(SMALL)))
    assert_full(proc)
    assert report.read_bytes() == before


def test_scene_out_on_a_full_disk(tmp_path):
    with small_disk(tmp_path / "disk", 60) as (disk, preexec):
        proc = run(cli("scene", "--seed", "1", "--out", str(disk / "house")), preexec)
        assert_full(proc)


def test_drive_record_on_a_full_disk_stops_the_robot_first(tmp_path):
    with small_disk(tmp_path / "disk", 60) as (disk, preexec):
        proc = run(cli("drive", "--robot", "sim", "--pixel", "80,70", "--policy", "expert", "--max-steps", "20",
                       "--record", str(disk / "rec.zarr"), sets=tuple(SMALL)), preexec)
        steps = [ln for ln in proc.stderr.splitlines() if ln.startswith("step ")]  # drive's live status, by design
        proc.stderr = "\n".join(ln for ln in proc.stderr.splitlines() if not ln.startswith("step "))
        assert steps
        assert_full(proc, "rec.zarr", "the robot was stopped first")


@pytest.mark.parametrize("sig,code", [(signal.SIGTERM, 143), (signal.SIGHUP, 129), (signal.SIGINT, 130)])
def test_a_stop_signal_commits_says_how_to_resume_and_resumes_identically(tmp_path, reference, sig, code):
    out = tmp_path / "s.zarr"
    cmd = gen_cmd(out, 24, "--workers", "2", sets=("gen.flush_frames=32",))
    with ctrl_c_as_a_terminal_delivers_it():
        proc = subprocess.Popen(cmd, stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True, env=_env())
    from pixnav_cli.data.store import TrajectoryStore
    from pixnav_cli.errors import StoreError

    deadline = time.time() + 180
    while time.time() < deadline and proc.poll() is None:
        try:
            if TrajectoryStore.open(out).num_episodes >= 4:
                break
        except StoreError:
            pass
        time.sleep(0.05)
    proc.send_signal(sig)
    _, err = proc.communicate(timeout=120)
    assert proc.returncode == code, err[-2000:]
    lines = [ln for ln in err.splitlines() if ln.strip() and not ln.startswith("pybullet build time")]
    stops = [ln for ln in lines if ln.startswith("stopped by")]
    assert len(stops) == 1 and "--resume" in stops[0] and str(out) in stops[0], err[-2000:]
    assert "leaked semaphore" not in err and "Traceback" not in err and "Task was destroyed" not in err, err[-2000:]
    again = run(gen_cmd(out, 24, "--workers", "2", "--resume", sets=("gen.flush_frames=32",)))
    assert again.returncode == 0, again.stderr[-2000:]
    assert_same(snapshot(out), reference)
