"""Shape columns (ours, not the paper's): how far a vertex stands out of the surface around it.

People pick the tips of protrusions (the paper, section 6: the learned models "predict tips of protrusions
well").  Curvature sees a tip at the scale of a few edges; these columns see it at the scale of a finger,
a limb or a head:

* ``Protrusion(r)`` for r in :data:`PROTRUSION_RADII` (÷ R): ``(v − c) · n / (r R)``, with ``c`` the mean of
  the surface within the Euclidean ball of radius ``r R`` around ``v`` and ``n`` the vertex normal.  It is
  positive on tips and ridges and negative in pits and creases, a multi-scale mean curvature of sorts: on a
  sphere of radius ρ the ball cuts a cap of height ``h = (r R)² / 2ρ`` whose centroid lies ``h / 2`` deep,
  so the value is ``r R / 4ρ``.  The surface is represented by its vertices weighted by their areas; on a
  mesh of more than :data:`PROTRUSION_SAMPLES` vertices, by that many vertices drawn once per mesh with
  probability proportional to their area (seeded, so a mesh always gets the same columns);
* ``HullDist``: the distance ÷ R from the vertex to the boundary of the mesh's convex hull (0 on the hull).

``benchmarks/model_variants.py`` (``train protrusion``) measured them in the learned model first.

**Sampling error** (``benchmarks/bench_shape.py``, against every vertex weighted by its area, on the
three largest SHREC'07 meshes of our data, 11.5k-15k vertices): the rank correlation of the sampled and
exact columns is 0.960-0.983 at 0.05R (a ball holds about 30 samples there) and 0.975-0.999 at 0.1R-0.3R;
the median error is 0.02-0.15 of the exact column's standard deviation.  **Cost** (the same benchmark,
on a shared 2-core machine): 1.0-1.4 s for all five columns on 11.5k-15k vertices and 15 s on 100k, with
the memory of one chunk of neighbourhood lists bounded whatever the mesh size (:data:`_CHUNK`).
"""

from __future__ import annotations

import numpy as np

from .mesh import Mesh

__all__ = ["PROTRUSION_RADII", "PROTRUSION_SAMPLES", "SHAPE_NAMES", "protrusion", "protrusions",
           "hull_distance", "shape_column", "shape_values"]

PROTRUSION_RADII = (0.05, 0.1, 0.2, 0.3)  #: ÷ R, the ball radii of the protrusion columns
PROTRUSION_SAMPLES = 4000  #: surface samples per mesh
#: the shape columns, in column order
SHAPE_NAMES = tuple(f"Protrusion({r:g})" for r in PROTRUSION_RADII) + ("HullDist",)
#: vertices per neighbourhood query: a ball holds at most the 4,000 samples, so one query's lists stay
#: below 1,024 x 4,000 pairs (about 100 MB at most) whatever the mesh size
_CHUNK = 1024


def _samples(mesh: Mesh, samples: int, seed: int) -> tuple[np.ndarray, np.ndarray]:
    """``(ids, weights)`` of the vertices standing for the surface: all of them weighted by area when there
    are at most ``samples``, else ``samples`` drawn with probability proportional to area, weighing 1."""
    a = np.asarray(mesh.vertex_areas, dtype=np.float64)
    ok = np.flatnonzero(a > 0)
    if len(ok) <= samples:
        return ok, a[ok]
    rng = np.random.default_rng(seed)
    ids = ok[rng.choice(len(ok), size=samples, replace=False, p=a[ok] / a[ok].sum())]
    return ids, np.ones(len(ids))


def protrusion(mesh: Mesh, radius: float, samples: int = PROTRUSION_SAMPLES, seed: int = 0,
               surface=None) -> np.ndarray:
    """``Protrusion(radius)`` of every vertex (see the module docstring); 0 where the ball holds no sample.

    ``surface``: ``(ids, weights)`` of the vertices standing for the surface (default: as the module
    docstring says)."""
    return protrusions(mesh, (radius,), samples, seed, surface)[0]


def protrusions(mesh: Mesh, radii, samples: int = PROTRUSION_SAMPLES, seed: int = 0, surface=None) -> list:
    """``[Protrusion(r) for r in radii]`` from one neighbourhood query per chunk of vertices, at the largest
    radius (the smaller balls are subsets of it)."""
    from scipy.spatial import cKDTree

    v = np.asarray(mesh.vertices, dtype=np.float64)
    radii = [float(r) for r in radii]
    out = [np.zeros(len(v)) for _ in radii]
    idx, w = _samples(mesh, samples, seed) if surface is None else surface
    if len(idx) == 0 or mesh.R <= 0 or not radii:
        return out
    tree = cKDTree(v[idx])
    pos = v[idx]
    normals = mesh.vertex_normals
    for s in range(0, len(v), _CHUNK):
        part = v[s:s + _CHUNK]
        near = cKDTree(part).sparse_distance_matrix(tree, max(radii) * mesh.R, output_type="coo_matrix")
        for k, radius in enumerate(radii):
            r = radius * mesh.R
            keep = near.data <= r
            rows, cols = near.row[keep], near.col[keep]
            wj = w[cols]
            mass = np.bincount(rows, weights=wj, minlength=len(part))
            total = np.stack([np.bincount(rows, weights=wj * pos[cols, a], minlength=len(part)) for a in range(3)],
                             axis=1)
            centre = total / np.where(mass > 0, mass, 1.0)[:, None]
            d = np.einsum("ij,ij->i", part - centre, normals[s:s + _CHUNK]) / r
            out[k][s:s + _CHUNK] = np.where(mass > 0, d, 0.0)
    return out


def hull_distance(mesh: Mesh) -> np.ndarray:
    """``HullDist``: distance ÷ R from each vertex to the boundary of the convex hull of the vertices (all
    zeros when the vertices span no volume: fewer than 4, or all on one plane)."""
    from scipy.spatial import ConvexHull, QhullError

    v = np.asarray(mesh.vertices, dtype=np.float64)
    if len(v) < 4 or mesh.R <= 0:
        return np.zeros(len(v))
    try:
        eq = ConvexHull(v).equations  # n · x + d <= 0 inside, n of unit length
    except QhullError:
        return np.zeros(len(v))
    out = np.concatenate([np.min(-(v[s:s + _CHUNK] @ eq[:, :3].T + eq[:, 3]), axis=1)
                          for s in range(0, len(v), _CHUNK)])
    return np.maximum(out, 0.0) / mesh.R


def shape_column(mesh: Mesh, name: str, seed: int = 0) -> np.ndarray:
    """The one shape column ``name`` of :data:`SHAPE_NAMES` (the value of :func:`shape_values` for it)."""
    if name == "HullDist":
        return hull_distance(mesh)
    if name not in SHAPE_NAMES:
        raise ValueError(f"not a shape column: {name!r} (one of {', '.join(SHAPE_NAMES)})")
    return protrusion(mesh, PROTRUSION_RADII[SHAPE_NAMES.index(name)], seed=seed)


def shape_values(mesh: Mesh, seed: int = 0) -> dict:
    """``{name: values}`` of every shape column of :data:`SHAPE_NAMES` (one draw of samples for all radii)."""
    out = dict(zip(SHAPE_NAMES, protrusions(mesh, PROTRUSION_RADII, seed=seed)))
    out["HullDist"] = hull_distance(mesh)
    return out
