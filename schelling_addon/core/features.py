"""The feature matrix: base properties and the paper's derived family (section 5F).

For every base property ``p`` the columns are ``p`` and ``%(p)``; for signed ones also ``|p|`` and
``%(|p|)``; for blurred ones ``Blur(p,k)`` and ``%(Blur(p,k))`` for k = 1..4 (sigma = 0.01R, 0.02R,
0.04R, 0.08R), and ``Blur(|p|,k)``, ``%(Blur(|p|,k))`` for signed ones.  Column names are exactly these
strings, e.g. ``%(Blur(|MinCurv|,1))``.  Which property is signed or blurred is recorded in the registry
(:mod:`.properties`: the paper blurs everything except HKS and the geodesic distances).

The paper's own notation also writes ``|Blur(p,k)|`` (Table 1's best filter for MinCurv); that column is
not part of the family (the family blurs ``|p|``), :func:`derived_column` computes it on demand.

**Tip columns** (ours, not the paper's; appended after the family): people pick the tips of a shape —
fingertips, the nose, the ends of limbs — which are the local maxima of properties such as AGD or HKS.
For each column ``c`` of :data:`TIP_SOURCES` present, ``TipDist(c)`` is the geodesic (edge-graph) distance
÷ R from each vertex to the nearest local maximum of ``c`` and ``TipRatio(c)`` is ``c`` (shifted to start
at 0) over its local maximum, each with its percentile.  A local maximum is a vertex whose value is the
largest within k edge hops, ``k = round(TIP_RADIUS · R / mean edge length)`` (TIP_RADIUS = 0.05, the
paper's Schelling point radius); that hop ring is the definition, not an approximation of a geodesic disc.
They raise the leave-one-out scores of the learned model (docs/model.md, "What was tried").

**Shape columns** (ours; appended after the tip columns, each followed by its percentile): ``Protrusion(r)``
for r = 0.05, 0.1, 0.2, 0.3 and ``HullDist`` (:mod:`.shape`), computed from the mesh itself: they need no
property.  ``shape=False`` leaves them out (the columns models trained before them know).
"""

from __future__ import annotations

import numpy as np

from .blur import BLUR_SIGMAS, BlurSet
from .filters import percentile
from .mesh import Mesh
from .properties import BLURRED, PROPERTY_NAMES, SIGNED
from .shape import SHAPE_NAMES, shape_column, shape_values

__all__ = ["LEVELS", "TIP_SOURCES", "TIP_RADIUS", "SHAPE_NAMES", "derived_names", "feature_names",
           "feature_matrix", "derived_column", "parse_column", "tip_names", "tip_values", "ring_max",
           "family_columns", "is_shape_column"]

LEVELS = tuple(range(1, len(BLUR_SIGMAS) + 1))
#: family columns whose local maxima mark tips (see the module docstring), in column order
TIP_SOURCES = ("AGD", "HKS101", "HKS51", "10GD", "Blur(|MinCurv|,2)", "Blur(|GaussCurv|,2)", "Blur(Saliency0.5,1)")
TIP_RADIUS = 0.05  #: ÷ R, the neighbourhood a tip is the maximum of


def derived_names(p: str) -> list[str]:
    """The un-percentiled filters of base property ``p``, in column order."""
    forms = [p] + ([f"|{p}|"] if p in SIGNED else [])
    names = list(forms)
    if p in BLURRED:
        names += [f"Blur({f},{k})" for f in forms for k in LEVELS]
    return names


def tip_names(base_names=PROPERTY_NAMES) -> list[str]:
    """The un-percentiled tip columns whose sources the given base properties provide, in column order."""
    have = set(base_names)
    return [f"{kind}({c})" for c in TIP_SOURCES if parse_column(c)["base"] in have for kind in ("TipDist", "TipRatio")]


def is_shape_column(name: str) -> bool:
    """Whether ``name`` is a shape column or its percentile (computed from the mesh, needing no property)."""
    bare = name.replace(" ", "")
    return (bare[2:-1] if bare.startswith("%(") and bare.endswith(")") else bare) in SHAPE_NAMES


def family_columns(names) -> list[int]:
    """Ids of the columns of ``names`` that belong to the paper's family (every column but the tip and
    shape columns)."""
    return [i for i, n in enumerate(names) if not {"tip", "shape"} & set(parse_column(n))]


def feature_names(base_names=PROPERTY_NAMES, shape: bool = True) -> list[str]:
    """All column names for the given base properties: each filter followed by its percentile, then the
    tip columns and (``shape``) the shape columns, each followed by its percentile."""
    out = []
    plain = [f for p in base_names for f in derived_names(p)] + tip_names(base_names)
    for f in plain + list(SHAPE_NAMES if shape else ()):
        out += [f, f"%({f})"]
    return out


def ring_max(mesh: Mesh, values, hops: int) -> np.ndarray:
    """The maximum of ``values`` over each vertex's ``hops``-ring (itself and vertices up to that many edges away)."""
    a = mesh.adjacency
    out = np.asarray(values, dtype=np.float64).copy()
    rows = np.flatnonzero(np.diff(a.indptr) > 0)  # reduceat needs non-empty segments
    for _ in range(int(hops) if len(rows) else 0):
        out[rows] = np.maximum(out[rows], np.maximum.reduceat(out[a.indices], a.indptr[rows]))
    return out


def tip_values(mesh: Mesh, column) -> tuple[np.ndarray, np.ndarray]:
    """``(TipDist, TipRatio)`` of one column (see the module docstring)."""
    from scipy.sparse.csgraph import dijkstra

    f = np.asarray(column, dtype=np.float64)
    f = f - f.min() if len(f) else f
    hops = max(1, int(round(TIP_RADIUS * mesh.R / max(mesh.mean_edge_length, 1e-300))))
    peak = ring_max(mesh, f, hops)
    tips = np.flatnonzero(f >= peak)
    d = dijkstra(mesh.adjacency, directed=False, indices=tips, min_only=True) / mesh.R
    finite = np.isfinite(d)
    d[~finite] = d[finite].max() if finite.any() else 0.0  # every component has a maximum: only a guard
    return d, f / np.maximum(peak, 1e-300)


def feature_matrix(mesh: Mesh, values: dict, base_names=None, blurs: BlurSet | None = None, shape: bool = True):
    """``(X, names)``: the (n, k) float32 feature matrix of ``mesh`` from base property ``values``.

    Every blurred column of every level comes from one :class:`BlurSet` (one factorisation, the same
    solves for all columns and levels).  Base properties missing from ``values`` are skipped; the shape
    columns (``shape``) need none.  An odd mesh (:mod:`.sanity`) is blurred on its repaired copy;
    left-out vertices get rows of zeros.
    """
    from .sanity import check

    found = check(mesh)
    if found.repaired:
        for p, v in values.items():
            if np.shape(v) != (mesh.n_vertices,):
                raise ValueError(f"{mesh.name}: property {p} has shape {np.shape(v)}, expected ({mesh.n_vertices},)")
        X, names = feature_matrix(found.work, {p: found.restrict(v) for p, v in values.items()}, base_names,
                                  shape=shape)
        return found.lift(X, fill=0.0), names
    base = [p for p in (base_names or PROPERTY_NAMES) if p in values]
    raw = {}
    to_blur = []
    for p in base:
        v = np.asarray(values[p], dtype=np.float64)
        if v.shape != (mesh.n_vertices,):
            raise ValueError(f"{mesh.name}: property {p} has shape {v.shape}, expected ({mesh.n_vertices},)")
        raw[p] = v
        if p in SIGNED:
            raw[f"|{p}|"] = np.abs(v)
        if p in BLURRED:
            to_blur += [p] + ([f"|{p}|"] if p in SIGNED else [])
    if to_blur:
        blurs = blurs or BlurSet(mesh)
        out = blurs.blur_levels(np.stack([raw[f] for f in to_blur], axis=1), LEVELS)
        for k in LEVELS:
            for j, f in enumerate(to_blur):
                raw[f"Blur({f},{k})"] = out[k][:, j]
    names = [f for p in base for f in derived_names(p)]
    for c in TIP_SOURCES:
        if c in raw:
            raw[f"TipDist({c})"], raw[f"TipRatio({c})"] = tip_values(mesh, raw[c])
            names += [f"TipDist({c})", f"TipRatio({c})"]
    if shape:
        raw.update(shape_values(mesh))
        names += list(SHAPE_NAMES)
    if not names:
        return np.zeros((mesh.n_vertices, 0), np.float32), []
    plain = np.stack([raw[f] for f in names], axis=1)
    ranks = percentile(plain)
    X = np.empty((mesh.n_vertices, 2 * len(names)), dtype=np.float32)
    X[:, 0::2], X[:, 1::2] = plain, ranks
    return X, [c for f in names for c in (f, f"%({f})")]


def parse_column(name: str) -> dict:
    """The parts of a column name: ``base``, ``abs_inside`` (``|p|``, ``Blur(|p|,k)``), ``abs_outside``
    (``|Blur(p,k)|``), ``level`` (None if unblurred) and ``percentile`` (``%(...)``).  A tip column
    (``TipDist(c)``, ``%(TipRatio(c))``) also has ``tip`` (its kind) and ``source`` (``c``), and the other
    parts of ``c``; a shape column (``Protrusion(0.1)``, ``%(HullDist)``) has ``shape`` (its name) and
    ``base`` None."""
    s = name.replace(" ", "")
    out = {"percentile": False, "abs_outside": False, "abs_inside": False, "level": None}
    if s.startswith("%(") and s.endswith(")"):
        out["percentile"], s = True, s[2:-1]
    if s in SHAPE_NAMES:
        return {**out, "base": None, "shape": s}
    for kind in ("TipDist", "TipRatio"):
        if s.startswith(kind + "(") and s.endswith(")"):
            inner = parse_column(s[len(kind) + 1:-1])
            if inner["percentile"]:
                raise ValueError(f"not a feature column name: {name!r}")
            return {**inner, "percentile": out["percentile"], "tip": kind, "source": s[len(kind) + 1:-1]}
    if s.startswith("|Blur(") and s.endswith(")|"):
        out["abs_outside"], s = True, s[1:-1]
    if s.startswith("Blur(") and s.endswith(")") and "," in s:
        s, level = s[5:-1].rsplit(",", 1)
        if not level.isdigit():
            raise ValueError(f"not a feature column name: {name!r}")
        out["level"] = int(level)
    if s.startswith("|") and s.endswith("|") and len(s) > 2:
        out["abs_inside"], s = True, s[1:-1]
    if not s or any(ch in s for ch in "|(),%"):
        raise ValueError(f"not a feature column name: {name!r}")
    out["base"] = s
    return out


def derived_column(mesh: Mesh, values: dict, name: str, blurs: BlurSet | None = None) -> np.ndarray:
    """One column by name, including forms outside the family such as ``%(|Blur(MinCurv,1)|)``."""
    from .sanity import check

    c = parse_column(name)
    if "shape" not in c and c["base"] not in values:
        raise KeyError(f"property {c['base']} not among the computed ones")
    found = check(mesh)
    if found.repaired:  # computed on the repaired copy of an odd mesh (see feature_matrix)
        sub = {} if "shape" in c else {c["base"]: found.restrict(values[c["base"]])}
        return found.lift(derived_column(found.work, sub, name))
    if "shape" in c:
        v = shape_column(mesh, c["shape"])
        return percentile(v) if c["percentile"] else v
    if "tip" in c:
        dist, ratio = tip_values(mesh, derived_column(mesh, values, c["source"], blurs))
        v = dist if c["tip"] == "TipDist" else ratio
        return percentile(v) if c["percentile"] else v
    v = np.asarray(values[c["base"]], dtype=np.float64)
    if c["abs_inside"]:
        v = np.abs(v)
    if c["level"] is not None:
        if c["level"] not in LEVELS:
            raise ValueError(f"{name}: blur level must be 1..{len(LEVELS)}")
        v = (blurs or BlurSet(mesh, levels=(c["level"],)))[c["level"]](v)
    if c["abs_outside"]:
        v = np.abs(v)
    return percentile(v) if c["percentile"] else v
