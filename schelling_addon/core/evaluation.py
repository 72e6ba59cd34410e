"""Scoring predicted Schelling distributions against human data (paper sections 6 and 7).

Per mesh (:func:`mesh_scores`): the normalised information gain of the Schelling point indicator S_P given
the prediction in 20 equal-count bins (``(H - H|bins) / H``, :func:`.metrics.information_gain`), the AUC of
S_P against the prediction, LCC (Pearson with S_D), NSS, and for the ``k`` greedy points of the prediction
(section 7: D = 0.05, k = 14) the fraction within 0.05R of a human Schelling point, plus each point's
normalised geodesic distance to the nearest human Schelling point (Figure 9 is the cumulative distribution of
those distances).  Scores are averaged per class and then over classes (:func:`class_means`), as the paper
averages.
"""

from __future__ import annotations

import numpy as np

from .geodesic import distances_from
from .mesh import Mesh
from .metrics import auc, indicator, information_gain, lcc, nss
from .schelling import POINTS_D, POINTS_K, greedy_points

__all__ = ["METRICS", "CONSISTENCY_RADIUS", "PAPER", "mesh_scores", "point_distances", "class_means",
           "consistency_curve", "column_gains"]

#: the paper's Table 2 (normalised information gain) and Table 1's best single property, for comparison
PAPER = {"inclass": 0.341, "outclass": 0.257, "best_single_property": 0.211}

METRICS = ("nig", "auc", "lcc", "nss", "points")
CONSISTENCY_RADIUS = 0.05  #: a point within this many R of a Schelling point is "consistent" (section 5A)


def point_distances(mesh: Mesh, points, targets, limit: float = 0.5) -> np.ndarray:
    """Normalised (÷R) edge-graph geodesic distance from each of ``points`` to the nearest of ``targets``.

    Distances beyond ``limit`` R are reported as ``inf`` (the search stops there).
    """
    points = np.asarray(points, dtype=np.int64)
    targets = np.asarray(targets, dtype=np.int64)
    if len(points) == 0:
        return np.zeros(0)
    if len(targets) == 0:
        return np.full(len(points), np.inf)
    d = distances_from(mesh, targets, limit=limit * mesh.R)  # (targets, n): fewer rows than points
    return d[:, points].min(axis=0) / mesh.R


def mesh_scores(mesh: Mesh, sd, sp, prediction, k: int = POINTS_K, separation: float = POINTS_D) -> dict:
    """All metrics of one prediction on one mesh (see the module docstring)."""
    pred = np.asarray(prediction, dtype=np.float64)
    labels = indicator(mesh.n_vertices, sp)
    pts = greedy_points(mesh, pred, k=k, separation=separation)
    dist = point_distances(mesh, pts, sp)
    return {
        "nig": information_gain(labels, pred),
        "auc": auc(labels, pred),
        "lcc": lcc(pred, sd),
        "nss": nss(pred, labels),
        "points": float(np.mean(dist <= CONSISTENCY_RADIUS)) if len(dist) else 0.0,
        "point_distances": dist.tolist(),
    }


def class_means(per_mesh: dict, classes: dict, metrics=METRICS) -> tuple[dict, dict]:
    """``(overall, per_class)``: metric means per class, then the mean over classes."""
    by_class: dict = {}
    for key, s in per_mesh.items():
        by_class.setdefault(classes.get(key, "?"), []).append(s)
    per_class = {c: {m: float(np.mean([s[m] for s in v])) for m in metrics} for c, v in sorted(by_class.items())}
    overall = {m: float(np.mean([c[m] for c in per_class.values()])) for m in metrics} if per_class else {}
    return overall, per_class


def consistency_curve(per_mesh: dict, classes: dict, thresholds=None) -> tuple[np.ndarray, np.ndarray]:
    """Figure 9: fraction of predicted points within each normalised distance threshold of S_P
    (averaged per mesh, then per class, then over classes)."""
    t = np.linspace(0, 0.25, 51) if thresholds is None else np.asarray(thresholds, float)
    by_class: dict = {}
    for key, s in per_mesh.items():
        d = np.asarray(s["point_distances"], float)
        frac = (d[None, :] <= t[:, None]).mean(axis=1) if len(d) else np.zeros(len(t))
        by_class.setdefault(classes.get(key, "?"), []).append(frac)
    curves = [np.mean(v, axis=0) for v in by_class.values()]
    return t, (np.mean(curves, axis=0) if curves else np.zeros(len(t)))


def column_gains(examples) -> np.ndarray:
    """Normalised information gain of S_P given each feature column of ``examples`` (``training.Example``),
    averaged per class, then over classes: how the best single property is found (Tables 1 and 2)."""
    by_class: dict = {}
    for e in examples:
        lab = indicator(e.mesh.n_vertices, e.sp)
        by_class.setdefault(e.cls, []).append([information_gain(lab, e.X[:, j]) for j in range(e.X.shape[1])])
    return np.mean([np.mean(v, axis=0) for v in by_class.values()], axis=0)
