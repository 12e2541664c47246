"""What a renderer returns for one camera pose."""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np


@dataclass
class Observation:
    rgb: np.ndarray  # (H, W, 3) uint8
    depth: np.ndarray  # (H, W) float32, metric z-depth, metres (far plane where nothing is hit)
    semantic: np.ndarray | None  # (H, W) int16 category ids (0 = structure), None if not rendered
    instance: np.ndarray | None  # (H, W) int32 object instance ids (0 = structure), None if not rendered
