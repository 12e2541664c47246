"""`ShortestPathExpert` on its own: it walks a real house's nav grid to the goal, stops inside the stop
distance, repeats itself exactly, and turns the short way toward the path."""

import math
from dataclasses import replace

import numpy as np
import pytest

from pixnav_cli.actions import Action
from pixnav_cli.config import PixnavConfig
from pixnav_cli.data.expert import ExpertFailure, ExpertSettings, ShortestPathExpert, field_at_many
from pixnav_cli.sim.camera import AgentPose, project
from pixnav_cli.sim.house import generate_house
from pixnav_cli.sim.world import World

MAX_STEPS = 300


@pytest.fixture(scope="module")
def cfg() -> PixnavConfig:
    return PixnavConfig()


@pytest.fixture(scope="module")
def settings(cfg) -> ExpertSettings:
    return ExpertSettings(stop_distance_m=cfg.gen.success_distance_m - cfg.gen.stop_margin_m)


@pytest.fixture(scope="module")
def world(cfg):
    """Val house 0 (three rooms, the ObjectNav tests' house); only its nav grid and `step` are used."""
    with World(generate_house("val", 0, cfg.scene), cfg) as w:
        yield w


def _pairs(grid, n: int, seed: int = 0, min_geodesic_m: float = 3.0) -> list[tuple[np.ndarray, np.ndarray]]:
    """`n` (start, goal) pairs in the largest free component, at least `min_geodesic_m` apart."""
    rng, out = np.random.default_rng(seed), []
    while len(out) < n:
        a, b = grid.sample(rng), grid.sample(rng)
        if min_geodesic_m <= grid.geodesic(a, b) < math.inf:
            out.append((a, b))
    return out


def _walk(world, expert: ShortestPathExpert, start: AgentPose) -> tuple[list[Action], list[AgentPose], list[bool]]:
    world.reset(start)
    actions, poses, bumps = [], [world.pose], []
    for _ in range(MAX_STEPS):
        a = expert.act(world.pose)
        actions.append(a)
        if a == Action.STOP:
            break
        res = world.step(a)
        poses.append(res.pose)
        bumps.append(res.collided)
    return actions, poses, bumps


def _expert(world, cfg, settings, goal_xy, z: float = 0.5) -> ShortestPathExpert:
    goal_point = np.array([goal_xy[0], goal_xy[1], z])
    return ShortestPathExpert(world.navgrid, np.asarray(goal_xy, float), goal_point, cfg, settings)


def test_reaches_the_goal_and_stops_within_the_stop_distance(world, cfg, settings):
    grid = world.navgrid
    for start_xy, goal_xy in _pairs(grid, 6):
        expert = _expert(world, cfg, settings, goal_xy)
        start = AgentPose(float(start_xy[0]), float(start_xy[1]), 0.3, 0.0)
        g0 = grid.geodesic(start_xy, goal_xy)
        actions, poses, bumps = _walk(world, expert, start)
        assert actions[-1] == Action.STOP, f"no Stop in {MAX_STEPS} steps"
        assert not any(bumps)  # a blocked move is never chosen
        end = poses[-1]
        assert grid.geodesic(end.xy, goal_xy) <= settings.stop_distance_m + 1e-6
        assert grid.geodesic(end.xy, goal_xy) < cfg.gen.success_distance_m
        assert Action.STOP not in actions[:-1]
        # it follows the shortest path: walked distance within 30 % (plus a step) of the geodesic
        moves = actions.count(Action.MOVE_AHEAD)
        assert (g0 - settings.stop_distance_m) / cfg.actions.forward_m - 1 <= moves
        assert moves * cfg.actions.forward_m <= 1.3 * g0 + cfg.actions.forward_m
        # a Stop faces the goal: within the horizontal field of view
        bearing = math.atan2(goal_xy[1] - end.y, goal_xy[0] - end.x) - end.yaw
        bearing = (bearing + math.pi) % (2 * math.pi) - math.pi
        assert abs(bearing) <= math.radians(cfg.camera.hfov_deg) / 2


def test_deterministic(world, cfg, settings):
    for start_xy, goal_xy in _pairs(world.navgrid, 3, seed=1):
        start = AgentPose(float(start_xy[0]), float(start_xy[1]), -1.0, 0.0)
        first = _walk(world, _expert(world, cfg, settings, goal_xy), start)[0]
        again = _walk(world, _expert(world, cfg, settings, goal_xy), start)[0]
        assert first == again and len(first) > 5


@pytest.mark.parametrize("limit_m", [0.5, 2.0, 6.0])
def test_a_bounded_goal_field_gives_the_same_actions(world, cfg, settings, limit_m):
    """field_limit_m stops the goal's Dijkstra early; a lookup past it falls back to the whole field, so the
    walk is the unbounded expert's, whatever the bound (0.5 m: from the first step; 6 m: hardly ever)."""
    grid = world.navgrid
    fell_back = []
    for i, (start_xy, goal_xy) in enumerate(_pairs(grid, 4, seed=3)):
        start = AgentPose(float(start_xy[0]), float(start_xy[1]), 0.3 * i, 0.0)
        grid._fields.clear()  # no cached whole field for this goal: the bounded one is computed
        bounded = _expert(world, cfg, replace(settings, field_limit_m=limit_m), goal_xy)
        assert bounded._bounded and np.isinf(bounded.field).sum() > np.isinf(grid.distance_field(goal_xy)).sum()
        walked = _walk(world, bounded, start)
        assert walked == _walk(world, _expert(world, cfg, settings, goal_xy), start)
        fell_back.append(not bounded._bounded)
    assert all(fell_back) if limit_m < 3.0 else not all(fell_back)  # every start here is 3 m or more away


def _open_straight_pair(grid, rng) -> tuple[np.ndarray, np.ndarray]:
    """A start and a goal 2.5 m apart in open space: the straight segment and a 0.5 m band around it are free."""
    for _ in range(5000):
        a = grid.sample(rng)
        yaw = rng.uniform(-math.pi, math.pi)
        d = np.array([math.cos(yaw), math.sin(yaw)])
        b = a + 2.5 * d
        side = np.array([-d[1], d[0]]) * 0.5
        if all(grid.segment_free(a + s, b + s) for s in (0 * side, side, -side)) and grid.in_largest(b):
            return a, b
    raise AssertionError("no open straight stretch in this house")


@pytest.mark.parametrize("offset_deg, expected", [(90, Action.TURN_RIGHT), (-90, Action.TURN_LEFT),
                                                  (150, Action.TURN_RIGHT), (-150, Action.TURN_LEFT)])
def test_turns_the_short_way_toward_the_path(world, cfg, settings, offset_deg, expected):
    """Facing `offset_deg` left of the path (positive: the path is on the right), the expert turns the short way
    and keeps turning until the path is ahead, then moves."""
    rng = np.random.default_rng(abs(offset_deg))
    a, b = _open_straight_pair(world.navgrid, rng)
    path_yaw = math.atan2(b[1] - a[1], b[0] - a[0])
    expert = _expert(world, cfg, settings, b)
    world.reset(AgentPose(float(a[0]), float(a[1]), path_yaw + math.radians(offset_deg), 0.0))
    turns = 0
    while (act := expert.act(world.pose)) == expected:
        world.step(act)
        turns += 1
    assert turns == round(abs(offset_deg) / cfg.actions.turn_deg)
    assert act == Action.MOVE_AHEAD
    left = (world.pose.yaw - path_yaw + math.pi) % (2 * math.pi) - math.pi
    assert abs(left) < 1e-6


def test_looks_down_at_a_goal_below_the_frame(world, cfg, settings):
    """Near the goal and facing it, a goal point under the bottom of the image asks for LookDown."""
    rng = np.random.default_rng(3)
    a, b = _open_straight_pair(world.navgrid, rng)
    yaw = math.atan2(b[1] - a[1], b[0] - a[0])
    here = a + 1.2 * np.array([math.cos(yaw), math.sin(yaw)])  # 1.3 m from the goal: near, not inside Stop
    pose = AgentPose(float(here[0]), float(here[1]), yaw, 0.0)
    floor_point = np.array([b[0], b[1], 0.0])  # 34 degrees down: under the frame's bottom edge (32) at pitch 0
    uv, z = project(floor_point[None], pose, cfg.camera)
    assert z[0] > 0 and uv[0, 1] > cfg.camera.height - 1
    expert = ShortestPathExpert(world.navgrid, b, floor_point, cfg, settings)
    assert expert.label(pose) == Action.LOOK_DOWN
    tilted = pose.with_(pitch=-math.radians(cfg.actions.tilt_deg))
    uv, _ = project(floor_point[None], tilted, cfg.camera)
    assert uv[0, 1] < cfg.camera.height - 1 - settings.view_margin_px  # in frame after one LookDown
    assert expert.label(tilted) == Action.MOVE_AHEAD


def test_a_repeated_state_is_an_oscillation_but_label_forgets(world, cfg, settings):
    (start_xy, goal_xy), = _pairs(world.navgrid, 1, seed=2)
    expert = _expert(world, cfg, settings, goal_xy)
    pose = AgentPose(float(start_xy[0]), float(start_xy[1]), 0.0, 0.0)
    first = expert.act(pose)
    with pytest.raises(ExpertFailure) as err:
        expert.act(pose)
    assert err.value.reason == "oscillation"
    assert expert.label(pose) == first and expert.label(pose) == first  # no memory between labels


def test_unreachable_start_raises(world, cfg, settings):
    (_, goal_xy), = _pairs(world.navgrid, 1, seed=4)
    expert = _expert(world, cfg, settings, goal_xy)
    with pytest.raises(ExpertFailure) as err:
        expert.act(AgentPose(-100.0, -100.0, 0.0, 0.0))
    assert err.value.reason == "unreachable"


def test_field_at_many_adds_the_offset_to_the_cell_centre(world):
    grid = world.navgrid
    (_, goal_xy), = _pairs(grid, 1, seed=5)
    field = grid.distance_field(goal_xy)
    i, j = np.argwhere(np.isfinite(field))[len(np.argwhere(np.isfinite(field))) // 2]
    centre = grid.to_world((i, j))
    vals = field_at_many(grid, field, np.array([centre, centre + [0.01, 0.0], [-100.0, -100.0]]))
    assert vals[0] == pytest.approx(field[i, j])
    assert vals[1] == pytest.approx(field[i, j] + 0.01)
    assert vals[2] == math.inf
