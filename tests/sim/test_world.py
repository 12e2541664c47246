import math

import numpy as np
import pytest

from pixnav_cli.actions import Action
from pixnav_cli.config import with_overrides
from pixnav_cli.errors import SimulatorError
from pixnav_cli.sim.camera import AgentPose
from pixnav_cli.sim.house import generate_house
from pixnav_cli.sim.portals import visible_rooms
from pixnav_cli.sim.views import line_of_sight
from pixnav_cli.sim.world import World


def _pose(world, seed=0):
    xy = world.navgrid.sample(np.random.default_rng(seed))
    return AgentPose(float(xy[0]), float(xy[1]), 0.4, 0.0)


def test_observation_types(world, cfg):
    world.reset(_pose(world))
    obs = world.render()
    assert obs.rgb.shape == (120, 160, 3) and obs.rgb.dtype == np.uint8
    assert obs.depth.shape == (120, 160) and obs.depth.dtype == np.float32
    assert obs.semantic.dtype == np.int16 and obs.instance.dtype == np.int32
    assert (obs.depth > cfg.camera.near_m).all() and (obs.depth <= cfg.camera.far_m + 1e-3).all()
    fast = world.render(semantic=False)
    assert fast.semantic is None and fast.instance is None
    assert np.array_equal(fast.rgb, obs.rgb)


def test_same_seed_same_pixels_other_seed_differs(house, cfg, world):
    pose = _pose(world, 1)
    a = world.render(pose=pose).rgb
    with World(generate_house("train", 3, cfg.scene), cfg) as w2:
        assert w2.render(pose=pose).rgb.tobytes() == a.tobytes()
        # interleaving two worlds in one process does not mix them up
        assert world.render(pose=pose).rgb.tobytes() == a.tobytes()
    other = generate_house("train", 4, cfg.scene)
    with World(other, cfg) as w3:
        assert w3.render().rgb.tobytes() != a.tobytes()


def test_move_ahead_is_blocked_by_walls(world, house):
    rng = np.random.default_rng(2)
    collisions = 0
    for _ in range(6):
        xy = world.navgrid.sample(rng)
        world.reset(AgentPose(float(xy[0]), float(xy[1]), float(rng.uniform(-math.pi, math.pi)), 0.0))
        for _ in range(200):
            before = world.pose
            res = world.step(Action.MOVE_AHEAD)
            assert world.navgrid.is_navigable(world.pose.xy)
            assert line_of_sight(house, before.xy, world.pose.xy, objects=False)
            if res.collided:
                assert world.pose == before
                collisions += 1
                break
            assert math.isclose(np.linalg.norm(world.pose.xy - before.xy), 0.25)
    assert collisions == 6


def test_turns_and_looks(world, cfg):
    world.reset(AgentPose(*_pose(world).xy, 0.0, 0.0))
    world.step(Action.TURN_LEFT)
    assert math.isclose(world.pose.yaw, math.radians(30))
    world.step(Action.TURN_RIGHT)
    world.step(Action.TURN_RIGHT)
    assert math.isclose(world.pose.yaw, math.radians(-30))
    for _ in range(10):
        world.step(Action.LOOK_DOWN)
    assert math.isclose(world.pose.pitch, math.radians(cfg.actions.min_pitch_deg))
    for _ in range(10):
        world.step(Action.LOOK_UP)
    assert math.isclose(world.pose.pitch, math.radians(cfg.actions.max_pitch_deg))
    before = world.pose
    assert not world.step(Action.STOP).collided and world.pose == before


def test_portal_culling_draws_the_same_pixels(house, grid, cfg, world):
    plain = with_overrides(cfg, **{"render.portal_culling": False})
    rng = np.random.default_rng(3)
    with World(house, plain, navgrid=grid) as ref:
        for _ in range(12):
            xy = grid.sample(rng)
            pose = AgentPose(float(xy[0]), float(xy[1]), float(rng.uniform(-3, 3)), float(rng.uniform(-0.7, 0.5)))
            a, b = world.render(pose=pose), ref.render(pose=pose)
            assert np.array_equal(a.rgb, b.rgb) and np.array_equal(a.instance, b.instance)
            assert len(visible_rooms(house, pose, cfg.camera)) <= len(house.rooms)


def test_set_camera(house, grid, cfg):
    with World(house, cfg, navgrid=grid) as w:
        w.set_camera(cfg.camera.model_copy(update={"width": 64, "height": 48, "hfov_deg": 90.0, "height_m": 1.2}))
        obs = w.render()
        assert obs.rgb.shape == (48, 64, 3) and w.intrinsics.width == 64
        assert w.cfg.camera.height_m == 1.2


def test_egl_backend_errors_clearly_or_works(house, grid, cfg):
    egl = with_overrides(cfg, **{"render.backend": "egl"})
    try:
        with World(house, egl, navgrid=grid) as w:
            assert w.render().rgb.shape == (120, 160, 3)
    except SimulatorError as exc:
        assert "render.backend=tiny" in str(exc)


@pytest.mark.parametrize("index", [0, 5])
def test_worlds_build_for_other_houses(cfg, index):
    h = generate_house("val", index, cfg.scene)
    with World(h, cfg) as w:
        assert w.render().instance.max() <= len(h.objects)
