"""habitat-lab episode datasets (ObjectNav-v1 and PointNav-v1 ``{split}.json.gz``) read and written.

The layout is habitat-lab's (``habitat/datasets/pointnav/pointnav_dataset.py`` and
``object_nav/object_nav_dataset.py``): a split file ``{split}/{split}.json.gz`` holding ``episodes``, or,
when a ``content/`` folder sits beside it, an empty list there and one ``content/{scene}.json.gz`` per
scene. habitat then reads only the content files, and so does :func:`read_episodes`. An ObjectNav file
keeps each goal list once, in ``goals_by_category`` under ``"{basename(scene_id)}_{object_category}"``,
with empty ``goals`` in its episodes; a file without it has the goals in each episode (PointNav's
``goals: [{position, radius}]`` too). The files' ``episode_id`` is kept (habitat's ObjectNav loader
renumbers episodes per file on load).

Positions stay in habitat's world (y up, metres; the agent looks along -z); :func:`yup_to_zup` and
:func:`yaw_from_quaternion` convert them to ours (z up, yaw 0 along +x, counter-clockwise positive).
"""

from __future__ import annotations

import gzip
import json
import math
import os
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np

from pixnav_cli.errors import InputError

_YAW_ONLY_TOL = 1e-3  # largest |x|, |z| of a unit quaternion still taken as a rotation about y
_REFETCH = "take the dataset again from habitat's data downloads (or rewrite it with write_episodes)"


@dataclass
class HabitatGoal:
    position_yup: np.ndarray  # (3,) habitat world
    object_id: str | int | None = None  # None for a PointNav goal
    object_category: str | None = None
    view_points_yup: list[np.ndarray] = field(default_factory=list)  # (3,) each: where it counts as seen
    radius: float | None = None


@dataclass
class HabitatEpisode:
    episode_id: str
    scene_id: str
    start_position_yup: np.ndarray  # (3,)
    start_rotation_xyzw: np.ndarray  # (4,) unit quaternion, habitat world
    object_category: str | None  # None for a PointNav episode
    goals: list[HabitatGoal]
    geodesic_distance: float | None = None  # metres, start to the nearest goal, from ``info``
    info: dict[str, Any] = field(default_factory=dict)  # the rest of ``info`` (euclidean_distance, ...)
    scene_dataset_config: str = "default"

    @property
    def goal_positions_yup(self) -> list[np.ndarray]:
        return [g.position_yup for g in self.goals]

    @property
    def view_points_yup(self) -> list[np.ndarray]:
        return [v for g in self.goals for v in g.view_points_yup]

    @property
    def goals_key(self) -> str:
        """habitat's ``goals_by_category`` key: the scene file's name and the category."""
        return f"{os.path.basename(self.scene_id)}_{self.object_category}"


def yup_to_zup(p: np.ndarray) -> np.ndarray:
    """(..., 3) habitat (x, y up, z) to ours (x, y, z up): (xh, yh, zh) -> (xh, -zh, yh)."""
    p = np.asarray(p, np.float64)
    return np.stack([p[..., 0], -p[..., 2], p[..., 1]], axis=-1)


def zup_to_yup(p: np.ndarray) -> np.ndarray:
    """(..., 3) ours to habitat's: (x, y, z) -> (x, z, -y)."""
    p = np.asarray(p, np.float64)
    return np.stack([p[..., 0], p[..., 2], -p[..., 1]], axis=-1)


def yaw_from_quaternion(q_xyzw: np.ndarray) -> float:
    """Our yaw in (-pi, pi] of a habitat agent rotation, a rotation by theta about +y: theta + pi/2.

    A quaternion with more than a rounding error of x or z tilts the agent, which habitat's agents never
    are: it raises rather than being projected, since that is most often a [w, x, y, z] array.
    """
    q = np.asarray(q_xyzw, np.float64)
    norm = float(np.linalg.norm(q)) if q.shape == (4,) else 0.0
    if not math.isfinite(norm) or norm < 1e-9:
        raise InputError(f"rotation {q.tolist()} is not a quaternion: pass 4 numbers [x, y, z, w]")
    x, y, z, w = q / norm
    if max(abs(x), abs(z)) > _YAW_ONLY_TOL:
        raise InputError(
            f"rotation {q.tolist()} is not a rotation about habitat's up axis (y): pass [x, y, z, w] of a "
            "yaw-only rotation ([w, x, y, z] order reads as a tilt)"
        )
    return _wrap(2.0 * math.atan2(y, w) + math.pi / 2)


def quaternion_from_yaw(yaw: float) -> np.ndarray:
    """(4,) [x, y, z, w] of the habitat agent rotation whose view has our ``yaw``."""
    half = (yaw - math.pi / 2) / 2
    return np.array([0.0, math.sin(half), 0.0, math.cos(half)])


def read_episodes(path: str | os.PathLike) -> list[HabitatEpisode]:
    """Episodes of a split file, or of every ``content/*.json.gz`` beside it (sorted by name)."""
    path = Path(path)
    split = _load(path)
    content = path.parent / "content"
    if not content.is_dir():
        return _episodes(split, path)
    return [ep for f in sorted(content.glob("*.json.gz")) for ep in _episodes(_load(f), f)]


def write_episodes(
    path: str | os.PathLike,
    episodes: list[HabitatEpisode],
    goals_by_category: bool = True,
    category_ids: dict[str, int] | None = None,
    scene_category_ids: dict[str, int] | None = None,
) -> None:
    """Write ``episodes`` as habitat lays out a split: ``path`` with no episodes, and one
    ``content/{scene}.json.gz`` per scene, each file written under a temporary name, then renamed. Content
    files of other scenes already there are removed, so the folder holds this split only.

    ObjectNav files carry ``category_to_task_category_id`` (``category_ids``; default: the categories in
    sorted order from 0) and ``category_to_scene_annotation_category_id`` (``scene_category_ids``, the
    scene's semantic ids, as MP3D's mpcat40 indices; default: the task ids), which habitat's loader needs.
    ``goals_by_category=False`` keeps the goals in each episode instead of sharing them per category.
    """
    path = Path(path)
    kinds = {ep.object_category is None for ep in episodes}
    if len(kinds) > 1:
        raise InputError("a split holds ObjectNav or PointNav episodes, not both: write them as two splits")
    header: dict[str, Any] = {"episodes": []}
    if kinds == {False}:
        categories = sorted({str(ep.object_category) for ep in episodes})
        task_ids = category_ids or {c: i for i, c in enumerate(categories)}
        _check_ids(task_ids, categories, "category_ids")
        _check_ids(scene_category_ids or task_ids, categories, "scene_category_ids")
        header["category_to_task_category_id"] = task_ids
        header["category_to_scene_annotation_category_id"] = scene_category_ids or task_ids
    by_scene: dict[str, list[HabitatEpisode]] = {}
    for ep in episodes:
        by_scene.setdefault(_scene_name(ep.scene_id), []).append(ep)
    content = path.parent / "content"
    content.mkdir(parents=True, exist_ok=True)
    for scene, eps in by_scene.items():
        _dump(content / f"{scene}.json.gz", {**header, **_scene_doc(eps, goals_by_category)})
    for stale in content.glob("*.json.gz"):
        if stale.name[: -len(".json.gz")] not in by_scene:
            stale.unlink()
    _dump(path, header)


def _wrap(angle: float) -> float:
    return math.pi - (math.pi - angle) % (2 * math.pi)


def _scene_name(scene_id: str) -> str:
    """``hm3d/val/00800-TEEsavR23oF/TEEsavR23oF.basis.glb`` -> ``TEEsavR23oF``: the content file's name."""
    return os.path.basename(scene_id).split(".")[0]


def _check_ids(ids: dict[str, int], categories: list[str], name: str) -> None:
    missing = [c for c in categories if c not in ids]
    if missing:
        raise InputError(f"{name} has no id for {', '.join(missing)}: add them, or leave {name} out")


def _load(path: Path) -> dict[str, Any]:
    if not path.is_file():
        raise InputError(f"no habitat episode file {path}: pass a split's json.gz, e.g. .../val/val.json.gz")
    try:
        with gzip.open(path, "rt", encoding="utf-8") as f:
            doc = json.load(f)
    except (OSError, EOFError, UnicodeDecodeError, json.JSONDecodeError) as err:
        raise InputError(f"{path} is not gzip'd JSON ({err}); {_REFETCH}") from None
    if not isinstance(doc, dict) or not isinstance(doc.get("episodes"), list):
        raise InputError(f"{path} has no 'episodes' list: not a habitat episode dataset; {_REFETCH}")
    return doc


def _episodes(doc: dict[str, Any], path: Path) -> list[HabitatEpisode]:
    shared = doc.get("goals_by_category")
    out = []
    for i, raw in enumerate(doc["episodes"]):
        where = f"{path}: episode {i}"
        try:
            out.append(_episode(raw, shared, where))
        except (AttributeError, KeyError, TypeError, ValueError) as err:
            raise InputError(f"{where} is malformed ({type(err).__name__}: {err}); {_REFETCH}") from None
    return out


def _episode(raw: dict[str, Any], shared: dict[str, Any] | None, where: str) -> HabitatEpisode:
    goals_raw = raw.get("goals") or []
    category = raw.get("object_category") or (goals_raw[0].get("object_category") if goals_raw else None)
    if shared is not None and category is not None:  # as habitat: the shared list wins
        key = f"{os.path.basename(raw['scene_id'])}_{category}"
        if key not in shared:
            raise InputError(f"{where}: goals_by_category has no {key!r}; {_REFETCH}")
        goals_raw = shared[key]
    info = dict(raw.get("info") or {})
    geodesic = info.pop("geodesic_distance", None)
    return HabitatEpisode(
        episode_id=str(raw["episode_id"]),
        scene_id=str(raw["scene_id"]),
        start_position_yup=_vec(raw["start_position"], 3, "start_position"),
        start_rotation_xyzw=_vec(raw["start_rotation"], 4, "start_rotation"),
        object_category=category,
        goals=[_goal(g) for g in goals_raw],
        geodesic_distance=None if geodesic is None else float(geodesic),
        info=info,
        scene_dataset_config=str(raw.get("scene_dataset_config", "default")),
    )


def _goal(raw: dict[str, Any]) -> HabitatGoal:
    views = [
        _vec(v["agent_state"]["position"], 3, "view_points position") for v in raw.get("view_points") or []
    ]
    radius = raw.get("radius")
    return HabitatGoal(
        position_yup=_vec(raw["position"], 3, "goal position"),
        object_id=raw.get("object_id"),
        object_category=raw.get("object_category"),
        view_points_yup=views,
        radius=None if radius is None else float(radius),
    )


def _vec(values: Any, n: int, name: str) -> np.ndarray:
    v = np.asarray(values, np.float64)
    if v.shape != (n,) or not np.isfinite(v).all():
        raise ValueError(f"{name} must be {n} finite numbers, not {values!r}")
    return v


def _scene_doc(episodes: list[HabitatEpisode], shared: bool) -> dict[str, Any]:
    if not shared or episodes[0].object_category is None:
        return {"episodes": [_episode_doc(ep, inline_goals=True) for ep in episodes]}
    goals: dict[str, list[dict[str, Any]]] = {}
    for ep in episodes:
        docs = [_goal_doc(g) for g in ep.goals]
        if goals.setdefault(ep.goals_key, docs) != docs:
            raise InputError(
                f"episodes of {ep.goals_key} name different goals: habitat shares one goal list per scene "
                "and category; give them the same goals, or pass goals_by_category=False"
            )
    return {"episodes": [_episode_doc(ep, inline_goals=False) for ep in episodes], "goals_by_category": goals}


def _episode_doc(ep: HabitatEpisode, inline_goals: bool) -> dict[str, Any]:
    info = {
        **ep.info,
        **({} if ep.geodesic_distance is None else {"geodesic_distance": ep.geodesic_distance}),
    }
    doc: dict[str, Any] = {
        "episode_id": str(ep.episode_id),
        "scene_id": ep.scene_id,
        "scene_dataset_config": ep.scene_dataset_config,
        "start_position": _floats(ep.start_position_yup),
        "start_rotation": _floats(ep.start_rotation_xyzw),
        "info": info,
        "goals": [_goal_doc(g) for g in ep.goals] if inline_goals else [],
        "start_room": None,
        "shortest_paths": None,
    }
    if ep.object_category is not None:
        doc["object_category"] = ep.object_category
    return doc


def _goal_doc(g: HabitatGoal) -> dict[str, Any]:
    doc: dict[str, Any] = {"position": _floats(g.position_yup), "radius": g.radius}
    if g.object_id is None and g.object_category is None:
        return doc  # a PointNav NavigationGoal takes nothing more
    if g.object_id is None:
        raise InputError(f"an ObjectNav goal of {g.object_category!r} has no object_id: habitat requires one")
    views = [
        {"agent_state": {"position": _floats(v), "rotation": None}, "iou": None} for v in g.view_points_yup
    ]
    return {**doc, "object_id": g.object_id, "object_category": g.object_category, "view_points": views}


def _floats(v: np.ndarray) -> list[float]:
    return [float(x) for x in np.asarray(v).ravel()]


def _dump(path: Path, doc: dict[str, Any]) -> None:
    tmp = path.with_name(f".{path.name}.{os.getpid()}.tmp")
    try:
        with gzip.open(tmp, "wt", encoding="utf-8") as f:
            json.dump(doc, f)
        os.replace(tmp, path)
    finally:
        tmp.unlink(missing_ok=True)
