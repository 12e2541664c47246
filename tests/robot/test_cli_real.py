"""`pixnav drive` on the real-robot path: a checkpoint policy, a replayed video camera, the ros2 backend
against a loopback rosbridge server."""

import json

import numpy as np
import pytest

from pixnav_cli.config import PixnavConfig, with_overrides
from pixnav_cli.data.inspect import verify_store
from pixnav_cli.data.store import TrajectoryStore
from pixnav_cli.policy.checkpoint import save_checkpoint
from tests.fakes.rosbridge_server import RosbridgeServer
from tests.robot.test_camera import write_video


@pytest.fixture
def ckpt(tiny_checkpoint):
    return str(tiny_checkpoint)


@pytest.fixture
def video(tmp_path):
    path = tmp_path / "replay.avi"
    write_video(path, n=8, w=320, h=240)
    return path


def _args(server, video, *rest):
    return ["--set", f"robot.backend={{type: ros2, url: '{server.url}'}}",
            "--set", f"robot.camera={{type: opencv, source: '{video}', hfov_deg: 100}}",
            "drive", "--robot", "ros2", "--camera", str(video), *rest]


def test_ros2_drive_with_checkpoint_and_replayed_camera(runner, cli, ckpt, video, tmp_path):
    with RosbridgeServer() as server:
        res = runner.invoke(cli, _args(server, video, "--policy", ckpt, "--pixel", "80,60", "--yes", "--max-steps", "4",
                                       "--record", str(tmp_path / "real"), "--json"))
        assert res.exit_code == 0, res.output
        out = json.loads(res.stdout)
        # the default mode is cmd_vel closed on odometry: a Twist stream per motion, no action goals
        twists = [m["msg"] for m in server.ops("publish") if m["topic"] == "/cmd_vel"]
        assert not server.ops("send_action_goal")
        assert ("MoveAhead" in out["actions"]) == any(t["linear"]["x"] > 0 for t in twists)
        assert bool({"TurnLeft", "TurnRight"} & set(out["actions"])) == any(t["angular"]["z"] != 0 for t in twists)
        assert set(out["actions"]) <= {"Stop", "MoveAhead", "TurnLeft", "TurnRight"}  # no tilt: looks masked
        last = server.wait_ops("publish", lambda ms: bool(ms) and ms[-1]["msg"]["linear"]["x"] == 0.0)[-1]
        assert last["topic"] == "/cmd_vel" and last["msg"]["linear"]["x"] == 0.0 and last["msg"]["angular"]["z"] == 0.0
    assert out["stop_undelivered"] == {"count": 0, "final_delivered": True} and out["stops_sent"] >= 1
    assert out["reason"] in ("stop", "max_steps") and 1 <= out["steps"] <= 4
    store = TrajectoryStore.open(tmp_path / "real")
    ep = store.read_episode(0)
    assert store.split == "real" and ep.rgb.shape == (out["steps"], 120, 160, 3)
    assert np.isfinite(ep.pose).all() and ep.pose[0].tolist() == pytest.approx([0, 0, 0, 0], abs=1e-6)
    assert np.isfinite(ep.track).all()  # the tiny model's predicted track (no ground truth on a real robot)
    assert ep.distance.tolist() == list(range(out["steps"] - 1, -1, -1))
    run = store.attrs["drive_runs"][0]
    assert len(run["predicted_track"]) == out["steps"] and ep.track[0].tolist() == [80.0, 60.0] and ep.track_visible[0]
    if out["steps"] > 1:  # later frames: the predictions
        assert run["predicted_track"][-1] == pytest.approx(ep.track[-1].tolist(), abs=0.01)
    assert store.attrs["drive_runs"][0]["robot"] == "ros2"


def test_confirmation_declined_sends_no_motion(runner, cli, ckpt, video):
    with RosbridgeServer() as server:
        res = runner.invoke(cli, _args(server, video, "--policy", ckpt, "--pixel", "80,60", "--json"), input="n\n")
        assert res.exit_code == 0, res.output
        assert json.loads(res.stdout[res.stdout.index("{"):])["reason"] == "declined"  # CliRunner echoes the typed input
        assert not server.ops("send_action_goal")
        assert "Drive the ros2 robot" in res.stderr


def test_create3_without_sdk_prints_the_install_line(runner, cli, ckpt, video, hide_module):
    hide_module("irobot_edu_sdk")
    res = runner.invoke(cli, ["drive", "--robot", "create3", "--camera", str(video), "--policy", ckpt, "--pixel", "1,1", "--yes"])
    assert res.exit_code == 2 and "pip install 'pixnav-cli[create3]'" in res.stderr


def test_sim_drive_with_a_checkpoint_uses_its_camera(runner, cli, tmp_path):
    import torch

    from pixnav_cli.policy.model import PixNavPolicy, PixNavSizes  # torch

    cfg = with_overrides(PixnavConfig(), **{"model.preset": "tiny", "camera.hfov_deg": 90.0, "camera.width": 128, "camera.height": 96})
    torch.manual_seed(1)
    ckpt = save_checkpoint(tmp_path / "wide", PixNavPolicy(PixNavSizes.from_section(cfg.model)), cfg, {"step": 0})
    sets = ["scene.split=val", "scene.seed=0", "scene.max_rooms=4", "robot.backend={type: sim, start_seed: 1}"]
    res = runner.invoke(cli, [*[a for s in sets for a in ("--set", s)], "drive", "--policy", str(ckpt), "--pixel", "64,90",
                              "--max-steps", "3", "--record", str(tmp_path / "rec"), "--json"])
    assert res.exit_code == 0, res.output
    assert "camera set from the checkpoint: hfov_deg 79.0->90.0, width 160->128, height 120->96" in res.stderr
    out = json.loads(res.stdout)
    store = TrajectoryStore.open(tmp_path / "rec")
    assert store.config.camera.hfov_deg == 90.0 and store.read_episode(0).rgb.shape[1:] == (96, 128, 3)
    assert np.isfinite(out["start_geodesic_m"]) and out["steps"] <= 3
    report = verify_store(store)  # true track labels from the sim, whatever the untrained policy did
    assert all("track" not in v for v in report.violations), report.violations


def test_wrong_flags_fail_before_connecting(runner, cli, video):
    # nothing listens on this port: a connection attempt would fail differently
    args = ["--set", "robot.backend={type: ros2, url: 'ws://127.0.0.1:9'}", "drive", "--robot", "ros2", "--camera", str(video)]
    res = runner.invoke(cli, [*args, "--policy", "expert", "--pixel", "1,1"])
    assert res.exit_code == 2 and "--policy expert needs the simulator's map" in res.stderr
    res = runner.invoke(cli, ["drive", "--policy", "expert", "--pixel", "500,60"])
    assert res.exit_code == 2 and "outside the policy's 160x120 frame" in res.stderr
    res = runner.invoke(cli, ["drive", "--policy", "expert", "--pixel", "5,6", "--target", "bed"])
    assert res.exit_code == 2 and "not both" in res.stderr
