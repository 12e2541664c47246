"""Grounding to the right pixel on synthetic images with known masks."""

import base64
import json

import cv2
import numpy as np
import pytest

from pixnav_cli.config.planner import PlannerConfig
from pixnav_cli.errors import LLMError
from pixnav_cli.planner.grounding import ground, mask_centre
from pixnav_cli.planner.session import LLMSession
from pixnav_cli.planner.types import Decision, Panorama, View
from tests.planner.conftest import make_cfg


def test_mask_centre_of_rectangle_ring_and_two_blobs():
    m = np.zeros((40, 50), bool)
    m[10:21, 20:31] = True  # 11x11 square centred on (25, 15)
    assert mask_centre(m) == ((25, 15), 121)
    ring = np.zeros((41, 41), bool)
    ring[5:36, 5:36] = True
    ring[10:31, 10:31] = False  # centroid (20, 20) is off the mask
    (x, y), n = mask_centre(ring)
    assert ring[y, x] and n == ring.sum()
    two = np.zeros((30, 60), bool)
    two[2:5, 2:5] = True  # small blob
    two[10:21, 40:51] = True  # large blob wins
    assert mask_centre(two) == ((45, 15), 121)
    assert mask_centre(np.zeros((5, 5), bool)) is None


def test_sim_grounding_hits_target_mask_centre(sim_like_panorama):
    cfg = PlannerConfig(grounding={"type": "sim"})
    session = LLMSession(cfg)
    goal = ground(Decision(view_id=2, goal="bed", target_in_sight=True, reason="seen"), sim_like_panorama, cfg, session)
    assert goal.pixel == (50, 28) and goal.source == "mask" and goal.box == [41, 23, 59, 33]
    assert sim_like_panorama.views[2].instance[28, 50] == 2
    # a synonym grounds to the same category; a missing object falls back to the floor
    goal = ground(Decision(view_id=0, goal="couch", target_in_sight=True, reason=""), sim_like_panorama, cfg, session)
    assert goal.pixel == (20, 26) and goal.query == "couch"
    goal = ground(Decision(view_id=1, goal="toilet", target_in_sight=True, reason=""), sim_like_panorama, cfg, session)
    assert goal.source == "floor_mask" and goal.query == "floor" and goal.pixel == (31, 40)  # centroid (31.5, 40.5): ties go to the first pixel


def _png_mask(mask):
    ok, buf = cv2.imencode(".png", mask.astype(np.uint8) * 255)
    return base64.b64encode(buf.tobytes()).decode()


def test_http_grounding_uses_service_mask(server, tmp_path):
    rgb = np.full((48, 64, 3), 128, np.uint8)
    pano = Panorama(views=[View(angle_deg=0, rgb=rgb)], source="images")
    mask = np.zeros((48, 64), bool)
    mask[5:16, 30:41] = True  # centre (35, 10)
    server.script_detect(
        {"detections": [
            {"label": "bed", "score": 0.1, "box": [0, 0, 10, 10]},  # below min_score
            {"label": "bed", "score": 0.9, "box": [30, 5, 40, 15], "mask": _png_mask(mask)},
        ]},
        {"detections": [{"label": "floor", "score": 0.8, "box": [0, 30, 63, 47]}]},
        {"detections": []},
    )
    cfg = make_cfg(server.url, tmp_path, grounding={"type": "http", "url": server.detect_url})
    session = LLMSession(cfg)
    goal = ground(Decision(view_id=0, goal="bed", target_in_sight=True, reason=""), pano, cfg, session)
    assert (goal.pixel, goal.source, goal.mask_pixels, goal.backend) == ((35, 10), "mask", 121, "http")
    req = server.requests[-1].body
    assert req["query"] == "bed" and (req["width"], req["height"]) == (64, 48) and req["image"].startswith("data:image/png;base64,")
    goal = ground(Decision(view_id=0, goal="floor", target_in_sight=False, reason=""), pano, cfg, session)
    assert (goal.pixel, goal.source) == ((32, 38), "floor_box") and server.requests[-1].body["query"] == "floor"
    goal = ground(Decision(view_id=0, goal="floor", target_in_sight=False, reason=""), pano, cfg, session)
    assert (goal.pixel, goal.source) == ((31, 37), "floor_heuristic")  # nothing found: bottom-centre, labelled as such


def test_http_grounding_errors_name_the_fix(server, tmp_path):
    pano = Panorama(views=[View(angle_deg=0, rgb=np.zeros((8, 8, 3), np.uint8))])
    cfg = make_cfg(server.url, tmp_path, grounding={"type": "http", "url": server.detect_url})
    server.script_detect({"boxes": []})
    with pytest.raises(LLMError, match="no valid \\{detections"):
        ground(Decision(view_id=0, goal="bed", target_in_sight=True, reason=""), pano, cfg, LLMSession(cfg))
    cfg = make_cfg(server.url, tmp_path, grounding={"type": "http"})
    with pytest.raises(LLMError, match="url: http://HOST:PORT/detect"):
        ground(Decision(view_id=0, goal="bed", target_in_sight=True, reason=""), pano, cfg, LLMSession(cfg))


def test_vlm_grounding_box_pixels_and_fractions(server, tmp_path, cfg):
    from pixnav_cli.planner.pipeline import build_session

    pano = Panorama(views=[View(angle_deg=0, rgb=np.zeros((48, 64, 3), np.uint8))], source="images")
    cfg = make_cfg(server.url, tmp_path, type="prior", perception="vlm")
    session = build_session(cfg, pano)
    server.script(json.dumps({"found": True, "box": [0.5, 0.5, 1.0, 1.0]}), '{"found": true, "box": [10, 40, 5, 44]}', '{"found": true, "box": [4, 40, 10, 44]}')
    goal = ground(Decision(view_id=0, goal="tv", target_in_sight=True, reason=""), pano, cfg, session)
    assert goal.pixel == (47, 35) and goal.source == "box"  # fractions of (W-1, H-1)
    goal = ground(Decision(view_id=0, goal="lamp", target_in_sight=True, reason=""), pano, cfg, session)
    assert goal.pixel == (7, 42)  # first box had x_max < x_min: repaired
    assert "x_max < x_min" in server.chat_requests[-1].body["messages"][-1]["content"]
    prompt = server.chat_requests[0].body["messages"][0]["content"][0]["text"]
    assert "Find the tv" in prompt and "64 pixels wide and 48 pixels high" in prompt


def test_vlm_sees_a_shrunk_image_and_boxes_are_scaled_back(server, tmp_path):
    from pixnav_cli.planner.pipeline import build_session

    pano = Panorama(views=[View(angle_deg=0, rgb=np.zeros((100, 200, 3), np.uint8))], source="images")
    cfg = make_cfg(server.url, tmp_path, type="prior", perception="vlm", vlm_max_side_px=100)
    server.script('{"found": true, "box": [40, 20, 60, 30]}')
    goal = ground(Decision(view_id=0, goal="bed", target_in_sight=True, reason=""), pano, cfg, build_session(cfg, pano))
    assert goal.pixel == (100, 50) and goal.box == [80, 40, 120, 60]  # in the original 200x100 image
    text, image = server.chat_requests[0].body["messages"][0]["content"]
    assert "100 pixels wide and 50 pixels high" in text["text"]
    sent = cv2.imdecode(np.frombuffer(base64.b64decode(image["image_url"]["url"].split(",", 1)[1]), np.uint8), cv2.IMREAD_COLOR)
    assert sent.shape == (50, 100, 3)
