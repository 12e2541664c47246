"""Navigation metrics: success, SPL, DTG, and their confidence intervals.

SPL follows Anderson et al. (2018): ``S * l / max(l, p)`` with ``l`` the start-to-goal geodesic and ``p``
the path the agent actually walked. SR gets a Wilson score interval (sound at 0 % and 100 %, unlike the
normal approximation); SPL and DTG get a percentile bootstrap interval on the mean (2000 resamples, fixed
seed), which respects SPL's [0, 1] range where a t interval would not.
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from dataclasses import asdict, dataclass

import numpy as np

Z95 = 1.959963984540054


def spl(success: bool, shortest_m: float, walked_m: float) -> float:
    """Success weighted by path length for one episode."""
    if not success:
        return 0.0
    if shortest_m <= 0.0:
        return 1.0
    return float(shortest_m / max(shortest_m, walked_m))


def path_length(xy: np.ndarray) -> float:
    """Length of a polyline of positions (K, 2), metres."""
    xy = np.asarray(xy, dtype=np.float64)
    if len(xy) < 2:
        return 0.0
    return float(np.linalg.norm(np.diff(xy, axis=0), axis=1).sum())


def wilson_interval(successes: int, n: int, z: float = Z95) -> tuple[float, float]:
    """Wilson score interval for a binomial proportion; (0, 1) for n = 0."""
    if n <= 0:
        return 0.0, 1.0
    p = successes / n
    denom = 1.0 + z * z / n
    centre = (p + z * z / (2 * n)) / denom
    half = z * math.sqrt(p * (1 - p) / n + z * z / (4 * n * n)) / denom
    lo = 0.0 if successes == 0 else max(0.0, centre - half)  # exact bounds at 0 % and 100 %
    hi = 1.0 if successes == n else min(1.0, centre + half)
    return lo, hi


def mcnemar_exact(only_a: int, only_b: int) -> float:
    """Two-sided exact McNemar p-value of paired successes: the binomial test of the discordant pairs (episodes
    exactly one of two agents solved) against a fair coin; 1.0 when there are none."""
    n, k = only_a + only_b, min(only_a, only_b)
    if n == 0:
        return 1.0
    return min(1.0, 2 * sum(math.comb(n, i) for i in range(k + 1)) / 2**n)


def t_interval(values: Sequence[float], level: float = 0.95) -> tuple[float, float]:
    """Student-t interval for the mean; the point itself for fewer than two finite values."""
    x = np.asarray([v for v in values if math.isfinite(v)], dtype=np.float64)
    if len(x) == 0:
        return math.nan, math.nan
    m = float(x.mean())
    if len(x) < 2:
        return m, m
    from scipy.stats import t

    half = float(t.ppf(0.5 + level / 2, len(x) - 1) * x.std(ddof=1) / math.sqrt(len(x)))
    return m - half, m + half


def bootstrap_interval(values: Sequence[float], level: float = 0.95, resamples: int = 2000, seed: int = 0) -> tuple[float, float]:
    """Percentile bootstrap interval for the mean (stays inside the data's range, unlike a t interval on
    a bounded metric such as SPL). A fixed seed makes it a pure function of the values."""
    x = np.asarray([v for v in values if math.isfinite(v)], dtype=np.float64)
    if len(x) == 0:
        return math.nan, math.nan
    if len(x) < 2:
        return float(x[0]), float(x[0])
    idx = np.random.default_rng(seed).integers(0, len(x), size=(resamples, len(x)))
    means = x[idx].mean(axis=1)
    lo, hi = np.quantile(means, [(1 - level) / 2, (1 + level) / 2])
    return float(lo), float(hi)


@dataclass
class LevelSummary:
    """Aggregates over the episodes of one level (fractions in [0, 1], distances in metres)."""

    level: str
    episodes: int
    successes: int
    sr: float
    sr_ci95: tuple[float, float]
    spl: float
    spl_ci95: tuple[float, float]
    dtg_m: float
    dtg_ci95: tuple[float, float]
    mean_steps: float
    mean_path_m: float
    mean_collisions: float
    stop_rate: float

    def to_dict(self) -> dict:
        d = asdict(self)
        for k in ("sr_ci95", "spl_ci95", "dtg_ci95"):
            d[k] = list(d[k])
        return d


def summarize(level: str, rows: Sequence[dict]) -> LevelSummary:
    """Aggregate per-episode result rows (as in the report) of one level."""
    n = len(rows)
    succ = [bool(r["success"]) for r in rows]
    spls = [float(r["spl"]) for r in rows]
    dtgs = [math.nan if r["dtg_m"] is None else float(r["dtg_m"]) for r in rows]
    k = sum(succ)

    def mean(key: str) -> float:
        return float(np.mean([float(r[key]) for r in rows])) if n else math.nan

    finite_dtg = [d for d in dtgs if math.isfinite(d)]
    return LevelSummary(
        level=level,
        episodes=n,
        successes=k,
        sr=k / n if n else math.nan,
        sr_ci95=wilson_interval(k, n),
        spl=float(np.mean(spls)) if n else math.nan,
        spl_ci95=bootstrap_interval(spls),
        dtg_m=float(np.mean(finite_dtg)) if finite_dtg else math.nan,
        dtg_ci95=bootstrap_interval(dtgs),
        mean_steps=mean("steps"),
        mean_path_m=mean("path_m"),
        mean_collisions=mean("collisions"),
        stop_rate=mean("stopped"),
    )
