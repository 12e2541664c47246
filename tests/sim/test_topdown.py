import numpy as np

from pixnav_cli.sim.camera import AgentPose
from pixnav_cli.sim.topdown import LEGEND_W_PX, draw_topdown, map_size, map_to_world, world_to_map


def test_topdown_image_and_mapping(house, grid):
    plain = draw_topdown(house, labels=False)
    assert plain.dtype == np.uint8 and plain.shape == (*map_size(house, 40), 3)
    rng = np.random.default_rng(0)
    a, b = grid.sample(rng), grid.sample(rng)
    full = draw_topdown(house, grid, paths=[grid.shortest_path(a, b)], points=[a, (b, (0, 200, 0))],
                        agents=[AgentPose(*a, 0.5, 0.0)], px_per_m=50)
    assert full.shape[1] == map_size(house, 50)[1] + LEGEND_W_PX
    xy = np.array([[1.0, 2.0], [3.5, 0.5]])
    assert np.allclose(map_to_world(world_to_map(xy, house, 50), house, 50), xy)
    # the room colour is painted at a room centre, and a red path pixel exists
    u, v = np.round(world_to_map(house.rooms[0].center, house, 40)).astype(int)
    assert plain[v, u].tolist() != [250, 250, 250]
    assert ((full[..., 0] == 220) & (full[..., 1] == 40)).any()


def test_decor_is_structure_and_inside_rooms(houses):
    kinds = set()
    for h in houses:
        for d in h.decor:
            kinds.add(d.kind)
            r = h.rooms[d.room_id]
            for p in d.parts:
                assert r.x0 - 1e-6 <= p.center[0] <= r.x1 + 1e-6 and r.y0 - 1e-6 <= p.center[1] <= r.y1 + 1e-6
                assert 0.0 <= p.center[2] <= h.wall_height_m
    assert {"window", "painting", "lamp", "rug"} <= kinds
