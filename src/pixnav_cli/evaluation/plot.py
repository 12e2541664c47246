"""Sweep plot with OpenCV (no matplotlib dependency): one panel per metric, bars per camera and level."""

from __future__ import annotations

from pathlib import Path

import numpy as np

from pixnav_cli.interrupts import write_image

PANEL_W, PANEL_H = 420, 300
MARGIN_L, MARGIN_B, MARGIN_T = 48, 70, 34
LEVEL_COLORS = [(200, 120, 40), (60, 150, 230), (90, 180, 90)]  # BGR
PANELS = (("sr", "SR %", 100.0), ("spl", "SPL %", 100.0), ("dtg_m", "DTG m", 1.0))


def _panel(title: str, labels: list[str], series: dict[str, list[float | None]], scale: float,
           baseline_index: int) -> np.ndarray:
    import cv2

    img = np.full((PANEL_H, PANEL_W, 3), 255, np.uint8)
    x0, y0, y1 = MARGIN_L, MARGIN_T, PANEL_H - MARGIN_B
    vals = [v * scale for s in series.values() for v in s if v is not None]
    top = _nice_top(max(vals + [1e-9]) * 1.05)
    if scale == 100.0:
        top = min(top, 100.0)
    font = cv2.FONT_HERSHEY_SIMPLEX
    for frac in (0.0, 0.25, 0.5, 0.75, 1.0):  # y grid and ticks
        y = int(y1 - frac * (y1 - y0))
        cv2.line(img, (x0, y), (PANEL_W - 8, y), (225, 225, 225), 1)
        cv2.putText(img, f"{frac * top:.2f}".rstrip("0").rstrip(".") if top < 10 else f"{frac * top:.0f}", (4, y + 4), font, 0.35, (80, 80, 80), 1, cv2.LINE_AA)
    cv2.putText(img, title, (x0, 22), font, 0.55, (0, 0, 0), 1, cv2.LINE_AA)
    n, k = len(labels), max(len(series), 1)
    group_w = (PANEL_W - 8 - x0) / max(n, 1)
    bar_w = group_w * 0.8 / k
    for g, label in enumerate(labels):
        gx = x0 + g * group_w + group_w * 0.1
        for j, (_, values) in enumerate(series.items()):
            v = values[g]
            if v is None:
                continue
            h = int((v * scale / top) * (y1 - y0))
            bx = int(gx + j * bar_w)
            cv2.rectangle(img, (bx, y1 - h), (int(bx + bar_w) - 2, y1), LEVEL_COLORS[j % len(LEVEL_COLORS)], -1)
        colour = (0, 0, 0) if g != baseline_index else (0, 0, 180)
        for line, text in enumerate(label.split(" / ")):
            cv2.putText(img, text, (int(gx), y1 + 16 + 14 * line), font, 0.38, colour, 1, cv2.LINE_AA)
    cv2.line(img, (x0, y1), (PANEL_W - 8, y1), (0, 0, 0), 1)
    return img


def _nice_top(value: float) -> float:
    """The smallest 4 x step above `value` with step 1, 2, 2.5 or 5 times a power of ten."""
    exp = 10.0 ** np.floor(np.log10(max(value, 1e-9) / 4))
    for m in (1.0, 2.0, 2.5, 5.0, 10.0):
        if 4 * m * exp >= value:
            return float(4 * m * exp)
    return float(40 * exp)


def plot_sweep(report: dict, path: Path) -> Path:
    """Write the sweep report as a PNG (SR, SPL and DTG panels; the baseline camera's label in red)."""
    import cv2

    cams = report["cameras"]
    labels = [c["label"] for c in cams]
    levels = list(cams[0]["levels"])
    base = next(i for i, c in enumerate(cams) if c["baseline"])
    panels = []
    for key, title, scale in PANELS:
        series = {lv: [c["levels"][lv][key] for c in cams] for lv in levels}
        panels.append(_panel(title, labels, series, scale, base))
    img = np.concatenate(panels, axis=1)
    legend = np.full((30, img.shape[1], 3), 255, np.uint8)
    title = f"camera sweep: {report['policy']['name']} ({report['protocol']['name']}, {report['protocol']['split']})"
    cv2.putText(legend, title, (8, 20), cv2.FONT_HERSHEY_SIMPLEX, 0.5, (0, 0, 0), 1, cv2.LINE_AA)
    x = img.shape[1] - 90 * len(levels)
    for j, lv in enumerate(levels):
        cv2.rectangle(legend, (x + 90 * j, 9), (x + 90 * j + 14, 23), LEVEL_COLORS[j % len(LEVEL_COLORS)], -1)
        cv2.putText(legend, f"{lv} m", (x + 90 * j + 18, 21), cv2.FONT_HERSHEY_SIMPLEX, 0.45, (0, 0, 0), 1, cv2.LINE_AA)
    img = np.concatenate([legend, img], axis=0)
    return write_image(path, img[..., ::-1], f"the plot {path}")  # atomically: a sweep rewrites it after each camera
