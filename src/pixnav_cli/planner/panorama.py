"""Panoramas: views captured by turning in place in the simulator, or images from files.

`capture_panorama(world)` is shared with the ObjectNav agent. In the simulator each view also carries
depth, semantic and instance images, a floor mask, and ground-truth labels (`View.truth`).
"""

from __future__ import annotations

import base64
import io
import math
from pathlib import Path
from typing import Any

from pixnav_cli.errors import InputError
from pixnav_cli.planner.types import Panorama, View, ViewCamera, ViewTruth
from pixnav_cli.sim.camera import AgentPose
from pixnav_cli.sim.floor import floor_mask, floor_points
from pixnav_cli.sim.scenes import load_scene
from pixnav_cli.sim.world import World


def load_image(path: str | Path) -> Any:
    """An image file as (H, W, 3) uint8 RGB."""
    import cv2

    p = Path(path)
    if not p.is_file():
        raise InputError(f"image {p} not found: check the path")
    bgr = cv2.imread(str(p), cv2.IMREAD_COLOR)
    if bgr is None:
        raise InputError(f"{p} is not an image OpenCV can read: give a PNG or JPEG")
    return bgr[:, :, ::-1].copy()


def images_panorama(paths: list[str | Path], angles_deg: list[float] | None = None, spacing_deg: float = 60.0) -> Panorama:
    """Images as panorama views; without angles they are taken to be `spacing_deg` apart, CCW."""
    if not paths:
        raise InputError("no images given: pass IMAGE [IMAGE ...], or --sim-seed N for a simulated house")
    if angles_deg is None:
        angles_deg = [i * spacing_deg for i in range(len(paths))]
    if len(angles_deg) != len(paths):
        raise InputError(f"--angles gives {len(angles_deg)} angles for {len(paths)} images: give one per image")
    views = [View(angle_deg=float(a), rgb=load_image(p)) for p, a in zip(paths, angles_deg, strict=True)]
    return Panorama(views=views, source="images", meta={"files": [str(p) for p in paths]})


def view_camera(camera: Any, pitch_rad: float) -> ViewCamera:
    """A panorama's record of the simulator camera (`camera` section) at a pitch."""
    return ViewCamera(height_m=camera.height_m, hfov_deg=camera.hfov_deg, pitch_rad=float(pitch_rad),
                      near_m=camera.near_m, far_m=camera.far_m)


def view_truth(house: Any, pose: Any, obs: Any, floor: Any, camera: Any, min_pixels: int = 20) -> tuple[ViewTruth, Any]:
    """Ground truth of one view and the floor of its room.

    Visible objects are those with >= min_pixels; the view's room is the one most floor pixels lie in, and
    the returned mask is the floor pixels inside that room (so a view through a doorway grounds to the far
    room's floor, not the floor in front of the robot).
    """
    import numpy as np

    ids, counts = np.unique(obs.instance[obs.instance > 0], return_counts=True)
    keep = {int(i): int(c) for i, c in zip(ids, counts, strict=True) if c >= min_pixels}
    objects = {i: house.object(i).category for i in keep}
    _, forward, right = floor_points(obs.depth, camera, pose.pitch)
    cy, sy = math.cos(pose.yaw), math.sin(pose.yaw)
    wx = pose.x + forward * cy + right * sy
    wy = pose.y + forward * sy - right * cy
    inside = [floor & (wx >= r.x0) & (wx <= r.x1) & (wy >= r.y0) & (wy <= r.y1) for r in house.rooms]
    votes = [int(np.count_nonzero(m)) for m in inside]
    if max(votes) > 0:
        best = int(np.argmax(votes))
        room, room_floor = house.rooms[best], inside[best]
    else:  # no floor in sight (facing a wall up close): the room the robot stands in
        room, room_floor = house.room_at(pose.x, pose.y) or house.rooms[0], floor
    return ViewTruth(room_type=room.type, objects=objects, pixels=keep), room_floor


def capture_panorama(world: Any, num_views: int = 6, spacing_deg: float = 60.0, min_pixels: int = 20) -> Panorama:
    """Turn in place: `num_views` views `spacing_deg` apart (CCW, starting at the current heading).

    Each view is rendered at its exact heading (`world.render(pose=...)`); the agent's pose is unchanged.
    """

    start = world.pose
    camera = world.cfg.camera
    views = []
    for k in range(num_views):
        pose = AgentPose(start.x, start.y, start.yaw + math.radians(k * spacing_deg), start.pitch)
        obs = world.render(pose=pose)
        floor = floor_mask(obs.depth, obs.semantic, camera, pose.pitch)
        truth, floor = view_truth(world.house, pose, obs, floor, camera, min_pixels)
        views.append(
            View(
                angle_deg=k * spacing_deg,
                rgb=obs.rgb,
                depth=obs.depth,
                semantic=obs.semantic,
                instance=obs.instance,
                floor=floor,
                truth=truth,
            )
        )
    house = world.house
    return Panorama(
        views=views,
        source="sim",
        pose=[float(start.x), float(start.y), float(start.yaw)],
        camera=view_camera(camera, start.pitch),
        meta={"split": house.split, "index": house.index, "seed": house.seed},
    )


# ------------------------------------------------------------------------------ (de)serialisation


def _arr_to_b64(arr: Any) -> str:
    import numpy as np

    buf = io.BytesIO()
    np.savez_compressed(buf, a=arr)
    return base64.b64encode(buf.getvalue()).decode()


def _arr_from_b64(text: str) -> Any:
    import numpy as np

    with np.load(io.BytesIO(base64.b64decode(text))) as data:
        return data["a"]


ARRAYS = ("rgb", "depth", "semantic", "instance", "floor")


def panorama_to_json(pano: Panorama) -> dict[str, Any]:
    views = []
    for v in pano.views:
        d: dict[str, Any] = {"angle_deg": v.angle_deg, "truth": v.truth.model_dump() if v.truth else None}
        for name in ARRAYS:
            arr = getattr(v, name)
            d[name] = None if arr is None else _arr_to_b64(arr)
        views.append(d)
    camera = pano.camera.model_dump() if pano.camera is not None else None
    return {"source": pano.source, "pose": pano.pose, "camera": camera, "meta": pano.meta, "views": views}


def panorama_from_json(data: dict[str, Any]) -> Panorama:
    views = []
    for d in data["views"]:
        arrays = {name: (_arr_from_b64(d[name]) if d.get(name) else None) for name in ARRAYS}
        truth = ViewTruth.model_validate(d["truth"]) if d.get("truth") else None
        views.append(View(angle_deg=d["angle_deg"], truth=truth, **arrays))
    return Panorama(views=views, source=data["source"], pose=data.get("pose"), camera=data.get("camera"),
                    meta=data.get("meta", {}))


def sim_panorama(cfg: Any, pose: tuple[float, float, float] | None = None) -> Panorama:
    """Build house `cfg.scene.seed` of split `cfg.scene.split` and capture a panorama there.

    `pose` is (x, y, yaw_rad); without one the simulator's default pose (centre of the largest room) is used.
    """

    house = load_scene(cfg)
    with World(house, cfg) as world:
        if pose is not None:
            x, y, yaw = pose
            if not world.navgrid.is_navigable((x, y)):
                near = world.navgrid.nearest_navigable((x, y))
                hint = f" (nearest free point: {near[0]:.2f},{near[1]:.2f})" if near is not None else ""
                raise InputError(f"pose {x:g},{y:g} is not free floor in house {cfg.scene.split}/{cfg.scene.seed}{hint}: pick another --pose")
            world.reset(AgentPose(x, y, yaw, math.radians(cfg.camera.pitch_deg)))
        sim_min = cfg.planner.grounding.min_pixels if cfg.planner.grounding.type == "sim" else 20
        return capture_panorama(world, cfg.planner.num_views, cfg.planner.view_spacing_deg, sim_min)
