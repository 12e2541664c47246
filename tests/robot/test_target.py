import json

import numpy as np

from pixnav_cli.config import PixnavConfig
from pixnav_cli.robot.safety import FrameSource
from pixnav_cli.robot.target import capture_by_turning, turn_to, view_turns
from tests.robot.fake_robot import FakeRobot, ListCamera
from tests.robot.test_sim_drive import SETS


def test_real_robot_panorama_turns_in_place():
    cfg = PixnavConfig()  # 6 views 60 deg apart, 30 deg turns
    assert view_turns(cfg) == (2, 60.0)
    robot = FakeRobot()
    cam = ListCamera([np.full((120, 160, 3), i, np.uint8) for i in range(10)])
    pano, heading = capture_by_turning(robot, FrameSource(cam, None, 5.0), cfg)
    assert [v.angle_deg for v in pano.views] == [0, 60, 120, 180, 240, 300] and heading == 300
    assert [int(v.rgb[0, 0, 0]) for v in pano.views] == [0, 1, 2, 3, 4, 5]
    assert robot.calls == ["TURN_LEFT"] * 10
    assert turn_to(robot, heading, 120.0, cfg.actions.turn_deg) == -6  # the shorter way: 180 deg right
    assert turn_to(robot, 300.0, 0.0, 30.0) == 2
    assert robot.calls[10:] == ["TURN_RIGHT"] * 6 + ["TURN_LEFT"] * 2


def test_sim_drive_to_a_target_with_the_offline_planner(runner, cli):
    args = [a for s in [*SETS, "planner.type=prior"] for a in ("--set", s)]
    res = runner.invoke(cli, [*args, "drive", "--policy", "expert", "--target", "bed", "--json"])
    assert res.exit_code == 0, res.output
    out = json.loads(res.stdout)
    plan = out["plan"]
    assert plan["target"] == "bed" and plan["planner"] == "prior" and 0 <= plan["view_id"] < 6
    assert plan["turns"] == round(((plan["angle_deg"] + 180) % 360 - 180) / 30)
    assert out["reason"] == "stop" and out["actions"][-1] == "Stop"
    assert out["final_geodesic_m"] < out["start_geodesic_m"]
    assert "panorama: 6 views (sim)" in res.stderr
