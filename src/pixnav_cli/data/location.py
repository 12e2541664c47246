"""Where a trajectory store lives: a local directory, or a prefix in S3-compatible object storage.

`store_location("data/train.zarr")` or `store_location("s3://bucket/prefix/train.zarr")` gives the object
the store layer (`data/store.py`) works through: the zarr store to open, whether anything is there,
clearing it, its size, a writability check and the one-writer lock. Everything else (the layout, the
commit record, repair, integrity checks) is the same code for both.

Object storage (the `[s3]` extra: s3fs) takes credentials the usual AWS way (environment, `~/.aws`
profiles, instance roles) and its endpoint from `AWS_ENDPOINT_URL` (or `AWS_ENDPOINT_URL_S3`, or a
profile's `endpoint_url`), so MinIO and other S3-compatible servers work unchanged.

Why the commit stays atomic without a rename: the commit record is the root group's `zarr.json` (its
`committed_episodes` attribute), and one PUT replaces an object whole; S3 has been strongly consistent
since December 2020, so the next reader sees either the old record or the new one. Chunks and array
shapes are written before it, as on disk.

One writer per store on object storage: there is no flock, so the writer holds a lease instead: the
object `.pixnav-writer.lock`, created with a conditional PUT (`If-None-Match: *`, refused when it
exists), renewed every `LEASE_S / 3` seconds with `If-Match` on its ETag, and deleted on release. A
writer that died leaves its lease behind: it is taken over (again with `If-Match`, so two takers cannot
both win) once it is `LEASE_S` old, or at once when its holder is a dead process on this host. A writer
whose renewal fails has lost the store and refuses to commit anything more.
"""

from __future__ import annotations

import atexit
import datetime as _dt
import json
import os
import shutil
import threading
from pathlib import Path
from typing import Any, Protocol

from pixnav_cli.data.lock import LOCK_NAME, WriterLock, describe_holder, whoami
from pixnav_cli.errors import StoreError
from pixnav_cli.paths import can_create_in

#: how long an object-storage lease lasts without renewal, seconds (renewed every third of it)
LEASE_S = 60.0
S3_INSTALL_HINT = "s3:// stores need s3fs: pip install 'pixnav-cli[s3]'"


class Lock(Protocol):
    def acquire(self) -> Lock: ...
    def release(self) -> None: ...
    def check(self) -> None: ...  # raise StoreError if the lock was lost (never for a flock)


class StoreLocation(Protocol):
    url: str  # how messages name the store
    path: Any  # a Path for a directory, the URL string for object storage

    def exists(self) -> bool: ...
    def is_file(self) -> bool: ...
    def has_root_metadata(self) -> bool: ...
    def zarr_store(self, read_only: bool) -> Any: ...
    def prepare(self, overwrite: bool) -> None: ...
    def children(self) -> list[str]: ...
    def clear(self) -> None: ...
    def disk_bytes(self) -> int: ...
    def check_writable(self) -> None: ...
    def check_store_writable(self) -> None: ...
    def writer_lock(self) -> Lock: ...


def _bookkeeping(name: str) -> bool:
    """pixnav's own objects in a store, not its content: the writer lock and writability probes (a reader
    that sees only these while a writer is starting finds no dataset, rather than a broken one)."""
    return name.rsplit("/", 1)[-1].startswith(".pixnav-")


def is_url(path: str | Path) -> bool:
    return isinstance(path, str) and "://" in path


def store_location(path: str | Path) -> StoreLocation:
    """The location of the store at `path`: a directory, or `s3://bucket/prefix` (other URL schemes are refused)."""
    if isinstance(path, DirectoryLocation | S3Location):
        return path
    if not is_url(path):
        return DirectoryLocation(Path(path))
    scheme = str(path).split("://", 1)[0].lower()
    if scheme not in ("s3", "s3a"):
        raise StoreError(f"{path}: stores live in a directory or at s3://bucket/prefix; {scheme}:// is not supported")
    return S3Location(str(path))


def store_name(path: str | Path) -> str:
    """`path` as messages and reports show it (a URL is kept as typed; `Path` would fold its `//`)."""
    return str(path) if is_url(path) else str(Path(path))


# -- a directory ---------------------------------------------------------------------------------------
class DirectoryLocation:
    def __init__(self, path: Path) -> None:
        self.path = Path(path)
        self.url = str(self.path)

    def exists(self) -> bool:
        return self.path.exists()

    def is_file(self) -> bool:
        return self.path.exists() and not self.path.is_dir()

    def has_root_metadata(self) -> bool:
        return (self.path / "zarr.json").is_file()

    def zarr_store(self, read_only: bool) -> Any:
        import zarr

        return zarr.storage.LocalStore(str(self.path), read_only=read_only)

    def prepare(self, overwrite: bool) -> None:
        """Make the directory (replacing a file there only when `overwrite`)."""
        if self.is_file():
            if not overwrite:
                raise StoreError(f"{self.path} already exists: pass --resume to continue it or --force to overwrite it")
            self.path.unlink()
        self.path.mkdir(parents=True, exist_ok=True)

    def children(self) -> list[str]:
        return [c.name for c in self.path.iterdir() if not _bookkeeping(c.name)] if self.path.is_dir() else []

    def clear(self) -> None:
        for child in self.path.iterdir():
            if child.name != LOCK_NAME:
                shutil.rmtree(child) if child.is_dir() else child.unlink()

    def disk_bytes(self) -> int:
        return sum(p.stat().st_size for p in self.path.rglob("*") if p.is_file())

    def check_writable(self) -> None:
        """Refuse, before any work, a store path that cannot be written: under a regular file, or in a
        read-only directory or file system. Probes by writing, so it is right for every cause."""
        existing = next(p for p in [self.path, *self.path.parents] if p.exists())
        if existing != self.path and not existing.is_dir():
            raise StoreError(f"cannot write a store at {self.path}: {existing} is a file, not a directory; choose another --out")
        probe_dir = existing if existing.is_dir() else existing.parent
        if not can_create_in(probe_dir):
            raise StoreError(f"cannot write a store at {self.path}: {probe_dir} is not writable; choose another --out or fix its permissions")

    def check_store_writable(self) -> None:
        """The store's groups and arrays can take new files and metadata (checked under the writer lock;
        chunk folders below the arrays are not probed)."""
        p = self.path
        for meta in [p / "zarr.json", *p.glob("*/zarr.json"), *p.glob("*/*/zarr.json")]:
            if not can_create_in(meta.parent) or (meta.exists() and not os.access(meta, os.W_OK)):
                raise StoreError(f"cannot write the store {p}: {meta.parent} is read-only; fix its permissions")

    def writer_lock(self) -> Lock:
        return WriterLock(self.path)


# -- object storage --------------------------------------------------------------------------------------
_FS: dict[bool, Any] = {}  # one s3fs instance per process and kind (asynchronous: the one zarr's event loop drives)


def _s3fs(asynchronous: bool = False):
    """This process's s3fs instance (the asynchronous one is what zarr stores use). Its listings are not
    cached: another process (a second writer, a killed run's successor) changes the prefix. The
    asynchronous instance's connection is closed on zarr's loop at exit (s3fs closes only synchronous
    instances itself, and aiohttp warns about an unclosed session)."""
    if asynchronous not in _FS:
        try:
            import s3fs
        except ImportError:
            raise StoreError(S3_INSTALL_HINT) from None
        fs = _FS[asynchronous] = s3fs.S3FileSystem(asynchronous=asynchronous, use_listings_cache=False,
                                                   skip_instance_cache=True)
        if asynchronous:
            def close() -> None:
                creator = getattr(fs, "_s3creator", None)
                if creator is not None:
                    from zarr.core.sync import sync

                    try:
                        sync(creator.__aexit__(None, None, None))
                    except Exception:  # noqa: BLE001 - the loop may already be gone at exit
                        pass

            atexit.register(close)  # runs before zarr's own loop shutdown (registered earlier, at import)
    return _FS[asynchronous]


def _s3_error(url: str, exc: Exception) -> StoreError:
    """An S3 failure as one line naming the fix (credentials, bucket, endpoint)."""
    name = type(exc).__name__
    text = str(exc)
    if isinstance(exc, PermissionError) or "AccessDenied" in text or "InvalidAccessKeyId" in text or "NoCredentials" in name:
        why = "access denied: set AWS_ACCESS_KEY_ID / AWS_SECRET_ACCESS_KEY or AWS_PROFILE"
    elif "NoSuchBucket" in text or "does not exist" in text:
        why = f"the bucket does not exist: create it (aws s3 mb s3://{url.split('://', 1)[1].split('/', 1)[0]})"
    elif "Could not connect" in text or "ConnectTimeout" in name or "EndpointConnectionError" in name or "ClientConnectorError" in text:
        why = "cannot reach the object store: check AWS_ENDPOINT_URL (MinIO, a local server) and the network"
    else:
        why = f"{name}: {text[:120]}"
    return StoreError(f"{url}: {why}")


class S3Location:
    def __init__(self, url: str) -> None:
        self.url = url.rstrip("/")
        self.path = self.url
        rest = self.url.split("://", 1)[1]
        self.bucket, _, self.prefix = rest.partition("/")
        if not self.bucket or not self.prefix:
            raise StoreError(f"{url}: give a prefix inside the bucket, for example s3://{self.bucket or 'bucket'}/data/train.zarr")
        self.key = f"{self.bucket}/{self.prefix}"
        self.fs = _s3fs()

    def _call(self, fn, *args, **kwargs):
        try:
            return fn(*args, **kwargs)
        except FileNotFoundError:
            raise
        except StoreError:
            raise
        except Exception as exc:  # noqa: BLE001 - botocore and aiohttp raise many types
            raise _s3_error(self.url, exc) from None

    def _bucket_exists(self) -> bool:
        try:
            self.fs.call_s3("head_bucket", Bucket=self.bucket)
        except FileNotFoundError:
            return False
        except Exception as exc:  # noqa: BLE001
            if "404" in str(exc) or "NoSuchBucket" in str(exc) or "Not Found" in str(exc):
                return False
            raise _s3_error(self.url, exc) from None
        return True

    def exists(self) -> bool:
        if not self._bucket_exists():
            return False
        page = self._call(self.fs.call_s3, "list_objects_v2", Bucket=self.bucket, Prefix=self.prefix + "/",
                          StartAfter=f"{self.prefix}/.pixnav-~", MaxKeys=1)  # bookkeeping sorts first: skip it
        return any(not _bookkeeping(o["Key"]) for o in page.get("Contents", []))

    def is_file(self) -> bool:
        return False  # a prefix is never a file

    def has_root_metadata(self) -> bool:
        return bool(self._call(self.fs.exists, f"{self.key}/zarr.json"))

    def zarr_store(self, read_only: bool) -> Any:
        from zarr.storage import FsspecStore

        return FsspecStore(_s3fs(asynchronous=True), read_only=read_only, path=self.key)

    def prepare(self, overwrite: bool) -> None:
        if not self._bucket_exists():
            raise StoreError(f"{self.url}: the bucket {self.bucket} does not exist: create it (aws s3 mb s3://{self.bucket})")

    def children(self) -> list[str]:
        try:
            names = self._call(self.fs.ls, self.key, detail=False)
        except FileNotFoundError:
            return []
        return [n.rsplit("/", 1)[-1] for n in names if not _bookkeeping(n)]

    def clear(self) -> None:
        keys = [k for k in self._call(self.fs.find, self.key) if not k.endswith("/" + LOCK_NAME)]
        if keys:
            self._call(self.fs.rm, keys)

    def disk_bytes(self) -> int:
        return int(self._call(self.fs.du, self.key, total=True))

    def check_writable(self) -> None:
        """Write and delete a probe object, so missing credentials or a read-only bucket fail before any work."""
        self.prepare(overwrite=False)
        probe = f"{self.key}/.pixnav-probe-{os.getpid()}"
        self._call(self.fs.pipe_file, probe, b"")
        self._call(self.fs.rm, probe)

    def check_store_writable(self) -> None:
        self.check_writable()

    def writer_lock(self) -> Lock:
        return S3Lease(self)


class S3Lease:
    """The one-writer lease of an object-storage store (see the module docstring)."""

    def __init__(self, loc: S3Location, lease_s: float | None = None) -> None:
        self.loc = loc
        self.key = f"{loc.bucket}/{loc.prefix}/{LOCK_NAME}"
        self._key = f"{loc.prefix}/{LOCK_NAME}"  # within the bucket
        self.lease_s = float(os.environ.get("PIXNAV_S3_LEASE_S", LEASE_S)) if lease_s is None else lease_s
        self._etag: str | None = None
        self._lost: str | None = None
        self._stop = threading.Event()
        self._thread: threading.Thread | None = None
        self._mutex = threading.Lock()

    @property
    def held(self) -> bool:
        return self._etag is not None

    def _body(self) -> bytes:
        return json.dumps({**whoami(), "lease_s": self.lease_s}).encode()

    def _put(self, **cond) -> str:
        out = self.loc.fs.call_s3("put_object", Bucket=self.loc.bucket, Key=self._key, Body=self._body(), **cond)
        return out["ETag"]

    def acquire(self) -> S3Lease:
        if self._etag is not None:
            return self
        self.loc.prepare(overwrite=False)
        try:
            self._etag = self._put(IfNoneMatch="*")
        except Exception as exc:  # noqa: BLE001
            if not _precondition_failed(exc):
                raise _s3_error(self.loc.url, exc) from None
            self._take_over()
        self._thread = threading.Thread(target=self._renew_loop, name="pixnav-s3-lease", daemon=True)
        self._thread.start()
        return self

    def _take_over(self) -> None:
        """The lease object exists: take it if it is stale, else refuse naming its holder."""
        try:
            head = self.loc.fs.call_s3("head_object", Bucket=self.loc.bucket, Key=self._key)
            holder = json.loads(self.loc.fs.cat_file(self.key) or b"{}")
        except Exception as exc:  # noqa: BLE001 - released meanwhile: try once more from scratch
            if isinstance(exc, FileNotFoundError) or "404" in str(exc) or "NoSuchKey" in str(exc):
                self._etag = self._put(IfNoneMatch="*")
                return
            raise _s3_error(self.loc.url, exc) from None
        age = (_dt.datetime.now(_dt.UTC) - head["LastModified"]).total_seconds()
        lease = float(holder.get("lease_s", self.lease_s))
        dead_here = holder.get("host") == whoami()["host"] and not _pid_alive(holder.get("pid"))
        if age < lease and not dead_here:
            raise StoreError(f"{self.loc.url} is being written by {describe_holder(holder)} (its lease was renewed "
                             f"{age:.0f} s ago and lapses {lease - age:.0f} s after the last renewal): wait for it to "
                             "finish or stop it")
        try:
            self._etag = self._put(IfMatch=head["ETag"])
        except Exception as exc:  # noqa: BLE001
            if _precondition_failed(exc):
                raise StoreError(f"{self.loc.url}: another writer took the store over at the same moment: wait for it "
                                 "to finish or stop it") from None
            raise _s3_error(self.loc.url, exc) from None

    def _renew_loop(self) -> None:
        while not self._stop.wait(self.lease_s / 3):
            with self._mutex:
                if self._etag is None:
                    return
                try:
                    self._etag = self._put(IfMatch=self._etag)
                except Exception as exc:  # noqa: BLE001
                    if _precondition_failed(exc):
                        self._lost = "another writer took the lease over"
                        return
                    # a transient failure: try again at the next tick; the lease lapses only after lease_s

    def check(self) -> None:
        """Raise StoreError if this writer lost its lease (so it must not commit)."""
        if self._lost:
            raise StoreError(f"{self.loc.url}: this writer lost its lease ({self._lost}); nothing more was committed: "
                             "check who else writes the store, then rerun with --resume")

    def release(self) -> None:
        self._stop.set()
        if self._thread is not None:
            self._thread.join(timeout=5)
        with self._mutex:
            etag, self._etag = self._etag, None
        if etag is None or self._lost:
            return
        try:  # delete only our own lease (S3 has no conditional delete everywhere: check the ETag first)
            head = self.loc.fs.call_s3("head_object", Bucket=self.loc.bucket, Key=self._key)
            if head["ETag"] == etag:
                self.loc.fs.call_s3("delete_object", Bucket=self.loc.bucket, Key=self._key)
        except Exception:  # noqa: BLE001 - an unreleased lease lapses after lease_s on its own
            pass

    def __enter__(self) -> S3Lease:
        return self.acquire()

    def __exit__(self, *exc) -> None:
        self.release()


def _precondition_failed(exc: Exception) -> bool:
    """A conditional PUT was refused (HTTP 412; s3fs raises it as FileExistsError)."""
    text = str(exc)
    return isinstance(exc, FileExistsError) or "pre-conditions" in text or "PreconditionFailed" in text or "412" in text or "ConditionalRequestConflict" in text


def _pid_alive(pid: Any) -> bool:
    if not isinstance(pid, int):
        return True  # unknown: assume alive
    try:
        os.kill(pid, 0)
    except ProcessLookupError:
        return False
    except PermissionError:
        return True
    return True

