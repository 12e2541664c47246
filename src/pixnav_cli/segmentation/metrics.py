"""Per-class IoU and per-view detection precision and recall of a segmenter against the simulator's labels."""

from __future__ import annotations

import numpy as np

from pixnav_cli.sim.semantics import OBJECTNAV_CATEGORIES, category_id

#: an object counts as in view with at least this many pixels at 160x120 (scaled with the image area)
DETECT_PIXELS = 400


def confusion(pred: np.ndarray, label: np.ndarray, classes: int) -> np.ndarray:
    """(C, C) counts, rows = truth, columns = prediction."""
    idx = label.astype(np.int64).ravel() * classes + pred.astype(np.int64).ravel()
    return np.bincount(idx, minlength=classes * classes).reshape(classes, classes)


def iou(conf: np.ndarray) -> np.ndarray:
    """Per-class IoU (NaN for a class neither in the truth nor predicted)."""
    tp = np.diag(conf).astype(float)
    union = conf.sum(0) + conf.sum(1) - tp
    with np.errstate(invalid="ignore", divide="ignore"):
        return np.where(union > 0, tp / union, np.nan)


def detections(pred: np.ndarray, label: np.ndarray, classes: list[int], min_pixels: int,
               truth_pixels: int | None = None) -> dict[int, np.ndarray]:
    """Per class: [true positives, false positives, false negatives] over views, a class being in a view
    when it covers at least `min_pixels` pixels in the prediction, and `truth_pixels` (default the same) in
    the truth."""
    out = {}
    for c in classes:
        truth = (label == c).reshape(len(label), -1).sum(1) >= (min_pixels if truth_pixels is None else truth_pixels)
        seen = (pred == c).reshape(len(pred), -1).sum(1) >= min_pixels
        out[c] = np.array([np.sum(truth & seen), np.sum(~truth & seen), np.sum(truth & ~seen)])
    return out


def objectnav_ids() -> list[int]:
    return [category_id(c) for c in OBJECTNAV_CATEGORIES]


def summary(conf: np.ndarray, det: dict[int, np.ndarray], names: tuple[str, ...]) -> dict:
    """The numbers a report keeps: per-class IoU, mean IoU over the ObjectNav categories and over all
    classes present, detection precision / recall per ObjectNav category."""
    per = iou(conf)
    six = objectnav_ids()
    rows = {}
    for c in six:
        tp, fp, fn = (int(v) for v in det[c])
        rows[names[c]] = {"iou": float(per[c]), "views_with_it": tp + fn, "precision": tp / (tp + fp) if tp + fp else None,
                          "recall": tp / (tp + fn) if tp + fn else None, "tp": tp, "fp": fp, "fn": fn}
    return {"iou": {names[c]: (None if np.isnan(per[c]) else float(per[c])) for c in range(len(names))},
            "miou_objectnav": float(np.nanmean(per[six])), "miou_all": float(np.nanmean(per)),
            "detection": rows, "pixel_accuracy": float(np.trace(conf) / conf.sum())}


def seen_threshold_sweep(pred: np.ndarray, label: np.ndarray, thresholds: list[int], truth_pixels: int = 50,
                         beta: float = 0.5) -> dict:
    """How `planner.learned_min_pixels` trades precision for recall: for each threshold, "the target is in this
    view" (the prediction covers >= threshold pixels of it) against the truth (the object covers >=
    `truth_pixels`), pooled over the six ObjectNav categories and views. `best` maximises F-beta; beta < 1
    weighs precision more, since a false "target in sight" ends in a wrong Stop and a miss only costs a detour."""
    rows = []
    for t in thresholds:
        tp, fp, fn = (int(v) for v in sum(detections(pred, label, objectnav_ids(), t, truth_pixels).values()))
        p, r = (tp / (tp + fp) if tp + fp else 0.0), (tp / (tp + fn) if tp + fn else 0.0)
        f = (1 + beta**2) * p * r / (beta**2 * p + r) if p + r else 0.0
        rows.append({"min_pixels": t, "precision": p, "recall": r, "f_beta": f, "tp": tp, "fp": fp, "fn": fn})
    return {"truth_pixels": truth_pixels, "beta": beta, "rows": rows,
            "best": max(rows, key=lambda row: row["f_beta"])["min_pixels"]}
