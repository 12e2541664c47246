"""The sim backend end to end: `pixnav drive --robot sim --policy expert` reaches a pixel goal."""

import json

import numpy as np
import pytest

from pixnav_cli.config import PixnavConfig, with_overrides
from pixnav_cli.data.store import TrajectoryStore
from pixnav_cli.robot.base import make_robot

SETS = ["scene.split=val", "scene.seed=0", "scene.max_rooms=4", "robot.backend={type: sim, start_seed: 1}"]


def sim_cfg():
    return with_overrides(PixnavConfig(), **{"scene.split": "val", "scene.seed": 0, "scene.max_rooms": 4,
                                              "robot.backend": {"type": "sim", "start_seed": 1}})


@pytest.fixture(scope="module")
def goal_pixel():
    """A floor pixel 1.5-3 m ahead with a straight free path to it (the expert's easy case)."""
    from pixnav_cli.sim.camera import unproject

    cfg = sim_cfg()
    with make_robot(cfg) as robot:
        robot.observe()
        world, depth = robot.world, robot.last_obs.depth
        here = np.array([world.pose.x, world.pose.y])
        for y in range(cfg.camera.height - 1, cfg.camera.height // 2, -4):
            for x in range(60, 101, 5):
                z = float(depth[y, x])
                point = unproject(np.array([[x, y]], float), np.array([z]), world.pose, cfg.camera)[0]
                if point[2] > 0.05 or not world.navgrid.is_navigable(point[:2]):
                    continue
                geo = world.navgrid.geodesic(here, point[:2])
                if 1.5 < geo < 3.0 and world.navgrid.segment_free(here, point[:2]):
                    return (x, y, geo)
    pytest.skip("no straight-line floor goal in view from this start")


def test_sim_robot_basics():
    with make_robot(sim_cfg()) as robot:
        assert robot.capabilities.camera and robot.capabilities.action_mask().all()
        rgb = robot.observe()
        assert rgb.shape == (120, 160, 3) and rgb.dtype == np.uint8
        p0 = robot.odometry()
        r = robot.act(2)  # TurnLeft
        assert r.pose[2] == pytest.approx(np.arctan2(np.sin(p0[2] + np.radians(30)), np.cos(p0[2] + np.radians(30))))


def test_drive_expert_reaches_pixel_goal_and_records(runner, cli, tmp_path, goal_pixel):
    x, y, geo = goal_pixel
    args = [a for s in SETS for a in ("--set", s)]
    res = runner.invoke(cli, [*args, "drive", "--robot", "sim", "--camera", "sim", "--policy", "expert",
                              "--pixel", f"{x},{y}", "--record", str(tmp_path / "rec"), "--json"])
    assert res.exit_code == 0, res.output
    out = json.loads(res.stdout)
    assert out["reason"] == "stop" and out["collisions"] == 0
    assert out["start_geodesic_m"] == pytest.approx(geo, abs=1e-3)
    assert out["final_geodesic_m"] <= PixnavConfig().gen.success_distance_m
    assert out["actions"][-1] == "Stop" and out["actions"].count("MoveAhead") >= 2
    store = TrajectoryStore.open(tmp_path / "rec")
    assert store.split == "sim" and store.num_episodes == 1
    ep = store.read_episode(0)
    assert len(ep.action) == out["steps"] and ep.rgb.shape[1:] == (120, 160, 3)
    assert ep.goal_pixel.tolist() == [x, y] and np.isfinite(ep.goal_point).all()
    assert np.isfinite(ep.pose).all() and ep.track_visible[0]
    assert "step   1" in res.stderr


def test_dry_run_and_missing_pixel(runner, cli, tmp_path, goal_pixel):
    x, y, _ = goal_pixel
    args = [a for s in SETS for a in ("--set", s)]
    res = runner.invoke(cli, [*args, "drive", "--policy", "expert", "--pixel", f"{x},{y}", "--dry-run", "--max-steps", "3", "--json"])
    assert res.exit_code == 0, res.output
    out = json.loads(res.stdout)
    assert out["dry_run"] and out["reason"] in ("max_steps", "stop") and out["steps"] <= 3
    assert out["final_geodesic_m"] == pytest.approx(out["start_geodesic_m"])  # it never moved
    frame = tmp_path / "first.png"
    res = runner.invoke(cli, [*args, "drive", "--policy", "expert", "--first-frame", str(frame)])
    assert res.exit_code == 2 and "--pixel X,Y" in res.stderr and frame.is_file()
