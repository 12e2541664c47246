"""Fixtures for ObjectNav tests: a tiny three-room house where the toilet is two rooms from the start."""

import math

import pytest

from pixnav_cli.config import load_config

#: val house 0 with exactly three rooms: bedroom (0), bathroom (1), living room (2); doorways 0-1 and 0-2,
#: so from the living room the toilet (in the bathroom) is two rooms away, through the bedroom
TINY_SETS = ["scene.min_rooms=3", "scene.max_rooms=3", "camera.width=96", "camera.height=72"]
TINY_HOUSE = 0
START_YAW = math.radians(270.0)


@pytest.fixture(autouse=True)
def _no_env(monkeypatch):
    for var in ("PIXNAV_LLM_URL", "PIXNAV_LLM_MODEL", "OPENAI_API_KEY", "PIXNAV_PROMPTS_DIR"):
        monkeypatch.delenv(var, raising=False)


def tiny_cfg(*extra: str):
    return load_config(sets=TINY_SETS + list(extra))


@pytest.fixture(scope="module")
def tiny_world():
    from pixnav_cli.sim.house import generate_house
    from pixnav_cli.sim.world import World

    cfg = tiny_cfg()
    world = World(generate_house("val", TINY_HOUSE, cfg.scene), cfg)
    yield world
    world.close()


def living_room_episode(world, target: str = "toilet", yaw: float = START_YAW):
    from pixnav_cli.objectnav.goals import ObjectNavEpisode, Viewpoints
    from pixnav_cli.sim.camera import AgentPose

    house = world.house
    room = next(r for r in house.rooms if r.type == "living_room")
    xy = world.navgrid.nearest_navigable(room.center)
    vp = Viewpoints(house, world.navgrid, target, 1.0)
    start = AgentPose(float(xy[0]), float(xy[1]), yaw, 0.0)
    return ObjectNavEpisode("val", 0, TINY_HOUSE, house.seed, 123, target, start, vp.distance(xy)), vp
