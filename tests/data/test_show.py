"""`data show` pictures: a contact sheet sized to its content (issue #32: it was 3840x1440 and half black)."""

import cv2
import numpy as np
import pytest
from scipy import ndimage

from pixnav_cli.data.generate import generate
from pixnav_cli.data.show import EMPTY_CELL, frame_grid, render_episode
from pixnav_cli.data.store import TrajectoryStore
from tests.data.test_generate import small_cfg


@pytest.fixture(scope="module")
def store(tmp_path_factory):
    path = tmp_path_factory.mktemp("show") / "s.zarr"
    generate(small_cfg("gen.episodes=2"), path)
    return TrajectoryStore.open(path)


def black_area(img: np.ndarray, margin: int = 8) -> int:
    """Pixels of black areas larger than `margin` x `margin` (a band, an empty cell, padding)."""
    black = img.max(axis=2) < 16
    return int(ndimage.binary_erosion(black, structure=np.ones((margin + 1, margin + 1))).sum())


@pytest.mark.parametrize(("n", "columns", "shape"), [(3, 8, (1, 3)), (8, 8, (1, 8)), (9, 8, (2, 5)), (17, 8, (3, 6)),
                                                    (16, 8, (2, 8)), (1, 8, (1, 1))])
def test_the_frame_grid_is_as_even_as_it_can_be(n, columns, shape):
    frames = [np.full((4, 6, 3), 10 + k, np.uint8) for k in range(n)]
    grid = frame_grid(frames, columns)
    assert grid.shape[:2] == (shape[0] * 4, shape[1] * 6)
    cells = [grid[r * 4:(r + 1) * 4, c * 6:(c + 1) * 6] for r in range(shape[0]) for c in range(shape[1])]
    assert [int(c[0, 0, 0]) for c in cells[:n]] == [10 + k for k in range(n)]  # reading order
    empty = cells[n:]
    assert len(empty) < shape[0] and all((c == EMPTY_CELL).all() for c in empty)


def test_black_area_finds_a_band():
    img = np.full((40, 60, 3), 200, np.uint8)
    assert black_area(img) == 0
    img[10:20] = 0  # a 10-row band
    assert black_area(img) > 0


def test_the_sheet_is_sized_to_its_content_with_no_black_area(store, tmp_path):
    rec = store.read_episode(0)
    out = render_episode(store, 0, tmp_path / "ep.png")
    sheet = cv2.imread(str(out))
    fh, fw = rec.rgb.shape[1] * 3, rec.rgb.shape[2] * 3  # frames are shown 3x
    rows = -(-rec.length // 8)
    per_row = -(-rec.length // rows)
    assert sheet.shape[0] == rows * fh  # no band above or below the frames
    map_w = sheet.shape[1] - per_row * fw
    assert 0 < map_w <= 2 * rows * fh  # the map beside them, as tall as the grid
    assert black_area(sheet) == 0
