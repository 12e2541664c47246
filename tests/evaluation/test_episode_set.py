"""The episode set is a pure function of (split, seed, level, count): the same for every policy and
every worker count, and results are identical for any worker count."""

from pixnav_cli.evaluation.episode_set import EpisodeSlot, sample_slot
from pixnav_cli.evaluation.evaluate import evaluate
from pixnav_cli.evaluation.harness import WorldCache
from tests.evaluation.conftest import small_cfg


def _specs(report):
    return [r["spec"] for r in report["episodes"]]


def test_same_episodes_for_every_policy():
    cfg = small_cfg(**{"eval.levels": ["1-3", "3-5"], "eval.episodes": 2})
    random = evaluate(cfg, "random")
    expert = evaluate(cfg, "expert")
    assert [(r["level"], r["index"]) for r in random["episodes"]] == [("1-3", 0), ("1-3", 1), ("3-5", 0), ("3-5", 1)]
    assert all(r["sampled"] for r in random["episodes"])
    assert _specs(random) == _specs(expert)
    for r in random["episodes"]:
        lo, hi = (1.0, 3.0) if r["level"] == "1-3" else (3.0, 5.0)
        assert lo <= r["geodesic_m"] <= hi


def test_slots_do_not_depend_on_what_ran_before():
    cfg = small_cfg()
    slot = EpisodeSlot("1-3", 2)
    _, alone, first_alone, _ = sample_slot(cfg, slot, WorldCache(cfg))
    worlds = WorldCache(cfg)
    for k in range(2):
        sample_slot(cfg, EpisodeSlot("1-3", k), worlds)
    _, after, first_after, _ = sample_slot(cfg, slot, worlds)
    assert alone == after
    assert (first_alone.rgb == first_after.rgb).all()


def test_seed_and_split_change_the_episodes():
    cfg = small_cfg(**{"eval.episodes": 1})
    base = sample_slot(cfg, EpisodeSlot("1-3", 0), WorldCache(cfg))[1]
    other_seed = small_cfg(**{"eval.episodes": 1, "eval.seed": 1})
    test_split = small_cfg(**{"eval.episodes": 1, "eval.split": "test"})
    assert sample_slot(other_seed, EpisodeSlot("1-3", 0), WorldCache(other_seed))[1] != base
    s = sample_slot(test_split, EpisodeSlot("1-3", 0), WorldCache(test_split))[1]
    assert s.split == "test" and s.scene_seed != base.scene_seed


def test_identical_results_with_one_or_two_workers(tiny_checkpoint):
    """A learned policy (torch, one thread per worker) and a baseline, in-process vs two spawned workers."""
    cfg = small_cfg(**{"eval.episodes": 2, "eval.max_steps": 8, "eval.houses": 2})
    two_cfg = cfg.model_copy(update={"eval": cfg.eval.model_copy(update={"workers": 2})})
    one, two = evaluate(cfg, str(tiny_checkpoint)), evaluate(two_cfg, str(tiny_checkpoint))
    assert one["episodes"] == two["episodes"] and one["levels"] == two["levels"]
    assert one["policy"]["sha256"] == two["policy"]["sha256"] and two["run"]["workers"] == 2
    assert len({r["actions"] for r in one["episodes"]}) > 1 or len(one["episodes"][0]["actions"]) > 1
