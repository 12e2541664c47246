"""The walkable grid of a mesh, by ray casting: habitat's recast settings, on a height field.

1. **Columns.** One vertical ray per grid cell centre, cast down from above the mesh and restarted below
   every hit, collects each column's surfaces (up to ``MAX_LAYERS``).
2. **Spans.** A surface is a walkable span where it faces up (by its winding) with a slope of at most
   ``max_slope_deg`` and the next surface above it is at least ``height_m`` away (the agent's clearance).
3. **Floors.** Spans in side-by-side cells join where their heights differ by at most ``max_step_m``
   (scipy's connected components on that graph), so a floor, a ramp or a low step is one piece, and a
   table top or a bed is an island. Pieces of at least ``MIN_FLOOR_FRACTION`` of the largest one are
   floors; pieces at a storey's height join it, pieces less than ``STOREY_GAP_M`` above or below one are
   furniture (:func:`find_storeys`); storeys are numbered from the lowest (``scene.floor``).
4. **Walls.** Vertical surfaces do not show in a height field, so short horizontal rays between
   neighbouring cell centres, at heights from ``max_step_m`` to ``height_m`` above the floor, find them:
   a ray that enters a surface blocks the cell it goes to, one that leaves a surface the cell it came from
   (for closed solids: exactly the cells whose centres lie inside).
5. **Erosion.** As :meth:`NavGrid.build` does: a cell is navigable when it is farther than the agent
   radius from every blocked cell.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np
from scipy import ndimage
from scipy.sparse import coo_matrix
from scipy.sparse.csgraph import connected_components

from pixnav_cli.errors import InputError
from pixnav_cli.sim.navgrid import NavGrid
from pixnav_cli.sim.scan.raycast import RayCaster

MAX_LAYERS = 24
MIN_FLOOR_FRACTION = 0.1
MIN_JOIN_M2 = 0.5
STOREY_GAP_M = 1.0
_EPS = 1e-4
_WALL_RAY_SPACING_M = 0.1


@dataclass(frozen=True)
class GridSettings:
    cell_m: float
    radius_m: float
    height_m: float = 1.2  # clearance the agent needs above a walkable span
    max_step_m: float = 0.2
    max_slope_deg: float = 45.0

    @classmethod
    def from_config(cls, cfg) -> GridSettings:
        return cls(cfg.scene.grid_cell_m, cfg.agent.radius_m, cfg.agent.height_m, cfg.agent.max_step_m,
                   cfg.agent.max_slope_deg)


@dataclass
class Storey:
    """One floor of a scan: the median height of its walkable spans (m) and its area (m^2)."""

    height_m: float
    area_m2: float


@dataclass
class Columns:
    """Every column's surfaces, lowest first: heights (L, H, W) (nan where a column has fewer), and
    whether each is a walkable span."""

    z: np.ndarray
    walkable: np.ndarray
    origin: np.ndarray
    cell_m: float


def cast_columns(caster: RayCaster, origin: np.ndarray, shape: tuple[int, int], cell_m: float,
                 top_z: float, s: GridSettings) -> Columns:
    H, W = shape
    xs = origin[0] + (np.arange(W) + 0.5) * cell_m
    ys = origin[1] + (np.arange(H) + 0.5) * cell_m
    gx, gy = np.meshgrid(xs, ys)
    n = H * W
    z_hit = np.full((MAX_LAYERS, n), np.nan, np.float32)
    up = np.zeros((MAX_LAYERS, n), bool)
    o = np.column_stack([gx.ravel(), gy.ravel(), np.full(n, top_z)]).astype(np.float32)
    d = np.tile(np.array([0, 0, -1], np.float32), (n, 1))
    active = np.arange(n)
    min_nz = math.cos(math.radians(s.max_slope_deg))
    for k in range(MAX_LAYERS):
        t, face, _, _ = caster.hits(o[active], d[active])
        ok = face >= 0
        active, t, face = active[ok], t[ok], face[ok]
        if not len(active):
            break
        zk = o[active, 2] - t
        z_hit[k, active] = zk
        up[k, active] = caster.face_normals(face)[:, 2] >= min_nz
        o[active, 2] = zk - _EPS
    # layer k holds the k-th surface from the top; flip so index 0 is the lowest
    count = np.sum(~np.isnan(z_hit), axis=0)
    idx = np.clip(count[None, :] - 1 - np.arange(MAX_LAYERS)[:, None], 0, MAX_LAYERS - 1)
    z = np.take_along_axis(z_hit, idx, 0)
    u = np.take_along_axis(up, idx, 0)
    valid = np.arange(MAX_LAYERS)[:, None] < count[None, :]
    z[~valid] = np.nan
    u &= valid
    above = np.full_like(z, np.inf)
    above[:-1] = np.where(valid[1:], z[1:], np.inf)
    walkable = u & (above - z >= s.height_m)
    keep = int(count.max()) if n else 0
    return Columns(z[:keep].reshape(keep, H, W), walkable[:keep].reshape(keep, H, W), origin, cell_m)


def span_components(cols: Columns, max_step_m: float) -> tuple[np.ndarray, int]:
    """Label (L, H, W) walkable spans: neighbouring spans within `max_step_m` share a label; -1 = none."""
    L, H, W = cols.z.shape
    node = np.full(cols.z.shape, -1, np.int64)
    node[cols.walkable] = np.arange(int(cols.walkable.sum()))
    rows, cols_ = [], []
    for dy, dx in ((0, 1), (1, 0)):
        a = node[:, : H - dy, : W - dx]
        b = node[:, dy:, dx:]
        za = cols.z[:, : H - dy, : W - dx]
        zb = cols.z[:, dy:, dx:]
        for la in range(L):
            for lb in range(L):
                m = (a[la] >= 0) & (b[lb] >= 0) & (np.abs(za[la] - zb[lb]) <= max_step_m)
                rows.append(a[la][m])
                cols_.append(b[lb][m])
    n = int(cols.walkable.sum())
    r = np.concatenate(rows) if rows else np.zeros(0, np.int64)
    c = np.concatenate(cols_) if cols_ else np.zeros(0, np.int64)
    graph = coo_matrix((np.ones(len(r), np.int8), (r, c)), shape=(n, n))
    k, labels = connected_components(graph, directed=False)
    out = np.full(cols.z.shape, -1, np.int64)
    out[cols.walkable] = labels
    return out, k


def find_storeys(cols: Columns, labels: np.ndarray, k: int, max_step_m: float) -> tuple[list[Storey], list[list[int]]]:
    """Storeys, lowest first, and the span pieces each is made of.

    Pieces are taken largest first. A piece within `max_step_m` of a storey's height (a room behind a high
    threshold) joins it when it has at least ``MIN_JOIN_M2``; one farther than ``STOREY_GAP_M`` from every
    storey starts a new storey when it has at least ``MIN_FLOOR_FRACTION`` of the largest piece's area; the
    rest (beds, tables, counters: raised, but less than a storey up) are furniture, not floor."""
    if k == 0:
        return [], []
    lab = labels[labels >= 0]
    area = np.bincount(lab, minlength=k) * cols.cell_m**2
    storeys: list[Storey] = []
    members: list[list[int]] = []
    for c in np.argsort(-area, kind="stable"):
        if area[c] < MIN_JOIN_M2:
            break
        h = float(np.median(cols.z[labels == c]))
        gaps = [abs(h - st.height_m) for st in storeys]
        near = int(np.argmin(gaps)) if gaps else -1
        if near >= 0 and gaps[near] <= max_step_m:
            storeys[near].area_m2 += float(area[c])
            members[near].append(int(c))
        elif (not gaps or min(gaps) > STOREY_GAP_M) and area[c] >= MIN_FLOOR_FRACTION * area.max():
            storeys.append(Storey(h, float(area[c])))
            members.append([int(c)])
    order = np.argsort([st.height_m for st in storeys])
    return [storeys[i] for i in order], [members[i] for i in order]


def _wall_cells(caster: RayCaster, floor_z: np.ndarray, origin, cell_m: float, s: GridSettings) -> np.ndarray:
    """(H, W) bool: cells a vertical surface blocks, found by rays between neighbouring cell centres."""
    H, W = floor_z.shape
    blocked = np.zeros((H, W), bool)
    ii, jj = np.nonzero(~np.isnan(floor_z))
    if not len(ii):
        return blocked
    lo = s.max_step_m + 0.02
    levels = np.arange(lo, s.height_m, _WALL_RAY_SPACING_M)
    levels = np.append(levels, s.height_m - 0.02)
    xy = origin + (np.column_stack([jj, ii]) + 0.5) * cell_m
    for dj, di in ((1, 0), (-1, 0), (0, 1), (0, -1)):
        d = np.array([dj, di, 0.0], np.float32)
        for h in levels:
            o = np.column_stack([xy, floor_z[ii, jj] + h]).astype(np.float32)
            t, face, _, _ = caster.hits(o, np.broadcast_to(d, o.shape), cell_m)
            hit = face >= 0
            if not hit.any():
                continue
            entering = caster.face_normals(face[hit]) @ d < 0
            ti, tj = ii[hit] + di, jj[hit] + dj
            far = entering & (ti >= 0) & (ti < H) & (tj >= 0) & (tj < W)
            blocked[ti[far], tj[far]] = True
            blocked[ii[hit][~entering], jj[hit][~entering]] = True
    return blocked


@dataclass
class MeshGrid:
    navgrid: NavGrid
    floor_z: np.ndarray  # (H, W) float32, the chosen storey's floor height per cell (nan: no floor)
    storeys: list[Storey]
    storey: int


def build_mesh_grid(caster: RayCaster, s: GridSettings, storey: int = 0,
                    bounds: tuple[np.ndarray, np.ndarray] | None = None) -> MeshGrid:
    """The nav grid of storey `storey` (0 = lowest) of the mesh under `caster`."""
    lo, hi = bounds if bounds is not None else caster.mesh.bounds
    cell = s.cell_m
    origin = np.array([lo[0] - cell, lo[1] - cell], float)
    W = int(np.ceil((hi[0] - lo[0]) / cell)) + 2
    H = int(np.ceil((hi[1] - lo[1]) / cell)) + 2
    if H * W > 40_000_000:
        raise InputError(f"the scan spans {hi[0] - lo[0]:.0f} x {hi[1] - lo[1]:.0f} m: at scene.grid_cell_m={cell} "
                         "that grid is too large; raise --set scene.grid_cell_m or crop the scan")
    cols = cast_columns(caster, origin, (H, W), cell, float(hi[2]) + 1.0, s)
    labels, k = span_components(cols, s.max_step_m)
    storeys, members = find_storeys(cols, labels, k, s.max_step_m)
    if not storeys:
        raise InputError("no walkable floor found in the scan (no upward surface with room above it): check that "
                         "the scan's up axis is right (scene.up_axis) and that its faces wind counter-clockwise")
    if not 0 <= storey < len(storeys):
        raise InputError(f"scene.floor={storey} but the scan has {len(storeys)} floor(s) "
                         f"(at {', '.join(f'{st.height_m:.2f} m' for st in storeys)}): use 0 to {len(storeys) - 1}")
    mine = np.isin(labels, members[storey])
    floor_z = np.where(mine, cols.z, np.inf).min(axis=0)
    floor_z = np.where(np.isfinite(floor_z), floor_z, np.nan).astype(np.float32)
    blocked = np.isnan(floor_z) | _wall_cells(caster, floor_z, origin, cell, s)
    clearance = ndimage.distance_transform_edt(~blocked) * cell
    return MeshGrid(NavGrid(clearance > s.radius_m, origin, cell, s.radius_m), floor_z, storeys, storey)
