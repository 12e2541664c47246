"""The offline path in a real simulated house: capture a panorama, plan with priors, ground on true masks."""

import math

import numpy as np
import pytest

from pixnav_cli.config import PixnavConfig
from pixnav_cli.planner import PlanMemory, VisitedRoom, plan
from pixnav_cli.planner.panorama import capture_panorama
from pixnav_cli.planner.priors import canonical_object


@pytest.fixture(scope="module")
def sim_pano():
    from pixnav_cli.sim.house import generate_house
    from pixnav_cli.sim.world import World

    cfg = PixnavConfig()
    house = generate_house("val", 7, cfg.scene)
    with World(house, cfg) as world:
        pose = world.pose
        pano = capture_panorama(world, 6, 60.0)
        assert world.pose == pose  # capture leaves the agent where it was
    return cfg, house, pano


def test_capture_panorama_views_and_truth(sim_pano):
    cfg, house, pano = sim_pano
    assert pano.source == "sim" and [v.angle_deg for v in pano.views] == [0, 60, 120, 180, 240, 300]
    room_types = {r.type for r in house.rooms}
    for v in pano.views:
        assert v.rgb.shape == (120, 160, 3) and v.depth.shape == (120, 160) and v.floor.dtype == bool
        assert v.truth.room_type in room_types
        for iid, cat in v.truth.objects.items():
            assert house.object(iid).category == cat and (v.instance == iid).sum() >= 20
        assert not (v.floor & (v.semantic > 0)).any()  # floor pixels are never object pixels
        if v.floor.any():  # floor pixels lie below the camera's horizon row (pitch 0)
            assert np.nonzero(v.floor)[0].min() > (v.rgb.shape[0] - 1) / 2


def test_prior_plan_grounds_a_visible_target_on_its_mask(sim_pano):
    cfg, house, pano = sim_pano
    seen = [(i, cat) for i, v in enumerate(pano.views) for cat in v.truth.objects.values()]
    assert seen, "house val/7 shows no object from the default pose"
    target = seen[0][1]
    result = plan(target, pano, cfg.planner.model_copy(update={"type": "prior"}))
    assert result.decision.target_in_sight and result.goal.source == "mask"
    view = pano.views[result.goal.view_id]
    x, y = result.goal.pixel
    iid = int(view.instance[y, x])
    assert iid > 0 and canonical_object(house.object(iid).category) == canonical_object(target)


def test_prior_plan_explores_towards_likely_room_and_memory_changes_it(sim_pano):
    cfg, house, pano = sim_pano
    visible = {c for v in pano.views for c in v.truth.objects.values()}
    target = next(t for t in ("toilet", "bed", "refrigerator", "sofa", "bathtub") if t not in visible)
    pcfg = cfg.planner.model_copy(update={"type": "prior"})
    first = plan(target, pano, pcfg)
    assert not first.decision.target_in_sight and first.goal.source == "floor_mask"
    view = pano.views[first.goal.view_id]
    x, y = first.goal.pixel
    assert view.floor[y, x]
    chosen_type = first.summary.views[first.goal.view_id].room_type
    memory = PlanMemory(visited_rooms=[VisitedRoom(room_type=chosen_type, step=1)])
    second = plan(target, pano, pcfg, memory)
    assert second.summary.views[second.goal.view_id].room_type != chosen_type
    assert math.isclose(max(second.scores.values()), second.scores[second.goal.view_id])
