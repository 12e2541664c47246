"""Looking at a trajectory store: summary statistics and an invariant checker."""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np

from pixnav_cli.actions import ACTION_NAMES, Action
from pixnav_cli.data.store import DATA_FIELDS, TrajectoryStore
from pixnav_cli.sim.camera import AgentPose, project


def store_info(store: TrajectoryStore) -> dict:
    """Counts, length histogram, action distribution, disk size, generation stats."""
    lengths = store.lengths
    actions = store.read("data/action", slice(0, store.num_frames))
    counts = np.bincount(actions.astype(np.int64), minlength=len(ACTION_NAMES)) if len(actions) else np.zeros(6, int)
    edges = [1, 9, 17, 33, 49, 65, 129, 10**9]
    hist = np.histogram(lengths, bins=edges)[0] if len(lengths) else np.zeros(len(edges) - 1, int)
    geo = store.meta("geodesic_m") if store.num_episodes else np.zeros(0)
    disk = store.disk_bytes()
    return {
        "path": str(store.path),
        "split": store.split,
        "episodes": store.num_episodes,
        "frames": store.num_frames,
        "mean_length": float(lengths.mean()) if len(lengths) else 0.0,
        "length_histogram": {f"{lo}-{hi - 1}" if hi < 10**9 else f">={lo}": int(n) for lo, hi, n in zip(edges[:-1], edges[1:], hist, strict=True)},
        "actions": {name: int(c) for name, c in zip(ACTION_NAMES, counts, strict=True)},
        "geodesic_m": {
            "mean": float(geo.mean()) if len(geo) else 0.0,
            "1-3m": int(((geo >= 1) & (geo < 3)).sum()),
            "3-5m": int(((geo >= 3) & (geo < 5)).sum()),
        },
        "disk_bytes": disk,
        "bytes_per_frame": disk / store.num_frames if store.num_frames else None,  # metadata only: no per-frame size
        "truncated": int(store.meta("truncated").sum()) if store.num_episodes else 0,
        "stats": store.attrs.get("stats", {}),
        "camera": store.config.camera.model_dump(),
        "camera_ranges": _camera_ranges(store),
    }


def _camera_ranges(store: TrajectoryStore) -> dict:
    """Min and max of the per-episode camera height and FOV (equal when the camera was fixed)."""
    out = {}
    for k in ("camera_height_m", "camera_hfov_deg"):
        v = store.meta(k) if store.num_episodes else np.zeros(0)
        out[k] = [float(v.min()), float(v.max())] if len(v) else []
    return out


@dataclass
class VerifyReport:
    checked_episodes: int = 0
    violations: list[str] = field(default_factory=list)
    notes: list[str] = field(default_factory=list)  # limits of the check, not violations

    @property
    def ok(self) -> bool:
        return not self.violations

    def add(self, msg: str, limit: int = 50) -> None:
        if len(self.violations) < limit:
            self.violations.append(msg)


def verify_store(store: TrajectoryStore, max_episodes: int | None = None, track_tol_px: float = 0.05) -> VerifyReport:
    """Check every invariant of the format; returns the violations found (empty means valid)."""
    cfg = store.config
    rep = VerifyReport()
    damaged = store.scan_chunks(max_episodes)  # every chunk of every array, frames included, decoded once
    for name, key, why in damaged:
        rep.add(f"chunk {name}/{key} is damaged: {why}")
    if damaged:  # the invariants below would read the damaged chunks
        rep.notes.append("invariants not checked: the chunks above are damaged; regenerate the store "
                         "(`pixnav gen --force`) or restore it from a copy")
        return rep
    if not store.integrity.get("checksums"):
        rep.notes.append("this store has no per-chunk checksums (made before pixnav added them): damage is found only "
                         "where a chunk fails to decode or is missing")
    n, e = store.num_frames, store.num_episodes
    if store.has_leftovers():
        rep.add("arrays hold rows past the last committed episode (an interrupted write): `pixnav gen --resume` repairs it")
    h, w = cfg.camera.height, cfg.camera.width
    if store.root["data/rgb"].shape[1:] != (h, w, 3):
        rep.add(f"data/rgb frames are {store.root['data/rgb'].shape[1:]}, config says {(h, w, 3)}")
    for name, (dtype, _shape) in DATA_FIELDS.items():
        if str(store.root[f"data/{name}"].dtype) != dtype:
            rep.add(f"data/{name} has dtype {store.root[f'data/{name}'].dtype}, expected {dtype}")
    lo, hi = cfg.gen.min_geodesic_m, cfg.gen.max_geodesic_m
    min_pitch, max_pitch = np.radians(cfg.actions.min_pitch_deg), np.radians(cfg.actions.max_pitch_deg)
    arrays = {k: store.read(f"data/{k}", slice(0, n)) for k in DATA_FIELDS if k != "rgb"}  # rgb: decoded above
    metas = {k: store.meta(k) for k in ("goal_pixel", "goal_point", "geodesic_m", "truncated", "episode_index",
                                        "camera_height_m", "camera_hfov_deg")}
    if e and np.any(np.diff(metas["episode_index"]) <= 0):
        rep.add("meta/episode_index is not strictly increasing (duplicated or reordered episodes)")
    count = e if max_episodes is None else min(e, max_episodes)
    relabelled = bool(store.attrs.get("relabel"))  # DAgger data: distance is the expert's steps to go, not a countdown
    for i in range(count):
        sl = store.episode_slice(i)
        act, dist = arrays["action"][sl], arrays["distance"][sl]
        t = len(act)
        truncated = bool(metas["truncated"][i])
        if np.any((act < 0) | (act > 5)):
            rep.add(f"episode {i}: action ids outside 0..5")
        if not truncated and act[-1] != Action.STOP:
            rep.add(f"episode {i}: last action is {ACTION_NAMES[act[-1]]}, not Stop")
        if np.any(act[:-1] == Action.STOP):
            rep.add(f"episode {i}: Stop before the last step")
        if relabelled:
            if np.any(dist < 0) or (not truncated and dist[-1] != 0) or np.any((dist == 0) != (act == Action.STOP)):
                rep.add(f"episode {i}: distance is not the expert's steps to Stop (0 exactly where the label is Stop)")
        elif not np.array_equal(np.diff(dist), -np.ones(t - 1)) or (not truncated and dist[-1] != 0) or dist[-1] < 0:
            rep.add(f"episode {i}: distance does not count down by one to 0")
        geo = metas["geodesic_m"][i]
        if np.isfinite(geo) and not (lo - 1e-4 <= geo <= hi + 1e-4):  # nan: a real run, no ground truth
            rep.add(f"episode {i}: geodesic {geo:.2f} m outside gen range {lo}-{hi} m")
        poses = arrays["pose"][sl]
        if np.any(poses[:, 3] < min_pitch - 1e-4) or np.any(poses[:, 3] > max_pitch + 1e-4):
            rep.add(f"episode {i}: pitch outside the configured limits")
        track, vis = arrays["track"][sl], arrays["track_visible"][sl]
        goal = metas["goal_point"][i].astype(np.float64)
        camera = cfg.camera.model_copy(update={"height_m": float(metas["camera_height_m"][i]),
                                                "hfov_deg": float(metas["camera_hfov_deg"][i])})
        for k in range(t):
            uv, z = project(goal[None], AgentPose(*map(float, poses[k])), camera)
            if z[0] <= camera.near_m:  # behind the camera: the projection is ill-conditioned and never used
                continue
            if np.abs(uv[0] - track[k]).max() > max(track_tol_px, 1e-3 * np.abs(uv[0]).max()):
                rep.add(f"episode {i} step {k}: track {track[k].tolist()} != projection of goal_point {uv[0].round(3).tolist()}")
                break
        inside = (track[:, 0] >= -0.5) & (track[:, 0] < w - 0.5) & (track[:, 1] >= -0.5) & (track[:, 1] < h - 0.5)
        if np.any(vis & ~inside):
            rep.add(f"episode {i}: track_visible set for a pixel outside the image")
        if np.abs(track[0] - metas["goal_pixel"][i]).max() > 0.1:
            rep.add(f"episode {i}: first-frame track {track[0].tolist()} differs from goal_pixel {metas['goal_pixel'][i].tolist()}")
        if not vis[0]:
            rep.add(f"episode {i}: goal pixel not visible in the first frame")
        rep.checked_episodes += 1
    return rep
