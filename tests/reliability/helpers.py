"""Shared pieces of the fault-injection suite: real `pixnav` processes, store snapshots, damage."""

from __future__ import annotations

import os
import shutil
import signal
import subprocess
import sys
from collections.abc import Iterator
from contextlib import contextmanager
from pathlib import Path

import numpy as np
import pytest
import zarr

from pixnav_cli.data.store import DATA_FIELDS, META_FIELDS

#: a small, fast generation config (houses of at most 4 rooms, 4 episodes per house)
SMALL = ["scene.max_rooms=4", "gen.episodes_per_house=4", "gen.houses=3", "gen.max_geodesic_m=3.5", "gen.workers=1"]
ARRAYS = [f"data/{k}" for k in DATA_FIELDS] + [f"meta/{k}" for k in META_FIELDS] + ["meta/episode_ends"]


@contextmanager
def ctrl_c_as_a_terminal_delivers_it() -> Iterator[None]:
    """SIGINT handled by Python's default handler while the block runs, as a terminal's Ctrl-C finds it.

    A shell ignores SIGINT for a background job (`make test &`, nohup), and an ignored SIGINT stays ignored
    in this process and across exec: a test of what Ctrl-C does would see nothing happen. A child started
    in the block gets the default disposition (exec resets a handled signal to default)."""
    previous = signal.signal(signal.SIGINT, signal.default_int_handler)
    try:
        yield
    finally:
        signal.signal(signal.SIGINT, previous)


def pixnav(*args: str, sets: list[str] | None = None, timeout: float = 300, **kw) -> subprocess.CompletedProcess:
    """Run the real CLI in a fresh process; returns the completed process (text output)."""
    cmd = [sys.executable, "-m", "pixnav_cli", *sum((["--set", s] for s in sets or []), []), *args]
    env = {**os.environ, "OMP_NUM_THREADS": "1", "COLUMNS": "200", "NO_COLOR": "1"}
    return subprocess.run(cmd, capture_output=True, text=True, timeout=timeout, env=env, **kw)


def gen_cmd(out: Path, episodes: int, *extra: str, sets: tuple[str, ...] = ()) -> list[str]:
    """`pixnav gen` with the small config plus `sets`, as a command line for subprocess."""
    return [sys.executable, "-m", "pixnav_cli", *sum((["--set", s] for s in [*SMALL, *sets]), []), "gen",
            "--episodes", str(episodes), "--out", str(out), *extra]


def error_line(proc: subprocess.CompletedProcess) -> str:
    """The one red error line; fails the test if stderr holds a traceback or more than one error."""
    err = proc.stderr
    assert "Traceback" not in err and "╭" not in err, f"a traceback instead of one line:\n{err[-2000:]}"
    lines = [ln for ln in err.splitlines() if ln.startswith("error:")]
    assert len(lines) == 1, f"expected one error line, got:\n{err[-2000:]}"
    others = [ln for ln in err.splitlines() if ln.strip() and not ln.startswith(("error:", "note:", "pybullet build time"))]
    assert not others, f"the error is not the one line shown:\n{err[-2000:]}"  # e.g. a progress bar at 0 (a note
    # said when the run started, such as eval's line about videos, is not part of the error)
    return lines[0]


def assert_refused(proc: subprocess.CompletedProcess, *fragments: str) -> str:
    """Exit code 2 with one error line holding every fragment."""
    assert proc.returncode == 2, f"rc={proc.returncode}\n{proc.stdout[-1000:]}\n{proc.stderr[-2000:]}"
    line = error_line(proc)
    for frag in fragments:
        assert frag in line, f"{frag!r} not in {line!r}"
    return line


def snapshot(path: Path) -> dict[str, np.ndarray]:
    """Every array of a store, committed rows only."""
    from pixnav_cli.data.store import TrajectoryStore

    root = zarr.open_group(str(path), mode="r")
    ends = TrajectoryStore.open(path).episode_ends  # rows past the commit record are not the store's
    n, e = (int(ends[-1]) if len(ends) else 0), len(ends)
    return {k: root[k][: (n if k.startswith("data/") else e)] for k in ARRAYS}


def assert_same(a: dict, b: dict) -> None:
    assert a.keys() == b.keys()
    for k in a:
        np.testing.assert_array_equal(a[k], b[k], err_msg=k)


def damage(store: Path, array: str, how: str, chunk: int = 0) -> Path:
    """Damage one chunk file of `array`: 'delete' it, 'truncate' it to a third, or 'flip' bytes in it."""
    arr = zarr.open_group(str(store), mode="r")[array]
    key = arr.metadata.encode_chunk_key((chunk, *(0,) * (len(arr.shape) - 1)))
    f = store / array / key
    assert f.is_file(), f
    if how == "delete":
        f.unlink()
    elif how == "truncate":
        data = f.read_bytes()
        f.write_bytes(data[: max(1, len(data) // 3)])
    elif how == "flip":
        data = bytearray(f.read_bytes())
        for i in (len(data) // 2, len(data) - 5):
            data[i] ^= 0xFF
        f.write_bytes(bytes(data))
    else:
        raise ValueError(how)
    return f


def copy_store(src: Path, dst: Path) -> Path:
    shutil.copytree(src, dst)
    return dst


def readonly(path: Path):
    """A context that makes `path` read-only for this process's children: a read-only bind mount in a
    private mount namespace when run as root (root ignores file modes), else chmod. Yields a command
    prefix to run the child under; skips the test where neither works."""
    import contextlib
    import stat

    @contextlib.contextmanager
    def ctx():
        if os.geteuid() != 0:
            modes = {p: p.stat().st_mode for p in [path, *path.rglob("*")]}
            for p in modes:
                p.chmod(modes[p] & ~(stat.S_IWUSR | stat.S_IWGRP | stat.S_IWOTH))
            try:
                yield []
            finally:
                for p, m in modes.items():
                    p.chmod(m)
            return
        probe = subprocess.run(["unshare", "-m", "sh", "-c", f"mount --bind '{path}' '{path}' && mount -o remount,ro,bind '{path}'"],
                               capture_output=True)
        if probe.returncode != 0:
            pytest.skip("running as root without mount namespaces: cannot make a path read-only")
        yield ["unshare", "-m", "sh", "-c", f"mount --bind '{path}' '{path}' && mount -o remount,ro,bind '{path}' && exec \"$@\"", "sh"]

    return ctx()
