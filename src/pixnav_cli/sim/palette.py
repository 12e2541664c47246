"""Every colour table of a house, and the draws that pick from them. RGB floats in [0, 1].

Houses are pinned (other packages' tests use particular ones), so these values and the order in which
they are drawn are part of every house: changing a colour, adding one or reordering a table changes
the houses that draw from it.
"""

from __future__ import annotations

import numpy as np

RGB = tuple[float, float, float]
RGBA = tuple[float, float, float, float]

# -- wood: one set of tones; floors and furniture each add their own darkest (and furniture a pale) tone
_WOOD_TONES: list[RGB] = [(0.62, 0.42, 0.24), (0.74, 0.56, 0.36), (0.47, 0.31, 0.18), (0.82, 0.68, 0.48)]
FLOOR_WOODS: list[RGB] = _WOOD_TONES + [(0.36, 0.24, 0.15)]
FURNITURE_WOODS: list[RGB] = _WOOD_TONES + [(0.33, 0.22, 0.14), (0.90, 0.84, 0.72)]

# -- surfaces (materials.py)
PAINTS: list[RGB] = [
    (0.93, 0.92, 0.88), (0.95, 0.95, 0.95), (0.90, 0.86, 0.78), (0.82, 0.87, 0.90), (0.86, 0.90, 0.82),
    (0.93, 0.85, 0.80), (0.80, 0.80, 0.84), (0.96, 0.91, 0.75), (0.74, 0.82, 0.78), (0.88, 0.78, 0.80),
]
TILES: list[RGB] = [(0.90, 0.90, 0.88), (0.75, 0.78, 0.80), (0.55, 0.57, 0.60), (0.86, 0.80, 0.70), (0.35, 0.42, 0.50)]
CARPETS: list[RGB] = [(0.55, 0.50, 0.45), (0.40, 0.45, 0.55), (0.60, 0.35, 0.30), (0.45, 0.52, 0.42), (0.70, 0.66, 0.58)]

# -- furniture (furniture.py)
FABRICS: list[RGB] = [
    (0.35, 0.38, 0.45), (0.55, 0.55, 0.55), (0.25, 0.35, 0.55), (0.55, 0.25, 0.22), (0.72, 0.66, 0.55),
    (0.30, 0.45, 0.35), (0.20, 0.20, 0.22), (0.60, 0.48, 0.35), (0.45, 0.30, 0.45),
]
BEDDING: list[RGB] = [(0.92, 0.92, 0.95), (0.70, 0.80, 0.90), (0.85, 0.75, 0.65), (0.60, 0.70, 0.60), (0.85, 0.60, 0.60), (0.50, 0.55, 0.70)]
PAINTED: list[RGB] = [(0.95, 0.95, 0.95), (0.20, 0.22, 0.25), (0.60, 0.65, 0.70), (0.80, 0.75, 0.65), (0.35, 0.45, 0.40), (0.55, 0.35, 0.30)]
CERAMIC: RGB = (0.96, 0.96, 0.96)
METAL: RGB = (0.72, 0.73, 0.75)
DARK: RGB = (0.08, 0.08, 0.09)
STONES: list[RGB] = [(0.85, 0.85, 0.82), (0.25, 0.25, 0.27), (0.70, 0.62, 0.52), (0.55, 0.55, 0.58)]
GREENS: list[RGB] = [(0.20, 0.50, 0.18), (0.28, 0.58, 0.25), (0.15, 0.40, 0.20), (0.35, 0.55, 0.20)]
POTS: list[RGB] = [(0.70, 0.38, 0.22), (0.92, 0.92, 0.90), (0.30, 0.30, 0.32), (0.55, 0.45, 0.35)]
BOOKS: list[RGB] = [(0.6, 0.1, 0.1), (0.1, 0.3, 0.6), (0.1, 0.5, 0.2), (0.8, 0.7, 0.2), (0.3, 0.2, 0.4), (0.85, 0.85, 0.8), (0.2, 0.2, 0.2)]

# -- decoration (decor.py)
GLASS: RGBA = (0.72, 0.86, 0.97, 1.0)
FRAMES: list[RGB] = [(0.95, 0.95, 0.95), (0.45, 0.30, 0.18), (0.15, 0.15, 0.15), (0.75, 0.6, 0.3)]
ART: list[RGB] = [
    (0.85, 0.30, 0.25), (0.20, 0.45, 0.70), (0.95, 0.80, 0.30), (0.30, 0.60, 0.40), (0.55, 0.35, 0.60),
    (0.95, 0.60, 0.40), (0.15, 0.20, 0.35), (0.85, 0.85, 0.80), (0.40, 0.70, 0.75),
]
RUGS: list[RGB] = [(0.60, 0.20, 0.20), (0.25, 0.30, 0.50), (0.75, 0.70, 0.60), (0.35, 0.45, 0.35), (0.50, 0.40, 0.55), (0.80, 0.55, 0.35)]


def rgba(c) -> RGBA:
    """An opaque RGBA of an RGB colour."""
    return (float(c[0]), float(c[1]), float(c[2]), 1.0)


def jitter(rng: np.random.Generator, c, s: float = 0.04) -> RGB:
    """`c` with each channel moved by up to +-`s` (one uniform draw per channel), clipped to [0, 1]."""
    return tuple(float(np.clip(v + rng.uniform(-s, s), 0.0, 1.0)) for v in c)


def pick(rng: np.random.Generator, palette, s: float = 0.04) -> RGBA:
    """A jittered, opaque colour drawn from `palette` (one integer draw, then the jitter's)."""
    return jitter(rng, palette[rng.integers(len(palette))], s) + (1.0,)
