"""The episode set is a pure function of (split, seed, k): same episodes for any count and any run."""

import math

from pixnav_cli.config.objectnav import OBJECTNAV_TARGETS
from pixnav_cli.objectnav.goals import HouseCache, sample_slot
from tests.objectnav.conftest import tiny_cfg


def _episodes(cfg, ks):
    cache = HouseCache(cfg)
    try:
        out = []
        for k in ks:
            world, ep, vp, _ = sample_slot(cfg, k, cache)
            out.append((ep, vp, world.navgrid.is_navigable((ep.start.x, ep.start.y)),
                        sorted({o.category for o in world.house.objects})))
        return out
    finally:
        cache.close()


def test_episodes_are_deterministic_and_independent_of_count():
    cfg = tiny_cfg("objectnav.houses=4", "objectnav.episodes=3")
    first = _episodes(cfg, range(3))
    again = _episodes(tiny_cfg("objectnav.houses=4", "objectnav.episodes=5"), [2, 0, 1])  # other count, other order
    assert [e.to_dict() for e, *_ in first] == [again[1][0].to_dict(), again[2][0].to_dict(), again[0][0].to_dict()]
    for ep, vp, navigable, categories in first:
        assert ep.target in OBJECTNAV_TARGETS and ep.target in categories
        assert navigable and 0 <= ep.house_index < 4 and ep.split == "val"
        assert ep.geodesic_m >= cfg.objectnav.min_start_geodesic_m and math.isfinite(ep.geodesic_m)
        assert ep.geodesic_m == vp.distance((ep.start.x, ep.start.y))
    other_seed = _episodes(tiny_cfg("objectnav.houses=4", "objectnav.seed=1"), range(3))
    assert [e.to_dict() for e, *_ in other_seed] != [e.to_dict() for e, *_ in first]


def test_targets_config_restricts_the_categories():
    cfg = tiny_cfg("objectnav.houses=4", "objectnav.targets=[toilet]")
    assert all(ep.target == "toilet" for ep, *_ in _episodes(cfg, range(3)))
