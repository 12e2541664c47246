"""Procedural, tileable surface textures (wood, tile, carpet, paint, stripes) as small numpy images.

Each texture is a pure function of its :class:`~pixnav_cli.sim.elements.Material`; it is written once as a PNG
into a cache folder (``$PIXNAV_CACHE_DIR/textures`` or the system temp dir) for ``pybullet.loadTexture``.
One texture image covers :func:`period_m` metres of surface in each direction and repeats.
"""

from __future__ import annotations

import hashlib
import os
import tempfile
from pathlib import Path

import numpy as np
from scipy import ndimage

from pixnav_cli.sim.elements import Material

SIZE = 128  # texture side, pixels


def period_m(m: Material) -> float:
    """Metres of surface one texture image spans."""
    return {"tile": 4 * m.scale_m, "stripes": 4 * m.scale_m}.get(m.kind, m.scale_m)


def _noise(rng, shape, sigma) -> np.ndarray:
    """Tileable smooth noise, zero mean, unit std."""
    n = ndimage.gaussian_filter(rng.standard_normal(shape), sigma, mode="wrap")
    return (n - n.mean()) / (n.std() + 1e-9)


def _mix(c1, c2, t) -> np.ndarray:
    c1, c2 = np.asarray(c1, float), np.asarray(c2, float)
    return c1 + (c2 - c1) * t[..., None]


def _wood(m: Material, rng) -> np.ndarray:
    n_planks = 8
    v = np.arange(SIZE)
    plank = v * n_planks // SIZE  # (SIZE,) plank index per row
    img = np.zeros((SIZE, SIZE, 3))
    grain = _noise(rng, (SIZE, SIZE), (0.6, 12.0))
    for k in range(n_planks):
        rows = plank == k
        tone = rng.uniform(-0.12, 0.12)
        base = np.clip(np.asarray(m.color) * (1 + tone), 0, 1)
        t = np.clip(0.5 + 0.35 * grain[rows], 0, 1)
        img[rows] = _mix(base, np.asarray(m.color2), t * 0.6)
        seam = int(rng.integers(SIZE))  # plank end joints, staggered
        img[rows, seam] *= 0.7
    img[(v % (SIZE // n_planks)) == 0] *= 0.6  # gaps between planks
    return img


def _tile(m: Material, rng) -> np.ndarray:
    n = 4
    step = SIZE // n
    img = np.zeros((SIZE, SIZE, 3))
    speck = _noise(rng, (SIZE, SIZE), 1.0)
    for i in range(n):
        for j in range(n):
            tone = rng.uniform(-0.06, 0.06)
            img[i * step : (i + 1) * step, j * step : (j + 1) * step] = np.asarray(m.color) * (1 + tone)
    img *= (1 + 0.03 * speck)[..., None]
    g = max(1, SIZE // 64)
    grout = np.zeros((SIZE, SIZE), bool)
    for k in range(n):
        grout[k * step : k * step + g, :] = True
        grout[:, k * step : k * step + g] = True
    img[grout] = m.color2
    return img


def _carpet(m: Material, rng) -> np.ndarray:
    fine = _noise(rng, (SIZE, SIZE), 0.7)
    coarse = _noise(rng, (SIZE, SIZE), 8.0)
    t = np.clip(0.5 + 0.25 * fine + 0.2 * coarse, 0, 1)
    return _mix(m.color, m.color2, t)


def _paint(m: Material, rng) -> np.ndarray:
    t = np.clip(0.5 + 0.5 * _noise(rng, (SIZE, SIZE), 10.0), 0, 1)
    return _mix(m.color, m.color2, t)


def _stripes(m: Material, rng) -> np.ndarray:
    u = np.arange(SIZE)
    band = ((u * 8 // SIZE) % 2).astype(float)  # 8 vertical bands
    img = _mix(m.color, m.color2, np.broadcast_to(band[None, :], (SIZE, SIZE)))
    return img * (1 + 0.01 * _noise(rng, (SIZE, SIZE), 4.0))[..., None]


_KINDS = {"wood": _wood, "tile": _tile, "carpet": _carpet, "paint": _paint, "stripes": _stripes}


def texture_image(m: Material) -> np.ndarray:
    """(SIZE, SIZE, 3) uint8 RGB texture of a material; row index = v, column index = u."""
    rng = np.random.default_rng(m.seed)
    img = _KINDS[m.kind](m, rng)
    return (np.clip(img, 0, 1) * 255).round().astype(np.uint8)


def cache_dir() -> Path:
    root = os.environ.get("PIXNAV_CACHE_DIR")
    base = Path(root) if root else Path(tempfile.gettempdir()) / f"pixnav-cache-{os.getuid() if hasattr(os, 'getuid') else 0}"
    d = base / "textures"
    d.mkdir(parents=True, exist_ok=True)
    return d


def texture_file(m: Material) -> Path:
    """Path of the material's PNG, written (atomically) the first time it is asked for."""
    import cv2

    key = hashlib.sha1(repr((m.kind, m.color, m.color2, m.scale_m, m.seed, SIZE)).encode()).hexdigest()[:16]
    path = cache_dir() / f"{m.kind}-{key}.png"
    if not path.exists():
        tmp = path.with_suffix(f".{os.getpid()}.tmp.png")
        cv2.imwrite(str(tmp), texture_image(m)[:, :, ::-1])
        os.replace(tmp, path)
    return path
