"""The map walk (`heuristic-map`, not in the paper): paths on the map go around what the depth showed, the walk
goes around a box that the straight walk runs into, and the policy refuses to run without depth."""

import math

import numpy as np
import pytest

from pixnav_cli.actions import Action
from pixnav_cli.errors import InputError
from pixnav_cli.evaluation.evaluate import evaluate
from pixnav_cli.mapping import DepthCamera, distance_field
from pixnav_cli.odometry import GuessWalker
from pixnav_cli.policy.baselines import HeuristicMapPolicy
from pixnav_cli.policy.interface import EpisodeStart, uses_depth
from pixnav_cli.policy.mapwalk import MapWalker
from tests.evaluation.conftest import small_cfg

CAM = DepthCamera(height_m=0.88, hfov_deg=79.0)
BOX = (1.0, 1.6, -1.0, 1.0)  # x0, x1, y0, y1: a box 0.9 m high and 2 m wide, across the way to a goal at (2.6, 0)
RADIUS = 0.18


def box_depth(x: float, y: float, yaw: float, w: int = 64, h: int = 48) -> np.ndarray:
    """The z-depth a level camera at (x, y, yaw) sees of the floor and BOX (ray cast, metres)."""
    f = (w / 2) / math.tan(math.radians(CAM.hfov_deg) / 2)
    right = (np.arange(w) - (w - 1) / 2)[None, :] / f * np.ones((h, 1))
    down = (np.arange(h) - (h - 1) / 2)[:, None] / f * np.ones((1, w))
    dx = np.cos(yaw) + right * np.sin(yaw)  # per unit of forward distance (= z-depth)
    dy = np.sin(yaw) - right * np.cos(yaw)
    dz = -down
    depth = np.where(down > 0, CAM.height_m / np.maximum(down, 1e-9), 20.0)
    x0, x1, y0, y1 = BOX
    with np.errstate(divide="ignore", invalid="ignore"):
        lo = np.full_like(dx, -np.inf)
        hi = np.full_like(dx, np.inf)
        for o, d, a, b in ((x, dx, x0, x1), (y, dy, y0, y1), (CAM.height_m, dz, 0.0, 0.9)):
            t0, t1 = (a - o) / d, (b - o) / d
            lo, hi = np.maximum(lo, np.minimum(t0, t1)), np.minimum(hi, np.maximum(t0, t1))
    hit = (hi >= lo) & (lo > 0)
    return np.where(hit, np.minimum(depth, lo), depth).astype(np.float32)


def blocked(x: float, y: float) -> bool:
    x0, x1, y0, y1 = BOX
    return math.hypot(x - min(max(x, x0), x1), y - min(max(y, y0), y1)) < RADIUS


def walk(walker, see: bool, steps: int = 64) -> tuple[Action, np.ndarray, int]:
    """Run a walker in the box world (true pose = its dead reckoning: a bump does not move it)."""
    x = y = yaw = 0.0
    bumps, action = 0, None
    for _ in range(steps):
        if see:
            walker.see(box_depth(x, y, yaw))
        action = walker.decide()
        if action == Action.STOP:
            break
        collided = False
        if action == Action.MOVE_AHEAD:
            nx, ny = x + 0.25 * math.cos(yaw), y + 0.25 * math.sin(yaw)
            collided = blocked(nx, ny)
            if not collided:
                x, y = nx, ny
        elif action in (Action.TURN_LEFT, Action.TURN_RIGHT):
            yaw += math.radians(30) * (1 if action == Action.TURN_LEFT else -1)
        bumps += collided
        walker.observe(action, collided)
    return action, np.array([x, y]), bumps


def test_distance_field_goes_around_walls_and_not_through_them():
    passable = np.ones((10, 10), bool)
    passable[:9, 5] = False  # a wall with a gap in the last row
    passable[0, 8] = False
    sources = np.zeros_like(passable)
    sources[0, 0] = True
    d = distance_field(passable, sources)
    assert d[0, 0] == 0 and d[0, 4] == 4  # along the free row
    assert math.isinf(d[3, 5]) and math.isinf(d[0, 8])  # walls are never reached
    assert d[0, 9] > 9 + 2 and math.isfinite(d[0, 9])  # around through the gap, not across
    assert d[4, 4] == pytest.approx(4 * math.sqrt(2))  # a diagonal step costs sqrt 2
    assert d[9, 9] == pytest.approx(5 * math.sqrt(2) + 8)  # down the wall, through the gap, along the row
    passable[9, 5] = False  # close the gap: the far side is unreachable
    assert math.isinf(distance_field(passable, sources)[0, 9])


def test_the_map_walk_goes_around_a_box_the_straight_walk_stops_at():
    goal = np.array([2.6, 0.0])
    action, xy, bumps = walk(MapWalker(goal, False, CAM, 0.25, 30.0, RADIUS, bump_stop=3), see=True)
    assert action == Action.STOP and np.hypot(*(xy - goal)) <= 0.6 and bumps <= 2  # a corner clipped (30 deg turns)
    action, xy, bumps = walk(GuessWalker(goal, False, 0.25, 30.0, bump_stop=3), see=False)
    assert bumps >= 4 and np.hypot(*(xy - goal)) > 1.5  # the heuristic sidesteps along the box, then stops at it


def test_a_bump_blocks_the_cells_ahead_so_the_path_turns_away():
    walker = MapWalker(np.array([2.0, 0.0]), False, CAM, 0.25, 30.0, RADIUS)
    walker.see(box_depth(0.0, 5.0, 0.0))  # seen from where the box is out of view: floor only, the way is clear
    assert walker.decide() == Action.MOVE_AHEAD
    walker.observe(Action.MOVE_AHEAD, True)  # an obstacle the depth did not show
    assert walker.decide() in (Action.TURN_LEFT, Action.TURN_RIGHT)
    assert walker.bumps.any()


def test_heuristic_map_needs_depth_and_runs_in_the_episode_loop():
    cfg = small_cfg(**{"eval.levels": ["1-3"], "eval.episodes": 3})
    pol = HeuristicMapPolicy(cfg)
    assert uses_depth(pol) and pol.uses_frames
    frame = np.zeros((cfg.camera.height, cfg.camera.width, 3), np.uint8)
    with pytest.raises(InputError, match="model.runner.depth_estimator.*--policy heuristic"):
        pol.reset(EpisodeStart(frame, (5.0, 10.0), seed=0), None)
    report = evaluate(cfg, "heuristic-map")  # the loop hands it each frame's rendered depth
    assert len(report["episodes"]) == 3 and report["policy"]["name"] == "heuristic-map"
    assert report["policy"]["uses"].startswith("each frame's depth (measured)")


def test_an_estimated_depth_maps_nearer_and_lets_low_points_block_nothing():
    """A floor whose points a depth error lifts 0.2 m (the camera seems 0.2 m lower than it is): with the
    map's own heights they block, with an estimated depth's (ESTIMATED_OBSTACLE_MIN_M) they do not; and nothing
    past `max_range_m` enters the map."""
    from pixnav_cli.mapping import OCCUPIED, OccupancyMap
    from pixnav_cli.policy import mapwalk

    floor = box_depth(0.0, 5.0, 0.0)  # floor only, as seen from 0.88 m
    lower = DepthCamera(height_m=CAM.height_m + 0.2, hfov_deg=CAM.hfov_deg)  # the same depth read 0.2 m higher up
    occ = OccupancyMap((0.0, 0.0), size_m=20.0)
    occ.integrate_depth(floor, lower, (0.0, 0.0, 0.0))
    assert (occ.grid == OCCUPIED).any()
    occ = OccupancyMap((0.0, 0.0), size_m=20.0)
    occ.integrate_depth(floor, lower, (0.0, 0.0, 0.0), obstacle_min_m=mapwalk.ESTIMATED_OBSTACLE_MIN_M)
    assert not (occ.grid == OCCUPIED).any()
    occ = OccupancyMap((0.0, 0.0), size_m=20.0)
    occ.integrate_depth(box_depth(0.0, 0.0, 0.0), CAM, (0.0, 0.0, 0.0), max_range_m=2.5)
    rows, cols = np.nonzero(occ.grid)
    xy = np.stack([occ.x0 + (cols + 0.5) * occ.cell_m, occ.y0 + (rows + 0.5) * occ.cell_m], axis=1)
    assert np.hypot(*xy.T).max() <= 2.5 + occ.cell_m
    assert (occ.grid == OCCUPIED).any()  # the box, 1.0 m ahead, is within range


def test_off_its_map_the_walk_goes_on_by_the_heuristics_rules():
    walker = MapWalker(np.array([2.0, 0.0]), False, CAM, 0.25, 30.0, RADIUS)
    walker.reckoner.xy = np.array([-30.0, 0.0])  # far beyond the map around the start
    walker.fallback.reckoner.xy = walker.reckoner.xy.copy()
    assert walker.decide() == walker.fallback.decide()


def test_the_depth_ceiling_script_walks_the_same_at_full_size_and_otherwise_on_the_reduced_depth(tmp_path):
    """scripts/map-depth-ceiling.py (results.md's "Where the estimated map loses its points"): at the camera's
    own size it is the plain eval, action for action; reduced to 8x6 the walk sees less and walks otherwise."""
    import json
    import subprocess
    import sys
    from pathlib import Path

    script = Path(__file__).parents[2] / "scripts" / "map-depth-ceiling.py"
    args = ["eval", "--policy", "heuristic-map", "--houses", "3", "--episodes", "3", "--level", "1-3"]

    def actions(size):
        report = tmp_path / f"{size}.json"
        subprocess.run([sys.executable, str(script), "--size", size, "--", *args, "--report", str(report)],
                       check=True, capture_output=True, cwd=tmp_path)
        return [e["actions"] for e in json.loads(report.read_text())["episodes"]]

    plain = evaluate(small_cfg(), "heuristic-map")
    assert actions("160x120") == [e["actions"] for e in plain["episodes"]]
    assert actions("8x6") != [e["actions"] for e in plain["episodes"]]
    refused = subprocess.run([sys.executable, str(script), "--size", "64x48", "--", *args, "--workers", "2"],
                             capture_output=True, text=True, cwd=tmp_path)
    assert refused.returncode == 2 and "leave out --workers" in refused.stderr
