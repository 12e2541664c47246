"""The frontier planner: the occupancy map from a real simulator panorama agrees with the house, frontiers
and paths on hand-made maps, the pixel it places lies on floor toward the frontier, and in the tiny house
the agent with `--planner frontier` finds a toilet two rooms away."""

import numpy as np
import pytest

from pixnav_cli.errors import InputError
from pixnav_cli.planner.frontier import (
    FREE,
    OCCUPIED,
    UNKNOWN,
    FrontierPlanner,
    OccupancyMap,
    floor_of,
    frontiers,
    path_back,
    view_points,
)
from pixnav_cli.planner.panorama import capture_panorama, images_panorama
from pixnav_cli.planner.planners import cluster_by_adjacency
from pixnav_cli.planner.types import PixelDecision, PlanMemory, Summary, ViewRecord
from tests.objectnav.conftest import living_room_episode, tiny_cfg


@pytest.fixture(scope="module")
def panorama(tiny_world):
    episode, _ = living_room_episode(tiny_world)
    tiny_world.reset(episode.start)
    return capture_panorama(tiny_world, 6, 60.0)


def in_rooms(house, xy: np.ndarray, margin: float) -> np.ndarray:
    inside = np.zeros(len(xy), bool)
    for r in house.rooms:
        inside |= (xy[:, 0] >= r.x0 - margin) & (xy[:, 0] <= r.x1 + margin) & (xy[:, 1] >= r.y0 - margin) & (xy[:, 1] <= r.y1 + margin)
    return inside


def cell_centres(occ: OccupancyMap, value: int) -> np.ndarray:
    rows, cols = np.nonzero(occ.grid == value)
    return np.stack([occ.x0 + (cols + 0.5) * occ.cell_m, occ.y0 + (rows + 0.5) * occ.cell_m], axis=1)


def test_the_map_of_one_panorama_agrees_with_the_house(tiny_world, panorama):
    occ = OccupancyMap(tuple(panorama.pose[:2]))
    occ.integrate(panorama)
    free, occupied = cell_centres(occ, FREE), cell_centres(occ, OCCUPIED)
    assert len(free) > 200 and len(occupied) > 50
    # free space is inside the house's rooms and navigable where it is far from furniture and walls
    assert in_rooms(tiny_world.house, free, 0.15).mean() > 0.97
    # the robot stands on free floor, and what is occupied is not open floor
    r, c, _ = occ.cells(np.array([panorama.pose[0]]), np.array([panorama.pose[1]]))
    assert occ.grid[r[0], c[0]] == FREE
    walkable = np.asarray(tiny_world.navgrid.is_navigable(occupied))
    assert walkable.mean() < 0.2
    # a second integration from the same pose changes nothing (the agent asks again with views withheld)
    before = occ.grid.copy()
    occ.integrate(panorama)
    assert np.array_equal(before, occ.grid)


def test_frontiers_are_free_cells_next_to_unknown_nearest_first_and_tried_ones_are_given_up():
    occ = OccupancyMap((0.0, 0.0), cell_m=0.1, size_m=4.0)  # 40 x 40 cells, origin at the centre
    occ.grid[:, :] = OCCUPIED
    occ.grid[15:25, 5:35] = FREE  # a corridor along x
    occ.grid[15:25, 35:38] = UNKNOWN  # unknown beyond its east end
    occ.grid[15:25, 2:5] = UNKNOWN  # and its west end
    start = (1.0, 0.0)  # nearer the east end
    steps = occ.path_steps(start)
    found = frontiers(occ, steps)
    assert len(found) == 2
    (d_east, east, n_east), (d_west, west, _) = found
    assert east[1] == 34 and west[1] == 5 and n_east == 10
    assert d_east < d_west
    path = path_back(steps, east)
    assert path[0] == east and steps[path[-1]] == 0
    assert all(steps[a] == steps[b] + 1 for a, b in zip(path, path[1:], strict=False))
    occ.tried.append(occ.centre(*east))
    assert [f[1][1] for f in frontiers(occ, steps)] == [5]


def test_a_frontier_beyond_a_wall_is_not_reachable():
    occ = OccupancyMap((0.0, 0.0), cell_m=0.1, size_m=4.0)
    occ.grid[:, :] = OCCUPIED
    occ.grid[10:30, 10:20] = FREE
    occ.grid[10:30, 22:30] = FREE  # a second room behind a wall (column 20-21), with unknown beside it
    occ.grid[10:30, 30:32] = UNKNOWN
    assert frontiers(occ, occ.path_steps((-0.5, 0.0))) == []


def summary_of(panorama, objects=None):
    objects = objects or {}
    return Summary(views=[ViewRecord(id=i, angle_deg=v.angle_deg, room_type=v.truth.room_type,
                                     objects=objects.get(i, [])) for i, v in enumerate(panorama.views)])


def test_the_decision_places_a_floor_pixel_on_the_path_to_the_nearest_frontier(panorama, tiny_world):
    summary, memory = summary_of(panorama), PlanMemory()
    planner = FrontierPlanner(tiny_cfg().planner, session=None)
    decision = planner.decide("toilet", summary, cluster_by_adjacency(summary), memory, panorama)
    assert isinstance(decision, PixelDecision) and not decision.target_in_sight
    assert "frontier" in decision.reason
    view = panorama.views[decision.view_id]
    u, v = decision.pixel
    _, _, h = view_points(view, panorama.camera, panorama.pose)
    assert floor_of(view, h, panorama.camera)[v, u]
    assert memory.occupancy is not None and len(memory.occupancy.tried) == 1
    assert "occupancy" not in memory.model_dump()  # the map stays in memory, not in traces


def test_a_target_in_sight_is_exploited_as_by_the_prior_planner(panorama):
    summary = summary_of(panorama, {3: ["toilet"]})
    decision = FrontierPlanner(tiny_cfg().planner, session=None).decide(
        "toilet", summary, cluster_by_adjacency(summary), PlanMemory(), panorama)
    assert decision.target_in_sight and decision.view_id == 3 and "exploit" in decision.reason


def test_images_without_depth_are_refused_with_the_fix(tmp_path):
    import cv2

    path = tmp_path / "a.png"
    cv2.imwrite(str(path), np.zeros((8, 8, 3), np.uint8))
    pano = images_panorama([path])
    summary = Summary(views=[ViewRecord(id=0, angle_deg=0.0, room_type="unknown", objects=[])])
    with pytest.raises(InputError, match="--planner prior"):
        FrontierPlanner(tiny_cfg().planner, session=None).decide("bed", summary, cluster_by_adjacency(summary),
                                                                 PlanMemory(), pano)


def test_the_frontier_agent_finds_the_toilet_two_rooms_away(tiny_world):
    from pixnav_cli.objectnav.agent import ObjectNavAgent

    episode, vp = living_room_episode(tiny_world)
    agent = ObjectNavAgent(tiny_cfg("objectnav.planner=frontier"), "expert")
    row, trace = agent.run(tiny_world, episode, vp)
    plans = [e for e in trace.events if e["kind"] == "plan"]
    assert plans and all(e["planner"] == "frontier" for e in plans)
    explore = [e for e in plans if not e["decision"]["target_in_sight"]]
    assert explore and all(e["goal"]["source"] == "frontier" for e in explore)
    assert row["success"] and row["end"] == "stop" and row["steps"] < 500
