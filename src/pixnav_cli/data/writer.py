"""`TrajectoryWriter`: the one writer of a trajectory store (layout and crash safety: `data/store.py`).

It creates a store (every array, its codec chain, the config and camera intrinsics in the root attributes)
or resumes one after repairing an interrupted write, then appends whole episodes in the commit order the
reader relies on: `data/*`, then `meta/*`, then `meta/episode_ends`, then the commit record.
"""

from __future__ import annotations

import datetime as _dt
from pathlib import Path

import numpy as np

from pixnav_cli import __version__
from pixnav_cli.config import PixnavConfig
from pixnav_cli.data.chunks import compressors
from pixnav_cli.data.location import StoreLocation, store_location
from pixnav_cli.data.store import (
    DATA_FIELDS,
    FORMAT_NAME,
    FORMAT_VERSION,
    META_FIELDS,
    EpisodeRecord,
    TrajectoryStore,
    creation_interrupted,
)
from pixnav_cli.errors import StoreError
from pixnav_cli.interrupts import deferred_signals, human_bytes, writing


def _intrinsics(cfg: PixnavConfig) -> dict:
    w, h = cfg.camera.width, cfg.camera.height
    f = (w / 2.0) / np.tan(np.radians(cfg.camera.hfov_deg) / 2.0)
    return {"fx": float(f), "fy": float(f), "cx": (w - 1) / 2.0, "cy": (h - 1) / 2.0, "width": w, "height": h}


class TrajectoryWriter:
    """Appends episodes to a store. Use :meth:`create` for a new store or :meth:`resume` to continue one.

    Episodes are buffered and flushed in blocks of whole episodes (at least `flush_frames` frames) so
    that chunks are written mostly whole; call :meth:`flush` / :meth:`close` (or use ``with``).
    """

    def __init__(self, store: TrajectoryStore, lock, flush_frames: int = 256) -> None:
        self.store = store
        self.lock = lock
        self.flush_frames = flush_frames
        self._buffer: list[EpisodeRecord] = []
        self._scratch: dict[str, np.ndarray] = {}  # per data array, reused by every flush (see _gather)
        cfg = store.config
        self._hw = (cfg.camera.height, cfg.camera.width)
        self._camera = {"camera_height_m": cfg.camera.height_m, "camera_hfov_deg": cfg.camera.hfov_deg}

    @classmethod
    def create(
        cls,
        path: str | Path,
        cfg: PixnavConfig,
        split: str,
        *,
        overwrite: bool = False,
        extra_attrs: dict | None = None,
        flush_frames: int = 256,
        restart_interrupted: bool = False,
    ) -> TrajectoryWriter:
        """A new store at `path`; one that exists is refused unless `overwrite`, or, with `restart_interrupted`,
        when its creation was interrupted (`creation_interrupted`: it holds nothing yet)."""
        loc = store_location(path)
        loc.check_writable()
        loc.prepare(overwrite)
        lock = loc.writer_lock().acquire()  # before looking inside: another writer may be filling the store
        try:
            if loc.children():
                if not overwrite and not (restart_interrupted and creation_interrupted(loc)):  # checked under the lock
                    if restart_interrupted:  # it looked interrupted a moment ago: another writer has made it since
                        raise StoreError(f"{loc.path} was created by another writer meanwhile: rerun the same command "
                                         "to continue it")
                    raise StoreError(f"{loc.path} already exists: pass --resume to continue it or --force to overwrite it")
                loc.clear()
            writer = cls._create_arrays(loc, cfg, split, extra_attrs, flush_frames, lock)
        except BaseException:
            lock.release()
            raise
        return writer

    @classmethod
    def _create_arrays(cls, loc: StoreLocation, cfg: PixnavConfig, split: str, extra_attrs: dict | None, flush_frames: int,
                       lock) -> TrajectoryWriter:
        import zarr

        root = zarr.open_group(loc.zarr_store(read_only=False), mode="a")  # not "w": that would delete the lock we hold
        h, w = cfg.camera.height, cfg.camera.width
        chunk = cfg.gen.chunk_frames
        comp = compressors(cfg.gen.codec, cfg.gen.codec_level)
        for name, (dtype, shape_fn) in DATA_FIELDS.items():
            tail = shape_fn(h, w)
            root.create_array(
                f"data/{name}",
                shape=(0, *tail),
                chunks=(chunk if name == "rgb" else 4096, *tail),
                dtype=dtype,
                compressors=comp if name == "rgb" else compressors("zstd"),
            )
        for name, (dtype, tail) in META_FIELDS.items():
            root.create_array(f"meta/{name}", shape=(0, *tail), chunks=(4096, *tail), dtype=dtype,
                              compressors=compressors("zstd"))
        root.create_array("meta/episode_ends", shape=(0,), chunks=(4096,), dtype="int64", compressors=compressors("zstd"))
        root.update_attributes(  # one metadata write (attrs.update writes once per key: a reader could see half)
            {
                "format": FORMAT_NAME,
                "version": FORMAT_VERSION,
                "pixnav_version": __version__,
                "created": _dt.datetime.now(_dt.UTC).isoformat(timespec="seconds"),
                "split": split,
                "config": cfg.model_dump(mode="json"),
                "intrinsics": _intrinsics(cfg),
                "action_names": ["Stop", "MoveAhead", "TurnLeft", "TurnRight", "LookUp", "LookDown"],
                "stats": {},
                "integrity": {"checksums": "crc32c", "all_chunks_written": True},
                "committed_episodes": 0,
                **(extra_attrs or {}),
            }
        )
        return cls(TrajectoryStore(loc, root), lock, flush_frames=flush_frames)

    @classmethod
    def resume(cls, path: str | Path, flush_frames: int = 256) -> TrajectoryWriter:
        store = TrajectoryStore.open(path)
        if store.version < FORMAT_VERSION:
            raise StoreError(f"{store.path} has store version {store.version}, which this pixnav reads but does not extend: "
                             "generate a new store (pass --force to overwrite it)")
        loc = store.location
        loc.check_writable()
        lock = loc.writer_lock().acquire()
        try:
            loc.check_store_writable()
            store = TrajectoryStore.open(loc, mode="r+")  # reopened under the lock: the last writer is done
            store.repair()
        except BaseException:
            lock.release()
            raise
        return cls(store, lock, flush_frames=flush_frames)

    # -- appending ---------------------------------------------------------------------------------
    def append(self, record: EpisodeRecord) -> None:
        record.validate(*self._hw)
        self._buffer.append(record)
        if sum(r.length for r in self._buffer) >= self.flush_frames:
            self.flush()

    def flush(self) -> None:
        if not self._buffer:
            return
        root, recs = self.store.root, self._buffer
        self.lock.check()  # a writer that lost its object-storage lease must not write
        if self.store.has_leftovers():  # a flush interrupted earlier in this process (Ctrl-C): start clean
            self.store.repair()
        nbytes = sum(r.length for r in recs) * int(np.prod(self._hw)) * 3  # the frames, before compression
        local = None if str(self.store.path).startswith(("s3://", "gs://")) else self.store.path
        with deferred_signals(), writing(f"{len(recs)} episodes to {self.store.path} ({human_bytes(nbytes)} of frames "
                                         "before compression)", None, local):
            self._write(root, recs)  # a stop signal waits for the commit record and the buffer's reset
            self.store._forget()
            self._buffer = []

    def _write(self, root, recs: list[EpisodeRecord]) -> None:
        every = {"write_empty_chunks": True}  # a missing chunk file can then only mean damage
        for name, (dtype, _shape) in DATA_FIELDS.items():
            arr = root[f"data/{name}"].with_config(every)
            arr.append(self._gather(name, dtype, recs), axis=0)
        for name, (dtype, tail) in META_FIELDS.items():
            raw = [getattr(r, name) for r in recs]
            raw = [self._camera[name] if v is None and name in self._camera else v for v in raw]
            vals = np.stack([np.asarray(v, dtype=dtype).reshape(tail) for v in raw])
            root[f"meta/{name}"].with_config(every).append(vals, axis=0)
        start = self.store.num_frames
        ends = start + np.cumsum([r.length for r in recs]).astype(np.int64)
        root["meta/episode_ends"].with_config(every).append(ends, axis=0)
        self.lock.check()
        root.attrs["committed_episodes"] = self.store.num_episodes + len(recs)  # the commit record: one atomic write, last

    def _gather(self, name: str, dtype, recs: list[EpisodeRecord]) -> np.ndarray:
        """The records' `name` arrays end to end, in a buffer kept from one flush to the next: a fresh
        100-MB frame array every flush costs more in page faults than copying the frames (measured in the
        parent of a 2-worker `gen`: 0.29 of its 0.88 CPU-ms a frame)."""
        parts = [np.asarray(getattr(r, name), dtype=dtype) for r in recs]
        n, tail = sum(len(p) for p in parts), parts[0].shape[1:]
        buf = self._scratch.get(name)
        if buf is None or len(buf) < n or buf.shape[1:] != tail:
            buf = self._scratch[name] = np.empty((max(n, self.flush_frames + 64), *tail), dtype=dtype)
        return np.concatenate(parts, axis=0, out=buf[:n])

    def set_stats(self, stats: dict) -> None:
        self.store.root.attrs["stats"] = stats

    @property
    def num_episodes(self) -> int:
        return self.store.num_episodes + len(self._buffer)

    @property
    def buffered(self) -> int:
        """Episodes appended but not yet committed to disk."""
        return len(self._buffer)

    def close(self) -> None:
        """Commit what is buffered and give up the writer lock (a writer cannot be reopened)."""
        try:
            self.flush()
        finally:
            self.lock.release()

    def __enter__(self) -> TrajectoryWriter:
        return self

    def __exit__(self, exc_type, exc, tb) -> None:
        # On an exception we still commit the whole episodes already buffered: each is complete.
        self.close()
