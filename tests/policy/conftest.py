"""Fixtures for policy tests: one thread, the tiny preset, small synthetic stores."""

import pytest

from pixnav_cli.config import PixnavConfig, with_overrides
from tests.policy.synthetic import make_store


@pytest.fixture(autouse=True)
def _one_thread():
    import torch

    n = torch.get_num_threads()
    torch.set_num_threads(1)
    yield
    torch.set_num_threads(n)


@pytest.fixture
def tiny_cfg() -> PixnavConfig:
    return with_overrides(
        PixnavConfig(),
        **{
            "model.preset": "tiny",
            "train.device": "cpu",
            "train.warmup_steps": 5,
            "train.lr": 3e-3,
            "train.log_interval": 1,
            "train.val_interval": 0,
            "train.batch_size": 8,
        },
    )


@pytest.fixture(scope="module")
def stores(tmp_path_factory):
    """(train, val) synthetic stores with short episodes."""
    root = tmp_path_factory.mktemp("stores")
    train = make_store(root / "train.zarr", 16, seed=0, min_len=3, max_len=8)
    val = make_store(root / "val.zarr", 6, seed=1, min_len=3, max_len=8)
    return train, val
