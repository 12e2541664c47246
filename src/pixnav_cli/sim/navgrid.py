"""Occupancy grid of a house's floor, geodesic distances and shortest paths.

Cells are ``cell_m`` squares; cell ``(i, j)`` (row i along +y, column j along +x) has its centre at
``origin + ((j + 0.5) * cell_m, (i + 0.5) * cell_m)``. A cell is navigable when the agent's centre may be
there: inside a room, and farther than the agent radius from every wall and every object footprint.

Geodesic distances run Dijkstra (scipy.sparse.csgraph) on the 16-connected graph of navigable cells
(the 8 king moves plus the 8 knight moves), which keeps the error against the true Euclidean length
under 3 % in any direction, against 8 % for 8 neighbours. Measured against scikit-fmm's fast marching on
house-sized grids it was as fast and needs no extra dependency (see docs/simulator.md).
"""

from __future__ import annotations

from collections import OrderedDict

import numpy as np
from scipy import ndimage
from scipy.sparse import coo_matrix
from scipy.sparse.csgraph import dijkstra

from pixnav_cli.sim.house import House

OBSTACLE_MAX_Z = 1.2  # object parts starting above this height (wall cabinets, lintels) do not block (agent.height_m)
_MOVES = [(0, 1), (1, 0), (1, 1), (1, -1), (1, 2), (2, 1), (2, -1), (1, -2)]
_CACHE = 8


class NavGrid:
    def __init__(self, free: np.ndarray, origin: np.ndarray, cell_m: float, radius_m: float):
        self.free = free  # (H, W) bool, navigable cells
        self.origin = np.asarray(origin, float)  # world xy of the grid's corner (cell (0, 0)'s lower-left)
        self.cell_m = float(cell_m)
        self.radius_m = float(radius_m)
        labels, n = ndimage.label(free, structure=np.ones((3, 3)))
        self.components = labels  # (H, W) int, 0 = blocked
        sizes = np.bincount(labels.ravel(), minlength=n + 1)
        sizes[0] = 0
        self.largest = labels == int(np.argmax(sizes)) if n else np.zeros_like(free)
        self._graph = None
        self._index = None
        self._fields: OrderedDict[tuple[int, int], tuple[np.ndarray, np.ndarray | None, float]] = OrderedDict()

    # ------------------------------------------------------------------------------------- building
    @classmethod
    def build(cls, house: House, radius_m: float, cell_m: float, height_m: float = OBSTACLE_MAX_Z,
              decor_step_m: float | None = None) -> NavGrid:
        """Rasterise rooms, walls and object footprints (parts starting below `height_m`, the agent's
        clearance), then inflate obstacles by `radius_m`.

        Decoration never blocks by default, as every store and result so far was made. With `decor_step_m`
        its parts between that height and `height_m` block too: window sills (0.76-0.96 m, 0.14 m deep) are
        what a grid built from the house's mesh sees and this one does not (docs/scans.md)."""
        xmin, ymin, xmax, ymax = house.bounds
        origin = np.array([xmin - cell_m, ymin - cell_m])
        W = int(np.ceil((xmax - xmin) / cell_m)) + 2
        H = int(np.ceil((ymax - ymin) / cell_m)) + 2
        xs = origin[0] + (np.arange(W) + 0.5) * cell_m
        ys = origin[1] + (np.arange(H) + 0.5) * cell_m
        floor = np.zeros((H, W), bool)
        blocked = np.zeros((H, W), bool)

        def span(a0, a1, coords):
            return slice(int(np.searchsorted(coords, a0)), int(np.searchsorted(coords, a1, side="right")))

        for r in house.rooms:
            floor[span(r.y0, r.y1, ys), span(r.x0, r.x1, xs)] = True
        for w in house.walls:
            if w.z0 < height_m:
                blocked[span(w.y0, w.y1, ys), span(w.x0, w.x1, xs)] = True
        parts = [p for o in house.objects if o.bbox_min[2] < height_m for p in o.parts]
        if decor_step_m is not None:
            parts += [p for d in house.decor for p in d.parts if p.center[2] + p.size[2] > decor_step_m]
        for p in parts:
            if p.center[2] - p.size[2] >= height_m:
                continue
            lo, hi = _part_footprint(p)
            blocked[span(lo[1], hi[1], ys), span(lo[0], hi[0], xs)] = True
        blocked |= ~floor
        clearance = ndimage.distance_transform_edt(~blocked) * cell_m
        return cls(clearance > radius_m, origin, cell_m, radius_m)

    # ------------------------------------------------------------------------------------ coordinates
    @property
    def shape(self) -> tuple[int, int]:
        return self.free.shape

    def to_cell(self, xy) -> np.ndarray:
        """World xy (2,) or (N, 2) to integer (row, col) cells (not clipped to the grid)."""
        xy = np.asarray(xy, float)
        ij = np.floor((xy - self.origin) / self.cell_m).astype(int)[..., ::-1]
        return ij

    def to_world(self, ij) -> np.ndarray:
        """(row, col) cells (2,) or (N, 2) to the world xy of their centres."""
        ij = np.asarray(ij, float)
        return self.origin + (ij[..., ::-1] + 0.5) * self.cell_m

    def _inside(self, ij: np.ndarray) -> np.ndarray:
        H, W = self.free.shape
        return (ij[..., 0] >= 0) & (ij[..., 0] < H) & (ij[..., 1] >= 0) & (ij[..., 1] < W)

    def is_navigable(self, xy) -> bool | np.ndarray:
        """Whether the agent's centre may stand at xy; (N, 2) input gives an (N,) bool array."""
        ij = np.atleast_2d(self.to_cell(xy))
        ok = self._inside(ij)
        out = np.zeros(len(ij), bool)
        out[ok] = self.free[ij[ok, 0], ij[ok, 1]]
        return bool(out[0]) if np.ndim(xy) == 1 else out

    def nearest_navigable(self, xy, max_dist_m: float | None = None) -> np.ndarray | None:
        """The navigable cell centre nearest to xy (xy itself if navigable), None if none within max_dist_m."""
        p, found = self.nearest_navigable_many(np.asarray(xy, float)[None], max_dist_m)
        return p[0] if found[0] else None

    def nearest_navigable_many(self, xy, max_dist_m: float | None = None) -> tuple[np.ndarray, np.ndarray]:
        """`nearest_navigable` of each point of (N, 2) `xy` at once: (points (N, 2), found (N,) bool);
        rows not found are nan."""
        xy = np.asarray(xy, float).reshape(-1, 2)
        out = np.full_like(xy, np.nan)
        nav = self.is_navigable(xy)
        out[nav] = xy[nav]
        rest = np.flatnonzero(~nav)
        if len(rest):
            if not hasattr(self, "_nearest_idx"):
                _, idx = ndimage.distance_transform_edt(~self.free, return_indices=True)
                self._nearest_idx = idx
            ij = np.clip(self.to_cell(xy[rest]), 0, np.array(self.free.shape) - 1)
            cells = self._nearest_idx[:, ij[:, 0], ij[:, 1]].T  # (M, 2)
            ok = self.free[cells[:, 0], cells[:, 1]]
            p = self.to_world(cells)
            if max_dist_m is not None:
                ok &= np.linalg.norm(p - xy[rest], axis=1) <= max_dist_m
            out[rest[ok]] = p[ok]
        return out, ~np.isnan(out[:, 0])

    def segment_free(self, a, b) -> bool:
        """Whether every point of the straight segment a-b is navigable (sampled every cell / 4)."""
        return bool(self.segments_free(a, np.asarray(b, float)[None])[0])

    def segments_free(self, a, bs) -> np.ndarray:
        """`segment_free(a, b)` for each row b of (K, 2) `bs`, in one pass: (K,) bool."""
        a, bs = np.asarray(a, float), np.asarray(bs, float).reshape(-1, 2)
        ns = np.maximum(2, np.ceil(np.linalg.norm(bs - a, axis=1) / (self.cell_m / 4)).astype(int) + 1)
        out = np.empty(len(bs), bool)
        for n in np.unique(ns):  # segments with the same sample count share one linspace
            rows = np.flatnonzero(ns == n)
            pts = a + np.linspace(0.0, 1.0, n)[None, :, None] * (bs[rows] - a)[:, None, :]  # (R, n, 2)
            out[rows] = self.is_navigable(pts.reshape(-1, 2)).reshape(len(rows), n).all(axis=1)
        return out

    # ------------------------------------------------------------------------------------- distances
    def _build_graph(self) -> None:
        H, W = self.free.shape
        index = -np.ones((H, W), int)
        ys, xs = np.nonzero(self.free)
        index[ys, xs] = np.arange(len(ys))
        rows, cols, wts = [], [], []
        for dy, dx in _MOVES:
            y2, x2 = ys + dy, xs + dx
            ok = (y2 >= 0) & (y2 < H) & (x2 >= 0) & (x2 < W)
            ok[ok] = self.free[y2[ok], x2[ok]]
            if abs(dy) + abs(dx) == 3:  # a knight move also needs the two cells it passes over
                ok &= self._knight_clear(ys, xs, dy, dx)
            elif dy and dx:  # no cutting corners on diagonals
                ok &= self.free[np.clip(ys + dy, 0, H - 1), xs] & self.free[ys, np.clip(xs + dx, 0, W - 1)]
            rows.append(index[ys[ok], xs[ok]])
            cols.append(index[y2[ok], x2[ok]])
            wts.append(np.full(int(ok.sum()), np.hypot(dy, dx) * self.cell_m))
        n = len(ys)
        half = coo_matrix((np.concatenate(wts), (np.concatenate(rows), np.concatenate(cols))), shape=(n, n)).tocsr()
        # _MOVES holds one direction of each edge; storing both lets Dijkstra run directed, which spares scipy
        # a transpose of the graph on every call (about 20 % of a field; the distances are the same)
        self._graph = (half + half.T).tocsr()
        self._index = index
        self._cells = np.stack([ys, xs], 1)

    def _knight_clear(self, ys, xs, dy, dx) -> np.ndarray:
        """Both cells a knight move (dy, dx) sweeps through are free."""
        H, W = self.free.shape
        if abs(dx) == 2:  # passes (0, sign dx) and (dy, sign dx)
            sx = int(np.sign(dx))
            a = self.free[np.clip(ys, 0, H - 1), np.clip(xs + sx, 0, W - 1)]
            b = self.free[np.clip(ys + dy, 0, H - 1), np.clip(xs + sx, 0, W - 1)]
        else:  # |dy| == 2: passes (sign dy, 0) and (sign dy, dx)
            sy = int(np.sign(dy))
            a = self.free[np.clip(ys + sy, 0, H - 1), np.clip(xs, 0, W - 1)]
            b = self.free[np.clip(ys + sy, 0, H - 1), np.clip(xs + dx, 0, W - 1)]
        return a & b

    def _field(self, goal_cell: tuple[int, int], limit_m: float = np.inf, parents: bool = False) -> tuple[np.ndarray, np.ndarray | None]:
        """(distance (H, W) metres, predecessor (H, W) flat cell index or -1, or None unless `parents`) from a
        navigable cell. Dijkstra stops at `limit_m`: cells farther read inf; every value up to it is exact
        (the same as an unbounded run: a longer path cannot improve a shorter one)."""
        hit = self._fields.get(goal_cell)
        if hit is not None and hit[2] >= limit_m and (hit[1] is not None or not parents):
            self._fields.move_to_end(goal_cell)
            return hit[0], hit[1]
        if self._graph is None:
            self._build_graph()
        src = self._index[goal_cell]
        out = dijkstra(self._graph, directed=True, indices=src, return_predecessors=parents, limit=limit_m)
        dist, pred = out if parents else (out, None)
        H, W = self.free.shape
        field = np.full((H, W), np.inf)
        field[self._cells[:, 0], self._cells[:, 1]] = dist
        parent = None
        if parents:
            parent = np.full((H, W), -1, np.int64)
            ok = pred >= 0
            parent[self._cells[ok, 0], self._cells[ok, 1]] = self._cells[pred[ok], 0] * W + self._cells[pred[ok], 1]
        self._fields[goal_cell] = (field, parent, limit_m)
        self._fields.move_to_end(goal_cell)
        if len(self._fields) > _CACHE:
            self._fields.popitem(last=False)
        return field, parent

    def _snap(self, xy) -> tuple[np.ndarray, tuple[int, int], float] | None:
        p = self.nearest_navigable(xy)
        if p is None:
            return None
        ij = self.to_cell(p)
        return p, (int(ij[0]), int(ij[1])), float(np.linalg.norm(np.asarray(xy, float) - p))

    def distance_field(self, goal_xy, limit_m: float | None = None) -> np.ndarray:
        """(H, W) geodesic distance in metres from every cell centre to goal_xy; inf where unreachable.

        A goal off the navigable area is first moved to its nearest navigable cell (that offset is added).
        With `limit_m`, Dijkstra stops there (faster on a large house): every value up to `limit_m` is exact,
        cells farther may read inf. The last few fields are cached, so repeated calls for one goal are cheap;
        do not modify the result."""
        s = self._snap(goal_xy)
        if s is None:
            return np.full(self.free.shape, np.inf)
        goal, cell, off = s
        field, _ = self._field(cell, np.inf if limit_m is None else float(limit_m))
        center = self.to_world(cell)
        return field + off + float(np.linalg.norm(goal - center))

    def geodesic(self, a, b, limit_m: float | None = None) -> float:
        """Shortest walkable distance a -> b in metres (inf if unreachable); never below the straight line.
        With `limit_m`, Dijkstra from b stops there: a path longer than about that reads inf."""
        sa, sb = self._snap(a), self._snap(b)
        if sa is None or sb is None:
            return float("inf")
        (pa, ca, oa), (pb, cb, ob) = sa, sb
        if ca == cb:
            return float(np.linalg.norm(np.asarray(a, float) - np.asarray(b, float)))
        field, _ = self._field(cb, np.inf if limit_m is None else float(limit_m))
        d = field[ca]
        if not np.isfinite(d):
            return float("inf")
        da = np.linalg.norm(pa - self.to_world(ca))
        db = np.linalg.norm(pb - self.to_world(cb))
        return float(max(oa + da + d + db + ob, np.linalg.norm(np.asarray(a, float) - np.asarray(b, float))))

    def shortest_path(self, a, b) -> np.ndarray:
        """(K, 2) waypoints from a (snapped to the grid) to b: the Dijkstra cell path, shortened so that
        consecutive waypoints see each other on the grid. Empty (0, 2) if b is unreachable from a."""
        sa, sb = self._snap(a), self._snap(b)
        if sa is None or sb is None:
            return np.zeros((0, 2))
        (pa, ca, _), (pb, cb, _) = sa, sb
        if ca == cb:
            return np.stack([pa, pb])
        field, parent = self._field(cb, parents=True)
        if not np.isfinite(field[ca]):
            return np.zeros((0, 2))
        W = self.free.shape[1]
        cells = [ca]
        k = ca[0] * W + ca[1]
        goal_k = cb[0] * W + cb[1]
        while k != goal_k:
            k = int(parent.flat[k])
            cells.append((k // W, k % W))
        pts = np.vstack([pa, self.to_world(np.array(cells[1:-1])).reshape(-1, 2), pb])
        return self._smooth(pts)

    def _smooth(self, pts: np.ndarray) -> np.ndarray:
        """Greedy string pulling: keep a waypoint only where the straight line to a later one is blocked."""
        out = [pts[0]]
        anchor, j = 0, 1
        while j < len(pts) - 1:
            if not self.segment_free(pts[anchor], pts[j + 1]):
                out.append(pts[j])
                anchor = j
            j += 1
        out.append(pts[-1])
        return np.array(out)

    # --------------------------------------------------------------------------------------- sampling
    def sample(self, rng: np.random.Generator) -> np.ndarray:
        """A uniform random navigable point of the largest connected component."""
        if not hasattr(self, "_largest_cells"):
            self._largest_cells = np.argwhere(self.largest)
        cell = self._largest_cells[rng.integers(len(self._largest_cells))]
        return self.to_world(cell) + rng.uniform(-0.5, 0.5, 2) * self.cell_m * 0.98

    def in_largest(self, xy) -> bool:
        ij = self.to_cell(xy)
        return bool(self._inside(ij) and self.largest[ij[0], ij[1]])


def _part_footprint(p) -> tuple[np.ndarray, np.ndarray]:
    c = np.array(p.center[:2])
    if p.shape == "box":
        cs, sn = abs(np.cos(p.yaw)), abs(np.sin(p.yaw))
        ex = np.array([cs * p.size[0] + sn * p.size[1], sn * p.size[0] + cs * p.size[1]])
    else:
        ex = np.array(p.size[:2])
    return c - ex, c + ex
