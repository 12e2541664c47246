"""The offline prior planner's rules on hand-made records."""

from pixnav_cli.config.planner import PlannerConfig
from pixnav_cli.planner.planners import PriorPlanner, closes_circle, cluster_by_adjacency
from pixnav_cli.planner.priors import room_prior
from pixnav_cli.planner.session import LLMSession
from pixnav_cli.planner.types import PlanMemory, Summary, ViewRecord, VisitedRoom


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
    assert d.view_id == 2 and "tied with views [3, 4], lowest id taken" in d.reason
