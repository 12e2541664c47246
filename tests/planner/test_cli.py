"""`pixnav plan` and `pixnav prompts` through CliRunner, against the loopback server."""

import json

import cv2
import numpy as np
import pytest

from tests.planner.test_pipeline import BOX, CAPTIONS, DECISION, GRAPH, SUMMARY


def test_plan_without_server_exits_2_saying_how_to_configure(runner, cli, tmp_path):
    """A VLM asked for by name with no server is refused with the fix (with no name, the shipped learned
    perception runs instead: tests/test_segmentation.py)."""
    img = tmp_path / "view.png"
    cv2.imwrite(str(img), np.zeros((24, 32, 3), np.uint8))
    res = runner.invoke(cli, ["plan", str(img), "--target", "bed", "--perception", "vlm"])
    assert res.exit_code == 2, res.output
    assert "planner.llm.base_url=http://localhost:11434/v1" in res.output and "ollama pull" in res.output
    assert "Traceback" not in res.output


def test_plan_bad_inputs_exit_2(runner, cli, tmp_path):
    res = runner.invoke(cli, ["plan", str(tmp_path / "missing.png"), "--target", "bed", "--planner", "prior"])
    assert res.exit_code == 2 and "not found" in res.output
    res = runner.invoke(cli, ["plan", "--sim-seed", "1", "--target", "bed", "--pose", "1,2"])
    assert res.exit_code == 2 and "exactly 3 numbers" in res.output
    res = runner.invoke(cli, ["plan", "--replay", str(tmp_path / "t.json")])
    assert res.exit_code == 2 and "trace" in res.output  # a replay needs no --target
    res = runner.invoke(cli, ["plan", "--sim-seed", "7", "--planner", "prior", "--trace", str(tmp_path / "p.json")])
    assert res.exit_code == 2 and "missing option --target" in res.output and not (tmp_path / "p.json").exists()
    res = runner.invoke(cli, ["plan", "--sim-seed", "1", "--target", "bed", "--planner", "llm"])
    assert res.exit_code == 2 and "no LLM endpoint configured" in res.output  # before building the house
    bad = tmp_path / "memory.json"
    bad.write_text('{"visited_rooms": 3}')
    res = runner.invoke(cli, ["plan", "--sim-seed", "1", "--target", "bed", "--planner", "prior", "--memory", str(bad)])
    assert res.exit_code == 2 and "is not a PlanMemory" in res.output and "Traceback" not in res.output


def test_plan_images_json_trace_out_then_replay(runner, cli, server, tmp_path):
    paths = []
    for i, color in enumerate([(90, 90, 90), (120, 100, 80), (60, 80, 120)]):
        img = np.zeros((48, 64, 3), np.uint8)
        img[:] = color
        paths.append(tmp_path / f"v{i}.png")
        cv2.imwrite(str(paths[-1]), img)
    server.script(*CAPTIONS, json.dumps(SUMMARY), json.dumps(GRAPH), json.dumps(DECISION), json.dumps(BOX))
    sets = ["--set", f"planner.llm.base_url={server.url}", "--set", "planner.llm.model=test-model",
            "--set", "planner.llm.backoff_s=0", "--set", f"planner.cache_dir={tmp_path / 'cache'}"]
    trace, ann = tmp_path / "trace.json", tmp_path / "ann.png"
    args = [*sets, "plan", *map(str, paths), "--angles", "0,120,240", "--target", "bed", "--json", "--trace", str(trace), "--out", str(ann)]
    res = runner.invoke(cli, args)
    assert res.exit_code == 0, res.output
    result = json.loads(res.stdout)
    assert result["goal"]["pixel"] == [50, 28] and result["goal"]["view_id"] == 2 and result["goal"]["angle_deg"] == 240
    assert result["templates"]["plan"] == "plan.v1" and len(server.chat_requests) == 10
    assert "4 plan (decision)" in res.stderr and "model usage" in res.stderr
    drawn = cv2.imread(str(ann))
    assert drawn is not None and drawn.shape[0] > 240 and drawn.shape[1] >= 3 * 64 * 5
    server.stop()
    res = runner.invoke(cli, ["plan", "--replay", str(trace), "--json", "-q"])
    assert res.exit_code == 0, res.output
    again = json.loads(res.stdout)
    assert again["goal"] == result["goal"] and again["decision"] == result["decision"] and again["graph"] == result["graph"]


def test_plan_prints_a_plain_result_line(runner, cli, server, tmp_path):
    img = tmp_path / "v.png"
    cv2.imwrite(str(img), np.zeros((48, 64, 3), np.uint8))
    summary = {"views": [{"id": 0, "angle_deg": 0, "room_type": "bedroom", "objects": ["bed"]}]}
    server.script("A bedroom.", "A bed.", json.dumps(summary), json.dumps({"found": True, "box": [10, 10, 20, 30]}))
    res = runner.invoke(cli, ["plan", str(img), "-t", "bed", "--planner", "prior", "--llm-url", server.url, "--llm-model", "test-model", "-q",
                              "--no-cache"])
    assert res.exit_code == 0, res.output
    assert res.stdout.strip().startswith("goal: view 0 (heading 0 deg), pixel 15,20 (box of bed, vlm)")


def test_prompts_list_and_show(runner, cli):
    res = runner.invoke(cli, ["prompts", "list"])
    assert res.exit_code == 0
    for name in ("perceive_room", "perceive_objects", "summarize", "cluster", "plan", "ground", "repair"):
        assert name in res.stdout
    assert "target, records, graph, memory" in res.stdout
    res = runner.invoke(cli, ["prompts", "show", "plan"])
    assert res.exit_code == 0 and res.stdout.startswith("# prompt: plan\n# version: 1")
    assert "{{target}}" in res.stdout
    res = runner.invoke(cli, ["prompts", "show", "nope"])
    assert res.exit_code == 2 and "pixnav prompts list" in res.output


def test_prompts_show_is_verbatim_in_a_narrow_terminal(runner, cli, monkeypatch):
    from pathlib import Path

    import pixnav_cli

    monkeypatch.setenv("COLUMNS", "40")  # rich would rewrap the long lines here
    res = runner.invoke(cli, ["prompts", "show", "plan"])
    shipped = Path(pixnav_cli.__file__).parent / "planner" / "prompts" / "plan.v1.txt"
    assert res.exit_code == 0 and res.stdout == shipped.read_text()


@pytest.mark.parametrize("target", ["bed"])
def test_plan_offline_in_the_simulator(runner, cli, tmp_path, target):
    trace, ann = tmp_path / "t.json", tmp_path / "a.png"
    args = ["plan", "--sim-seed", "7", "--split", "val", "--planner", "prior", "--target", target, "--json", "--trace", str(trace), "--out", str(ann)]
    res = runner.invoke(cli, args)
    assert res.exit_code == 0, res.output
    result = json.loads(res.stdout)
    assert result["perception"] == "sim" and result["grounding"] == "sim" and result["usage"] == []
    assert result["config"]["type"] == "prior" and result["config"]["num_views"] == 6
    assert len(result["captions"]) == 6 and [c["angle_deg"] for c in result["captions"]] == [0, 60, 120, 180, 240, 300]
    x, y = result["goal"]["pixel"]
    assert 0 <= x < 160 and 0 <= y < 120 and result["goal"]["source"] in ("mask", "floor_mask")
    assert cv2.imread(str(ann)) is not None
    res = runner.invoke(cli, ["plan", "--replay", str(trace), "--json", "-q"])
    assert res.exit_code == 0 and json.loads(res.stdout)["goal"] == result["goal"]


def test_failed_run_still_writes_its_trace_and_replays_the_failure(runner, cli, server, tmp_path):
    img = tmp_path / "v.png"
    cv2.imwrite(str(img), np.zeros((48, 64, 3), np.uint8))
    server.script("A bedroom.", "A bed.", "no json, sorry", "still none")
    trace = tmp_path / "t.json"
    args = ["--set", "planner.max_repair_attempts=1", "plan", str(img), "-t", "bed", "--llm-url", server.url, "--llm-model", "test-model",
            "--no-cache", "--trace", str(trace)]
    res = runner.invoke(cli, args)
    assert res.exit_code == 2 and "stage 'summarize' in 2 tries" in res.output
    data = json.loads(trace.read_text())
    assert data["result"] is None and "summarize" in data["error"]
    assert [e["stage"] for e in data["exchanges"]] == ["perceive", "perceive", "summarize", "summarize"]
    assert data["exchanges"][2]["error"] == "the reply contains no JSON object"
    res = runner.invoke(cli, ["plan", "--replay", str(trace), "-q"])
    assert res.exit_code == 2 and "stage 'summarize' in 2 tries" in res.output


def test_llm_planner_on_a_simulated_panorama(runner, cli, server, tmp_path):
    """sim perception (exact records, no summarize call), LLM cluster and plan, sim grounding on true masks."""
    graph = {"views": [{"view_id": i, "room": "r0"} for i in range(6)], "current_room": "r0", "edges": []}
    decision = {"view_id": 5, "goal": "tv monitor", "target_in_sight": True, "reason": "a tv monitor is in view 5"}
    server.script(json.dumps(graph), json.dumps(decision))
    args = ["plan", "--sim-seed", "7", "--split", "val", "--planner", "llm", "-t", "tv_monitor", "--llm-url", server.url,
            "--llm-model", "test-model", "--no-cache", "--json", "-q"]
    res = runner.invoke(cli, args)
    assert res.exit_code == 0, res.output
    result = json.loads(res.stdout)
    assert [r.body["response_format"]["json_schema"]["name"] for r in server.chat_requests] == ["cluster", "plan"]
    records = server.chat_requests[0].body["messages"][0]["content"]
    assert '"room_type":"office"' in records and "tv_monitor" in records  # ground-truth records reach the LLM
    assert result["goal"]["source"] == "mask" and result["goal"]["view_id"] == 5
    assert result["templates"] == {"cluster": "cluster.v2", "plan": "plan.v1"}


def test_plan_with_the_frontier_planner_in_the_simulator_and_on_images(runner, cli, server, tmp_path):
    trace = tmp_path / "t.json"
    args = ["plan", "--sim-seed", "7", "--split", "val", "--planner", "frontier", "--target", "bed", "--json", "--trace", str(trace)]
    res = runner.invoke(cli, args)
    assert res.exit_code == 0, res.output
    result = json.loads(res.stdout)
    assert result["planner"] == "frontier" and result["usage"] == []
    assert result["goal"]["source"] in ("frontier", "mask") and "frontier" in result["decision"]["reason"] + result["goal"]["source"]
    res = runner.invoke(cli, ["plan", "--replay", str(trace), "--json", "-q"])  # the trace keeps the camera it needs
    assert res.exit_code == 0, res.output
    assert json.loads(res.stdout)["goal"] == result["goal"]
    img = tmp_path / "v.png"
    cv2.imwrite(str(img), np.zeros((48, 64, 3), np.uint8))
    res = runner.invoke(cli, ["plan", str(img), "--target", "bed", "--planner", "frontier", "--llm-url", server.url,
                              "--llm-model", "test-model", "--no-cache"])
    assert res.exit_code == 2 and "use --planner prior for images" in res.output and "Traceback" not in res.output
    assert server.chat_requests == []  # refused before the VLM was asked anything
