"""Success, SPL and viewpoint distances on hand-made grids and trajectories."""

import math

import numpy as np
import pytest

from pixnav_cli.evaluation.metrics import path_length, spl
from pixnav_cli.objectnav.benchmark import protocol_block, rejudge
from pixnav_cli.objectnav.goals import Viewpoints
from pixnav_cli.objectnav.rules import ObjectNavProtocol
from pixnav_cli.sim.navgrid import NavGrid
from tests.objectnav.conftest import tiny_cfg


class _Object:
    def __init__(self, x0, y0, x1, y1):
        self.box = (x0, y0, x1, y1)

    def footprint(self):
        return self.box


class _House:
    """Just what Viewpoints reads: objects by category."""

    def __init__(self, objects):
        self.objects = objects

    def objects_of(self, category):
        return list(self.objects.get(category, []))


@pytest.fixture
def corridor():
    """A 6 m x 1 m free corridor on a 0.05 m grid (origin 0, 0), a sofa footprint at its far end."""
    free = np.ones((20, 120), bool)
    grid = NavGrid(free, np.zeros(2), 0.05, 0.18)
    house = _House({"sofa": [_Object(5.5, 0.2, 6.0, 0.8)]})
    return grid, house


def test_viewpoints_are_cells_within_the_radius_of_the_footprint(corridor):
    grid, house = corridor
    vp = Viewpoints(house, grid, "sofa", 1.0)
    xs = vp.points()[:, 0]
    assert xs.min() == pytest.approx(4.525) and xs.max() == pytest.approx(5.975)
    assert Viewpoints(house, grid, "bed", 1.0).empty
    assert math.isinf(Viewpoints(house, grid, "bed", 1.0).distance((1.0, 0.5)))
    # geodesic to the nearest viewpoint: a straight corridor, so the x gap (to the cell centre)
    assert vp.distance((1.0, 0.525)) == pytest.approx(3.525, abs=0.03)
    assert vp.distance((5.0, 0.525)) < 0.04  # standing on a viewpoint


def test_success_rules_of_both_protocols():
    habitat = ObjectNavProtocol("habitat", 0.1, 1.0, 500, 64)
    official = ObjectNavProtocol("pixnav-official", 1.0, 1.0, 500, 64)
    assert habitat.success(True, 0.05) and official.success(True, 0.05)
    assert not habitat.success(True, 0.5) and official.success(True, 0.5)
    assert not habitat.success(True, 0.1) and not official.success(True, 1.0)  # strict <, as Habitat's Success
    assert not habitat.success(False, 0.0) and not official.success(False, 0.0)  # Stop is always required
    cfg = tiny_cfg("objectnav.protocol=pixnav-official")
    assert ObjectNavProtocol.from_config(cfg).success_distance_m == 1.0
    assert ObjectNavProtocol.from_config(tiny_cfg()).success_distance_m == 0.1


def _row(xy, vp, stopped, target="sofa", l_m=None):
    xy = np.asarray(xy, float)
    walked = path_length(xy)
    dtg = vp.distance(xy[-1])
    l_m = vp.distance(xy[0]) if l_m is None else l_m
    row = {"target": target, "stopped": stopped, "dtg_m": dtg, "geodesic_m": l_m, "path_m": walked,
           "steps": len(xy) - 1 + int(stopped), "collisions": 0, "plans": 1, "model_calls": 0, "prompt_tokens": 0,
           "completion_tokens": 0, "model_latency_s": 0.0, "wall_s": 0.1, "end": "stop" if stopped else "step_limit"}
    return rejudge({**row, "success": False, "spl": 0.0}, "habitat")


def test_spl_and_success_on_hand_made_trajectories(corridor):
    grid, house = corridor
    vp = Viewpoints(house, grid, "sofa", 1.0)
    y = 0.525
    straight = [(1.0 + 0.25 * k, y) for k in range(15)]  # 1.0 -> 4.5 m: 3.5 m walked, ends on the first viewpoint
    detour = [(1.0 - 0.25 * k, y) for k in range(3)] + [(0.5 + 0.25 * k, y) for k in range(17)]  # back 0.5 m first
    short = [(1.0 + 0.25 * k, y) for k in range(14)]  # stops at 4.25 m: 0.275 m before the viewpoints
    a, b, c = _row(straight, vp, True), _row(detour, vp, True), _row(short, vp, True)
    l_m = vp.distance((1.0, y))
    assert a["success"] and a["spl"] == pytest.approx(l_m / max(l_m, 3.5))
    assert b["success"] and b["path_m"] == pytest.approx(4.5) and b["spl"] == pytest.approx(l_m / 4.5)
    assert not c["success"] and c["spl"] == 0.0  # 0.275 m > 0.1 m
    c_official = rejudge(c, "pixnav-official")
    assert c_official["success"] and c_official["spl"] == pytest.approx(spl(True, l_m, 3.25))
    not_stopped = _row(straight, vp, False)
    assert not not_stopped["success"] and not rejudge(not_stopped, "pixnav-official")["success"]


def test_report_blocks_break_down_by_category(corridor):
    grid, house = corridor
    house.objects["bed"] = [_Object(0.0, 0.2, 0.4, 0.8)]
    vp_sofa, vp_bed = Viewpoints(house, grid, "sofa", 1.0), Viewpoints(house, grid, "bed", 1.0)
    y = 0.525
    rows = [_row([(1.0 + 0.25 * k, y) for k in range(15)], vp_sofa, True),
            _row([(3.0 - 0.25 * k, y) for k in range(2)], vp_sofa, True),
            _row([(3.0 - 0.25 * k, y) for k in range(8)], vp_bed, True, target="bed")]
    block = protocol_block(tiny_cfg(), rows, "habitat")
    assert block["overall"]["episodes"] == 3 and block["overall"]["successes"] == 2
    assert set(block["per_category"]) == {"sofa", "bed"}
    assert block["per_category"]["sofa"]["successes"] == 1 and block["per_category"]["bed"]["sr"] == 1.0
    lo, hi = block["overall"]["sr_ci95"]
    assert lo < 2 / 3 < hi
    assert protocol_block(tiny_cfg(), rows, "pixnav-official")["success_distance_m"] == 1.0


class _Wall:
    def __init__(self, x0, y0, x1, y1, z0=0.0):
        self.x0, self.y0, self.x1, self.y1, self.z0 = x0, y0, x1, y1, z0


def test_no_viewpoints_behind_a_wall(corridor):
    grid, house = corridor
    house.walls = [_Wall(5.2, 0.0, 5.3, 1.0)]  # a full-height wall 0.2-0.3 m before the sofa, across the corridor
    vp = Viewpoints(house, grid, "sofa", 1.0)
    assert vp.points()[:, 0].min() > 5.3  # only the cells between the wall and the sofa
    house.walls = [_Wall(5.2, 0.0, 5.3, 1.0, z0=2.05)]  # a lintel over a doorway does not hide it
    assert Viewpoints(house, grid, "sofa", 1.0).points()[:, 0].min() == np.float64(4.525)
