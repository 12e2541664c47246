"""Shared, session-scoped simulator fixtures: houses and worlds are costly, build each once."""

import pytest

from pixnav_cli.config import PixnavConfig
from pixnav_cli.sim.house import generate_house
from pixnav_cli.sim.navgrid import NavGrid
from pixnav_cli.sim.world import World


@pytest.fixture(scope="session")
def cfg() -> PixnavConfig:
    return PixnavConfig()


@pytest.fixture(scope="session")
def houses(cfg):
    """A dozen train houses of all sizes."""
    return [generate_house("train", i, cfg.scene) for i in range(12)]


@pytest.fixture(scope="session")
def house(houses):
    return houses[3]


@pytest.fixture(scope="session")
def grid(house, cfg):
    return NavGrid.build(house, cfg.agent.radius_m, cfg.scene.grid_cell_m)


@pytest.fixture(scope="session")
def world(house, grid, cfg):
    w = World(house, cfg, navgrid=grid)
    yield w
    w.close()
