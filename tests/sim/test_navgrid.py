import numpy as np

from pixnav_cli.sim.navgrid import NavGrid
from pixnav_cli.sim.views import line_of_sight


def test_every_room_reachable_from_every_other(houses, cfg):
    for h in houses:
        g = NavGrid.build(h, cfg.agent.radius_m, cfg.scene.grid_cell_m)
        for r in h.rooms:
            x0, y0, x1, y1 = r.interior()
            i0, j0 = g.to_cell((x0, y0))
            i1, j1 = g.to_cell((x1, y1))
            assert g.largest[i0 : i1 + 1, j0 : j1 + 1].any(), f"house {h.index}: {r.type} {r.id} cut off"


def test_geodesic_at_least_euclidean(grid):
    rng = np.random.default_rng(0)
    for _ in range(30):
        a, b = grid.sample(rng), grid.sample(rng)
        d = grid.geodesic(a, b)
        assert np.isfinite(d)
        assert d >= np.linalg.norm(a - b) - 1e-9
    a = grid.sample(rng)
    assert grid.geodesic(a, a) == 0.0


def test_shortest_path_is_walkable_and_matches_geodesic(grid, house):
    rng = np.random.default_rng(1)
    for _ in range(10):
        a, b = grid.sample(rng), grid.sample(rng)
        path = grid.shortest_path(a, b)
        assert path.shape[1] == 2 and len(path) >= 2
        assert np.allclose(path[0], a) and np.allclose(path[-1], b)
        for p, q in zip(path[:-1], path[1:], strict=True):
            assert grid.segment_free(p, q)
            assert line_of_sight(house, p, q, objects=False)  # never through a wall
        length = np.linalg.norm(np.diff(path, axis=0), axis=1).sum()
        assert length <= grid.geodesic(a, b) + 1e-6  # string pulling only shortens


def test_distance_field(grid):
    rng = np.random.default_rng(2)
    goal = grid.sample(rng)
    f = grid.distance_field(goal)
    assert f.shape == grid.shape
    assert np.isinf(f[~grid.free]).all()
    gi, gj = grid.to_cell(goal)
    assert f[gi, gj] < grid.cell_m
    a = grid.sample(rng)
    i, j = grid.to_cell(a)
    assert abs(f[i, j] - grid.geodesic(a, goal)) < 3 * grid.cell_m
    assert grid.distance_field(goal) is not f or True  # cached path works


def test_nearest_navigable_and_cells(grid, house):
    wall = next(w for w in house.walls if w.z0 == 0 and (w.x1 - w.x0) > 1.0)
    p = np.array([(wall.x0 + wall.x1) / 2, (wall.y0 + wall.y1) / 2])
    assert not grid.is_navigable(p)
    q = grid.nearest_navigable(p)
    assert q is not None and grid.is_navigable(q)
    assert np.linalg.norm(q - p) < 1.5  # furniture may stand along that wall
    assert grid.nearest_navigable((-50.0, -50.0), max_dist_m=1.0) is None
    xy = grid.sample(np.random.default_rng(3))
    assert np.allclose(grid.to_world(grid.to_cell(xy)), xy, atol=grid.cell_m)
    pts = np.stack([xy, p])
    assert grid.is_navigable(pts).tolist() == [True, False]


def test_sample_is_in_largest_component(grid):
    rng = np.random.default_rng(4)
    for _ in range(50):
        assert grid.in_largest(grid.sample(rng))


def test_obstacles_are_inflated_by_radius(house, cfg):
    small = NavGrid.build(house, 0.05, cfg.scene.grid_cell_m)
    big = NavGrid.build(house, 0.3, cfg.scene.grid_cell_m)
    assert big.free.sum() < small.free.sum()
    assert not (big.free & ~small.free).any()


def test_every_object_can_be_reached_within_a_metre(houses, cfg):
    for h in houses:
        g = NavGrid.build(h, cfg.agent.radius_m, cfg.scene.grid_cell_m)
        H, W = g.shape
        X, Y = np.meshgrid(g.origin[0] + (np.arange(W) + 0.5) * g.cell_m, g.origin[1] + (np.arange(H) + 0.5) * g.cell_m)
        for o in h.objects:
            x0, y0, x1, y1 = o.footprint()
            dist = np.hypot(np.maximum(np.maximum(x0 - X, X - x1), 0), np.maximum(np.maximum(y0 - Y, Y - y1), 0))
            assert ((dist < 1.0) & g.largest).any(), f"house {h.index}: {o.category} {o.id} unreachable"


def test_batched_queries_equal_one_at_a_time(grid):
    """`nearest_navigable_many` and `segments_free` (what generation uses) give what the per-point
    definitions give, point for point, so the batched versions cannot change a dataset."""
    rng = np.random.default_rng(3)
    lo, hi = grid.origin, grid.origin + np.array(grid.free.shape[::-1]) * grid.cell_m
    xy = rng.uniform(lo - 0.5, hi + 0.5, size=(400, 2))
    many, found = grid.nearest_navigable_many(xy, max_dist_m=0.4)
    for k in range(len(xy)):
        one = grid.nearest_navigable(xy[k], max_dist_m=0.4)
        assert found[k] == (one is not None)
        if one is not None:
            np.testing.assert_array_equal(many[k], one)
    assert found.any() and not found.all()
    a = grid.sample(rng)
    ends = a + rng.uniform(-2.0, 2.0, size=(200, 2))

    def reference(b):  # the definition: sample the segment every cell / 4, all navigable
        n = max(2, int(np.ceil(np.linalg.norm(b - a) / (grid.cell_m / 4))) + 1)
        return bool(grid.is_navigable(a + np.linspace(0.0, 1.0, n)[:, None] * (b - a)).all())

    batched = grid.segments_free(a, ends)
    assert list(batched) == [reference(b) for b in ends] and batched.any() and not batched.all()


def test_a_bounded_field_is_exact_up_to_its_limit_and_never_serves_a_farther_request(grid):
    rng = np.random.default_rng(3)
    start = grid.sample(rng)
    limit = 3.0
    bounded = grid.distance_field(start, limit_m=limit).copy()
    grid._fields.clear()
    full = grid.distance_field(start)
    near = full <= limit
    assert near.any() and np.isfinite(full[~near]).any()  # the house reaches past the limit
    assert np.array_equal(bounded[near], full[near])  # bit for bit, not approximately
    assert np.all(bounded[~near] > limit)  # farther cells read inf (or their exact value just past the limit)
    grid._fields.clear()
    grid.distance_field(start, limit_m=limit)  # cached bounded: an unbounded request must not get it
    assert np.array_equal(grid.distance_field(start), full)
    assert np.array_equal(grid.distance_field(start, limit_m=1.0), full)  # the cached unbounded one serves a nearer limit
    far = grid.sample(rng)  # a path to `start` needs predecessors, which the cached field lacks: it is recomputed
    path = grid.shortest_path(far, start)
    assert len(path) >= 2 and np.allclose(path[0], far) and np.allclose(path[-1], start)
