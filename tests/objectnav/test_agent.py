"""The hierarchical agent in a tiny house: it finds a target two rooms away; Stop and step-limit rules;
the trace accounts for every action and decision."""

from collections import deque

import numpy as np
import pytest

from pixnav_cli.actions import Action
from pixnav_cli.evaluation.metrics import path_length
from pixnav_cli.objectnav.agent import PHASES, ObjectNavAgent
from tests.objectnav.conftest import living_room_episode, tiny_cfg


def door_distance(house, a: int, b: int) -> int:
    adj = {r.id: set() for r in house.rooms}
    for d in house.doors:
        adj[d.room_a].add(d.room_b)
        adj[d.room_b].add(d.room_a)
    seen, queue = {a: 0}, deque([a])
    while queue:
        u = queue.popleft()
        for v in adj[u] - seen.keys():
            seen[v] = seen[u] + 1
            queue.append(v)
    return seen.get(b, -1)


@pytest.fixture(scope="module")
def found(tiny_world):
    episode, vp = living_room_episode(tiny_world)
    agent = ObjectNavAgent(tiny_cfg(), "expert")
    row, trace = agent.run(tiny_world, episode, vp)
    return row, trace, episode


def test_the_target_is_two_rooms_away(tiny_world):
    house = tiny_world.house
    start_room = next(r for r in house.rooms if r.type == "living_room")
    toilet_rooms = {o.room_id for o in house.objects_of("toilet")}
    assert len(house.rooms) == 3 and toilet_rooms
    assert min(door_distance(house, start_room.id, r) for r in toilet_rooms) == 2


def test_prior_expert_agent_finds_it(found, tiny_world):
    row, trace, episode = found
    assert row["success"] and row["stopped"] and row["end"] == "stop"
    assert row["dtg_m"] < 0.1
    assert row["steps"] < 500 and row["plans"] >= 2
    assert row["planner_calls"] == sum(e["kind"] == "plan" for e in trace.events) >= row["plans"]
    assert row["model_calls"] == 0 and row["prompt_tokens"] == 0  # offline: no model
    walked = path_length(np.asarray(trace.xy))
    assert row["path_m"] == pytest.approx(walked)
    assert row["spl"] == pytest.approx(episode.geodesic_m / max(episode.geodesic_m, walked))
    assert 0.0 < row["spl"] <= 1.0
    rooms = [e["current_room"] for e in trace.events if e["kind"] == "plan"]
    assert rooms[0] == "living_room" and "bedroom" in rooms and rooms[-1] == "bathroom"
    final = tiny_world.house.room_at(*trace.xy[-1])
    assert final.type == "bathroom"


def test_stop_only_after_the_policy_stops_at_a_target_in_sight(found):
    row, trace, _ = found
    assert trace.actions[-1] == Action.STOP and trace.phases[-1] == "S"
    assert trace.phases.count("S") == 1 and trace.actions.count(int(Action.STOP)) == 1
    policies = [e for e in trace.events if e["kind"] == "policy"]
    assert policies[-1]["stopped"] and policies[-1]["target_in_sight"]
    last_plan = [e for e in trace.events if e["kind"] == "plan"][-1]
    assert last_plan["decision"]["target_in_sight"] and last_plan["decision"]["goal"] == "toilet"
    # every earlier policy run ended without the agent stopping: it replanned
    for e in policies[:-1]:
        assert not (e["stopped"] and e["target_in_sight"])


def test_trace_accounts_for_every_action_and_decision(found):
    row, trace, _ = found
    n = row["steps"]
    assert len(trace.actions) == len(trace.phases) == len(trace.cycles) == len(trace.collided) == n
    assert len(trace.xy) == len(trace.yaw) == n + 1
    assert set(trace.phases) <= set(PHASES.values())
    ev = trace.events
    cycles = sorted(set(trace.cycles))
    assert cycles == list(range(1, max(cycles) + 1))
    for kind in ("panorama", "plan", "face", "policy"):
        assert {e["cycle"] for e in ev if e["kind"] == kind} == set(cycles), kind
    assert sum(e["actions"] for e in ev if e["kind"] == "policy") == trace.phases.count("N")
    assert sum(e["turns"] for e in ev if e["kind"] == "face") == trace.phases.count("F")
    assert sum(e.get("actions", 0) for e in ev if e["kind"] == "level") == trace.phases.count("L")
    assert trace.phases.count("P") == 10 * len(cycles)  # 6 views, 60 deg apart, 30 deg per turn
    assert row["steps_by_phase"] == {name: trace.phases.count(letter) for name, letter in PHASES.items()}
    for e in ev:
        if e["kind"] == "plan":
            assert e["decision"]["reason"] and len(e["goal"]["pixel"]) == 2 and e["memory"]["step"] == e["step"]
    # the memory of visited rooms grows by one room per cycle
    mems = [len(e["memory"]["visited_rooms"]) for e in ev if e["kind"] == "plan" and not e["withheld"]]
    assert mems == list(range(len(cycles)))
    d = trace.to_dict()
    assert len(d["actions"]) == n and len(d["phases"]) == n


def test_step_limit_ends_the_episode(tiny_world):
    episode, vp = living_room_episode(tiny_world)
    agent = ObjectNavAgent(tiny_cfg("objectnav.max_steps=23"), "expert")
    row, trace = agent.run(tiny_world, episode, vp)
    assert row["steps"] == 23 and row["end"] == "step_limit"
    assert not row["success"] and not row["stopped"]
    assert "S" not in trace.phases
    assert trace.events[-1]["kind"] == "step_limit" and trace.events[-1]["step"] == 23


def test_random_exploration_baseline_is_deterministic(tiny_world):
    episode, vp = living_room_episode(tiny_world, target="bed")
    cfg = tiny_cfg("objectnav.planner=random", "objectnav.max_steps=80")
    rows = [ObjectNavAgent(cfg, "expert").run(tiny_world, episode, vp) for _ in range(2)]
    (a, ta), (b, tb) = rows
    assert ta.actions == tb.actions and a["dtg_m"] == b["dtg_m"]
    plans = [e for e in ta.events if e["kind"] == "plan"]
    assert plans and all(e["planner"] == "random" for e in plans)
    assert all("random exploration" in e["decision"]["reason"] or e["decision"]["target_in_sight"] for e in plans)


def test_a_checkpoint_as_the_low_level_policy(tiny_world, tiny_checkpoint):
    episode, vp = living_room_episode(tiny_world)
    agent = ObjectNavAgent(tiny_cfg("objectnav.max_steps=40", "objectnav.policy_steps=8"), str(tiny_checkpoint))
    assert agent.describe()["policy"]["kind"] == "checkpoint"
    row, trace = agent.run(tiny_world, episode, vp)
    policies = [e for e in trace.events if e["kind"] == "policy"]
    assert policies and all(e["actions"] <= 8 for e in policies)
    assert sum(e["actions"] for e in policies) == trace.phases.count("N")
    assert row["steps"] <= 40 and len(trace.actions) == row["steps"]


def test_the_stop_check_confirms_a_real_target_and_rejects_what_it_cannot_see(found, tiny_world):
    """objectnav.confirm_stop_fraction: at the toilet the frame shows it, so a modest fraction confirms the
    Stop as before; a fraction no frame can reach rejects every sighting, and a rejected place is not
    approached again."""
    row, trace, episode = found
    vp = living_room_episode(tiny_world)[1]
    agent = ObjectNavAgent(tiny_cfg("objectnav.confirm_stop_fraction=0.02"), "expert")
    checked, checked_trace = agent.run(tiny_world, episode, vp)
    checks = [e for e in checked_trace.events if e["kind"] == "stop_check"]
    assert checked["success"] and checked["steps"] == row["steps"]  # the same walk, one check at the end
    assert len(checks) == 1 and checks[0]["confirmed"] and checks[0]["target_fraction"] >= 0.02

    agent = ObjectNavAgent(tiny_cfg("objectnav.confirm_stop_fraction=1.0", "objectnav.max_steps=300"), "expert")
    never, never_trace = agent.run(tiny_world, episode, vp)
    checks = [e for e in never_trace.events if e["kind"] == "stop_check"]
    assert not never["stopped"] and never["end"] == "step_limit" and Action.STOP not in never_trace.actions
    assert checks and not any(c["confirmed"] for c in checks)
    withheld = [e for e in never_trace.events if e.get("withheld_because")]
    assert withheld  # the rejected toilet was held back from the planner when it was sighted again
