"""habitat ObjectNav/PointNav datasets: written and read back, files laid out by hand as habitat-lab's
loaders expect them, and the y-up <-> z-up frame conversions."""

import gzip
import json
import math

import numpy as np
import pytest

from pixnav_cli.errors import InputError
from pixnav_cli.sim.scan.habitat_episodes import (
    HabitatEpisode,
    HabitatGoal,
    quaternion_from_yaw,
    read_episodes,
    write_episodes,
    yaw_from_quaternion,
    yup_to_zup,
    zup_to_yup,
)

SCENE_A = "hm3d/val/00800-TEEsavR23oF/TEEsavR23oF.basis.glb"
SCENE_B = "hm3d/val/00802-wcojb4TFT35/wcojb4TFT35.basis.glb"


def _gz(path, doc):
    path.parent.mkdir(parents=True, exist_ok=True)
    with gzip.open(path, "wt") as f:
        json.dump(doc, f)


def _read_gz(path):
    with gzip.open(path, "rt") as f:
        return json.load(f)


def _goal(x, object_id, category="chair", views=((0.5, 0.1, 0.5),)):
    return HabitatGoal(np.array([x, 0.4, -2.0]), object_id, category, [np.array(v) for v in views])


def _episodes():
    chairs = [_goal(1.0, 12), _goal(3.0, 40, views=((2.5, 0.1, -1.0), (3.5, 0.1, -1.0)))]
    bed = [_goal(-4.0, 7, "bed")]
    rot = quaternion_from_yaw(0.3)
    return [
        HabitatEpisode(
            "0", SCENE_A, np.array([0.1, 0.1, 0.2]), rot, "chair", chairs, 5.25, {"euclidean_distance": 4.0}
        ),
        HabitatEpisode("1", SCENE_A, np.array([2.0, 0.1, 1.0]), rot, "bed", bed, 7.5),
        HabitatEpisode("7", SCENE_B, np.array([-1.0, 3.1, 0.0]), rot, "chair", [_goal(0.0, 3)], None),
    ]


def _assert_same(got, want):
    assert len(got) == len(want)
    for g, w in zip(got, want, strict=True):
        assert (g.episode_id, g.scene_id, g.object_category) == (w.episode_id, w.scene_id, w.object_category)
        assert (g.geodesic_distance, g.info, g.scene_dataset_config) == (
            w.geodesic_distance,
            w.info,
            w.scene_dataset_config,
        )
        np.testing.assert_array_equal(g.start_position_yup, w.start_position_yup)
        np.testing.assert_array_equal(g.start_rotation_xyzw, w.start_rotation_xyzw)
        np.testing.assert_array_equal(g.goal_positions_yup, w.goal_positions_yup)
        np.testing.assert_array_equal(g.view_points_yup, w.view_points_yup)
        assert [(x.object_id, x.object_category, x.radius) for x in g.goals] == [
            (x.object_id, x.object_category, x.radius) for x in w.goals
        ]


@pytest.mark.parametrize("shared", [True, False])
def test_write_then_read_is_the_same(tmp_path, shared):
    path = tmp_path / "val" / "val.json.gz"
    write_episodes(path, _episodes(), goals_by_category=shared)
    got = read_episodes(path)
    # read in content-file order: TEEsavR23oF's two, then wcojb4TFT35's
    _assert_same(got, _episodes())
    assert sorted(p.name for p in (tmp_path / "val").rglob("*")) == [
        "TEEsavR23oF.json.gz",
        "content",
        "val.json.gz",
        "wcojb4TFT35.json.gz",
    ]


def test_written_files_are_habitat_layout(tmp_path):
    path = tmp_path / "val" / "val.json.gz"
    write_episodes(path, _episodes())
    split = _read_gz(path)
    assert split == {
        "episodes": [],
        "category_to_task_category_id": {"bed": 0, "chair": 1},
        "category_to_scene_annotation_category_id": {"bed": 0, "chair": 1},
    }
    scene = _read_gz(tmp_path / "val" / "content" / "TEEsavR23oF.json.gz")
    assert scene["category_to_task_category_id"] == {"bed": 0, "chair": 1}
    assert sorted(scene["goals_by_category"]) == ["TEEsavR23oF.basis.glb_bed", "TEEsavR23oF.basis.glb_chair"]
    first = scene["episodes"][0]
    assert first["goals"] == [] and first["object_category"] == "chair"
    assert first["info"] == {"euclidean_distance": 4.0, "geodesic_distance": 5.25}
    chair40 = scene["goals_by_category"]["TEEsavR23oF.basis.glb_chair"][1]
    assert chair40["object_id"] == 40 and chair40["position"] == [3.0, 0.4, -2.0]
    assert chair40["view_points"][1] == {
        "agent_state": {"position": [3.5, 0.1, -1.0], "rotation": None},
        "iou": None,
    }
    assert not list(tmp_path.rglob("*.tmp"))


def test_explicit_category_ids_and_a_rewrite_drops_other_scenes(tmp_path):
    path = tmp_path / "val" / "val.json.gz"
    write_episodes(path, _episodes())
    write_episodes(path, _episodes()[:1], category_ids={"chair": 3}, scene_category_ids={"chair": 3})
    assert [p.name for p in (tmp_path / "val" / "content").iterdir()] == ["TEEsavR23oF.json.gz"]
    assert _read_gz(path)["category_to_scene_annotation_category_id"] == {"chair": 3}
    with pytest.raises(InputError, match="category_ids has no id for bed"):
        write_episodes(path, _episodes(), category_ids={"chair": 0})


def test_hand_built_hm3d_content_layout(tmp_path):
    """As objectnav_hm3d_v1's val/ holds it: an empty split file and one content file per scene."""
    cats = {"chair": 0, "bed": 1, "plant": 2, "toilet": 3, "tv_monitor": 4, "sofa": 5}
    _gz(
        tmp_path / "val" / "val.json.gz",
        {
            "episodes": [],
            "category_to_task_category_id": cats,
            "category_to_scene_annotation_category_id": cats,
        },
    )
    view = {"agent_state": {"position": [-2.9, 0.16, 1.4], "rotation": [0, 0.96, 0, -0.28]}, "iou": 0.07}
    goal = {
        "position": [-3.1, 0.9, 2.2],
        "radius": None,
        "object_id": 412,
        "object_name": "toilet_412",
        "object_name_id": None,
        "object_category": "toilet",
        "room_id": None,
        "room_name": None,
        "view_points": [view, {**view, "agent_state": {"position": [-3.4, 0.16, 1.5], "rotation": None}}],
    }
    episode = {
        "episode_id": "0",
        "scene_id": SCENE_A,
        "scene_dataset_config": "./data/scene_datasets/hm3d/hm3d_annotated_basis.scene_dataset_config.json",
        "additional_obj_config_paths": [],
        "start_position": [-0.2, 0.16, 3.5],
        "start_rotation": [0, 0.5, 0, 0.8660254],
        "info": {"geodesic_distance": 4.07, "euclidean_distance": 1.6, "closest_goal_object_id": 412},
        "goals": [],
        "start_room": None,
        "shortest_paths": None,
        "object_category": "toilet",
    }
    _gz(
        tmp_path / "val" / "content" / "TEEsavR23oF.json.gz",
        {
            "episodes": [episode],
            "category_to_task_category_id": cats,
            "category_to_scene_annotation_category_id": cats,
            "goals_by_category": {"TEEsavR23oF.basis.glb_toilet": [goal]},
        },
    )
    (ep,) = read_episodes(tmp_path / "val" / "val.json.gz")
    assert (ep.episode_id, ep.scene_id, ep.object_category, ep.geodesic_distance) == (
        "0",
        SCENE_A,
        "toilet",
        4.07,
    )
    assert ep.info == {"euclidean_distance": 1.6, "closest_goal_object_id": 412}
    assert ep.scene_dataset_config.endswith("hm3d_annotated_basis.scene_dataset_config.json")
    np.testing.assert_array_equal(ep.start_position_yup, [-0.2, 0.16, 3.5])
    np.testing.assert_array_equal(ep.start_rotation_xyzw, [0, 0.5, 0, 0.8660254])
    np.testing.assert_array_equal(ep.goal_positions_yup, [[-3.1, 0.9, 2.2]])
    np.testing.assert_array_equal(ep.view_points_yup, [[-2.9, 0.16, 1.4], [-3.4, 0.16, 1.5]])
    assert (ep.goals[0].object_id, ep.goals[0].object_category) == (412, "toilet")
    assert yaw_from_quaternion(ep.start_rotation_xyzw) == pytest.approx(
        math.radians(60) + math.pi / 2, abs=1e-6
    )


def test_hand_built_pointnav_split_file(tmp_path):
    path = tmp_path / "pointnav_gibson_v1" / "val" / "val.json.gz"
    episode = {
        "episode_id": "3",
        "scene_id": "gibson/Cantwell.glb",
        "start_position": [1, 0.1, 2],
        "start_rotation": [0, 0, 0, 1],
        "info": {"geodesic_distance": 3.5, "difficulty": "easy"},
        "goals": [{"position": [2, 0.1, -1], "radius": None}],
        "shortest_paths": None,
        "start_room": None,
    }
    _gz(path, {"episodes": [episode]})
    (ep,) = read_episodes(path)
    assert (ep.episode_id, ep.object_category, ep.geodesic_distance, ep.info) == (
        "3",
        None,
        3.5,
        {"difficulty": "easy"},
    )
    np.testing.assert_array_equal(ep.goal_positions_yup, [[2, 0.1, -1]])
    assert ep.view_points_yup == [] and ep.goals[0].object_id is None and ep.scene_dataset_config == "default"
    out = tmp_path / "copy" / "val.json.gz"
    write_episodes(out, [ep])
    _assert_same(read_episodes(out), [ep])
    goals = _read_gz(out.parent / "content" / "Cantwell.json.gz")["episodes"][0]["goals"]
    assert goals == [{"position": [2.0, 0.1, -1.0], "radius": None}]


def test_objectnav_episodes_with_inline_goals_take_the_category_from_them(tmp_path):
    goal = {"position": [0, 0, 0], "object_id": 1, "object_category": "sofa", "view_points": []}
    episode = {
        "episode_id": 0,
        "scene_id": "mp3d/x/x.glb",
        "start_position": [0, 0, 0],
        "start_rotation": [0, 0, 0, 1],
        "goals": [goal],
    }
    _gz(tmp_path / "s.json.gz", {"episodes": [episode]})
    (ep,) = read_episodes(tmp_path / "s.json.gz")
    assert (ep.episode_id, ep.object_category, ep.geodesic_distance) == ("0", "sofa", None)


def test_missing_and_malformed_files(tmp_path):
    with pytest.raises(
        InputError, match=r"no habitat episode file .*nope\.json\.gz: pass a split's json\.gz"
    ):
        read_episodes(tmp_path / "nope.json.gz")
    (tmp_path / "plain.json.gz").write_text("{}")
    with pytest.raises(InputError, match=r"plain\.json\.gz is not gzip'd JSON .*take the dataset again"):
        read_episodes(tmp_path / "plain.json.gz")
    _gz(tmp_path / "list.json.gz", [1, 2])
    with pytest.raises(InputError, match="has no 'episodes' list"):
        read_episodes(tmp_path / "list.json.gz")
    _gz(
        tmp_path / "e.json.gz",
        {"episodes": [{"episode_id": "0", "scene_id": "a.glb", "start_position": [0, 0]}]},
    )
    with pytest.raises(
        InputError, match=r"e\.json\.gz: episode 0 is malformed \(ValueError: start_position must"
    ):
        read_episodes(tmp_path / "e.json.gz")
    ep = {
        "episode_id": "0",
        "scene_id": "a/b.glb",
        "start_position": [0, 0, 0],
        "start_rotation": [0, 0, 0, 1],
        "object_category": "bed",
        "goals": [],
    }
    _gz(tmp_path / "g.json.gz", {"episodes": [ep], "goals_by_category": {"b.glb_chair": []}})
    with pytest.raises(InputError, match=r"episode 0: goals_by_category has no 'b\.glb_bed'"):
        read_episodes(tmp_path / "g.json.gz")


def test_write_refusals(tmp_path):
    objectnav, pointnav = (
        _episodes()[0],
        HabitatEpisode("9", SCENE_A, np.zeros(3), np.array([0, 0, 0, 1.0]), None, []),
    )
    with pytest.raises(InputError, match="ObjectNav or PointNav episodes, not both"):
        write_episodes(tmp_path / "v.json.gz", [objectnav, pointnav])
    other = HabitatEpisode("2", SCENE_A, np.zeros(3), np.array([0, 0, 0, 1.0]), "chair", [_goal(9.0, 99)])
    with pytest.raises(
        InputError, match="TEEsavR23oF.basis.glb_chair name different goals.*goals_by_category=False"
    ):
        write_episodes(tmp_path / "v.json.gz", [objectnav, other])
    write_episodes(tmp_path / "v.json.gz", [objectnav, other], goals_by_category=False)
    nameless = HabitatEpisode(
        "3", SCENE_A, np.zeros(3), np.array([0, 0, 0, 1.0]), "bed", [_goal(1.0, None, "bed")]
    )
    with pytest.raises(InputError, match="ObjectNav goal of 'bed' has no object_id"):
        write_episodes(tmp_path / "w.json.gz", [nameless])


def test_a_failed_write_leaves_the_old_files(tmp_path):
    path = tmp_path / "val" / "val.json.gz"
    write_episodes(path, _episodes())
    before = (path.parent / "content" / "TEEsavR23oF.json.gz").read_bytes()
    broken = _episodes()
    broken[1].info = {"not json": {1, 2}}  # json.dump fails half way through the scene's file
    with pytest.raises(TypeError):
        write_episodes(path, broken)
    assert (path.parent / "content" / "TEEsavR23oF.json.gz").read_bytes() == before
    assert not list(tmp_path.rglob("*.tmp"))
    _assert_same(read_episodes(path), _episodes())


def test_frames():
    np.testing.assert_array_equal(yup_to_zup([1.0, 2.0, 3.0]), [1.0, -3.0, 2.0])
    np.testing.assert_array_equal(zup_to_yup([1.0, -3.0, 2.0]), [1.0, 2.0, 3.0])
    p = np.random.default_rng(0).normal(size=(5, 4, 3))
    np.testing.assert_array_equal(zup_to_yup(yup_to_zup(p)), p)
    np.testing.assert_array_equal(yup_to_zup(zup_to_yup(p)), p)
    assert np.linalg.det(np.stack([yup_to_zup(e) for e in np.eye(3)])) == pytest.approx(1.0)  # a rotation


def test_identity_agent_looks_along_our_plus_y():
    assert yaw_from_quaternion([0, 0, 0, 1]) == pytest.approx(math.pi / 2)
    np.testing.assert_allclose(quaternion_from_yaw(math.pi / 2), [0, 0, 0, 1], atol=1e-12)
    np.testing.assert_allclose(yup_to_zup([0, 0, -1]), [0, 1, 0])  # habitat's forward, -z


def _habitat_forward(q):
    """habitat's -z rotated by the quaternion [x, y, z, w], by the rotation matrix."""
    x, y, z, w = q
    r = np.array(
        [
            [1 - 2 * (y * y + z * z), 2 * (x * y - z * w), 2 * (x * z + y * w)],
            [2 * (x * y + z * w), 1 - 2 * (x * x + z * z), 2 * (y * z - x * w)],
            [2 * (x * z - y * w), 2 * (y * z + x * w), 1 - 2 * (x * x + y * y)],
        ]
    )
    return r @ np.array([0.0, 0.0, -1.0])


@pytest.mark.parametrize("yaw", [-3.0, -1.2, 0.0, 0.7, math.pi / 2, 2.9, math.pi])
def test_yaw_is_where_the_agent_looks(yaw):
    q = quaternion_from_yaw(yaw)
    assert np.linalg.norm(q) == pytest.approx(1.0)
    fx, fy, fz = yup_to_zup(_habitat_forward(q))
    assert fz == pytest.approx(0.0, abs=1e-12)
    assert abs(math.remainder(math.atan2(fy, fx) - yaw, 2 * math.pi)) < 1e-9
    assert abs(math.remainder(yaw_from_quaternion(q) - yaw, 2 * math.pi)) < 1e-9
    assert yaw_from_quaternion(-q) == pytest.approx(
        yaw_from_quaternion(q), abs=1e-9
    )  # q and -q: one rotation
    assert -math.pi < yaw_from_quaternion(q) <= math.pi


def test_a_tilted_or_reordered_quaternion_raises():
    tilt = [math.sin(0.1), 0, 0, math.cos(0.1)]  # 0.2 rad about x: not a rotation about y
    with pytest.raises(InputError, match=r"not a rotation about habitat's up axis \(y\).*\[w, x, y, z\]"):
        yaw_from_quaternion(tilt)
    with pytest.raises(InputError, match="not a rotation about habitat's up axis"):
        yaw_from_quaternion([1, 0, 0, 0])  # identity written [w, x, y, z]
    with pytest.raises(InputError, match="is not a quaternion"):
        yaw_from_quaternion([0, 0, 0, 0])
    assert yaw_from_quaternion([1e-5, 0.6, 0, 0.8]) == pytest.approx(2 * math.atan2(0.6, 0.8) + math.pi / 2)
