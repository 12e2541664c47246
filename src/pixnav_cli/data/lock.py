"""One writer per store: `WriterLock`, an exclusive lock that a crashed writer cannot leave behind.

The lock is `fcntl.flock` on `<store>/.pixnav-writer.lock`. The kernel releases it when the holding
process exits, however it exits (SIGKILL included), so there is no stale lock to clear by hand. The
file also records who holds it (host, pid, command, start time), so a refused second writer can say who
holds the store. The file stays in the store after the writer is gone: its presence means nothing, only
a held lock does.

`flock` holds across processes on one machine and on most network file systems that implement it; a
store on object storage holds a lease instead (`data/location.py`'s `S3Lease`, with the same calls:
`acquire`, `release`, `check`).
"""

from __future__ import annotations

import datetime as _dt
import json
import os
import socket
import sys
from pathlib import Path

from pixnav_cli.errors import StoreError

LOCK_NAME = ".pixnav-writer.lock"


class WriterLock:
    """Exclusive writer lock of the store at `store_path` (a directory). Use as a context manager."""

    def __init__(self, store_path: str | Path) -> None:
        self.store_path = Path(store_path)
        self.path = self.store_path / LOCK_NAME
        self._fd: int | None = None

    @property
    def held(self) -> bool:
        return self._fd is not None

    def acquire(self) -> WriterLock:
        """Take the lock or raise StoreError naming the process that holds it."""
        import fcntl

        if self._fd is not None:
            return self
        try:
            fd = os.open(self.path, os.O_RDWR | os.O_CREAT, 0o644)
        except OSError as exc:
            raise StoreError(f"cannot lock {self.store_path} for writing ({exc.strerror}): "
                             "check that the directory exists and is writable") from None
        try:
            fcntl.flock(fd, fcntl.LOCK_EX | fcntl.LOCK_NB)
        except BlockingIOError:
            holder = describe_holder(_read_holder(fd))
            os.close(fd)
            raise StoreError(f"{self.store_path} is being written by {holder}: wait for it to finish or stop it "
                             "(the lock is released when that process exits, even if it crashes)") from None
        except OSError as exc:
            os.close(fd)
            raise StoreError(f"cannot lock {self.store_path} for writing ({exc.strerror}): "
                             "put the store on a file system that supports flock") from None
        os.ftruncate(fd, 0)
        os.pwrite(fd, json.dumps(whoami()).encode(), 0)
        self._fd = fd
        return self

    def release(self) -> None:
        import fcntl

        if self._fd is None:
            return
        try:
            os.ftruncate(self._fd, 0)
            fcntl.flock(self._fd, fcntl.LOCK_UN)
        finally:
            os.close(self._fd)
            self._fd = None

    def check(self) -> None:
        """A flock cannot be lost while its process lives (the object-storage lease can: `location.S3Lease`)."""

    def __enter__(self) -> WriterLock:
        return self.acquire()

    def __exit__(self, *exc) -> None:
        self.release()


def whoami() -> dict:
    return {
        "host": socket.gethostname(),
        "pid": os.getpid(),
        "command": " ".join([os.path.basename(sys.argv[0]), *sys.argv[1:]])[:300],
        "since": _dt.datetime.now(_dt.UTC).isoformat(timespec="seconds"),
    }


def _read_holder(fd: int) -> dict:
    try:
        return json.loads(os.pread(fd, 4096, 0).decode() or "{}")
    except (OSError, ValueError):
        return {}


def describe_holder(holder: dict) -> str:
    if not holder:
        return "another process"
    return f"pid {holder.get('pid')} on {holder.get('host')} (`{holder.get('command')}`, since {holder.get('since')})"
