"""The five stages against the loopback server: scripted replies in call order, real HTTP."""

import json

import numpy as np
import pytest

from pixnav_cli.errors import LLMError
from pixnav_cli.planner import PlanMemory, plan
from pixnav_cli.planner.pipeline import build_session
from pixnav_cli.planner.session import extract_json
from pixnav_cli.planner.trace import load_trace, make_trace, replay, save_trace
from pixnav_cli.planner.types import Panorama, View
from tests.planner.conftest import make_cfg

CAPTIONS = [
    "A living room.", "A grey sofa on the left, a lamp.",
    "A corridor.", "A doorway at the far end, wooden floor.",
    "A bedroom.", "A large bed on the right with a white cover; a wardrobe on the left.",
]
SUMMARY = {"views": [
    {"id": 0, "angle_deg": 0, "room_type": "Living Room", "objects": ["sofa", "lamp"]},
    {"id": 1, "angle_deg": 120, "room_type": "corridor", "objects": ["doorway"]},
    {"id": 2, "angle_deg": 240, "room_type": "bedroom", "objects": ["bed", "wardrobe"]},
]}
GRAPH = {"views": [{"view_id": 0, "room": "r0"}, {"view_id": 1, "room": "r1"}, {"view_id": 2, "room": "r2"}],
         "current_room": "r0", "edges": [["r0", "r1"], ["r0", "r2"]]}  # cluster.v2: each view's room
DECISION = {"view_id": 2, "goal": "bed", "target_in_sight": True, "reason": "a bed is visible in view 2"}
BOX = {"found": True, "box": [41, 23, 59, 33]}


def image_panorama(sim_like):
    return Panorama(views=[View(angle_deg=v.angle_deg, rgb=v.rgb) for v in sim_like.views], source="images")


def script_full_run(server):
    server.script(*CAPTIONS, json.dumps(SUMMARY), "```json\n" + json.dumps(GRAPH) + "\n```", "Sure! " + json.dumps(DECISION), json.dumps(BOX))


def test_llm_pipeline_end_to_end(server, cfg, sim_like_panorama):
    pano = image_panorama(sim_like_panorama)
    script_full_run(server)
    seen = []
    result = plan("bed", pano, cfg, on_stage=lambda name, value: seen.append(name))
    assert seen == ["perceive", "summarize", "cluster", "plan", "ground"]
    assert [c.room for c in result.captions] == CAPTIONS[0::2]
    assert result.summary.views[0].room_type == "living_room"
    assert result.graph.current_room == "r0" and len(result.graph.rooms) == 3
    assert result.decision.view_id == 2 and result.decision.target_in_sight
    g = result.goal
    assert (g.view_id, g.angle_deg, g.pixel, g.source, g.backend) == (2, 240, (50, 28), "box", "vlm")  # box centre
    assert result.templates == {
        "cluster": "cluster.v2", "ground": "ground.v1", "perceive_objects": "perceive_objects.v1",
        "perceive_room": "perceive_room.v1", "plan": "plan.v1", "summarize": "summarize.v1",
    }
    assert server.remaining == 0 and len(server.chat_requests) == 10
    # perceive requests carry the view's image; summarize carries every caption
    first = server.chat_requests[0].body["messages"][0]["content"]
    assert first[1]["image_url"]["url"].startswith("data:image/png;base64,")
    summarize_text = server.chat_requests[6].body["messages"][0]["content"]
    assert all(c in summarize_text for c in CAPTIONS)
    plan_text = server.chat_requests[8].body["messages"][0]["content"]
    assert "looking for a bed" in plan_text and "first plan" in plan_text
    usage = {row["stage"]: row for row in result.usage}
    assert usage["perceive"]["calls"] == 6 and usage["plan"]["prompt_tokens"] == 11


def test_cache_makes_rerun_free(server, cfg, sim_like_panorama):
    pano = image_panorama(sim_like_panorama)
    script_full_run(server)
    first = plan("bed", pano, cfg)
    second = plan("bed", pano, cfg)
    assert len(server.chat_requests) == 10  # second run: all cache hits
    assert second.goal == first.goal and second.decision == first.decision
    assert all(row["cached"] == row["calls"] for row in second.usage)


def test_trace_replay_gives_same_result_without_server(server, cfg, sim_like_panorama, tmp_path):
    pano = image_panorama(sim_like_panorama)
    script_full_run(server)
    session = build_session(cfg, pano)
    memory = PlanMemory()
    result = plan("bed", pano, cfg, memory, session=session)
    path = tmp_path / "trace.json"
    save_trace(path, make_trace("bed", cfg, memory, pano, session, result))
    server.stop()
    again, _ = replay(load_trace(path))
    for field in ("captions", "summary", "graph", "decision", "goal", "templates"):
        assert getattr(again, field) == getattr(result, field), field
    data = json.loads(path.read_text())
    assert len(data["exchanges"]) == 10 and "base64" not in json.dumps(data["exchanges"])


def test_malformed_json_is_repaired_with_the_error_quoted(server, tmp_path, sim_like_panorama):
    pano = Panorama(views=sim_like_panorama.views, source="images")  # real-image path, but with masks for grounding
    bad = {"views": [{"id": 0, "angle_deg": 0, "room_type": "x", "objects": []}]}  # valid JSON, wrong ids
    server.script(*CAPTIONS, "I think view 0 is a living room.", json.dumps(bad), json.dumps(SUMMARY))
    cfg = make_cfg(server.url, tmp_path, type="prior", perception="vlm", grounding={"type": "sim"})
    result = plan("bed", pano, cfg)
    assert result.summary.views[2].objects == ["bed", "wardrobe"]
    reqs = server.chat_requests
    assert len(reqs) == 9
    msgs = reqs[7].body["messages"]
    assert [m["role"] for m in msgs] == ["user", "assistant", "user"]
    assert msgs[1]["content"] == "I think view 0 is a living room."
    assert "contains no JSON object" in msgs[2]["content"] and '"views"' in msgs[2]["content"]
    last = reqs[8].body["messages"][-1]["content"]
    assert "exactly the ids [0, 1, 2]" in last
    assert result.templates["repair"] == "repair.v1"
    assert result.goal.source == "mask" and result.goal.pixel == (50, 28)


def test_malformed_json_rejected_after_max_attempts(server, tmp_path, sim_like_panorama):
    cfg = make_cfg(server.url, tmp_path, max_repair_attempts=1, type="llm", perception="sim")
    server.script("not json", '{"current_room": 5}')
    with pytest.raises(LLMError) as exc:
        plan("bed", sim_like_panorama, cfg)
    msg = str(exc.value)
    assert "stage 'cluster' in 2 tries" in msg and "max_repair_attempts" in msg
    assert len(server.chat_requests) == 2


def test_extract_json_variants():
    assert extract_json('{"a": 1}') == {"a": 1}
    assert extract_json('Here:\n```json\n{"a": [1, 2]}\n```') == {"a": [1, 2]}
    assert extract_json('The answer is {"a": {"b": 2}} as asked.') == {"a": {"b": 2}}
    with pytest.raises(ValueError):
        extract_json("no braces here")


def test_memory_reaches_the_plan_prompt(server, tmp_path, sim_like_panorama):
    cfg = make_cfg(server.url, tmp_path, type="llm", perception="sim")
    server.script(json.dumps(GRAPH), json.dumps(DECISION))
    memory = PlanMemory(visited_rooms=[{"room_type": "kitchen", "step": 3}], tried_goals=["doorway"])
    result = plan("bed", sim_like_panorama, cfg, memory)
    text = server.chat_requests[1].body["messages"][0]["content"]
    assert "visited a kitchen (step 3)" in text and "went to a doorway" in text
    # sim grounding of the LLM's decision: centre of the bed's ground-truth mask
    assert result.goal.source == "mask" and result.goal.pixel == (50, 28)


def test_no_server_needed_for_prior_on_sim(sim_like_panorama, tmp_path):
    from pixnav_cli.config.planner import PlannerConfig

    cfg = PlannerConfig(type="prior", cache_dir=str(tmp_path))
    result = plan("bed", sim_like_panorama, cfg)
    assert result.perception == "sim" and result.grounding == "sim" and result.usage == []
    assert result.decision.view_id == 2 and result.decision.target_in_sight
    assert result.goal.pixel == (50, 28) and result.goal.mask_pixels == 19 * 11
    assert "sofa" in result.captions[0].objects and result.captions[2].room == "This is a bedroom."


def test_target_not_in_sight_goes_to_floor_centre(sim_like_panorama, tmp_path):
    from pixnav_cli.config.planner import PlannerConfig

    result = plan("toilet", sim_like_panorama, PlannerConfig(type="prior"))
    assert not result.decision.target_in_sight and result.decision.goal == "floor"
    assert result.goal.source == "floor_mask" and result.goal.query == "floor"
    view = sim_like_panorama.views[result.goal.view_id]
    x, y = result.goal.pixel
    assert view.floor[y, x] and y >= 34
    assert np.isfinite(list(result.scores.values())).all()


def test_random_is_a_registered_planner(sim_like_panorama):
    """`random` runs with the prior planner's config: a target in sight is the prior's decision; otherwise
    a view drawn from the caller's stream (the same stream gives the same views)."""
    from pixnav_cli.config.planner import PlannerConfig
    from pixnav_cli.planner.planners import PLANNERS, RandomPlanner

    assert PLANNERS["random"] is RandomPlanner
    cfg = PlannerConfig(type="prior")
    seen = plan("bed", sim_like_panorama, cfg, planner="random", rng=np.random.default_rng(0))
    assert seen.planner == "random" and seen.config["type"] == "random"
    assert seen.decision == plan("bed", sim_like_panorama, cfg).decision
    picks = [[plan("toilet", sim_like_panorama, cfg, planner="random", rng=rng).decision.view_id for _ in range(8)]
             for rng in (np.random.default_rng(3), np.random.default_rng(3))]
    assert picks[0] == picks[1] and len(set(picks[0])) > 1
    last = plan("toilet", sim_like_panorama, cfg, planner="random", rng=np.random.default_rng(3))
    assert "random exploration" in last.decision.reason and last.scores[last.decision.view_id] == 1.0


def test_parallel_perceive_keeps_view_order(tmp_path, sim_like_panorama):
    import base64

    import cv2

    from pixnav_cli.planner.perception import perceive
    from tests.fakes.llm_server import FakeLLMServer, Reply

    names = {90: "living room", 120: "corridor", 60: "bedroom"}

    def answer(body):  # a stand-in VLM that reads the image it is sent
        text, image = body["messages"][0]["content"]
        png = base64.b64decode(image["image_url"]["url"].split(",", 1)[1])
        rgb = cv2.imdecode(np.frombuffer(png, np.uint8), cv2.IMREAD_COLOR)[:, :, ::-1]
        room = names[int(rgb[0, 0, 0])]
        return Reply(content=f"A {room}." if "type of room" in text["text"] else f"things in the {room}", delay_s=0.05)

    with FakeLLMServer(models=["test-model"], responder=answer) as srv:
        cfg = make_cfg(srv.url, tmp_path, parallel_requests=3)
        pano = image_panorama(sim_like_panorama)
        session = build_session(cfg, pano)
        captions = perceive(pano, cfg, session)
        assert [c.room for c in captions] == ["A living room.", "A corridor.", "A bedroom."]
        assert [c.objects for c in captions] == ["things in the living room", "things in the corridor", "things in the bedroom"]
        assert [e.template for e in session.exchanges] == ["perceive_room.v1", "perceive_objects.v1"] * 3
        assert len(srv.chat_requests) == 6
