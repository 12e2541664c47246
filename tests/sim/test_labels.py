"""Labels on pictures sit on a filled dark box: readable on a light wall (issue #32: white labels on light
walls). Each picture maker is drawn on a light beige wall, and no wall may show right around the text."""

from types import SimpleNamespace

import numpy as np
import pytest
from scipy import ndimage

from pixnav_cli.sim.labels import LABEL_BACKING, draw_label
from pixnav_cli.sim.semantics import PALETTE
from pixnav_cli.sim.views import contact_sheet

#: a light wall, RGB; not grey, so no blend of white ink and a grey backing can pass for it
WALL = np.array([232, 214, 178])


def wall(h: int, w: int) -> np.ndarray:
    return np.broadcast_to(WALL, (h, w, 3)).astype(np.uint8).copy()


def assert_text_on_dark(img: np.ndarray, under=WALL, margin: int = 2) -> None:
    """There is white text, and within `margin` px of any of it the colour it was written on (`under`, a
    colour that is not white) does not show."""
    ink = img.min(axis=2) >= 245
    assert ink.any(), "no label drawn"
    near = ndimage.binary_dilation(ink, iterations=margin)
    shows = np.all(np.abs(img.astype(int) - np.asarray(under)) <= 6, axis=2)
    assert not (near & shows).any(), f"{int((near & shows).sum())} pixels of the picture right around the text"


def test_draw_label_fills_a_dark_box_behind_the_text_inside_the_picture():
    img = wall(40, 120)
    x0, y0, x1, y1 = draw_label(img, "t=3 MoveAhead d=5", (100, 2))  # asked for partly outside: moved in
    assert 0 <= x0 < x1 < 120 and 0 <= y0 < y1 < 40
    box = img[y0:y1 + 1, x0:x1 + 1]
    assert (box == LABEL_BACKING).all(axis=2).mean() > 0.5 and (box.min(axis=2) > 240).any()
    assert (img[:, :x0] == WALL).all() and (img[y1 + 1:] == WALL).all()  # nothing outside the box
    assert_text_on_dark(img)


def test_the_old_outlined_label_fails_the_check():
    """The check can fail: white text with a thin black outline (the style before issue #32) shows the
    wall between its strokes."""
    import cv2

    img = wall(40, 160)
    cv2.putText(img, "t=3 MoveAhead", (6, 20), cv2.FONT_HERSHEY_SIMPLEX, 0.5, (0, 0, 0), 3, cv2.LINE_AA)
    cv2.putText(img, "t=3 MoveAhead", (6, 20), cv2.FONT_HERSHEY_SIMPLEX, 0.5, (255, 255, 255), 1, cv2.LINE_AA)
    try:
        assert_text_on_dark(img)
    except AssertionError:
        return
    raise AssertionError("an outlined label passed the dark-backing check")


def test_the_view_sheet_names_categories_on_dark_boxes():
    semantic = np.zeros((60, 80), np.int32)
    semantic[5:55, 5:75] = 1
    obs = SimpleNamespace(rgb=wall(60, 80), depth=np.full((60, 80), 2.0, np.float32), semantic=semantic)
    sheet = contact_sheet(obs, title="view 0: bed")
    assert sheet.shape == (22 + 120, 3 * 160 + 2 * 4, 3)
    sem_panel = sheet[22:, 2 * (160 + 4):]  # below the title bar: the third panel
    assert_text_on_dark(sem_panel, under=PALETTE[1])


def _data_frame():
    from pixnav_cli.data.show import annotate_frame

    return annotate_frame(wall(120, 160), (float("nan"), float("nan")), False, "t=12 TurnLeft d=3")


def _video_frame():
    from pixnav_cli.evaluation.video import first_person_panel

    return first_person_panel(wall(120, 160), None, ["t=4 MoveAhead", "steps to stop: 2.0"])


def _track_picture():
    from pixnav_cli.policy.pictures import track_picture

    n = 4
    return track_picture(np.stack([wall(60, 80)] * n), np.zeros((n, 2)), np.full((n, 2), np.nan), np.zeros(n, bool))


@pytest.mark.parametrize("picture", [_data_frame, _video_frame, _track_picture],
                         ids=["data show frame", "episode video (and eval contact sheets)", "training track picture"])
def test_every_picture_maker_writes_on_a_dark_box(picture):
    assert_text_on_dark(picture())
