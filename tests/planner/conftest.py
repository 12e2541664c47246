"""Fixtures for planner tests: a loopback chat-completions server and configs pointing at it."""

import numpy as np
import pytest

from pixnav_cli.config.planner import PlannerConfig
from pixnav_cli.planner.types import Panorama, View, ViewTruth
from tests.fakes.llm_server import FakeLLMServer


@pytest.fixture
def server():
    with FakeLLMServer(models=["test-model"]) as srv:
        yield srv


@pytest.fixture(autouse=True)
def _no_env(monkeypatch):
    for var in ("PIXNAV_LLM_URL", "PIXNAV_LLM_MODEL", "OPENAI_API_KEY", "PIXNAV_PROMPTS_DIR"):
        monkeypatch.delenv(var, raising=False)


def make_cfg(url: str, tmp_path, **extra) -> PlannerConfig:
    """A planner config for the fake server: tiny backoff and timeout, cache in tmp_path."""
    endpoint = {"base_url": url, "model": "test-model", "backoff_s": 0.0, "timeout_s": 2.0, "max_retries": 2}
    tree = {"llm": endpoint, "cache_dir": str(tmp_path / "cache"), **extra}
    return PlannerConfig.model_validate(tree)


@pytest.fixture
def cfg(server, tmp_path) -> PlannerConfig:
    return make_cfg(server.url, tmp_path)


def synthetic_view(angle: float, color: tuple[int, int, int], objects: dict[int, tuple[str, tuple[int, int, int, int]]], room: str):
    """A 64x48 view with rectangular objects {instance_id: (category, (x0, y0, x1, y1))} and floor below y=34."""
    h, w = 48, 64
    rgb = np.zeros((h, w, 3), np.uint8)
    rgb[:] = color
    instance = np.zeros((h, w), np.int32)
    for iid, (_, (x0, y0, x1, y1)) in objects.items():
        instance[y0:y1 + 1, x0:x1 + 1] = iid
        rgb[y0:y1 + 1, x0:x1 + 1] = (200, 30, 30)
    floor = np.zeros((h, w), bool)
    floor[34:, :] = True
    floor &= instance == 0
    pixels = {i: int((instance == i).sum()) for i in objects}
    truth = ViewTruth(room_type=room, objects={i: c for i, (c, _) in objects.items()}, pixels=pixels)
    depth = np.full((h, w), 2.0, np.float32)
    return View(angle_deg=angle, rgb=rgb, depth=depth, instance=instance, semantic=(instance > 0).astype(np.int32), floor=floor, truth=truth)


@pytest.fixture
def sim_like_panorama() -> Panorama:
    """Three views 120 deg apart with ground truth: a living room (sofa), a corridor, a bedroom with a bed."""
    views = [
        synthetic_view(0, (90, 90, 90), {1: ("sofa", (10, 20, 30, 32))}, "living_room"),
        synthetic_view(120, (120, 100, 80), {}, "corridor"),
        synthetic_view(240, (60, 80, 120), {2: ("bed", (41, 23, 59, 33)), 3: ("wardrobe", (2, 5, 10, 30))}, "bedroom"),
    ]
    return Panorama(views=views, source="sim", pose=[0.0, 0.0, 0.0])
