"""The offline prior planner's rules on hand-made records."""

import numpy as np

from pixnav_cli.config.planner import PlannerConfig
from pixnav_cli.planner.planners import PriorPlanner, closes_circle, cluster_by_adjacency
from pixnav_cli.planner.priors import room_prior
from pixnav_cli.planner.session import LLMSession
from pixnav_cli.planner.types import Panorama, PlanMemory, Summary, View, ViewRecord, VisitedRoom


def summary(rooms, spacing=60.0, objects=None):
    objects = objects or {}
    return Summary(views=[ViewRecord(id=i, angle_deg=i * spacing, room_type=r, objects=objects.get(i, [])) for i, r in enumerate(rooms)])


def test_runs_wrap_round_a_closed_panorama():
    g = cluster_by_adjacency(summary(["kitchen", "hall", "bedroom", "bedroom", "lounge", "kitchen"]))
    by_type = {r.room_type: r.view_ids for r in g.rooms}
    assert by_type == {"kitchen": [0, 5], "corridor": [1], "bedroom": [2, 3], "living_room": [4]}
    assert g.room_of(5).id == g.room_of(0).id
    assert g.current_room == g.room_of(0).id  # tie of two-view runs: the first one
    assert sorted(map(tuple, g.edges)) == sorted((g.current_room, r.id) for r in g.rooms if r.id != g.current_room)


def test_open_panorama_does_not_wrap_and_robot_room_absorbs_same_type():
    assert not closes_circle([0, 60, 120]) and closes_circle([0, 120, 240]) and closes_circle([0, 90, 180, 270])
    g = cluster_by_adjacency(summary(["kitchen", "bedroom", "kitchen"], spacing=60))  # 0..120 deg: no wrap
    assert {r.room_type: r.view_ids for r in g.rooms} == {"kitchen": [0, 2], "bedroom": [1]}
    g = cluster_by_adjacency(summary(["corridor", "corridor", "bathroom", "corridor", "office", "office"]))
    assert g.room_of(0).view_ids == [0, 1, 3] and g.rooms[g.rooms.index(g.room_of(0))].id == g.current_room


def test_prior_exploits_visible_target_and_explores_by_prior_and_memory():
    planner = PriorPlanner(PlannerConfig(type="prior"), LLMSession(PlannerConfig()))
    s = summary(["living_room", "living_room", "corridor", "bedroom", "kitchen", "living_room"], objects={4: ["fridge"]})
    g = planner.cluster(s)
    d = planner.decide("refrigerator", s, g, PlanMemory())
    assert (d.view_id, d.goal, d.target_in_sight) == (4, "refrigerator", True)
    d = planner.decide("bed", s, g, PlanMemory())
    assert (d.view_id, d.goal, d.target_in_sight) == (3, "floor", False)
    assert "P(bed|bedroom)=0.95" in d.reason and planner.scores[3] == round(room_prior("bed", "bedroom") + 0.3, 4)
    d = planner.decide("bed", s, g, PlanMemory(visited_rooms=[VisitedRoom(room_type="bedroom")]))
    assert d.view_id != 3 and planner.scores[3] < 0.3
    d = planner.decide("toilet", s, g, PlanMemory())  # no bathroom seen: the other rooms tie, and the reason says so
    assert d.view_id == 2 and "tied with views [3, 4], view 2 taken: the nearest to the robot's heading (120 deg off)" in d.reason


def panorama_with_floor(fractions):
    """Views whose floor masks cover `fractions` of a 10x10 image (None: no mask)."""
    views = []
    for i, f in enumerate(fractions):
        floor = None if f is None else (np.arange(100).reshape(10, 10) < round(f * 100))
        views.append(View(angle_deg=60.0 * i, rgb=np.zeros((10, 10, 3), np.uint8), floor=floor))
    return Panorama(views=views, source="sim")


def test_a_six_way_tie_goes_on_the_way_the_robot_faces_where_its_floor_is_open():
    planner = PriorPlanner(PlannerConfig(type="prior"), LLMSession(PlannerConfig()))
    s = summary(["bedroom"] * 6)  # one room all round: every view scores the same for a toilet
    g = planner.cluster(s)
    d = planner.decide("toilet", s, g, PlanMemory(), panorama_with_floor([0.1, 0.2, 0.05, 0.45, 0.3, 0.2]))
    assert len(set(planner.scores.values())) == 1
    assert d.view_id == 0 and ("tied with views [1, 2, 3, 4, 5], view 0 taken: the nearest to the robot's heading "
                               "(0 deg off) with open floor (10% of the image)") in d.reason
    # straight ahead is a wall up close: the nearest open view (60 deg left and right tie: the lower id)
    d = planner.decide("toilet", s, g, PlanMemory(), panorama_with_floor([0.01, 0.2, 0.02, 0.45, 0.3, 0.2]))
    assert d.view_id == 1 and "view 1 taken: the nearest to the robot's heading (60 deg off) with open floor (20%" in d.reason
    d = planner.decide("toilet", s, g, PlanMemory(), panorama_with_floor([0.01, 0.3, 0.02, 0.45, 0.3, 0.2]))
    assert d.view_id == 1  # views 1 and 5 are both 60 deg off
    # every view faces a wall: the most free floor
    d = planner.decide("toilet", s, g, PlanMemory(), panorama_with_floor([0.01, 0.02, 0.0, 0.04, 0.03, 0.01]))
    assert d.view_id == 3 and "view 3 taken: none has open floor (view 0 1%, view 1 2%, view 2 0%, view 3 4%" in d.reason
    assert d.reason.endswith("): the most (explore)")
    d = planner.decide("toilet", s, g, PlanMemory(), panorama_with_floor([0.0] * 6))
    assert d.view_id == 0 and d.reason.endswith("): the lowest id (explore)")
    # camera images without floor masks: the heading alone, said so
    d = planner.decide("toilet", s, g, PlanMemory(), panorama_with_floor([None] * 6))
    assert d.view_id == 0 and "view 0 taken: the nearest to the robot's heading (0 deg off) (no floor masks to compare)" in d.reason
    # views with doorways outscore the rest; of the two, the one whose floor is open
    s = summary(["bedroom"] * 6, objects={2: ["doorway"], 4: ["door"]})
    d = planner.decide("toilet", s, planner.cluster(s), PlanMemory(), panorama_with_floor([0.3, 0.3, 0.02, 0.3, 0.3, 0.3]))
    assert d.view_id == 4 and ("views [2, 4] show open doorways; of them the nearest to the robot's heading (120 deg off) "
                               "with open floor (30% of the image)") in d.reason


def test_a_tie_between_a_doorway_and_a_likelier_room_goes_to_the_doorway():
    planner = PriorPlanner(PlannerConfig(type="prior"), LLMSession(PlannerConfig()))
    s = summary(["bedroom", "bedroom", "kitchen", "kitchen"], objects={2: ["doorway"]})
    g = planner.cluster(s)
    planner.DOORWAY_BONUS = 0.0  # the doorway view and the plain kitchen view now score the same
    d = planner.decide("toilet", s, g, PlanMemory(), panorama_with_floor([0.5, 0.5, 0.1, 0.6]))
    assert planner.scores[2] == planner.scores[3] and d.view_id == 2
    assert "tied with views [3], view 2 taken: it shows an open doorway" in d.reason
