"""The walkable grid of a mesh (heightfield.build_mesh_grid) on synthetic meshes built here: obstacles,
steps, ramps, clearance, thin walls, storeys, furniture and a mesh upside down."""

import math

import numpy as np
import pytest

from pixnav_cli.config import PixnavConfig, with_overrides
from pixnav_cli.errors import InputError
from pixnav_cli.sim.scan.heightfield import GridSettings, build_mesh_grid
from pixnav_cli.sim.scan.raycast import RayCaster
from tests.sim.scan.meshes import DOWN, box, floor, merge, quad

S = GridSettings.from_config(PixnavConfig())  # cell 0.05, radius 0.18, height 1.2, step 0.2, slope 45


def grid_of(*parts, s: GridSettings = S, storey: int = 0):
    return build_mesh_grid(RayCaster(merge(*parts)), s, storey)


def test_defaults_are_habitats_recast_settings():
    assert (S.cell_m, S.radius_m, S.height_m, S.max_step_m, S.max_slope_deg) == (0.05, 0.18, 1.2, 0.2, 45.0)


def test_box_obstacle_is_blocked_and_eroded_by_the_radius():
    g = grid_of(floor(0, 0, 4, 4), box((1.7, 1.7, 0.0), (2.3, 2.3, 0.8)))
    nav = g.navgrid
    assert len(g.storeys) == 1 and abs(g.storeys[0].height_m) < 1e-3
    # inside the box, and closer to it than the radius: blocked
    for p in [(2.0, 2.0), (1.75, 2.25), (2.3 + 0.1, 2.0), (2.0, 1.7 - 0.12), (1.7 - 0.14, 2.0)]:
        assert not nav.is_navigable(p), p
    # a little farther than the radius from every face: free
    for p in [(2.3 + 0.25, 2.0), (2.0, 1.7 - 0.25), (1.7 - 0.25, 2.0), (2.0, 2.3 + 0.25), (1.0, 1.0), (3.0, 3.0)]:
        assert nav.is_navigable(p), p
    # the floor's own edge is eroded too
    assert not nav.is_navigable((0.1, 2.0)) and nav.is_navigable((0.3, 2.0))
    # around the box, not through it
    assert not nav.segment_free((1.0, 2.0), (3.0, 2.0))
    d = nav.geodesic((1.0, 2.0), (3.0, 2.0))
    assert 2.2 < d < 3.2


def _step(h: float):
    """A 4 x 4 m floor whose part x > 2.5 is `h` higher, with the riser between."""
    return (floor(0, 0, 2.5, 4), floor(2.5, 0, 4, 4, z=h),
            quad([(2.5, 0, 0), (2.5, 4, 0), (2.5, 4, h), (2.5, 0, h)], (-1, 0, 0)))


def test_a_low_step_is_walkable_across():
    g = grid_of(*_step(0.15))
    a, b = (1.5, 2.0), (3.3, 2.0)
    assert g.navgrid.is_navigable(a) and g.navgrid.is_navigable(b)
    assert g.navgrid.geodesic(a, b) == pytest.approx(1.8, abs=0.08)  # the grid adds up to a cell's diagonal
    i, j = g.navgrid.to_cell(b)
    assert g.floor_z[i, j] == pytest.approx(0.15, abs=1e-3)  # the renderer puts the camera on the step


def test_a_high_step_is_not():
    g = grid_of(*_step(0.3))
    assert len(g.storeys) == 1 and abs(g.storeys[0].height_m) < 1e-3
    assert g.navgrid.is_navigable((1.5, 2.0))
    assert not g.navgrid.is_navigable((3.3, 2.0))
    x = g.navgrid.to_world(np.argwhere(g.navgrid.free))[:, 0]
    assert x.max() < 2.5  # nothing up there is floor


def _ramp(deg: float, length: float = 1.5):
    """A floor x <= 2 and a ramp rising at `deg` from x = 2 to x = 2 + length."""
    top = length * math.tan(math.radians(deg))
    return (floor(0, 0, 2, 4), quad([(2, 0, 0), (2 + length, 0, top), (2 + length, 4, top), (2, 4, 0)], (0, 0, 1)))


def test_a_30_degree_ramp_is_walkable():
    g = grid_of(*_ramp(30))
    mid = (2.75, 2.0)
    assert g.navgrid.is_navigable(mid)
    i, j = g.navgrid.to_cell(mid)
    assert g.floor_z[i, j] == pytest.approx(0.75 * math.tan(math.radians(30)), abs=0.03)
    assert g.navgrid.geodesic((1.0, 2.0), mid) == pytest.approx(1.75, abs=0.08)


def test_a_60_degree_ramp_is_not():
    g = grid_of(*_ramp(60))
    mid = (2.75, 2.0)
    assert g.navgrid.is_navigable((1.0, 2.0))
    assert not g.navgrid.is_navigable(mid)
    i, j = g.navgrid.to_cell(mid)
    assert np.isnan(g.floor_z[i, j])


def test_a_low_table_blocks_and_a_high_shelf_does_not():
    cfg = with_overrides(PixnavConfig(), **{"agent.height_m": 1.2})
    s = GridSettings.from_config(cfg)
    table = box((0.8, 0.8, 0.68), (1.8, 1.8, 0.72))  # a top on no legs: only its height matters
    shelf = box((2.4, 2.2, 1.48), (3.4, 2.8, 1.52))
    g = grid_of(floor(0, 0, 4, 4), table, shelf, s=s)
    assert len(g.storeys) == 1 and abs(g.storeys[0].height_m) < 1e-3
    assert not g.navgrid.is_navigable((1.3, 1.3))
    assert g.navgrid.is_navigable((2.9, 2.5))
    # a taller agent does not fit under the shelf either
    tall = grid_of(floor(0, 0, 4, 4), table, shelf, s=GridSettings.from_config(with_overrides(cfg, **{"agent.height_m": 1.6})))
    assert not tall.navgrid.is_navigable((2.9, 2.5))


@pytest.mark.parametrize("facing", [1, -1])
def test_a_thin_single_sided_wall_cannot_be_crossed(facing):
    # one quad at x = 2 from y = 0 to y = 3, facing +x or -x only; the way round is past its end at y = 3
    wall = quad([(2, 0, 0), (2, 3, 0), (2, 3, 2.2), (2, 0, 2.2)], (facing, 0, 0))
    g = grid_of(floor(0, 0, 4, 4), wall)
    a, b = (1.5, 1.0), (2.5, 1.0)
    assert g.navgrid.is_navigable(a) and g.navgrid.is_navigable(b)
    assert not g.navgrid.segment_free(a, b)
    # up to the wall's end (plus the radius) and back down: about 2 x 2.2 m, never 1 m
    assert g.navgrid.geodesic(a, b) > 4.0
    assert math.isfinite(g.navgrid.geodesic(a, b))


def _two_storeys():
    """A 4 x 4 m ground floor and, 2.7 m up, a 3 x 4 m floor on a 0.2 m slab."""
    return floor(0, 0, 4, 4), box((0, 0, 2.5), (3, 4, 2.7))


def test_scene_floor_picks_the_storey():
    ground, upper = (grid_of(*_two_storeys(), storey=k) for k in (0, 1))
    for g in (ground, upper):
        assert [round(st.height_m, 3) for st in g.storeys] == [0.0, 2.7]
    assert ground.storey == 0 and upper.storey == 1
    i, j = ground.navgrid.to_cell((1.5, 2.0))
    assert ground.floor_z[i, j] == pytest.approx(0.0, abs=1e-3) and upper.floor_z[i, j] == pytest.approx(2.7, abs=1e-3)
    # the ground floor reaches x = 3.5 (under open sky), the upper one stops at 3
    assert ground.navgrid.is_navigable((3.5, 2.0)) and not upper.navgrid.is_navigable((3.5, 2.0))
    assert upper.storeys[1].area_m2 == pytest.approx(12.0, rel=0.05)


def test_a_floor_past_the_top_storey_names_scene_floor():
    with pytest.raises(InputError, match=r"scene\.floor=2.*2 floor\(s\).*use 0 to 1"):
        grid_of(*_two_storeys(), storey=2)


def test_a_bed_is_furniture_not_a_floor():
    bed = box((1.0, 1.0, 0.02), (3.0, 2.5, 0.55))  # 3 m^2 at 0.55 m
    g = grid_of(floor(0, 0, 4, 4), bed)
    assert len(g.storeys) == 1 and abs(g.storeys[0].height_m) < 1e-3
    assert not g.navgrid.is_navigable((2.0, 1.75))
    assert g.navgrid.is_navigable((2.0, 3.2))
    with pytest.raises(InputError, match=r"scene\.floor"):
        grid_of(floor(0, 0, 4, 4), bed, storey=1)


def test_a_mesh_facing_down_names_up_axis():
    wall = quad([(2, 0, 0), (2, 4, 0), (2, 4, 2.2), (2, 0, 2.2)], (1, 0, 0))
    with pytest.raises(InputError, match=r"scene\.up_axis"):
        grid_of(floor(0, 0, 4, 4, normal=DOWN), wall)
