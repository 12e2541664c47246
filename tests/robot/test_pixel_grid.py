"""The first frame saved to pick `--pixel X,Y` from: enlarged, with ticks and coordinates in frame pixels."""

import cv2
import numpy as np

from pixnav_cli.robot.pixel_grid import (
    BACKING,
    MARGIN_TOP,
    TICK_EVERY_PX,
    picture_point,
    pixel_grid_picture,
    view_scale,
)


def test_the_picture_is_the_frame_enlarged_with_ticks_at_frame_pixel_coordinates():
    rng = np.random.default_rng(0)
    frame = rng.integers(0, 256, (120, 160, 3), dtype=np.uint8)
    pic = pixel_grid_picture(frame)
    s = view_scale(160)
    assert s == 4 and pic.shape[1] >= 160 * s and pic.shape[0] >= 120 * s
    # every frame pixel is an s x s block at picture_point (its top-left corner is off the grid lines)
    for x, y in [(0, 0), (37, 81), (80, 60), (159, 119), (40, 20)]:
        px, py = picture_point(x, y, s)
        assert (pic[py, px] == frame[y, x]).all() and (pic[py + s - 1, px] == frame[y, x]).all(), (x, y)
    # a tick above every 20th column, at the pixel's centre, and none between them
    row = pic[MARGIN_TOP - 2]
    for x in range(0, 160):
        cx = picture_point(x, 0, s)[0] + s // 2
        assert (row[cx] > 200).all() == (x % TICK_EVERY_PX == 0), x
    # ... and along the left edge for every 20th row
    col = pic[:, picture_point(0, 0, s)[0] - 2]
    for y in range(0, 120):
        cy = picture_point(0, y, s)[1] + s // 2
        assert (col[cy] > 200).all() == (y % TICK_EVERY_PX == 0), y


def test_labels_sit_on_a_dark_backing_beside_each_tick():
    frame = np.full((120, 160, 3), 235, np.uint8)  # a light wall: white labels on it would vanish
    pic = pixel_grid_picture(frame)
    s = view_scale(160)
    x0, y0 = picture_point(0, 0, s)
    top = pic[:y0 - 6]  # the labels' band above the ticks
    assert (top.reshape(-1, 3) == BACKING).all(axis=1).mean() > 0.7  # mostly the dark backing
    for x in range(0, 160, TICK_EVERY_PX):  # ink (a number) above each tick
        cx = picture_point(x, 0, s)[0] + s // 2
        assert (top[:, max(cx - 6, 0):cx + 7] > 200).any(), x
    between = picture_point(10, 0, s)[0] + s // 2  # nothing written halfway between two ticks
    assert not (top[:, between - 3:between + 4] > 200).any()


def test_a_large_frame_is_not_enlarged_and_its_labels_do_not_overlap():
    frame = np.zeros((480, 640, 3), np.uint8)
    pic = pixel_grid_picture(frame)
    assert view_scale(640) == 1 and pic.shape[1] < 700
    x0, y0 = picture_point(0, 0, 1)
    ink = np.flatnonzero((pic[:y0 - 6] > 200).any(axis=(0, 2)))  # columns holding label ink
    labels = 1 + int((np.diff(ink) > 4).sum())  # groups of ink apart by more than 4 blank columns: one a label
    assert labels == len(range(0, 640, 2 * TICK_EVERY_PX))  # every other tick labelled (0, 40, ... 600), apart


def test_drive_without_a_pixel_saves_the_gridded_first_frame(runner, cli, tmp_path, monkeypatch):
    monkeypatch.chdir(tmp_path)  # as typed: ./pixnav_first_frame.png
    sets = ["scene.split=val", "scene.seed=0", "scene.max_rooms=4", "robot.backend={type: sim, start_seed: 1}"]
    res = runner.invoke(cli, [*(a for s in sets for a in ("--set", s)), "drive", "--policy", "heuristic"])
    assert res.exit_code == 2 and "no goal: pick a pixel on pixnav_first_frame.png (160x120)" in res.stderr
    assert "its ticks and numbers are frame pixels" in res.stderr
    pic = cv2.imread(str(tmp_path / "pixnav_first_frame.png"))
    assert pic is not None and pic.shape[1] == picture_point(160, 0, 4)[0]  # enlarged 4x, beside the margin
