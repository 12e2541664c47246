"""Text on pictures (contact sheets, episode frames and videos): light ink on a filled dark box, readable on
light walls and dark floors alike."""

from __future__ import annotations

import numpy as np

#: RGB
LABEL_INK, LABEL_BACKING = (255, 255, 255), (24, 24, 24)


def draw_label(img: np.ndarray, text: str, org: tuple[int, int], scale: float = 0.4, centre: bool = False,
               pad: int = 3) -> tuple[int, int, int, int]:
    """Write `text` on `img` in place over a filled dark rectangle; `org` is the text's bottom-left corner
    (its centre with `centre`), moved in where the text would leave the picture. Returns the rectangle
    (x0, y0, x1, y1), inclusive."""
    import cv2

    font = cv2.FONT_HERSHEY_SIMPLEX
    (w, h), base = cv2.getTextSize(text, font, scale, 1)
    x, y = (org[0] - w // 2, org[1] + h // 2) if centre else org
    x = min(max(x, pad), max(img.shape[1] - 1 - w - pad, pad))
    y = min(max(y, h + pad), max(img.shape[0] - 1 - base - pad, h + pad))
    box = (x - pad, y - h - pad, min(x + w + pad, img.shape[1] - 1), min(y + base + pad, img.shape[0] - 1))
    cv2.rectangle(img, box[:2], box[2:], LABEL_BACKING, -1)
    cv2.putText(img, text, (x, y), font, scale, LABEL_INK, 1, cv2.LINE_AA)
    return box
