"""The first frame as a picture to choose `--pixel X,Y` from: upscaled, with a pixel grid and coordinates.

The frame is enlarged by a whole factor (nearest neighbour, so each frame pixel is a `scale` x `scale` block)
and framed by dark margins holding tick marks every `every_px` frame pixels with their coordinates, in frame
pixels: the numbers read off the picture are the ones `--pixel` takes. Faint lines carry the ticks across the
image. Frame pixel (x, y) is the block whose top-left corner is `picture_point(x, y, scale)`.
"""

from __future__ import annotations

import math

import numpy as np

#: the picture is about this wide (a 160 px frame is shown 4x), as in the click window of `pixnav drive`
VIEW_WIDTH_PX = 640
TICK_EVERY_PX = 20
MARGIN_LEFT, MARGIN_TOP, FOOTER_H = 34, 22, 24
BACKING = (24, 24, 24)  # RGB: the dark margins the labels sit on
INK = (240, 240, 240)
GRID_ALPHA = 0.35  # opacity of the lines across the image
_FONT_SCALE = 0.4


def view_scale(width_px: int) -> int:
    """The whole factor a frame `width_px` wide is enlarged by (1 for frames VIEW_WIDTH_PX wide or more)."""
    return max(1, VIEW_WIDTH_PX // max(1, width_px))


def picture_point(x: int, y: int, scale: int) -> tuple[int, int]:
    """Top-left corner (column, row) in the picture of frame pixel (x, y)."""
    return MARGIN_LEFT + x * scale, MARGIN_TOP + y * scale


def pixel_grid_picture(rgb: np.ndarray, every_px: int = TICK_EVERY_PX) -> np.ndarray:
    """(H, W, 3) uint8 RGB frame -> RGB picture with ticks and coordinates every `every_px` frame pixels."""
    import cv2

    h, w = rgb.shape[:2]
    s = view_scale(w)
    big = np.repeat(np.repeat(rgb, s, axis=0), s, axis=1)  # (H*s, W*s, 3): pixel (x, y) -> one s x s block
    pic = np.empty((MARGIN_TOP + h * s + FOOTER_H, MARGIN_LEFT + w * s, 3), np.uint8)
    pic[:] = BACKING
    x0, y0 = picture_point(0, 0, s)
    pic[y0:y0 + h * s, x0:x0 + w * s] = big
    xs, ys = range(0, w, every_px), range(0, h, every_px)
    _grid_lines(pic, [picture_point(x, 0, s)[0] + s // 2 for x in xs], [picture_point(0, y, s)[1] + s // 2 for y in ys],
                (y0, y0 + h * s), (x0, x0 + w * s))
    font = cv2.FONT_HERSHEY_SIMPLEX
    (label_w, label_h), _ = cv2.getTextSize(str(max(w, h)), font, _FONT_SCALE, 1)
    every_x = math.ceil((label_w + 6) / (every_px * s))  # label every tick whose label fits: they never overlap
    every_y = math.ceil((label_h + 4) / (every_px * s))
    for i, x in enumerate(xs):
        cx = picture_point(x, 0, s)[0] + s // 2
        pic[y0 - 5:y0, cx] = INK
        if i % every_x == 0:
            tw = cv2.getTextSize(str(x), font, _FONT_SCALE, 1)[0][0]
            cv2.putText(pic, str(x), (min(max(cx - tw // 2, 0), pic.shape[1] - tw), y0 - 8), font, _FONT_SCALE, INK, 1, cv2.LINE_AA)
    for i, y in enumerate(ys):
        cy = picture_point(0, y, s)[1] + s // 2
        pic[cy, x0 - 5:x0] = INK
        if i % every_y == 0:
            tw = cv2.getTextSize(str(y), font, _FONT_SCALE, 1)[0][0]
            cv2.putText(pic, str(y), (x0 - 7 - tw, min(cy + 4, y0 + h * s)), font, _FONT_SCALE, INK, 1, cv2.LINE_AA)
    caption = f"{w}x{h} frame, ticks every {every_px} px: pass --pixel X,Y"
    cv2.putText(pic, caption, (x0, pic.shape[0] - 8), font, 0.45, INK, 1, cv2.LINE_AA)
    return pic


def _grid_lines(pic: np.ndarray, cols: list[int], rows: list[int], row_span: tuple[int, int],
                col_span: tuple[int, int]) -> None:
    """Faint light lines over the image at the tick columns and rows (blended, so the frame shows through)."""
    (r0, r1), (c0, c1) = row_span, col_span
    ink = np.asarray(INK, np.float32)
    for c in cols:
        seg = pic[r0:r1, c].astype(np.float32)
        pic[r0:r1, c] = (seg * (1 - GRID_ALPHA) + ink * GRID_ALPHA).astype(np.uint8)
    for r in rows:
        seg = pic[r, c0:c1].astype(np.float32)
        pic[r, c0:c1] = (seg * (1 - GRID_ALPHA) + ink * GRID_ALPHA).astype(np.uint8)
