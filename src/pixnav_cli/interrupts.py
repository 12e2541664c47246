"""Stop signals and full disks: how a command ends when it is told to stop or runs out of space.

- SIGTERM (what Slurm, Kubernetes and systemd send) and SIGHUP (a closed terminal) stop a command the way
  Ctrl-C does: inside :func:`stop_signals` they raise :class:`StopSignal`, a ``KeyboardInterrupt``, in the
  main thread, so every ``finally`` runs (stores commit what is finished, pools stop their workers). The
  exit code is 128 + the signal's number: 130, 143, 129.
- A long command says what an interruption keeps with :func:`keeping` (a callable, asked when it
  happens: "1,200 episodes committed in data/train.zarr: rerun with --resume to continue").
- A full disk is an ``OSError`` (ENOSPC, EDQUOT, or EFBIG past a file-size limit) raised wherever a write
  happens, often wrapped by a library or thrown from its writer thread. :func:`disk_full_error` finds it in
  an exception's chain; :func:`writing` turns one raised while writing a known file into
  :class:`DiskFullError`, whose message names the file, how much was being written, and the fix.
"""

from __future__ import annotations

import errno
import shutil
import signal
import threading
from collections.abc import Callable, Iterator
from contextlib import contextmanager
from pathlib import Path

from pixnav_cli.errors import PixnavError

DISK_FULL_ERRNOS = frozenset({errno.ENOSPC, errno.EDQUOT, errno.EFBIG})
_DISK_FULL_TEXTS = ((errno.ENOSPC, "No space left on device"), (errno.EDQUOT, "Disk quota exceeded"),
                    (errno.EFBIG, "File too large"))
_SIGNALS = tuple(getattr(signal, n) for n in ("SIGTERM", "SIGHUP") if hasattr(signal, n))


class StopSignal(KeyboardInterrupt):
    """SIGTERM or SIGHUP, raised like Ctrl-C's KeyboardInterrupt."""

    def __init__(self, signum: int):
        self.signum = int(signum)
        super().__init__(signal.Signals(signum).name)


class DiskFullError(PixnavError):
    """A write failed because the disk (or a quota, or a file-size limit) is full."""


def exit_code(exc: KeyboardInterrupt) -> int:
    """128 + the signal that stopped the command: 130 for Ctrl-C, 143 for SIGTERM, 129 for SIGHUP."""
    return 128 + (exc.signum if isinstance(exc, StopSignal) else int(signal.SIGINT))


def signal_name(exc: KeyboardInterrupt) -> str:
    return signal.Signals(exc.signum).name if isinstance(exc, StopSignal) else "Ctrl-C"


@contextmanager
def stop_signals() -> Iterator[None]:
    """While active (in the main thread), SIGTERM and SIGHUP raise StopSignal."""
    if threading.current_thread() is not threading.main_thread():
        yield
        return

    def handler(signum, frame):
        raise StopSignal(signum)

    _LAST.clear()
    previous = {s: signal.signal(s, handler) for s in _SIGNALS}
    try:
        yield
    finally:
        for s, h in previous.items():
            signal.signal(s, h)


@contextmanager
def deferred_signals() -> Iterator[None]:
    """While active (in the main thread), Ctrl-C, SIGTERM and SIGHUP wait: a signal that arrives is acted on
    (as the handler outside would) when the block ends. For short writes that must not stop halfway, such as
    a store's commit: the interrupted command then commits that batch or none of it, never half."""
    if threading.current_thread() is not threading.main_thread():
        yield
        return
    arrived: list[int] = []
    watched = (signal.SIGINT, *_SIGNALS)
    previous = {s: signal.signal(s, lambda signum, frame: arrived.append(signum)) for s in watched}
    try:
        yield
    finally:
        for s, h in previous.items():
            signal.signal(s, h)
        for signum in arrived[:1]:  # the first one ends the command; the handler outside decides how
            handler = previous[signum]
            if callable(handler):
                handler(signum, None)
            elif handler == signal.SIG_DFL:
                signal.raise_signal(signum)


_KEEPING: list[Callable[[], str | None]] = []
_LAST: list[str] = []  # the note of the last block an exception left (its `finally` has run by then)


def _ask(note: Callable[[], str | None]) -> str | None:
    try:
        return note()
    except Exception:  # a note must never hide the stop it explains
        return None


@contextmanager
def keeping(note: Callable[[], str | None]) -> Iterator[None]:
    """While active, `note()` says what an interruption or a full disk leaves behind and how to go on; it is
    asked again as an exception leaves the block (after the block's own cleanup has committed what it could)."""
    _KEEPING.append(note)
    try:
        yield
    except BaseException:
        text = _ask(note)
        if text:
            _LAST[:] = [text]
        raise
    finally:
        _KEEPING.remove(note)


def kept() -> str | None:
    """The innermost active note's text, else the note of the block the current exception left."""
    for note in reversed(_KEEPING):
        text = _ask(note)
        if text:
            return text
    return _LAST[0] if _LAST else None


def disk_full_error(exc: BaseException | None) -> OSError | None:
    """The full-disk OSError in `exc`'s chain (causes, contexts, exception groups), or None."""
    seen: set[int] = set()
    todo = [exc]
    while todo:
        e = todo.pop()
        if e is None or id(e) in seen:
            continue
        seen.add(id(e))
        if isinstance(e, OSError) and e.errno in DISK_FULL_ERRNOS:
            return e
        for code, text in _DISK_FULL_TEXTS:  # libraries that report the OS error in words (safetensors' Rust)
            if text in str(e):
                return OSError(code, text)
        todo += [e.__cause__, e.__context__, *getattr(e, "exceptions", ())]
    return None


def human_bytes(n: float) -> str:
    for unit in ("B", "kB", "MB", "GB", "TB"):
        if abs(n) < 1000 or unit == "TB":
            return f"{n:.0f} {unit}" if unit == "B" else f"{n:.1f} {unit}"
        n /= 1000
    return f"{n:.1f} TB"


def free_bytes(path: str | Path) -> int | None:
    """Free bytes on the file system holding `path` (its nearest existing parent), None if unknown."""
    p = Path(path).expanduser().absolute()
    while not p.exists() and p != p.parent:
        p = p.parent
    try:
        return shutil.disk_usage(p).free
    except OSError:
        return None


def disk_full_message(err: OSError, what: str | None = None, nbytes: int | None = None,
                      where: str | Path | None = None) -> str:
    """One line: what was being written (about `nbytes`), what is free on its disk (`where`), and the fix."""
    what = what or (f"'{err.filename}'" if err.filename else "a file")
    size = f" ({human_bytes(nbytes)})" if nbytes else ""
    place = where or err.filename
    free = free_bytes(place) if place else None
    room = f"; {human_bytes(free)} free there" if free is not None else ""
    why = {errno.EFBIG: "the file-size limit was reached", errno.EDQUOT: "the disk quota is used up"}.get(
        err.errno, "no space left on the device")
    after = kept()
    fix = f"free space, then {after}" if after else "free space, then run the command again"
    return f"{why} writing {what}{size}{room}: {fix}"


@contextmanager
def writing(what: str, nbytes: int | None = None, where: str | Path | None = None) -> Iterator[None]:
    """Turn a full disk while writing `what` (about `nbytes`, on the disk of path `where`) into a DiskFullError
    naming them and the fix."""
    try:
        yield
    except DiskFullError:
        raise
    except BaseException as e:
        full = disk_full_error(e)
        if full is None:
            raise
        raise DiskFullError(disk_full_message(full, what, nbytes, where)) from None


def replace_atomically(path: str | Path, write: Callable[[Path], None], what: str | None = None,
                       nbytes: int | None = None) -> Path:
    """`write(tmp)` into a temporary file beside `path`, then rename it over `path`: readers see the old file
    or the new one, never a cut-short one. On a full disk the old file stays, the temporary file goes, and
    the error is a DiskFullError naming `what` (default: the path)."""
    import os

    path = Path(path)
    path.parent.mkdir(parents=True, exist_ok=True)
    tmp = path.with_name(f".{path.name}.{os.getpid()}.tmp")
    try:
        with writing(what or str(path), nbytes, path.parent):
            write(tmp)
            os.replace(tmp, path)
    finally:
        tmp.unlink(missing_ok=True)
    return path


def write_bytes_atomically(path: str | Path, data: bytes | str, what: str | None = None) -> Path:
    raw = data.encode() if isinstance(data, str) else data
    return replace_atomically(path, lambda tmp: tmp.write_bytes(raw), what, len(raw))


def write_image(path: str | Path, rgb, what: str | None = None) -> Path:
    """An RGB uint8 image as PNG/JPEG (by suffix), atomically. cv2.imwrite only returns False on a full disk;
    encoding in memory first turns that into a real error."""
    import cv2
    import numpy as np

    ok, buf = cv2.imencode(Path(path).suffix or ".png", np.ascontiguousarray(rgb[..., ::-1]))
    if not ok:
        raise PixnavError(f"OpenCV cannot encode an image of shape {getattr(rgb, 'shape', '?')} as {Path(path).suffix}: "
                          "use .png or .jpg")
    return write_bytes_atomically(path, buf.tobytes(), what)


def check_space(where: str | Path, need: int, what: str, force: bool, warn: Callable[[str], None] | None = None) -> None:
    """Before long work: refuse (DiskFullError) when `where`'s disk has less free than the `need` bytes that
    `what` will take, unless `force`, which only warns. Object storage (s3://) is not checked."""
    if str(where).startswith(("s3://", "gs://")):
        return
    free = free_bytes(where)
    if free is None or need <= free:
        return
    msg = f"{what} take about {human_bytes(need)}, and {where} has {human_bytes(free)} free"
    if force:
        if warn is not None:
            warn(f"warning: {msg}: going on, it may stop when the disk fills (then free space and --resume)")
        return
    raise DiskFullError(f"{msg}: free space or ask for less; --force starts anyway")
