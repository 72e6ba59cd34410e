"""Saliency-guided decimation: from a Schelling distribution to per-vertex collapse weights (paper section 9).

The paper keeps detail where people look by scaling each quadric error by ``S_D^2`` (section 9, Figure 11).
Blender's Decimate modifier (COLLAPSE) cannot scale the error; it *adds* a term instead.  In Blender's
``bmesh_decimate_collapse`` the cost of collapsing edge ``(a, b)`` of length ``L`` is::

    cost = quadric_error(a, b) + L * (2 - w_a - w_b) * factor

where ``w`` is the vertex-group weight and ``factor`` the modifier's ``vertex_group_factor``; an edge with
``w = 0`` at either end is never collapsed.  So the weight means "allowed to collapse": salient vertices
need *low* weights, and no weight may be zero or the target face count becomes unreachable.

:func:`decimation_weights` is the shipped mapping, in two steps:

1. **Spread** (:func:`spread_saliency`): a geodesic Gaussian blur of the saliency, standard deviation
   ``spread * R`` (``DEFAULT_SPREAD = 0.04``), divided by its maximum.  What issue 9 measures - and what a
   viewer looks at - is the neighbourhood of a Schelling point (within 0.05R), while a human S_D is a
   Gaussian of sigma 0.01R around each click: at 0.03R from a peak it is down to 1 % of it, so weights
   made from S_D itself protect the cores and leave most of each neighbourhood to collapse.  Blurred by
   0.04R, a peak keeps about half its height 0.05R away.
2. **Curve** (:func:`collapse_weights`)::

       w = 1 - strength * (1 - floor) * s ** gamma        (s = the spread saliency, in [0, 1])

   ``strength`` in [0, 1] says how much saliency is honoured (0: every weight 1, plain quadric
   decimation), ``floor`` > 0 is the smallest weight (the most salient vertex still collapses, at the
   highest extra cost), ``gamma`` shapes the curve (above 1 protects the peaks more than the shoulders).
   The saliency is made relative to its own maximum (:func:`relative_saliency`): a human S_D peaks near
   0.5, a predicted one near 1, a painted mask at 1, and all three should protect their peaks alike.
   ``floor`` only scales the largest extra cost by ``1 - floor`` - a role ``factor`` already plays - so
   it stays at 0.05.

The factor.  The extra term is a length, Blender's quadric error a sum of squared distances that grows
as the decimation gets coarser and differs from mesh to mesh (flat CAD parts cost nothing, sharp
creases a lot).  A factor fixed per mean edge length (the first version) therefore either did nothing
at 2 % or, on CAD-like meshes (SHREC'07 mech, table, bearing), made the modifier trade their creases
for salient detail, at several times the unweighted error on those meshes.  :func:`modifier_factor`
instead sets the factor against the error that unweighted decimation makes at the same target: with
``e0`` the RMS distance of the original vertices to the unweighted result (one extra evaluation of the
modifier), ``l`` the mean edge length and ``r`` the fraction of faces kept::

    vertex_group_factor = factor * e0^2 / (l * sqrt(r))

Reasoning: at the end of a decimation to ``r`` a vertex quadric holds about ``6 / r`` planes, so a
collapse costs about ``(12 / r) e0^2`` while the edges are about ``l / sqrt(r)`` long; the extra term
``L (2 - w_a - w_b) factor'`` then matches ``k`` times the frontier's quadric cost when ``factor'`` is
proportional to ``e0^2 / (l sqrt(r))``.  Both terms scale with the square of the mesh's size, the
factor follows the target, and a mesh that decimates without error gets no extra term at all.

The defaults are tuned by ``benchmarks/bench_decimation.py tune`` (the human S_D of 18 of the 35
SHREC'07 meshes, the other 17 held out; error = mean distance of the original vertices to the
decimated surface / R, salient region = within 0.05R of the human Schelling points; selection: the
lowest worst salient ratio over 10 %, 5 % and 2 % among the settings whose whole-mesh error stays within
15 % of unweighted at all three; grids spread 0.02-0.06 R, gamma 1.5-3, factor 120-300):
``spread = 0.04, gamma = 2, factor = 150``: salient 0.80 / 0.81 / 0.86 of unweighted for whole 1.11 /
1.10 / 1.13 on the tuning half, 0.83 / 0.88 / 0.94 for 1.10 / 1.09 / 1.08 held out (issue 9's
first-pass mapping without the spread: 0.90 / 0.90 / 0.90 and 0.86 / 0.86 / 0.94).

Why not issue 9's 0.70: the additive term.  ``L (2 - w_a - w_b)`` penalises long edges wherever the
weight is low, so protected regions stay finely and evenly meshed even along directions where the
surface is flat, which costs faces and buys no accuracy; a multiplied quadric (the paper's way) keeps
long edges where they are harmless.  With the 0.05R region itself as the weights (an oracle, not a
mapping; ``bench_decimation.py bound``) the modifier reaches at best 0.76 / 0.80 / 0.90 within the 15 %
whole-mesh bound (factor 70, 35 meshes), QSlim with the same region's quadrics x 11 0.61 / 0.63 / 0.65
for 1.09 / 1.08 / 1.06.  The shipped mapping (0.82 / 0.85 / 0.90 for 1.10 / 1.10 / 1.10 on all 35) is within 0.06 of that
bound; QSlim with a
spread saliency (``core.qslim.saliency_weights``: the headless ``decimate``'s default method and the
operator's Method QSlim) reaches 0.70 / 0.69 / 0.68.  Numbers, MeshLab and the predicted S_D: ``docs/decimation.md``.
"""

from __future__ import annotations

import numpy as np

__all__ = ["DEFAULT_STRENGTH", "DEFAULT_FLOOR", "DEFAULT_GAMMA", "DEFAULT_FACTOR", "DEFAULT_NORMALISE",
           "DEFAULT_SPREAD", "NORMALISE", "MAX_MODIFIER_FACTOR", "SALIENT_RADIUS", "relative_saliency",
           "spread_saliency", "collapse_weights", "decimation_weights", "modifier_factor", "ratio_for_faces",
           "salient_region", "surface_distances"]

DEFAULT_STRENGTH = 1.0  #: fraction of the weight range saliency may use
DEFAULT_FLOOR = 0.05  #: smallest weight: nothing is locked (0 would never collapse)
DEFAULT_GAMMA = 2.0  #: the curve: tuned (benchmarks/bench_decimation.py tune, see the module docstring)
DEFAULT_FACTOR = 150.0  #: against the unweighted error: tuned (see the module docstring)
DEFAULT_NORMALISE = "max"  #: how saliency is made relative before the curve (see :func:`relative_saliency`)
NORMALISE = ("max", "rank", "none")
MAX_MODIFIER_FACTOR = 1000.0  #: Blender's hard limit of ``vertex_group_factor``
SALIENT_RADIUS = 0.05  #: issue 9's salient region: vertices within this many R of a Schelling point
DEFAULT_SPREAD = 0.04  #: sigma / R of the geodesic blur that spreads saliency before the curve: tuned


def spread_saliency(mesh, saliency, spread: float = DEFAULT_SPREAD, normalise: str = DEFAULT_NORMALISE) -> np.ndarray:
    """Saliency spread over the neighbourhood people look at, in [0, 1] relative to its maximum.

    A geodesic Gaussian blur of standard deviation ``spread * R`` (``core.blur.GeodesicBlur``, the heat
    blur of the paper's ``Blur(p, k)``) of :func:`relative_saliency`, divided by its maximum again.
    ``spread = 0`` returns :func:`relative_saliency` unchanged.  Raises ``ValueError`` for a negative
    ``spread`` or a saliency of the wrong length.
    """
    if not (np.isfinite(spread) and spread >= 0.0):
        raise ValueError(f"spread must be 0 or more, got {spread}")
    s = relative_saliency(saliency, normalise)
    if len(s) != mesh.n_vertices:
        raise ValueError(f"{mesh.name}: {len(s)} saliency values for {mesh.n_vertices} vertices")
    if spread == 0.0 or not s.any() or mesh.n_faces == 0:
        return s
    from .blur import GeodesicBlur

    # the rational heat blur can ring slightly below 0 far from the peaks: relative_saliency clips it
    return relative_saliency(GeodesicBlur(mesh, spread * mesh.R)(s), "max")


def relative_saliency(saliency, normalise: str = DEFAULT_NORMALISE) -> np.ndarray:
    """Saliency in [0, 1] relative to the mesh itself; non-finite and negative values count as 0.

    ``"max"``: divided by its maximum (a human S_D peaks near 0.5, a predicted one near 1; a painted
    mask of ones stays 1).  ``"rank"``: the fraction of vertices whose value is at most this one (the top
    vertex is 1, ties share the highest rank).  ``"none"``: clipped to [0, 1] as given.
    """
    if normalise not in NORMALISE:
        raise ValueError(f"normalise must be one of {', '.join(NORMALISE)}, got {normalise!r}")
    s = np.asarray(saliency, dtype=np.float64).ravel()
    s = np.clip(np.where(np.isfinite(s), s, 0.0), 0.0, None)
    if normalise == "max":
        top = s.max() if len(s) else 0.0
        return s / top if top > 0 else np.zeros_like(s)
    if normalise == "rank":
        ranked = np.sort(s)
        return np.searchsorted(ranked, s, side="right") / max(len(s), 1)
    return np.clip(s, 0.0, 1.0)


def collapse_weights(saliency, strength: float = DEFAULT_STRENGTH, floor: float = DEFAULT_FLOOR,
                     gamma: float = DEFAULT_GAMMA, normalise: str = DEFAULT_NORMALISE) -> np.ndarray:
    """Per-vertex Decimate weights ("allowed to collapse") in ``[floor, 1]`` from a saliency.

    ``w = 1 - strength * (1 - floor) * s ** gamma`` with ``s = relative_saliency(saliency, normalise)``;
    non-finite saliency counts as 0 (collapsible).  Raises ``ValueError`` for parameters outside
    ``strength in [0, 1]``, ``floor in (0, 1]``, ``gamma > 0``.
    """
    _check_curve(strength, floor, gamma)
    s = relative_saliency(saliency, normalise)
    w = 1.0 - strength * (1.0 - floor) * s ** gamma
    return np.clip(w, floor, 1.0)


def _check_curve(strength, floor, gamma) -> None:
    if not 0.0 <= strength <= 1.0:
        raise ValueError(f"strength must be in [0, 1], got {strength}")
    if not 0.0 < floor <= 1.0:
        raise ValueError(f"floor must be in (0, 1] (a weight of 0 never collapses), got {floor}")
    if not gamma > 0.0:
        raise ValueError(f"gamma must be positive, got {gamma}")


def decimation_weights(mesh, saliency, strength: float = DEFAULT_STRENGTH, floor: float = DEFAULT_FLOOR,
                       gamma: float = DEFAULT_GAMMA, normalise: str = DEFAULT_NORMALISE,
                       spread: float = DEFAULT_SPREAD) -> np.ndarray:
    """The shipped mapping, saliency to Decimate weights: :func:`spread_saliency`, then :func:`collapse_weights`.

    Every parameter is checked before the blur is computed; ``ValueError`` names the bad one.
    """
    _check_curve(strength, floor, gamma)
    return collapse_weights(spread_saliency(mesh, saliency, spread, normalise), strength, floor, gamma, "none")


def modifier_factor(mean_edge_length: float, unweighted_error: float, ratio: float,
                    factor: float = DEFAULT_FACTOR) -> float:
    """Blender's ``vertex_group_factor``: ``factor * e0^2 / (l * sqrt(ratio))``, clipped to Blender's range.

    ``e0`` is the RMS distance of the original vertices to the *unweighted* result at the same target,
    ``l`` the mean edge length, ``ratio`` the fraction of faces kept (see the module docstring).
    """
    if not factor >= 0.0:
        raise ValueError(f"factor must be 0 or more, got {factor}")
    if not (np.isfinite(mean_edge_length) and mean_edge_length > 0):
        raise ValueError("the mesh has no edges of positive length")
    if not (np.isfinite(unweighted_error) and unweighted_error >= 0):
        raise ValueError(f"the unweighted error must be finite and 0 or more, got {unweighted_error}")
    if not 0.0 < ratio <= 1.0:
        raise ValueError(f"ratio must be in (0, 1], got {ratio}")
    return float(min(factor * unweighted_error ** 2 / (mean_edge_length * np.sqrt(ratio)), MAX_MODIFIER_FACTOR))


def ratio_for_faces(target: int, measured: dict, n_triangles: int) -> float:
    """Next Decimate ratio to try for ``target`` faces, given ``measured`` ``{ratio: faces}`` so far.

    Blender's ratio counts triangles and its result may re-join triangles into quads, so the face count is
    not proportional to the ratio; the search interpolates between the measured points bracketing the
    target (the first guess is ``target / n_triangles``).
    """
    if not measured:
        return float(np.clip(target / max(n_triangles, 1), 0.0, 1.0))
    pts = sorted(measured.items())
    lo = [(r, f) for r, f in pts if f <= target]
    hi = [(r, f) for r, f in pts if f > target]
    if lo and hi:
        (r0, f0), (r1, f1) = lo[-1], hi[0]
        if f1 == f0:
            return (r0 + r1) / 2
        return float(r0 + (target - f0) * (r1 - r0) / (f1 - f0))
    r, f = (lo[-1] if lo else hi[0])
    # one-sided: scale the nearest ratio by the face shortfall (faces grow about linearly with the ratio)
    return float(np.clip(r * target / max(f, 1), 0.0, 1.0))


def salient_region(mesh, sd, radius: float = SALIENT_RADIUS) -> np.ndarray:
    """Boolean mask of the vertices within ``radius * R`` (edge-graph geodesic) of the Schelling points of ``sd``.

    Issue 9's measure of "what people look at": the neighbourhoods of the paper's ``S_P`` (section 4).
    Empty when ``sd`` has no Schelling point.
    """
    from .geodesic import distances_from
    from .schelling import schelling_points

    sp = schelling_points(mesh, sd)
    if len(sp) == 0:
        return np.zeros(mesh.n_vertices, dtype=bool)
    d = distances_from(mesh, sp, limit=radius * mesh.R)
    return np.isfinite(d).any(axis=0)


def surface_distances(points, vertices, faces) -> np.ndarray:
    """Distance from each of ``points`` to the nearest point of the triangle surface ``(vertices, faces)``.

    Exact point-to-triangle distances through ``mathutils``' BVH tree (the one Blender module core may
    use); ``faces`` are triangles.
    """
    from mathutils import Vector
    from mathutils.bvhtree import BVHTree

    v = np.asarray(vertices, dtype=np.float64)
    f = np.asarray(faces, dtype=np.int64)
    if len(f) == 0:
        raise ValueError("the surface has no faces")
    tree = BVHTree.FromPolygons(v.tolist(), f.tolist(), all_triangles=True)
    return np.fromiter((tree.find_nearest(Vector(p))[3] for p in np.asarray(points, dtype=np.float64)),
                       dtype=np.float64, count=len(points))
