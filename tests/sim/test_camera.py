import math

import numpy as np

from pixnav_cli.sim.camera import AgentPose, Intrinsics, camera_pose, project, unproject
from pixnav_cli.sim.views import object_view_pose


def test_intrinsics_follow_the_conventions(cfg):
    K = Intrinsics.from_config(cfg.camera)
    assert math.isclose(K.fx, 80 / math.tan(math.radians(79) / 2)) and K.fx == K.fy
    assert (K.cx, K.cy, K.width, K.height) == (79.5, 59.5, 160, 120)


def test_camera_axes(cfg):
    t, R = camera_pose(AgentPose(1.0, 2.0, 0.0, 0.0), cfg.camera)
    assert np.allclose(t, [1.0, 2.0, cfg.camera.height_m])
    assert np.allclose(R[:, 2], [1, 0, 0]) and np.allclose(R[:, 0], [0, -1, 0]) and np.allclose(R[:, 1], [0, 0, -1])
    _, R = camera_pose(AgentPose(0, 0, math.pi / 2, math.radians(30)), cfg.camera)
    assert np.allclose(R.T @ R, np.eye(3)) and np.isclose(np.linalg.det(R), 1.0)
    assert R[2, 2] > 0  # pitch up looks up


def test_project_unproject_round_trip(cfg):
    rng = np.random.default_rng(0)
    pose = AgentPose(0.3, -1.2, 0.7, -0.3)
    uv = rng.uniform([0, 0], [160, 120], (200, 2))
    z = rng.uniform(0.1, 10.0, 200)
    pts = unproject(uv, z, pose, cfg.camera)
    uv2, z2 = project(pts, pose, cfg.camera)
    assert np.allclose(uv, uv2, atol=1e-9) and np.allclose(z, z2, atol=1e-9)
    # the optical axis hits the principal point
    t, R = camera_pose(pose, cfg.camera)
    uv, z = project(t + 2.0 * R[:, 2], pose, cfg.camera)
    assert np.allclose(uv[0], [79.5, 59.5]) and np.isclose(z[0], 2.0)


def _surface_distance(house, pts):
    """Distance of each point to the nearest floor, ceiling or wall face of the house."""
    d = np.minimum(np.abs(pts[:, 2]), np.abs(pts[:, 2] - house.wall_height_m))
    for w in house.walls:
        lo, hi = np.array([w.x0, w.y0, w.z0]), np.array([w.x1, w.y1, w.z1])
        outside = np.maximum(np.maximum(lo - pts, pts - hi), 0)
        inside = np.minimum(pts - lo, hi - pts).min(axis=1).clip(min=0)
        d = np.minimum(d, np.linalg.norm(outside, axis=1) + inside)
    return d


def test_unprojected_depth_lands_on_surfaces(world, house, cfg):
    rng = np.random.default_rng(5)
    errs = []
    for _ in range(6):
        xy = world.navgrid.sample(rng)
        pose = AgentPose(float(xy[0]), float(xy[1]), float(rng.uniform(-3, 3)), float(rng.uniform(-0.6, 0.4)))
        obs = world.render(pose=pose)
        vs, us = np.nonzero((obs.instance == 0) & (obs.depth < cfg.camera.far_m * 0.99))
        pts = unproject(np.stack([us, vs], 1), obs.depth[vs, us], pose, cfg.camera)
        errs.append(_surface_distance(house, pts))
    err = np.concatenate(errs)
    assert np.median(err) < 0.01, np.median(err)
    assert np.quantile(err, 0.95) < 0.03, np.quantile(err, 0.95)


def test_floor_depth_is_exact(world, house, cfg):
    r = max(house.rooms, key=lambda r: r.area)
    xy = world.navgrid.nearest_navigable(r.center)
    pose = AgentPose(float(xy[0]), float(xy[1]), 0.3, math.radians(-45))
    obs = world.render(pose=pose)
    u = np.arange(160)
    v = np.full(160, 115)
    pts = unproject(np.stack([u, v], 1), obs.depth[v, u], pose, cfg.camera)
    floor = obs.instance[v, u] == 0
    assert floor.mean() > 0.5
    assert np.abs(pts[floor, 2]).max() < 0.02


def test_projected_object_centre_hits_the_object(world, house, cfg):
    rng = np.random.default_rng(6)
    hits = 0
    beds = house.objects_of("bed")
    assert beds
    for bed in beds:
        pose = object_view_pose(house, world.navgrid, bed, rng, cfg.camera, cfg.actions)
        assert pose is not None
        obs = world.render(pose=pose)
        (u, v), z = project(bed.center, pose, cfg.camera)[0][0], project(bed.center, pose, cfg.camera)[1][0]
        assert 0 <= u < 160 and 0 <= v < 120 and z > 0
        iu, iv = int(round(u)), int(round(v))
        hits += obs.instance[iv, iu] == bed.id
        assert obs.semantic[iv, iu] == 1  # 'bed' is category 1
        assert (obs.instance == bed.id).mean() > 0.02  # and a real part of the picture
    assert hits == len(beds)
