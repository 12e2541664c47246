"""`TrajectoryStore`: ragged expert (or real-robot) episodes flattened along time in one zarr v3 group.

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

Crash safety: an append writes every `data/*` array, then every `meta/*` array, and `meta/episode_ends`
last. `episode_ends` is the commit record: rows past `episode_ends[-1]` (or meta rows past
`len(episode_ends)`) are leftovers of an interrupted write; readers ignore them and `repair()` (used by
`gen --resume`) truncates them away, so no half-written episode is ever visible. zarr writes each file
atomically, but an append is two writes (the array's new shape, then its chunk): a writer killed between
them leaves `episode_ends` longer than its data, and the new rows read as the fill value 0. Such a zero
tail after a strictly increasing prefix is that interrupted commit, not damage: it is not committed.
"""

from __future__ import annotations

import datetime as _dt
from dataclasses import dataclass, fields
from pathlib import Path
from typing import Any

import numpy as np

from pixnav_cli import __version__
from pixnav_cli.config import PixnavConfig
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


def _compressor(codec: str):
    import zarr

    if codec == "none":
        return None
    return zarr.codecs.BloscCodec(cname=codec, clevel=3 if codec == "zstd" else 5, shuffle="noshuffle")


def _intrinsics(cfg: PixnavConfig) -> dict:
    w, h = cfg.camera.width, cfg.camera.height
    f = (w / 2.0) / np.tan(np.radians(cfg.camera.hfov_deg) / 2.0)
    return {"fx": float(f), "fy": float(f), "cx": (w - 1) / 2.0, "cy": (h - 1) / 2.0, "width": w, "height": h}


def committed_ends(raw: np.ndarray, path: Path) -> np.ndarray:
    """The committed prefix of a raw `meta/episode_ends`: strictly increasing, then only an interrupted
    commit's zeros. Anything else is damage and raises StoreError."""
    bad = np.flatnonzero(np.diff(np.concatenate([[0], raw])) <= 0)
    n = int(bad[0]) if len(bad) else len(raw)
    if np.any(raw[n:] != 0):
        raise StoreError(f"{path} is corrupt: meta/episode_ends is not strictly increasing at episode {n}; regenerate it")
    return raw[:n]


class TrajectoryStore:
    """Read access (and crash repair) for a trajectory store. Open with :meth:`open`."""

    def __init__(self, path: Path, root: Any) -> None:
        self.path = Path(path)
        self.root = root
        self._ends: np.ndarray | None = None

    # -- opening -------------------------------------------------------------------------------------
    @classmethod
    def open(cls, path: str | Path, mode: str = "r") -> TrajectoryStore:
        """Open and check a store; raises StoreError naming the fix for a missing, foreign or corrupt one."""
        import zarr

        path = Path(path)
        if not path.exists():
            raise StoreError(f"no dataset at {path}: create one with `pixnav gen --out {path}`")
        try:
            root = zarr.open_group(str(path), mode=mode)
        except Exception as exc:  # zarr raises several unrelated types here
            raise StoreError(f"{path} is not a zarr store ({exc.__class__.__name__}): point to a pixnav dataset directory") from None
        fmt = root.attrs.get("format")
        if fmt != FORMAT_NAME:
            raise StoreError(
                f"{path} is not a pixnav trajectory store (format={fmt!r}): use a store made by `pixnav gen`, "
                "or pass --force to overwrite it"
            )
        version = root.attrs.get("version")
        if not isinstance(version, int) or version > FORMAT_VERSION:
            raise StoreError(f"{path} has store version {version!r}; this pixnav reads version <= {FORMAT_VERSION}: upgrade pixnav")
        store = cls(path, root)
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
        missing = [f"data/{k}" for k in DATA_FIELDS if f"data/{k}" not in self._names()]
        missing += [f"meta/{k}" for k in [*self.meta_fields, "episode_ends"] if f"meta/{k}" not in self._names()]
        if missing:
            raise StoreError(f"{self.path} is corrupt: missing arrays {', '.join(missing)}; regenerate it with `pixnav gen --force`")
        ends = self.episode_ends
        n = int(ends[-1]) if len(ends) else 0
        short = [k for k in DATA_FIELDS if self.root[f"data/{k}"].shape[0] < n]
        short += [k for k in self.meta_fields if self.root[f"meta/{k}"].shape[0] < len(ends)]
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
        if self._ends is None:
            self._ends = committed_ends(np.asarray(self.root["meta/episode_ends"][:], dtype=np.int64), self.path)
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
        """True if an interrupted append left rows past the last committed episode."""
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
        return np.asarray(self.root[f"meta/{name}"][: self.num_episodes])

    def read_episode(self, i: int, fields_: tuple[str, ...] | None = None) -> EpisodeRecord:
        sl = self.episode_slice(i)
        data = {k: np.asarray(self.root[f"data/{k}"][sl]) for k in (fields_ or DATA_FIELDS)}
        for k in DATA_FIELDS:
            data.setdefault(k, None)
        meta = {k: np.asarray(self.root[f"meta/{k}"][i]) for k in self.meta_fields}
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
        return sum(p.stat().st_size for p in self.path.rglob("*") if p.is_file())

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
        return removed


class TrajectoryWriter:
    """Appends episodes to a store. Use :meth:`create` for a new store or :meth:`resume` to continue one.

    Episodes are buffered and flushed in blocks of whole episodes (at least `flush_frames` frames) so
    that chunks are written mostly whole; call :meth:`flush` / :meth:`close` (or use ``with``).
    """

    def __init__(self, store: TrajectoryStore, flush_frames: int = 256) -> None:
        self.store = store
        self.flush_frames = flush_frames
        self._buffer: list[EpisodeRecord] = []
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
    ) -> TrajectoryWriter:
        import zarr

        path = Path(path)
        occupied = path.exists() and (not path.is_dir() or any(path.iterdir()))
        if occupied:
            if not overwrite:
                raise StoreError(f"{path} already exists: pass --resume to continue it or --force to overwrite it")
            import shutil

            shutil.rmtree(path) if path.is_dir() else path.unlink()
        root = zarr.open_group(str(path), mode="w")
        h, w = cfg.camera.height, cfg.camera.width
        chunk = cfg.gen.chunk_frames
        comp = _compressor(cfg.gen.codec)
        for name, (dtype, shape_fn) in DATA_FIELDS.items():
            tail = shape_fn(h, w)
            root.create_array(
                f"data/{name}",
                shape=(0, *tail),
                chunks=(chunk if name == "rgb" else 4096, *tail),
                dtype=dtype,
                compressors=comp if name == "rgb" else _compressor("zstd"),
            )
        for name, (dtype, tail) in META_FIELDS.items():
            root.create_array(f"meta/{name}", shape=(0, *tail), chunks=(4096, *tail), dtype=dtype)
        root.create_array("meta/episode_ends", shape=(0,), chunks=(4096,), dtype="int64")
        root.attrs.update(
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
                **(extra_attrs or {}),
            }
        )
        return cls(TrajectoryStore(path, root), flush_frames=flush_frames)

    @classmethod
    def resume(cls, path: str | Path, flush_frames: int = 256) -> TrajectoryWriter:
        store = TrajectoryStore.open(path, mode="r+")
        if store.version < FORMAT_VERSION:
            raise StoreError(f"{path} has store version {store.version}, which this pixnav reads but does not extend: "
                             "generate a new store (pass --force to overwrite it)")
        store.repair()
        return cls(store, flush_frames=flush_frames)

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
        for name, (dtype, _shape) in DATA_FIELDS.items():
            root[f"data/{name}"].append(np.concatenate([np.asarray(getattr(r, name), dtype=dtype) for r in recs]), axis=0)
        for name, (dtype, tail) in META_FIELDS.items():
            raw = [getattr(r, name) for r in recs]
            raw = [self._camera[name] if v is None and name in self._camera else v for v in raw]
            vals = np.stack([np.asarray(v, dtype=dtype).reshape(tail) for v in raw])
            root[f"meta/{name}"].append(vals, axis=0)
        start = self.store.num_frames
        ends = start + np.cumsum([r.length for r in recs]).astype(np.int64)
        root["meta/episode_ends"].append(ends, axis=0)  # the commit record: written last
        self.store._ends = None
        self._buffer = []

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
        self.flush()

    def __enter__(self) -> TrajectoryWriter:
        return self

    def __exit__(self, exc_type, exc, tb) -> None:
        # On an exception we still commit the whole episodes already buffered: each is complete.
        self.close()


def record_field_names() -> list[str]:
    return [f.name for f in fields(EpisodeRecord)]
