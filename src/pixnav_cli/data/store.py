"""`TrajectoryStore`: ragged expert (or real-robot) episodes flattened along time in one zarr v3 group.
Its one writer is `TrajectoryWriter` (`data/writer.py`); chunk codecs and checks are in `data/chunks.py`.

Layout (documented for users in docs/dataset.md; readable with plain `zarr`, no pixnav import):

    data/rgb (N,H,W,3) u8   data/action (N,) i8     data/track (N,2) f32   data/track_visible (N,) bool
    data/distance (N,) i32  data/pose (N,4) f32     data/collided (N,) bool
    meta/episode_ends (E,) i64 cumulative           meta/goal_pixel (E,2) f32   meta/goal_point (E,3) f32
    meta/goal_target (E,2) f32  meta/geodesic_m (E,) f32  meta/scene_seed (E,) i64  meta/house_index (E,) i64
    meta/episode_seed (E,) i64
    meta/episode_index (E,) i64  (position of the episode in the generator's deterministic sequence)
    meta/truncated (E,) bool  (cut at gen.max_steps, so its last action is not Stop)
    meta/camera_height_m (E,) f32  meta/camera_hfov_deg (E,) f32  (the episode's camera: it varies per episode
    when `gen.camera_height_range_m` / `gen.camera_hfov_range_deg` are set; version 2 and later)

Crash safety: an append writes every `data/*` array, then every `meta/*` array, then `meta/episode_ends`,
and last the commit record: the group attribute `committed_episodes`, one atomic file write. Rows past
the committed episodes are leftovers of an interrupted write; readers ignore them and `repair()` (used by
`gen --resume`) truncates them away, so no half-written episode is ever visible. A committed row that
cannot be read (a missing or damaged chunk) is damage and is refused.

Stores made before `committed_episodes` existed use `episode_ends` as the commit record. zarr writes each
file atomically, but an append is two writes (the new shape, then the chunk), so a writer killed between
them leaves `episode_ends` longer than its data: its new rows read as the fill value 0, or lie in a chunk
file that does not exist. Such a tail is an interrupted commit when frames past the committed prefix
exist (a commit writes its frames first), and damage otherwise.

Integrity (stores made by this version): every chunk carries a crc32c checksum and every chunk file is
written (zarr would skip all-zero chunks), so a changed, cut-short or missing chunk is caught on read.
One writer at a time: `data/lock.py` (a flock) for a directory, a lease for object storage
(`data/location.py`, which also says why the commit stays atomic there).
"""

from __future__ import annotations

from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np

from pixnav_cli.config import PixnavConfig
from pixnav_cli.data.chunks import (
    blosc_header_problem,
    chunk_exists,
    chunk_keys,
    decode_problem,
    decode_reason,
    has_checksum,
    raw_chunk,
)
from pixnav_cli.data.location import StoreLocation, store_location
from pixnav_cli.errors import StoreError

FORMAT_NAME = "pixnav-trajectories"
FORMAT_VERSION = 2
#: meta arrays added in version 2; a version-1 store had one camera for all episodes (its config's)
CAMERA_META = ("camera_height_m", "camera_hfov_deg")

#: per-frame arrays: name -> (dtype, trailing shape given (H, W))
DATA_FIELDS: dict[str, tuple[str, Any]] = {
    "rgb": ("uint8", lambda h, w: (h, w, 3)),
    "action": ("int8", lambda h, w: ()),
    "track": ("float32", lambda h, w: (2,)),
    "track_visible": ("bool", lambda h, w: ()),
    "distance": ("int32", lambda h, w: ()),
    "pose": ("float32", lambda h, w: (4,)),
    "collided": ("bool", lambda h, w: ()),
}
#: arrays that can never hold an all-zero chunk (so zarr always wrote it): a missing chunk is damage in any store
ALWAYS_WRITTEN = {"data/rgb", "meta/episode_ends"}
#: per-episode arrays (episode_ends is handled separately: it is the commit record)
META_FIELDS: dict[str, tuple[str, tuple]] = {
    "goal_pixel": ("float32", (2,)),
    "goal_point": ("float32", (3,)),
    "goal_target": ("float32", (2,)),
    "geodesic_m": ("float32", ()),
    "scene_seed": ("int64", ()),
    "house_index": ("int64", ()),
    "episode_seed": ("int64", ()),
    "episode_index": ("int64", ()),
    "truncated": ("bool", ()),
    "camera_height_m": ("float32", ()),
    "camera_hfov_deg": ("float32", ()),
}


@dataclass
class EpisodeRecord:
    """One episode: per-step arrays of length T plus per-episode metadata."""

    rgb: np.ndarray  # (T,H,W,3) uint8
    action: np.ndarray  # (T,) int8
    track: np.ndarray  # (T,2) float32 goal pixel (x, y) in each frame
    track_visible: np.ndarray  # (T,) bool
    distance: np.ndarray  # (T,) int32 steps remaining to Stop
    pose: np.ndarray  # (T,4) float32 x, y, yaw_rad, pitch_rad
    collided: np.ndarray  # (T,) bool
    goal_pixel: np.ndarray  # (2,) pixel in the first frame
    goal_point: np.ndarray  # (3,) unprojected 3D goal point
    goal_target: np.ndarray  # (2,) nearest navigable point to goal_point
    geodesic_m: float
    scene_seed: int
    episode_seed: int
    episode_index: int
    house_index: int = -1  # index of the house inside the store's split (-1: not a generated house)
    truncated: bool = False  # cut at gen.max_steps: the last action is not Stop
    camera_height_m: float | None = None  # None: the store config's camera
    camera_hfov_deg: float | None = None

    @property
    def length(self) -> int:
        return int(len(self.action))

    def validate(self, height: int, width: int) -> None:
        t = self.length
        for name, (_dtype, shape_fn) in DATA_FIELDS.items():
            arr = np.asarray(getattr(self, name))
            want = (t, *shape_fn(height, width))
            if arr.shape != want:
                raise StoreError(f"episode field {name} has shape {arr.shape}, expected {want}")
        if t == 0:
            raise StoreError("cannot store an empty episode")


STORE_CHILDREN = frozenset({"zarr.json", "data", "meta"})  # all a store holds besides pixnav's bookkeeping


def _leftover(name: str) -> bool:
    """A temporary file of zarr's atomic metadata write (`zarr.<hex>.partial`), left by a kill during it."""
    return name.endswith(".partial")


def _listing(zstore, prefix: str) -> set[str]:
    """Every entry under `prefix` of a zarr store, those zarr would skip (no metadata) included."""
    from zarr.core.sync import sync

    async def collect() -> set[str]:
        return {k async for k in zstore.list_dir(prefix)}

    return {k for k in sync(collect()) if not _leftover(k)}


def creation_interrupted(path: str | Path | StoreLocation) -> bool:
    """Whether `path` is a store whose creation stopped before it was finished, so that `pixnav gen --resume`
    may start it again instead of refusing it as foreign: a zarr group without attributes (they are written
    last, after the arrays) whose only members are the groups `data` and `meta`, each holding only arrays
    with no rows and no chunk files, and nothing that zarr could not read. Anything else, a lost root
    `zarr.json` over real arrays say, is never taken for one."""
    import zarr

    loc = store_location(path)
    children = {c for c in loc.children() if not _leftover(c)}
    if not loc.exists() or not children <= STORE_CHILDREN:
        return False
    if not loc.has_root_metadata():
        return not children  # killed before the root group was written: nothing but pixnav's lock
    try:
        zstore = loc.zarr_store(read_only=True)
        root = zarr.open_group(zstore, mode="r")
        if dict(root.attrs):
            return False
        for name in children - {"zarr.json"}:
            group = root.get(name)  # the root is not listed through zarr: its lock file is no zarr node
            if not isinstance(group, zarr.Group):
                return False
            arrays = dict(group.arrays())
            if _listing(zstore, name) != {"zarr.json", *arrays}:
                return False  # a member without metadata, or a subgroup
            for key, arr in arrays.items():
                if arr.shape[0] != 0 or _listing(zstore, f"{name}/{key}") != {"zarr.json"}:
                    return False
        return True
    except Exception:  # noqa: BLE001 - damaged metadata is not ours to restart
        return False


def _metadata_damaged(path: Path, file: str, exc: Exception) -> StoreError:
    return StoreError(f"{path}: {file} is damaged ({exc.__class__.__name__}), so the store cannot be read: "
                      "restore it from a copy or regenerate the store (`pixnav gen --force`)")


def committed_ends(raw: np.ndarray, rows: int, data_rows: int, path: Path) -> np.ndarray:
    """The committed prefix of `meta/episode_ends`, whose first `rows` of `len(raw)` rows could be read
    (the rest lie in chunk files that do not exist). The prefix is strictly increasing; after it come only
    an interrupted commit's rows (zeros, or rows in a chunk that never reached disk). A commit writes its
    frames first, so an interrupted one always leaves frames past the prefix (`data_rows` is the frame
    arrays' length): without them a missing or zeroed tail is damage, and so is anything else."""
    bad = np.flatnonzero(np.diff(np.concatenate([[0], raw[:rows]])) <= 0)
    n = int(bad[0]) if len(bad) else rows
    if np.any(raw[n:rows] != 0):
        raise StoreError(f"{path} is corrupt: meta/episode_ends is not strictly increasing at episode {n}; regenerate it")
    committed = raw[:n]
    frames = int(committed[-1]) if n else 0
    if n < len(raw) and data_rows <= frames:
        why = "a chunk of it is missing" if rows < len(raw) else "it ends in zeros"
        raise StoreError(f"{path} is corrupt: meta/episode_ends lists {len(raw)} episodes but {why} and no interrupted "
                         "write explains it; restore the store from a copy or regenerate it")
    return committed


class TrajectoryStore:
    """Read access (and crash repair) for a trajectory store. Open with :meth:`open`."""

    def __init__(self, location: StoreLocation, root: Any) -> None:
        self.location = location
        self.path = location.path  # a Path, or the s3:// URL
        self.root = root
        self._ends: np.ndarray | None = None
        self._present: set[str] = set()  # chunk keys already seen on disk
        self._arrays: dict[str, Any] = {}  # array handles: each costs a metadata read (a request on object storage)
        self._meta: dict[str, np.ndarray] = {}  # committed per-episode columns, read whole once

    def array(self, name: str) -> Any:
        """The zarr array `name` ("data/rgb"), its metadata read once per open (or until the next commit)."""
        arr = self._arrays.get(name)
        if arr is None:
            arr = self._arrays[name] = self.root[name]
        return arr

    def _forget(self) -> None:
        """Drop what was read of the arrays: a commit or a repair changed them."""
        self._ends = None
        self._arrays.clear()
        self._meta.clear()

    # -- opening -------------------------------------------------------------------------------------
    @classmethod
    def open(cls, path: str | Path | StoreLocation, mode: str = "r") -> TrajectoryStore:
        """Open and check a store (a directory or an s3:// URL); raises StoreError naming the fix for a
        missing, foreign or corrupt one."""
        import zarr

        loc = store_location(path)
        path = loc.path
        if not loc.exists():
            raise StoreError(f"no dataset at {path}: create one with `pixnav gen --out {path}`")
        zstore = loc.zarr_store(read_only=mode == "r")
        for last in (False, True):  # a writer may be creating the store right now: look twice
            try:
                root = zarr.open_group(zstore, mode=mode)
                break
            except Exception as exc:  # zarr raises several unrelated types here
                if not last:
                    continue
                if loc.has_root_metadata():
                    raise _metadata_damaged(path, "zarr.json", exc) from None
                raise StoreError(f"{path} is not a zarr store ({exc.__class__.__name__}): point to a pixnav dataset directory") from None
        fmt = root.attrs.get("format")
        if fmt is None and creation_interrupted(loc):
            raise StoreError(f"{path} holds no episodes yet: a writer is creating it right now, or its creation was "
                             "interrupted (then rerun the same `pixnav gen` with --resume to start it again)")
        if fmt != FORMAT_NAME:
            raise StoreError(
                f"{path} is not a pixnav trajectory store (format={fmt!r}): use a store made by `pixnav gen`, "
                "or pass --force to overwrite it"
            )
        version = root.attrs.get("version")
        if not isinstance(version, int) or version > FORMAT_VERSION:
            raise StoreError(f"{path} has store version {version!r}; this pixnav reads version <= {FORMAT_VERSION}: upgrade pixnav")
        store = cls(loc, root)
        store._check_arrays()
        return store

    @property
    def version(self) -> int:
        return int(self.root.attrs.get("version", FORMAT_VERSION))

    @property
    def meta_fields(self) -> list[str]:
        """The per-episode arrays this store holds (version 1 had no camera arrays)."""
        return [k for k in META_FIELDS if self.version >= 2 or k not in CAMERA_META]

    def _check_arrays(self) -> None:
        for name in ["data", "meta", *(f"data/{k}" for k in DATA_FIELDS), *(f"meta/{k}" for k in META_FIELDS), "meta/episode_ends"]:
            try:
                node = self.root.get(name)
            except Exception as exc:  # noqa: BLE001 - a damaged zarr.json raises JSON or unicode errors
                raise _metadata_damaged(self.path, f"{name}/zarr.json", exc) from None
            if node is not None and "/" in name:
                self._arrays[name] = node
        names = self._names()
        missing = [f"data/{k}" for k in DATA_FIELDS if f"data/{k}" not in names]
        missing += [f"meta/{k}" for k in [*self.meta_fields, "episode_ends"] if f"meta/{k}" not in names]
        if missing:
            raise StoreError(f"{self.path} is corrupt: missing arrays {', '.join(missing)}; regenerate it with `pixnav gen --force`")
        ends = self.episode_ends
        n = int(ends[-1]) if len(ends) else 0
        short = [k for k in DATA_FIELDS if self.array(f"data/{k}").shape[0] < n]
        short += [k for k in self.meta_fields if self.array(f"meta/{k}").shape[0] < len(ends)]
        if short:
            raise StoreError(f"{self.path} is corrupt: arrays {', '.join(short)} are shorter than meta/episode_ends says; regenerate it")

    def _names(self) -> set[str]:
        names = set()
        for group in ("data", "meta"):
            if group in self.root:
                names |= {f"{group}/{k}" for k in self.root[group].array_keys()}
        return names

    # -- properties ----------------------------------------------------------------------------------
    @property
    def attrs(self) -> dict:
        return dict(self.root.attrs)

    @property
    def config(self) -> PixnavConfig:
        return PixnavConfig.model_validate(self.root.attrs["config"])

    @property
    def split(self) -> str:
        return str(self.root.attrs.get("split", ""))

    @property
    def episode_ends(self) -> np.ndarray:
        """The committed episode ends (an interrupted commit's zero tail is dropped; see the module doc)."""
        if self._ends is None and "committed_episodes" in self.root.attrs:
            e = int(self.root.attrs["committed_episodes"])
            arr = self.array("meta/episode_ends")
            if not 0 <= e <= arr.shape[0]:
                raise StoreError(f"{self.path} is corrupt: it records {e} committed episodes but meta/episode_ends holds "
                                 f"{arr.shape[0]}; restore it from a copy or regenerate it")
            ends = self.read("meta/episode_ends", slice(0, e)).astype(np.int64)  # a missing chunk here is damage
            if e and (np.any(np.diff(ends) <= 0) or ends[0] <= 0):
                raise StoreError(f"{self.path} is corrupt: meta/episode_ends is not strictly increasing; regenerate it")
            self._ends = ends
        if self._ends is None:  # stores made before the commit count: the zero-tail rule below
            arr = self.array("meta/episode_ends")
            # a commit killed before its new chunk reached disk leaves trailing chunks absent: not committed
            keys = chunk_keys(arr, 0, arr.shape[0]) if arr.shape[0] else []
            written = len(keys)
            while written and not chunk_exists(arr, keys[written - 1]):
                written -= 1
            rows = min(arr.shape[0], written * arr.chunks[0])
            raw = np.zeros(arr.shape[0], np.int64)
            raw[:rows] = self.read("meta/episode_ends", slice(0, rows))
            self._ends = committed_ends(raw, rows, self.array("data/action").shape[0], self.path)
        return self._ends

    @property
    def num_episodes(self) -> int:
        return int(len(self.episode_ends))

    @property
    def num_frames(self) -> int:
        ends = self.episode_ends
        return int(ends[-1]) if len(ends) else 0

    @property
    def lengths(self) -> np.ndarray:
        return np.diff(np.concatenate([[0], self.episode_ends]))

    def has_leftovers(self) -> bool:
        """True if an interrupted append left rows past the last committed episode (read afresh, not from
        the cached handles: an interrupted flush in this process changed the shapes behind them)."""
        n, e = self.num_frames, self.num_episodes
        return any(self.root[f"data/{k}"].shape[0] != n for k in DATA_FIELDS) or any(
            self.root[f"meta/{k}"].shape[0] != e for k in [*self.meta_fields, "episode_ends"]
        )

    def episode_slice(self, i: int) -> slice:
        if not 0 <= i < self.num_episodes:
            raise StoreError(f"episode {i} out of range: {self.path} has {self.num_episodes} episodes (0..{self.num_episodes - 1})")
        ends = self.episode_ends
        return slice(int(ends[i - 1]) if i > 0 else 0, int(ends[i]))

    def meta(self, name: str) -> np.ndarray:
        """A per-episode array, committed rows only (a version-1 store's camera comes from its config)."""
        if name in CAMERA_META and name not in self.meta_fields:
            cam = self.config.camera
            value = cam.height_m if name == "camera_height_m" else cam.hfov_deg
            return np.full(self.num_episodes, value, dtype=np.float32)
        if name not in self._meta:
            col = self.read(f"meta/{name}", slice(0, self.num_episodes))
            col.flags.writeable = False  # shared by every caller until the next commit
            self._meta[name] = col
        return self._meta[name]

    # -- reading with integrity checks ---------------------------------------------------------------
    @property
    def integrity(self) -> dict:
        """What this store can prove about damage: `checksums` (crc32c per chunk) and `all_chunks_written`
        (so a missing chunk file is damage, not an all-zero chunk zarr chose not to write)."""
        return dict(self.root.attrs.get("integrity", {}))

    def read(self, name: str, rows: slice) -> np.ndarray:
        """Rows `rows` of array `name` ("data/rgb", "meta/goal_pixel"); a missing or damaged chunk raises
        StoreError naming the chunk, never a crash or silent zeros."""
        arr = self.array(name)
        start, stop, _ = rows.indices(arr.shape[0])
        if stop <= start:
            return np.asarray(arr[start:stop])
        keys = chunk_keys(arr, start, stop)
        self.check_chunks(name, arr, keys)
        try:
            return np.asarray(arr[start:stop])
        except Exception as exc:  # checksum mismatch, a decompressor's error: the chunk is damaged
            bad = next((k for k in keys if decode_problem(arr, k)), keys[0])
            raise self.damaged(name, bad, decode_reason(exc)) from None

    def check_chunks(self, name: str, arr: Any, keys: list[str]) -> None:
        """Raise StoreError for the first chunk in `keys` that is missing or, without checksums, fails the
        blosc header check (a truncated blosc chunk can crash the decompressor)."""
        for key in keys:
            full = f"{arr.path}/{key}"
            if full in self._present:
                continue
            problem = self._presence_problem(name, arr, key)
            if problem:
                raise self.damaged(name, key, problem)
            self._present.add(full)

    def _presence_problem(self, name: str, arr: Any, key: str) -> str | None:
        """Why chunk `key` cannot be read, short of decoding it (None: it can be). A chunk file may be absent
        only in a store that did not write every chunk (zarr skips all-fill chunks by default), and never
        for frames or episode ends."""
        strict = bool(self.integrity.get("all_chunks_written")) or name in ALWAYS_WRITTEN
        if has_checksum(arr):
            return "the chunk file is missing" if strict and not chunk_exists(arr, key) else None
        raw = raw_chunk(arr, key)
        if raw is None:
            return "the chunk file is missing" if strict else None
        return blosc_header_problem(arr, raw)

    def scan_chunks(self, episodes: int | None = None) -> list[tuple[str, str, str]]:
        """Every missing or damaged chunk holding the first `episodes` committed episodes (all by default):
        (array, chunk key, why). Reads and decodes each chunk once."""
        e = self.num_episodes if episodes is None else min(episodes, self.num_episodes)
        n = int(self.episode_ends[e - 1]) if e else 0
        names = [*(f"data/{k}" for k in DATA_FIELDS), *(f"meta/{k}" for k in self.meta_fields), "meta/episode_ends"]
        found = []
        for name in names:
            arr = self.array(name)
            rows = n if name.startswith("data/") else e
            for key in chunk_keys(arr, 0, rows) if rows else []:
                why = self._presence_problem(name, arr, key) or decode_problem(arr, key)
                if why:
                    found.append((name, key, why))
        return found

    def damaged(self, name: str, key: str, why: str) -> StoreError:
        return StoreError(f"{self.path}: chunk {name}/{key} is damaged ({why}); `pixnav data verify {self.path}` "
                          "lists every damaged chunk: regenerate the store (`pixnav gen --force`) or restore it from a copy")

    def read_episode(self, i: int, fields_: tuple[str, ...] | None = None) -> EpisodeRecord:
        sl = self.episode_slice(i)
        data = {k: self.read(f"data/{k}", sl) for k in (fields_ or DATA_FIELDS)}
        for k in DATA_FIELDS:
            data.setdefault(k, None)
        meta = {k: self.meta(k)[i] for k in self.meta_fields}
        cam = {k: float(meta[k]) for k in CAMERA_META if k in meta}
        return EpisodeRecord(
            **data,
            goal_pixel=meta["goal_pixel"],
            goal_point=meta["goal_point"],
            goal_target=meta["goal_target"],
            geodesic_m=float(meta["geodesic_m"]),
            scene_seed=int(meta["scene_seed"]),
            house_index=int(meta["house_index"]),
            episode_seed=int(meta["episode_seed"]),
            episode_index=int(meta["episode_index"]),
            truncated=bool(meta["truncated"]),
            **cam,
        )

    def disk_bytes(self) -> int:
        return self.location.disk_bytes()

    # -- repair ------------------------------------------------------------------------------------
    def repair(self) -> int:
        """Truncate leftovers of an interrupted append; returns the number of frame rows removed."""
        n, e = self.num_frames, self.num_episodes
        removed = 0
        for k in DATA_FIELDS:
            arr = self.root[f"data/{k}"]
            if arr.shape[0] != n:
                removed = max(removed, arr.shape[0] - n)
                arr.resize((n, *arr.shape[1:]))
        for k in [*self.meta_fields, "episode_ends"]:
            arr = self.root[f"meta/{k}"]
            if arr.shape[0] != e:
                arr.resize((e, *arr.shape[1:]))
        self._forget()
        return removed
