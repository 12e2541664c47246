"""Metric maths on hand-made trajectories: SPL with detours, DTG, collisions, Wilson and bootstrap CIs."""

import math

import numpy as np
import pytest

from pixnav_cli.config import load_config
from pixnav_cli.evaluation.metrics import bootstrap_interval, path_length, spl, summarize, wilson_interval
from pixnav_cli.evaluation.protocol import EvalProtocol
from pixnav_cli.evaluation.rollout import run_episode
from tests.evaluation.gridworld import GridWorld, Scripted, spec

A, L, R, S = 1, 2, 3, 0  # MoveAhead, TurnLeft, TurnRight, Stop
START, GOAL = (0.125, 1.125), (2.875, 1.125)
# down 1 m, right 2.75 m, up 1 m: 4.75 m around the wall
AROUND = [R, R, R, A, A, A, A, L, L, L] + [A] * 11 + [L, L, L, A, A, A, A]


@pytest.fixture
def cfg():
    return load_config(flags={"eval.max_steps": 64})


def rollout(cfg, actions, stop=True, **flags):
    cfg = load_config(flags={**{"eval.max_steps": 64}, **flags})
    world = GridWorld(cfg)
    g = world.navgrid.geodesic(np.array(START), np.array(GOAL))
    sp = spec(START, GOAL, g)
    row = run_episode(world, sp, world.render(), Scripted(actions, stop), EvalProtocol.from_config(cfg), cfg)
    return row, g, world


def test_spl_is_shortest_over_walked_on_a_detour(cfg):
    row, g, _ = rollout(cfg, AROUND)
    assert 3.0 < g < 4.75  # the grid's geodesic beats the staircase walk
    assert row["success"] and row["stopped"]
    assert row["path_m"] == pytest.approx(4.75, abs=1e-9)
    assert row["spl"] == pytest.approx(g / 4.75)
    assert row["dtg_m"] == pytest.approx(0.0, abs=1e-6)
    assert row["steps"] == len(AROUND) + 1 and row["collisions"] == 0


def test_a_longer_detour_lowers_spl_in_proportion(cfg):
    back_and_forth = [A, A] + [L] * 6 + [A, A] + [L] * 6  # 1 m out and back, same pose afterwards
    row, g, _ = rollout(cfg, back_and_forth + AROUND)
    assert row["path_m"] == pytest.approx(5.75, abs=1e-9)
    assert row["spl"] == pytest.approx(g / 5.75)


def test_collisions_count_but_do_not_lengthen_the_path(cfg):
    # from the start facing +x: 5 moves reach x = 1.375, the 6th and 7th hit the wall at x = 1.5
    row, _, world = rollout(cfg, [A] * 7)
    assert row["collisions"] == 2
    assert row["path_m"] == pytest.approx(1.25)
    assert world.pose.x == pytest.approx(1.375)


def test_dtg_is_the_geodesic_left_and_failure_scores_zero(cfg):
    row, _, world = rollout(cfg, [R, R, R, A, A, A, A])  # stop at the bottom-left corner
    expected = world.navgrid.geodesic(np.array([0.125, 0.125]), np.array(GOAL))
    assert row["dtg_m"] == pytest.approx(expected)
    assert row["dtg_m"] > 2.5
    assert not row["success"] and row["spl"] == 0.0


def test_strict_needs_stop_and_official_forces_it_at_step_32(cfg):
    # reaches the goal in 28 actions, then turns in place for ever
    strict, _, _ = rollout(cfg, AROUND, stop=False)
    assert not strict["success"] and not strict["stopped"] and strict["steps"] == 64
    assert strict["dtg_m"] < 1.0
    official, _, _ = rollout(cfg, AROUND, stop=False, **{"eval.protocol": "pixnav-official"})
    assert official["success"] and official["forced_stop"] and not official["stopped"]
    assert official["steps"] == 32


def test_official_success_needs_no_stop_but_strict_inequality():
    p = EvalProtocol.from_config(load_config(flags={"eval.protocol": "pixnav-official"}))
    assert p.success(False, 0.99) and not p.success(True, 1.0)
    s = EvalProtocol.from_config(load_config())
    assert s.success(True, 1.0) and not s.success(False, 0.1)


def test_spl_edge_cases():
    assert spl(False, 2.0, 2.0) == 0.0
    assert spl(True, 2.0, 1.0) == 1.0  # stopping inside the radius early is not penalised
    assert spl(True, 2.0, 8.0) == 0.25
    assert path_length(np.array([[0, 0], [3, 4], [3, 0]])) == pytest.approx(9.0)


def test_wilson_interval_known_values():
    lo, hi = wilson_interval(5, 10)
    assert (lo, hi) == pytest.approx((0.2366, 0.7634), abs=1e-4)
    lo, hi = wilson_interval(0, 10)
    assert lo == 0.0 and hi == pytest.approx(0.2775, abs=1e-4)
    lo, hi = wilson_interval(10, 10)
    assert hi == 1.0 and lo == pytest.approx(0.7225, abs=1e-4)
    assert wilson_interval(0, 0) == (0.0, 1.0)


def test_bootstrap_interval_is_deterministic_and_bounded():
    values = [0.0] * 7 + [1.0, 0.8, 0.5]
    a, b = bootstrap_interval(values), bootstrap_interval(values)
    assert a == b
    assert 0.0 <= a[0] <= np.mean(values) <= a[1] <= 1.0
    assert bootstrap_interval([0.3]) == (0.3, 0.3)
    assert all(math.isnan(v) for v in bootstrap_interval([]))


def test_summarize_by_hand():
    rows = [
        {"success": True, "spl": 0.5, "dtg_m": 0.4, "steps": 10, "path_m": 4.0, "collisions": 1, "stopped": True},
        {"success": False, "spl": 0.0, "dtg_m": 2.6, "steps": 64, "path_m": 6.0, "collisions": 3, "stopped": False},
        {"success": True, "spl": 1.0, "dtg_m": 0.9, "steps": 12, "path_m": 2.0, "collisions": 0, "stopped": True},
        {"success": False, "spl": 0.0, "dtg_m": None, "steps": 2, "path_m": 0.0, "collisions": 0, "stopped": True},
    ]
    s = summarize("1-3", rows)
    assert s.episodes == 4 and s.successes == 2 and s.sr == 0.5
    assert s.sr_ci95 == wilson_interval(2, 4)
    assert s.spl == pytest.approx(0.375)
    assert s.dtg_m == pytest.approx((0.4 + 2.6 + 0.9) / 3)  # an unreachable end is left out of DTG
    assert s.mean_steps == pytest.approx(22.0) and s.mean_collisions == 1.0 and s.stop_rate == 0.75
