"""The paper's analysis of Schelling points (section 5), as data.

Per-person point sets (collected records):

* **A, consistency** (:func:`consistency`): for the k-th point of every set, the normalised geodesic
  distance ``d / R`` to the closest point of every other set on the same mesh; cumulative distributions
  overall and by selection order (1, 2-3, 4-7, 8-15, 16+), and the fraction within 0.05R (the paper:
  48.5 %; random points: 12.8 %, measured here by sets of the same sizes drawn uniformly by area).
* **C, symmetry** (:func:`symmetry_consistency`): the distance from each point to the closest point of its
  own set after the symmetry map (``SymmetryMap``) is applied (the paper: 76.0 % within 0.05R).
* **D, spacing** (:func:`spacing`): per class, the histogram of the distance from each point to the
  nearest other point of its set (Figure 4).

Every average is taken "first over all points within the same mesh, then over all meshes within the same
object class, and finally over all classes" (:func:`class_mean`).  Distances are edge-graph (Dijkstra).

Published distributions (``N.val``) and mesh properties:

* **Table 1** (:func:`information_table`): for every base property and filter, the normalised information
  gain of ``S_P`` given the filter ``f`` and given ``%(f)`` (20 equal-count bins over the vertices of all
  meshes pooled, each mesh weighing the same), and the best filter per property (highest ``G(%(f))``).
* **Random-forest importance** (:func:`forest_importance`): a random forest regressing ``S_D`` on the best
  filter and its percentile of every property; importance as permutation importance, the mean decrease
  of R^2 on meshes held out (Breiman's "mean decrease of accuracy", x1000), and as mean decrease of
  impurity (x1000, summing to 1000).
* **Figure 6** (:func:`coverage`): each property's ``K = 14`` strongest local maxima (of its best filter)
  spread by 0.02R (:func:`strongest_maxima`); a Schelling point is explained by the first property, in
  the order given, with such a maximum within 0.05R.
* **Figure 5** (:func:`segcenter_histogram`): the histogram of ``SegCenter`` at the Schelling points.
* **A, estimated from a published distribution** (:func:`pseudo_point_sets`): the paper did not publish
  per-person sets, but its ``N.val`` determine the pooled clicks exactly (:func:`.aggregation.recover_selections`);
  dealing them out to ``N`` people at random gives sets whose consistency estimates A without order.
"""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np
from scipy.sparse.csgraph import dijkstra

from .features import derived_names, parse_column
from .metrics import IG_BINS, information_gain
from .mesh import Mesh
from .saliency import local_maxima
from .schelling import greedy_points
from .study import distance_to_set

__all__ = ["CONSISTENT", "ORDER_GROUPS", "THRESHOLDS", "SPACING_BINS", "PAPER", "PAPER_TABLE1",
           "PAPER_ORDER", "MeshPointSets", "MeshData", "class_mean", "consistency", "symmetry_consistency",
           "spacing", "nearest_other", "pseudo_point_sets", "information_table", "best_filters", "forest_importance",
           "strongest_maxima", "coverage", "segcenter_histogram"]

CONSISTENT = 0.05  #: a point within this many R of another set is "consistent" with it (section 5A)
ORDER_GROUPS = ((1, 1), (2, 3), (4, 7), (8, 15), (16, None))  #: selection-order groups of Figure 3
THRESHOLDS = np.round(np.linspace(0.0, 0.3, 121), 6)  #: distance thresholds (in R) of the cumulative curves
SPACING_BINS = np.round(np.linspace(0.0, 0.6, 31), 6)  #: spacing histogram bin edges (in R), Figure 4
SEGCENTER_BINS = np.round(np.linspace(0.0, 1.0, 11), 6)  #: Figure 5 bins

#: The paper's numbers (section 5) printed beside ours.
PAPER = {"consistent": 0.485, "random": 0.128, "symmetric": 0.760, "segcenter_last_bin": 0.25,
         "coverage": {"MinCurv": 0.567}, "unexplained": 0.11}
#: Table 1 of the paper: property -> (best filter, G(f), G(%(f)), I(f), I(%(f))), all x1000.
PAPER_TABLE1 = {
    "MinCurv": ("|Blur(p,1)|", 195, 203, 216, 801), "GaussCurv": ("|p|", 201, 211, 59, 267),
    "Symmetry": ("Blur(p,4)", 12, 25, 18, 84), "SDF": ("p", 17, 26, 31, 54),
    "SegCenter": ("Blur(p,3)", 24, 43, 15, 33), "HKS101": ("p", 104, 141, 15, 31),
    "Saliency0.3": ("p", 48, 85, 26, 30), "MaxCurv": ("Blur(|p|,4)", 53, 99, 19, 30),
    "ZPosition": ("p", 20, 51, 29, 27), "ZNormal": ("p", 11, 14, 24, 25),
    "MeanCurv": ("Blur(p,4)", 43, 98, 11, 23), "CurvDiff": ("p", 29, 46, 22, 21), "AGD": ("p", 25, 85, 18, 18),
}
#: The order of Table 1 and of Figure 6 (bottom to top).
PAPER_ORDER = tuple(PAPER_TABLE1)


# --- hierarchical averages ------------------------------------------------------------------------------
def class_mean(per_mesh: dict, classes: dict):
    """``(overall, per_class)``: mean over meshes of a class, then over classes (section 5A).

    ``per_mesh`` maps a mesh key to a number or an array (None: the mesh has no value and is left out);
    ``classes`` maps a key to its class (missing: class ``"all"``).  ``overall`` is None if nothing is left.
    """
    groups: dict = {}
    for key, v in per_mesh.items():
        if v is not None:
            groups.setdefault(classes.get(key, "all"), []).append(np.asarray(v, dtype=np.float64))
    per_class = {c: np.mean(vs, axis=0) for c, vs in groups.items()}
    overall = np.mean(list(per_class.values()), axis=0) if per_class else None
    return overall, per_class


# --- per-person point sets ------------------------------------------------------------------------------
@dataclass
class MeshPointSets:
    """The point sets collected on one mesh, each as vertex ids in the order they were selected."""

    key: str
    mesh: Mesh
    sets: list
    cls: str = "all"
    symmetry_map: np.ndarray | None = None  # SymmetryMap: the symmetric image of every vertex


def _curve(d: np.ndarray, thresholds) -> np.ndarray:
    """Fraction of the finite-or-not distances ``d`` at or below each threshold."""
    d = np.sort(d.ravel())
    return np.searchsorted(d, thresholds, side="right") / max(len(d), 1)


def _other_set_distances(mesh: Mesh, sets, limit: float) -> list:
    """Per set i, the (len(P_i), n_sets - 1) distances (in R) from its points to each other set."""
    fields = [distance_to_set(mesh, p, limit=limit) for p in sets]
    out = []
    for i, p in enumerate(sets):
        others = [fields[j][p] for j in range(len(sets)) if j != i]
        out.append(np.stack(others, axis=1) / mesh.R if others else np.zeros((len(p), 0)))
    return out


def _random_sets(mesh: Mesh, sizes, rng) -> list:
    """Sets of the given sizes of distinct vertices drawn uniformly by surface area."""
    w = mesh.vertex_areas / mesh.vertex_areas.sum()
    return [rng.choice(mesh.n_vertices, size=min(int(s), mesh.n_vertices), replace=False, p=w) for s in sizes]


def consistency(data, thresholds=THRESHOLDS, radius: float = CONSISTENT, random_repeats: int = 3,
                seed: int = 0, by_order: bool = True) -> dict:
    """Section 5A on ``data`` (a list of :class:`MeshPointSets` with two or more sets each).

    Returns ``thresholds``; ``overall`` and ``per_class`` curves; ``by_order`` curves per order group;
    ``fraction`` (within ``radius``) overall, per class, per mesh and per order group; ``random`` the same
    fraction for random sets of the same sizes.  A mesh's curve is the fraction of (point, other set)
    pairs within each threshold.
    """
    thresholds = np.asarray(thresholds, dtype=np.float64)
    rng = np.random.default_rng(seed)
    classes = {d.key: d.cls for d in data}
    curves, fractions, rand = {}, {}, {}
    order_curves = {g: {} for g in ORDER_GROUPS}
    order_fraction = {g: {} for g in ORDER_GROUPS}
    limit = max(float(thresholds.max()), radius)
    for item in data:
        sets = [np.asarray(s, dtype=np.int64) for s in item.sets if len(s)]
        if len(sets) < 2:
            continue
        m = item.mesh
        dists = _other_set_distances(m, sets, limit * m.R)
        flat = np.concatenate([d.ravel() for d in dists])
        curves[item.key] = _curve(flat, thresholds)
        fractions[item.key] = float(np.mean(flat <= radius))
        if by_order:
            ranks = np.concatenate([np.repeat(np.arange(1, len(s) + 1), len(sets) - 1) for s in sets])
            for g in ORDER_GROUPS:
                sel = (ranks >= g[0]) & (ranks <= (g[1] if g[1] is not None else np.inf))
                if np.any(sel):
                    order_curves[g][item.key] = _curve(flat[sel], thresholds)
                    order_fraction[g][item.key] = float(np.mean(flat[sel] <= radius))
        vals = []
        for _ in range(random_repeats):
            rs = _random_sets(m, [len(s) for s in sets], rng)
            vals.append(np.mean(np.concatenate([d.ravel() for d in _other_set_distances(m, rs, radius * m.R)])
                                <= radius))
        rand[item.key] = float(np.mean(vals)) if vals else None
    overall, per_class = class_mean(curves, classes)
    f_overall, f_class = class_mean(fractions, classes)
    r_overall, r_class = class_mean(rand, classes)
    out = {"thresholds": thresholds, "radius": radius, "overall": overall, "per_class": per_class,
           "fraction": {"overall": f_overall, "per_class": f_class, "per_mesh": fractions},
           "random": {"overall": r_overall, "per_class": r_class, "per_mesh": rand}, "meshes": len(curves)}
    if by_order:
        out["by_order"] = {_group_name(g): class_mean(order_curves[g], classes)[0] for g in ORDER_GROUPS}
        out["fraction"]["by_order"] = {_group_name(g): class_mean(order_fraction[g], classes)[0]
                                       for g in ORDER_GROUPS}
    return out


def _group_name(g) -> str:
    lo, hi = g
    return f"{lo}" if hi == lo else (f"{lo}+" if hi is None else f"{lo}-{hi}")


def symmetry_consistency(data, thresholds=THRESHOLDS, radius: float = CONSISTENT) -> dict:
    """Section 5C: distance (in R) from every point to its own set mapped by the symmetry map.

    Uses the items with a ``symmetry_map``; returns ``overall``/``per_class`` curves and ``fraction``
    within ``radius`` (overall, per class, per mesh) like :func:`consistency`.
    """
    thresholds = np.asarray(thresholds, dtype=np.float64)
    classes = {d.key: d.cls for d in data}
    curves, fractions = {}, {}
    limit = max(float(thresholds.max()), radius)
    for item in data:
        if item.symmetry_map is None:
            continue
        sym = np.asarray(item.symmetry_map, dtype=np.int64)
        ds = []
        for s in item.sets:
            s = np.asarray(s, dtype=np.int64)
            if len(s):
                ds.append(distance_to_set(item.mesh, sym[s], limit=limit * item.mesh.R)[s] / item.mesh.R)
        if ds:
            flat = np.concatenate(ds)
            curves[item.key] = _curve(flat, thresholds)
            fractions[item.key] = float(np.mean(flat <= radius))
    overall, per_class = class_mean(curves, classes)
    f_overall, f_class = class_mean(fractions, classes)
    return {"thresholds": thresholds, "radius": radius, "overall": overall, "per_class": per_class,
            "fraction": {"overall": f_overall, "per_class": f_class, "per_mesh": fractions}, "meshes": len(curves)}


def nearest_other(mesh: Mesh, points) -> np.ndarray:
    """Edge-graph distance from each of ``points`` (distinct vertex ids) to the nearest other one.

    One multi-source Dijkstra: the shortest path from a point to its nearest other point crosses only
    their two Voronoi cells, so the answer is the least ``d(u) + |uv| + d(v)`` over the edges ``uv``
    joining the point's cell to another's.  ``inf`` for a point with no other in its component.
    """
    pts = np.asarray(points, dtype=np.int64)
    d, _pred, src = dijkstra(mesh.adjacency, directed=False, indices=pts, min_only=True, return_predecessors=True)
    e = mesh.edges
    a, b = src[e[:, 0]], src[e[:, 1]]
    cross = (a != b) & (a >= 0) & (b >= 0)
    through = d[e[cross, 0]] + np.maximum(mesh.edge_lengths[cross], np.finfo(float).tiny) + d[e[cross, 1]]
    best = np.full(mesh.n_vertices, np.inf)  # indexed by source vertex
    np.minimum.at(best, a[cross], through)
    np.minimum.at(best, b[cross], through)
    return best[pts]


def spacing(data, bins=SPACING_BINS) -> dict:
    """Section 5D, Figure 4: per class the histogram (a density over ``bins``, in R) of the distance from
    each point to the nearest other point of its own set; ``overall`` is the mean of the class histograms.
    Distances beyond the last edge fall in the last bin."""
    bins = np.asarray(bins, dtype=np.float64)
    classes = {d.key: d.cls for d in data}
    hists, medians = {}, {}
    for item in data:
        near = []
        for s in item.sets:
            s = np.unique(np.asarray(s, dtype=np.int64))
            if len(s) >= 2:
                near.append(nearest_other(item.mesh, s) / item.mesh.R)
        if near:
            v = np.concatenate(near)
            h, _ = np.histogram(np.minimum(v, bins[-1]), bins=bins)
            hists[item.key] = h / (h.sum() * np.diff(bins))
            medians[item.key] = float(np.median(v))
    overall, per_class = class_mean(hists, classes)
    m_overall, m_class = class_mean(medians, classes)
    return {"bins": bins, "overall": overall, "per_class": per_class,
            "median": {"overall": m_overall, "per_class": m_class, "per_mesh": medians}, "meshes": len(hists)}


def pseudo_point_sets(counts, n_sets: int, rng=None) -> list:
    """Deal pooled selection ``counts`` (per vertex) out to ``n_sets`` people at random.

    Each vertex selected ``c`` times goes to ``c`` distinct people (nobody selects a vertex twice), so
    the sets aggregate to exactly the same ``S_D``; each set's order is random (selection order is lost).
    """
    rng = np.random.default_rng(rng)
    c = np.asarray(counts, dtype=np.int64)
    if c.max(initial=0) > n_sets:
        raise ValueError(f"a vertex was selected {c.max()} times by {n_sets} people")
    sets = [[] for _ in range(n_sets)]
    for v in np.flatnonzero(c):
        for person in rng.choice(n_sets, size=int(c[v]), replace=False):
            sets[person].append(int(v))
    return [np.asarray(rng.permutation(s), dtype=np.int64) for s in sets]


# --- properties against the published distributions -----------------------------------------------------
@dataclass
class MeshData:
    """One mesh with its published ``S_D``, Schelling points and feature matrix (``names`` its columns)."""

    key: str
    mesh: Mesh
    sd: np.ndarray
    points: np.ndarray  # S_P vertex ids
    X: np.ndarray
    names: list
    cls: str = "all"
    extra: dict = field(default_factory=dict)  # e.g. human SegCenter for Figure 5

    def column(self, name: str) -> np.ndarray:
        return self.X[:, self.names.index(name)]


def _base_properties(items) -> list:
    """Base property names present (as a raw column) in every item, in column order (a column is a base
    property when it parses to itself: not a filter, a percentile or a tip column)."""
    names = [n for n in items[0].names if parse_column(n)["base"] == n]
    return [n for n in names if all(n in it.names for it in items)]


def information_table(items, bins: int = IG_BINS) -> list:
    """Table 1, all filters: one row per (property, filter) with ``G(f)`` and ``G(%(f))`` (normalised).

    Rows are dicts ``property, filter, label, G, G_pct``; ``label`` writes the filter as the paper does
    (``p``, ``|p|``, ``Blur(p,1)``, ``Blur(|p|,4)``).
    """
    y = np.concatenate([np.isin(np.arange(it.mesh.n_vertices), it.points) for it in items])
    w = np.concatenate([np.full(it.mesh.n_vertices, 1.0 / it.mesh.n_vertices) for it in items])
    rows = []
    for p in _base_properties(items):
        for f in derived_names(p):
            if not all(f in it.names for it in items):
                continue
            g = information_gain(y, np.concatenate([it.column(f) for it in items]), bins, w)
            gp = information_gain(y, np.concatenate([it.column(f"%({f})") for it in items]), bins, w)
            rows.append({"property": p, "filter": f, "label": _filter_label(p, f), "G": g, "G_pct": gp})
    return rows


def _filter_label(p: str, f: str) -> str:
    return f.replace(f"|{p}|", "|p|").replace(p, "p") if f != p else "p"


def best_filters(rows) -> dict:
    """Property -> its row with the highest ``G(%(f))`` (ties: the simpler filter, listed first)."""
    best = {}
    for r in rows:
        if r["property"] not in best or r["G_pct"] > best[r["property"]]["G_pct"]:
            best[r["property"]] = r
    return best


def forest_importance(items, best: dict, trees: int = 100, rows_per_mesh: int = 2000, seed: int = 0,
                      repeats: int = 3, folds: int = 2) -> dict:
    """Random-forest importance of each property's best filter ``f`` and of ``%(f)`` for ``S_D``.

    A ``RandomForestRegressor`` (``trees`` trees, a third of the columns per split, leaves of at least 5)
    on ``rows_per_mesh`` random vertices of every mesh; the meshes are split into ``folds`` groups
    (alternating within each class), each group held out once.  ``perm``: permutation importance, the
    mean decrease of R^2 on the held-out meshes over ``repeats`` shuffles, x1000; ``mdi``: the forest's
    mean decrease of impurity, x1000 (the columns sum to 1000).  Also ``r2``: held-out R^2 of the forest.
    """
    from sklearn.ensemble import RandomForestRegressor
    from sklearn.inspection import permutation_importance

    props = list(best)
    cols = [c for p in props for c in (best[p]["filter"], f"%({best[p]['filter']})")]
    rng = np.random.default_rng(seed)
    parts, groups = [], []
    by_class: dict = {}
    for it in items:
        by_class.setdefault(it.cls, []).append(it)
    fold_of = {}
    k = 0
    for c in sorted(by_class):
        for it in by_class[c]:
            fold_of[it.key] = k % folds
            k += 1
    for it in items:
        idx = rng.choice(it.mesh.n_vertices, size=min(rows_per_mesh, it.mesh.n_vertices), replace=False)
        parts.append((np.stack([it.column(c)[idx] for c in cols], axis=1), it.sd[idx]))
        groups.append(np.full(len(idx), fold_of[it.key]))
    X = np.concatenate([p[0] for p in parts]).astype(np.float32)
    y = np.concatenate([p[1] for p in parts])
    g = np.concatenate(groups)
    perm, mdi, r2 = [], [], []
    for fold in range(folds):
        train, test = g != fold, g == fold
        if not train.any() or not test.any():
            continue
        rf = RandomForestRegressor(n_estimators=trees, max_features=1 / 3, min_samples_leaf=5,
                                   random_state=seed + fold, n_jobs=1)
        rf.fit(X[train], y[train])
        pi = permutation_importance(rf, X[test], y[test], n_repeats=repeats, random_state=seed + fold, n_jobs=1)
        perm.append(pi.importances_mean)
        mdi.append(rf.feature_importances_)
        r2.append(rf.score(X[test], y[test]))
    if not perm:
        raise ValueError("random-forest importance needs meshes in at least two folds")
    perm = np.mean(perm, axis=0) * 1000
    mdi = np.mean(mdi, axis=0) * 1000
    out = {"columns": cols, "r2": float(np.mean(r2)), "rows": int(len(y)), "trees": trees}
    out["properties"] = {p: {"perm_f": float(perm[2 * i]), "perm_pct": float(perm[2 * i + 1]),
                             "mdi_f": float(mdi[2 * i]), "mdi_pct": float(mdi[2 * i + 1])}
                         for i, p in enumerate(props)}
    return out


def strongest_maxima(mesh: Mesh, values, k: int = 14, spread: float = 0.02) -> np.ndarray:
    """The ``k`` largest local maxima of ``values`` spread by ``spread`` R (Figure 6).

    Local maxima are the vertices above all their mesh neighbours; the largest are taken by the greedy
    algorithm of section 7 (:func:`.schelling.greedy_points`), so no two are closer than ``spread`` R.
    Greedy over all vertices instead would place several "maxima" on the flank of one broad peak: on 19
    SHREC meshes the share of Schelling points near the 14 maxima of ``Blur(MinCurv,3)`` drops from
    44 % to 31 % (``Blur(|MinCurv|,1)``: 43 % to 31 %; mean over meshes; ``benchmarks/coverage_maxima.py``).
    """
    v = np.asarray(values, dtype=np.float64)
    return greedy_points(mesh, np.where(local_maxima(mesh, v), v, -np.inf), k=k, separation=spread)


def coverage(items, order, k: int = 14, spread: float = 0.02, radius: float = CONSISTENT) -> dict:
    """Figure 6: the fraction of Schelling points first explained by each property of ``order``.

    ``order`` lists ``(property, filter column)`` bottom to top.  Per mesh the votes are fractions of its
    Schelling points; they are averaged per class, then over classes (``overall``); ``unexplained`` is
    what no property explains.  Meshes without Schelling points are left out.
    """
    names = [p for p, _ in order] + ["unexplained"]
    classes = {it.key: it.cls for it in items}
    per_mesh = {}
    for it in items:
        sp = np.asarray(it.points, dtype=np.int64)
        if len(sp) == 0:
            continue
        explained = np.full(len(sp), len(order))  # index into names; default "unexplained"
        for j, (_p, col) in enumerate(order):
            maxima = strongest_maxima(it.mesh, it.column(col), k, spread)
            near = distance_to_set(it.mesh, maxima, limit=radius * it.mesh.R)[sp] <= radius * it.mesh.R
            explained = np.where((explained == len(order)) & near, j, explained)
        per_mesh[it.key] = np.bincount(explained, minlength=len(names)) / len(sp)
    overall, per_class = class_mean(per_mesh, classes)
    return {"names": names, "order": [list(o) for o in order], "overall": overall, "per_class": per_class,
            "per_mesh": per_mesh, "k": k, "spread": spread, "radius": radius}


def segcenter_histogram(items, values_key: str = "SegCenter", bins=SEGCENTER_BINS) -> dict | None:
    """Figure 5: the distribution of a segment-centeredness column over the Schelling points.

    ``values_key`` is a feature column or an ``extra`` entry of the items; per mesh a normalised
    histogram (fractions of its Schelling points), averaged per class then over classes.  None when no
    item has the values.
    """
    bins = np.asarray(bins, dtype=np.float64)
    classes = {it.key: it.cls for it in items}
    per_mesh = {}
    for it in items:
        if values_key in it.extra:
            v = np.asarray(it.extra[values_key], dtype=np.float64)
        elif values_key in it.names:
            v = it.column(values_key).astype(np.float64)
        else:
            continue
        if len(it.points) == 0:
            continue
        h, _ = np.histogram(np.clip(v[it.points], bins[0], bins[-1]), bins=bins)
        per_mesh[it.key] = h / h.sum()
    if not per_mesh:
        return None
    overall, per_class = class_mean(per_mesh, classes)
    return {"bins": bins, "overall": overall, "per_class": per_class, "meshes": len(per_mesh)}
