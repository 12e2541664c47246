"""Scan test data made here (``scripts/scan-testdata.py``, the scan tests): the scan folders of
:mod:`pixnav_cli.sim.scan.testdata` and habitat ObjectNav datasets of their HM3D-layout scans."""

from __future__ import annotations

from dataclasses import dataclass
from pathlib import Path

from pixnav_cli.config import with_overrides
from pixnav_cli.objectnav.episodes_file import export_objectnav_episodes
from pixnav_cli.objectnav.goals import HouseCache
from pixnav_cli.sim.scan.testdata import ktx2_encoder, write_hm3d, write_mp3d, write_two_storey


@dataclass
class TestData:
    root: Path
    hm3d: Path
    two_storey: Path
    mp3d: Path
    objectnav: dict[str, Path]  # split -> its {split}.json.gz
    ktx2: bool  # whether the HM3D folder's textures are KTX2


def write_testdata(cfg, root: Path, houses: dict[str, list[int]] | None = None, episodes: int = 20) -> TestData:
    """``hm3d/``, ``two_storey/``, ``mp3d/`` and ``objectnav/<split>/<split>.json.gz`` under `root`."""
    houses = houses or {"train": [0, 1, 2], "val": [0, 1], "test": [0, 1]}
    root = Path(root)
    hm3d = write_hm3d(cfg, root / "hm3d", houses)
    datasets = {}
    for split in houses:
        scfg = with_overrides(cfg, **{"scene.source": "scans", "scene.scans": str(hm3d), "objectnav.split": split,
                                      "objectnav.episodes": episodes, "objectnav.houses": len(houses[split])})
        worlds = HouseCache(scfg)
        try:
            datasets[split] = root / "objectnav" / split / f"{split}.json.gz"
            export_objectnav_episodes(scfg, datasets[split], worlds)
        finally:
            worlds.close()
    two = write_two_storey(cfg, root / "two_storey")
    mp3d = write_mp3d(cfg, root / "mp3d")
    return TestData(root, hm3d, two, mp3d, datasets, ktx2_encoder() is not None)
