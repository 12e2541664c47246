"""Pixel goals: the point under a pixel is where the pixel's depth says, and its target is navigable."""

import math

import numpy as np

from pixnav_cli.sim.camera import AgentPose, project
from pixnav_cli.sim.pixel_goals import MAX_GOAL_SNAP_M, in_depth_range, pixel_goal, points_under


def test_points_under_pixels_project_back_onto_them(world, cfg):
    xy = world.navgrid.sample(np.random.default_rng(3))
    world.reset(AgentPose(float(xy[0]), float(xy[1]), 0.4, math.radians(-15)))
    obs = world.render(semantic=False)
    rng = np.random.default_rng(0)
    pix = np.stack([rng.integers(0, cfg.camera.width, 50), rng.integers(0, cfg.camera.height, 50)], axis=1)
    z = obs.depth[pix[:, 1], pix[:, 0]].astype(np.float64)
    pix, z = pix[in_depth_range(z, cfg.camera)], z[in_depth_range(z, cfg.camera)]
    assert len(pix) > 10
    uv, z2 = project(points_under(pix, obs.depth, world.pose, cfg.camera), world.pose, cfg.camera)
    np.testing.assert_allclose(uv, pix, atol=1e-6)
    np.testing.assert_allclose(z2, z, rtol=1e-9)


def test_in_depth_range_drops_the_near_and_far_planes(cfg):
    cam = cfg.camera
    z = np.array([cam.near_m, cam.near_m * 1.01, 1.0, cam.far_m * 0.98, cam.far_m * 0.99, cam.far_m])
    assert in_depth_range(z, cam).tolist() == [False, True, True, True, False, False]


def test_pixel_goal_targets_the_navigable_point_nearest_the_pixels_point(world, cfg):
    xy = world.navgrid.sample(np.random.default_rng(5))
    world.reset(AgentPose(float(xy[0]), float(xy[1]), 1.1, math.radians(-30)))
    obs = world.render(semantic=False)
    pixel = (cfg.camera.width // 2, cfg.camera.height - 1)  # the floor just ahead
    point, target = pixel_goal(pixel, obs.depth, world.pose, cfg.camera, world.navgrid)
    assert abs(point[2]) < 0.02 and target is not None and world.navgrid.is_navigable(target)
    assert np.linalg.norm(target - point[:2]) <= MAX_GOAL_SNAP_M
    # a point farther than snap_m from every navigable cell has no target within it
    far = np.full_like(obs.depth, cfg.camera.far_m * 0.9)
    up = AgentPose(float(xy[0]), float(xy[1]), 1.1, math.radians(30))
    point, target = pixel_goal(pixel, far, up, cfg.camera, world.navgrid, snap_m=0.5)
    assert not world.navgrid.is_navigable(point[:2]) and target is None
    assert pixel_goal(pixel, far, up, cfg.camera, world.navgrid)[1] is not None  # no snap_m: the nearest anywhere
