"""The sim backend end to end: `pixnav drive --robot sim --policy expert` reaches a pixel goal."""

import json

import numpy as np
import pytest

from pixnav_cli.config import PixnavConfig, with_overrides
from pixnav_cli.data.inspect import verify_store
from pixnav_cli.data.store import TrajectoryStore
from pixnav_cli.robot.base import make_robot
from pixnav_cli.sim.camera import unproject

BASE_SETS = ["scene.split=val", "scene.seed=0", "scene.max_rooms=4"]
SETS = [*BASE_SETS, "robot.backend={type: sim, start_seed: 1}"]


def sim_cfg(start_seed: int = 1):
    return with_overrides(PixnavConfig(), **{"scene.split": "val", "scene.seed": 0, "scene.max_rooms": 4,
                                              "robot.backend": {"type": "sim", "start_seed": start_seed}})


def _straight_floor_goal(start_seed: int):
    cfg = sim_cfg(start_seed)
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
    return None


@pytest.fixture(scope="module")
def goal_pixel():
    """A floor pixel 1.5-3 m ahead with a straight free path to it (the expert's easy case), from the first
    start seed that has one; sets the module's SETS to that start seed."""
    global SETS
    for start_seed in range(1, 40):
        found = _straight_floor_goal(start_seed)
        if found is not None:
            SETS = [*BASE_SETS, f"robot.backend={{type: sim, start_seed: {start_seed}}}"]
            return found
    raise AssertionError("no start seed in 1..39 sees a straight-line floor goal: the house generator changed a lot")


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
    assert store.split == "val" and store.num_episodes == 1  # the house split, so `data show` rebuilds the house
    ep = store.read_episode(0)
    assert len(ep.action) == out["steps"] and ep.rgb.shape[1:] == (120, 160, 3)
    assert ep.goal_pixel.tolist() == [x, y] and np.isfinite(ep.goal_point).all()
    assert np.isfinite(ep.pose).all() and ep.track_visible[0] and ep.house_index == 0
    assert ep.distance.tolist() == list(range(out["steps"] - 1, -1, -1))  # hindsight labels, as in gen
    report = verify_store(store)
    assert report.ok, report.violations  # a sim drive is a valid training episode (true track labels)
    run = store.attrs["drive_runs"][0]
    assert len(run["predicted_distance"]) == out["steps"]
    # the expert reports what a learned policy predicts: the goal's true pixel (at the start, the pixel
    # itself) and the steps still to go (geodesic / forward step)
    assert run["predicted_track"][0] == pytest.approx([x, y], abs=0.01)
    assert run["predicted_distance"][0] == pytest.approx(geo / PixnavConfig().actions.forward_m, abs=0.01)
    assert all(d is not None for d in run["predicted_distance"])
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


def test_ctrl_c_stops_the_sim_robot_via_the_cli(tmp_path, goal_pixel):
    """A real `pixnav drive` process, paced in real time, interrupted with SIGINT mid-run."""
    import os
    import signal
    import subprocess
    import sys
    import time
    from pathlib import Path

    x, y, _ = goal_pixel
    root = Path(__file__).resolve().parents[2]
    seed = SETS[-1].split("start_seed:")[1].strip(" }")
    sets = [*BASE_SETS, f"robot.backend={{type: sim, start_seed: {seed}, realtime: true, step_s: 0.5}}"]
    cmd = [sys.executable, "-m", "pixnav_cli", *[a for s in sets for a in ("--set", s)], "drive", "--policy", "expert",
           "--pixel", f"{x},{y}", "--json", "--record", str(tmp_path / "rec")]
    err_path = tmp_path / "stderr.txt"
    with err_path.open("w") as err:
        proc = subprocess.Popen(cmd, cwd=root, stdout=subprocess.PIPE, stderr=err, text=True, env={**os.environ, "COLUMNS": "200"})
        try:
            for _ in range(1200):  # until the second step is on screen (up to 120 s on a loaded machine)
                if "step   2" in err_path.read_text() or proc.poll() is not None:
                    break
                time.sleep(0.1)
            assert proc.poll() is None, err_path.read_text()
            proc.send_signal(signal.SIGINT)
            out, _ = proc.communicate(timeout=60)
        finally:
            if proc.poll() is None:
                proc.kill()
    assert proc.returncode == 130, err_path.read_text()
    result = json.loads(out)
    assert result["reason"] == "interrupted" and result["stops_sent"] >= 2
    assert 2 <= result["steps"] < 8
    # the interrupted run is still recorded, flagged as truncated
    store = TrajectoryStore.open(tmp_path / "rec")
    assert store.num_episodes == 1 and store.attrs["drive_runs"][0]["reason"] == "interrupted"


def test_an_undelivered_stop_is_a_red_line_and_a_failed_run(runner, cli, monkeypatch, goal_pixel):
    """A robot that cannot be told to stop (stop() -> False): the warning is printed once, at the first
    failed Stop, the result says how many failed, and the command fails (exit 2) naming the fix."""
    from pixnav_cli.robot.sim import SimRobot

    monkeypatch.setattr(SimRobot, "stop", lambda self: False)
    x, y, _ = goal_pixel
    args = [a for s in SETS for a in ("--set", s)]
    res = runner.invoke(cli, [*args, "drive", "--policy", "expert", "--pixel", f"{x},{y}", "--max-steps", "2", "--json"])
    assert res.exit_code == 2, res.output
    out = json.loads(res.stdout)
    assert out["reason"] == "max_steps" and out["stops_sent"] == 0
    assert out["stop_undelivered"] == {"count": 1, "final_delivered": False}
    assert res.stderr.count("STOP NOT DELIVERED on leaving the drive loop: the sim robot did not get it") == 1
    assert "error: reached robot.safety.max_steps=2; the final Stop could not be delivered" in res.stderr
    assert "stop it by hand" in res.stderr
