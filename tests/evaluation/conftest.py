"""Small evaluation configs: few houses (house builds dominate), few episodes, short episodes."""

import pytest

from pixnav_cli.config import load_config


def small_cfg(**flags):
    base = {"eval.houses": 3, "eval.episodes": 3, "eval.levels": ["1-3"], "eval.workers": 1}
    return load_config(flags={**base, **flags})


@pytest.fixture(scope="session")
def tiny_checkpoint(tmp_path_factory):
    """An untrained tiny-preset PixNav checkpoint (enough to exercise the runner end to end)."""
    import torch

    from pixnav_cli.config import with_overrides
    from pixnav_cli.policy.checkpoint import save_checkpoint
    from pixnav_cli.policy.model import PixNavPolicy, PixNavSizes

    torch.manual_seed(0)
    cfg = with_overrides(load_config(), **{"model.preset": "tiny"})
    model = PixNavPolicy(PixNavSizes.from_section(cfg.model))
    return save_checkpoint(tmp_path_factory.mktemp("ckpt") / "tiny", model, cfg, {"step": 0})
