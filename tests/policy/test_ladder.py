"""The learnability ladder (docs/policy.md): the shipped recipe's tiny model must climb each rung when it
fits a small generated store. Thresholds are asserted; a change that breaks learning fails the first rung
it breaks."""

from pathlib import Path

import pytest

from pixnav_cli.config import load_config, with_overrides
from pixnav_cli.policy.ladder import RUNGS, measure_ladder

RECIPE = Path(__file__).resolve().parents[2] / "configs" / "pretrained.yaml"
#: the recipe reaches 5.1 px, 4.9 px and action accuracy 1.0 on these 24 episodes in 400 steps
THRESHOLDS = {"track_px_t0": 6.0, "track_px": 12.0}
ACTION_MARGIN = 0.2  # rung 3: action accuracy this far above the majority-action share


@pytest.fixture(scope="module")
def ladder_store(tmp_path_factory):
    from pixnav_cli.data.generate import generate

    cfg = load_config(None, ["scene.max_rooms=4", "gen.episodes_per_house=8", "gen.houses=3", "gen.max_geodesic_m=4",
                             "gen.workers=1", "gen.episodes=24"])
    path = tmp_path_factory.mktemp("ladder") / "gen.zarr"
    assert generate(cfg, path).episodes == 24
    return path


@pytest.fixture(scope="module")
def fitted(ladder_store, tmp_path_factory):
    from pixnav_cli.policy.checkpoint import load_checkpoint
    from pixnav_cli.policy.train import train_policy

    cfg = with_overrides(load_config(RECIPE, []), **{
        "train.steps": 400, "train.batch_size": 8, "train.warmup_steps": 20, "train.checkpoint_interval": 400,
        "train.val_interval": 0, "train.device": "cpu", "train.augment": 0.0})
    run = tmp_path_factory.mktemp("ladder-run")
    train_policy(cfg, ladder_store, run)
    model, cfg, _ = load_checkpoint(run / "last.safetensors")
    return measure_ladder(model.eval(), cfg, ladder_store)


@pytest.mark.parametrize("rung", RUNGS, ids=[r.metric for r in RUNGS])
def test_the_recipe_climbs_each_rung(fitted, rung):
    value = fitted[rung.metric]
    threshold = THRESHOLDS.get(rung.metric, fitted["majority_action"] + ACTION_MARGIN)
    print(f"rung {rung.name}: {value:.3f} {rung.unit} (threshold {threshold:.3f})")
    assert rung.passes(value, threshold), f"{rung.name}: {value:.3f} {rung.unit}, needs {threshold:.3f}"
