"""Saliency-guided decimation in Blender: a Decimate modifier (COLLAPSE) driven by collapse weights.

:func:`decimate_object` is the one entry point; the ``schelling.decimate`` operator and the headless
``decimate`` command both call it.  The saliency (the ``schelling_sd`` attribute by default) is spread
over the neighbourhood people look at (:func:`core.decimation.spread_saliency`, a geodesic blur) and
becomes per-vertex collapse weights (:func:`core.decimation.decimation_weights`), written to the helper
vertex group ``schelling_collapse`` (the contract's group ``schelling`` keeps the saliency itself); the
modifier ``Schelling Decimate`` reads it.  The modifier stays live (non-destructive) unless ``apply``.

:func:`qslim_object` is the other way, destructive: the paper's method (QSlim with saliency-scaled
quadrics, ``core.qslim``), which protects the salient region more than the modifier can
(docs/decimation.md); the operator's *Method* chooses it, and it is the headless ``decimate``'s default.

Targets: a ``ratio`` is Blender's own (it counts triangles); a ``faces`` count is reached by a short
search on the evaluated mesh (Blender re-joins triangles into quads where it can, so the face count is not
proportional to the ratio) and lands within ``tolerance`` (2 % by default) of the target when the
mesh allows it.
"""

from __future__ import annotations

import bpy
import numpy as np

from . import attributes
from .mesh_data import _arrays, mesh_from_object
from .core.decimation import (DEFAULT_FACTOR, DEFAULT_FLOOR, DEFAULT_GAMMA, DEFAULT_NORMALISE, DEFAULT_SPREAD,
                              DEFAULT_STRENGTH, decimation_weights, modifier_factor, ratio_for_faces,
                              surface_distances)

__all__ = ["MODIFIER_NAME", "COLLAPSE_GROUP", "decimate_object", "qslim_object", "evaluated_face_count",
           "evaluated_arrays", "mean_edge_length"]

MODIFIER_NAME = "Schelling Decimate"
COLLAPSE_GROUP = "schelling_collapse"
MAX_STEPS = 8
ERROR_SAMPLES = 4000  #: original vertices sampled to measure the unweighted error that sets the factor


def mean_edge_length(me: bpy.types.Mesh) -> float:
    """Mean length of the mesh's edges (object space), in bulk."""
    n = len(me.vertices)
    co = np.empty(n * 3, dtype=np.float64)
    me.vertices.foreach_get("co", co)
    ev = np.empty(len(me.edges) * 2, dtype=np.int64)
    me.edges.foreach_get("vertices", ev)
    co, ev = co.reshape(n, 3), ev.reshape(-1, 2)
    return float(np.linalg.norm(co[ev[:, 0]] - co[ev[:, 1]], axis=1).mean()) if len(ev) else 0.0


def _evaluated(obj):
    depsgraph = bpy.context.evaluated_depsgraph_get()
    depsgraph.update()
    return obj.evaluated_get(depsgraph)


def evaluated_face_count(obj) -> int:
    """Faces of the object as the viewport shows it (all enabled modifiers evaluated)."""
    return len(_evaluated(obj).data.polygons)


def evaluated_arrays(obj):
    """``(vertices (n, 3) float64, triangles (m, 3) int64)`` of the evaluated object, in object space."""
    ob = _evaluated(obj)
    try:
        return _arrays(ob.to_mesh())  # the same bulk read as for the original mesh
    finally:
        ob.to_mesh_clear()


def _modifier(obj):
    mod = obj.modifiers.get(MODIFIER_NAME)
    if mod is not None and mod.type != "DECIMATE":
        obj.modifiers.remove(mod)
        mod = None
    if mod is None:
        mod = obj.modifiers.new(MODIFIER_NAME, "DECIMATE")
    mod.decimate_type = "COLLAPSE"
    mod.show_viewport = True
    return mod


def _saliency(obj, saliency):
    if saliency is None:
        saliency = attributes.read_float(obj.data)
        if saliency is None:
            raise ValueError(f"{obj.name}: no '{attributes.FLOAT_ATTR}' attribute; run Predict first, "
                             "or decimate with strength 0")
    s = np.asarray(saliency, dtype=np.float64).ravel()
    if len(s) != len(obj.data.vertices):
        raise ValueError(f"{obj.name}: {len(s)} saliency values for {len(obj.data.vertices)} vertices")
    return s


def _check_target(obj, ratio, faces) -> None:
    """``ValueError`` (one line) unless ``obj`` is a mesh object in Object Mode and exactly one target is valid."""
    if obj is None or obj.type != "MESH":
        raise ValueError(f"{getattr(obj, 'name', obj)!s} is not a mesh object")
    if obj.mode != "OBJECT":
        raise ValueError(f"{obj.name}: decimation needs Object Mode (the object is in {obj.mode.title()} Mode)")
    if (ratio is None) == (faces is None):
        raise ValueError("give exactly one target: a ratio or a face count")
    if ratio is not None and not 0.0 < ratio <= 1.0:
        raise ValueError(f"ratio must be in (0, 1], got {ratio}")


def decimate_object(obj, saliency=None, ratio: float | None = None, faces: int | None = None,
                    strength: float = DEFAULT_STRENGTH, apply: bool = False, floor: float = DEFAULT_FLOOR,
                    gamma: float = DEFAULT_GAMMA, factor: float = DEFAULT_FACTOR, tolerance: float = 0.02,
                    progress=None, normalise: str = DEFAULT_NORMALISE, spread: float = DEFAULT_SPREAD) -> dict:
    """Decimate ``obj`` with a saliency-driven Decimate modifier; give exactly one of ``ratio`` and ``faces``.

    ``saliency``: per-vertex values in [0, 1] (default: the ``schelling_sd`` attribute); ignored when
    ``strength`` is 0 (plain quadric decimation).  ``spread`` (sigma of the geodesic blur, in R; 0: none)
    and ``normalise``, ``strength``, ``floor``, ``gamma`` shape the collapse weights; ``factor`` sets the
    modifier's vertex-group factor against the error of unweighted decimation to the same target, which
    one extra evaluation measures first
    (``core.decimation``; the defaults are the mapping tuned in ``benchmarks/bench_decimation.py``).
    ``progress(done, total)`` is called after each evaluation of the modifier (a face target takes up
    to ``MAX_STEPS``, plus the unweighted one).  The object must be in Object Mode.  Returns
    ``dict(faces_before, faces_after, modifier, ratio, vertex_group_factor, evaluations)``; ``modifier`` is
    the live modifier, or None once applied.
    Raises ``ValueError`` with a one-line reason for bad input; the object is then left unchanged.
    """
    _check_target(obj, ratio, faces)
    me = obj.data
    faces_before = len(me.polygons)
    if faces_before <= 3:
        raise ValueError(f"{obj.name}: the mesh has {faces_before} faces; Decimate needs more than 3")
    if faces is not None and not 0 < faces <= faces_before:
        raise ValueError(f"face target must be between 1 and {faces_before}, got {faces}")
    weighted = strength > 0
    # validate everything before touching the object, so bad input changes nothing
    weights = None
    if weighted:
        values = _saliency(obj, saliency)
        weights = decimation_weights(mesh_from_object(obj), values, strength, floor, gamma, normalise, spread)
    edge_length = mean_edge_length(me)
    if weighted:
        modifier_factor(edge_length, 0.0, ratio or 1.0, factor)  # raises for a bad factor or no edges
    sizes = np.empty(faces_before, dtype=np.int32)
    me.polygons.foreach_get("loop_total", sizes)
    n_tris = int((sizes - 2).sum())

    mod = _modifier(obj)
    mod.vertex_group = ""
    mod.invert_vertex_group = False
    mod.vertex_group_factor = 1.0
    if obj.vertex_groups.get(COLLAPSE_GROUP) is not None:
        obj.vertex_groups.remove(obj.vertex_groups[COLLAPSE_GROUP])
    evaluations = 0
    if weighted:
        # the factor is set against the unweighted error at this target (core.decimation's docstring)
        first = ratio if ratio is not None else ratio_for_faces(faces, {}, n_tris)
        mod.ratio = first
        e0 = _unweighted_error(obj, me)
        evaluations += 1
        attributes.write_group(obj, weights, name=COLLAPSE_GROUP)
        mod.vertex_group = COLLAPSE_GROUP
        mod.vertex_group_factor = modifier_factor(edge_length, e0, first, factor)

    if ratio is not None:
        mod.ratio = ratio
        faces_after = evaluated_face_count(obj)
        evaluations += 1
    else:
        measured, best = {}, None
        for _ in range(MAX_STEPS):
            r = ratio_for_faces(faces, measured, n_tris)
            if r in measured:
                break
            mod.ratio = r
            got = evaluated_face_count(obj)
            evaluations += 1
            if progress is not None:
                progress(evaluations, MAX_STEPS + int(weighted))
            measured[r] = got
            if best is None or abs(got - faces) < abs(measured[best] - faces):
                best = r
            if abs(got - faces) <= tolerance * faces:
                break
        mod.ratio = best
        faces_after = measured[best]
    result = dict(faces_before=faces_before, faces_after=faces_after, modifier=mod, ratio=float(mod.ratio),
                  vertex_group_factor=float(mod.vertex_group_factor), evaluations=evaluations)
    if apply:
        _apply(obj, mod)
        result["modifier"] = None
        result["faces_after"] = len(obj.data.polygons)
    return result


def _unweighted_error(obj, me, samples: int = ERROR_SAMPLES) -> float:
    """RMS distance of (up to ``samples`` evenly strided) original vertices to the evaluated surface."""
    n = len(me.vertices)
    co = np.empty(n * 3, dtype=np.float64)
    me.vertices.foreach_get("co", co)
    co = co.reshape(n, 3)[::max(1, n // samples)]
    V, F = evaluated_arrays(obj)
    if len(F) == 0:
        return 0.0
    return float(np.sqrt(np.mean(surface_distances(co, V, F) ** 2)))


def _apply(obj, mod) -> None:
    """Apply the modifier to the mesh data; the helper group and stale point ids go with it."""
    with bpy.context.temp_override(object=obj, active_object=obj, selected_objects=[obj],
                                   selected_editable_objects=[obj]):
        bpy.ops.object.modifier_apply(modifier=mod.name)
    _forget_old_mesh(obj)


def _forget_old_mesh(obj) -> None:
    """After a destructive decimation: the helper group and the point ids of the mesh before it go."""
    vg = obj.vertex_groups.get(COLLAPSE_GROUP)
    if vg is not None:
        obj.vertex_groups.remove(vg)
    if "schelling_points" in obj:
        del obj["schelling_points"]  # vertex ids of the mesh before decimation


def qslim_object(obj, saliency=None, ratio: float | None = None, faces: int | None = None,
                 strength: float = DEFAULT_STRENGTH, spread: float | None = None, gamma: float | None = None,
                 floor: float | None = None, budget: float | None = None, progress=None) -> dict:
    """Replace ``obj``'s mesh by QSlim's saliency-weighted decimation of it (destructive; give one target).

    ``ratio`` keeps that fraction of the triangles, ``faces`` aims at that many (the result is all
    triangles, so a face is a triangle).  ``saliency`` as in :func:`decimate_object` (default: the
    ``schelling_sd`` attribute; ignored when ``strength`` is 0: plain QSlim); ``spread``, ``gamma`` and
    ``floor`` default to QSlim's tuned mapping (``core.qslim.saliency_weights``).  The new mesh keeps the
    object's transform and material slots, and the Schelling attributes (float, colour, group) where the
    object had them, carried over from the input vertex each output vertex came from; UV maps, other
    attributes and vertex-group weights, per-face materials and the extracted points (vertex ids) are
    not carried.  A live ``Schelling Decimate`` modifier is removed (it would decimate the result again).
    ``budget`` (for example ``core.qslim.BUDGET``, 0.15): search the floor instead (``core.qslim.budgeted``,
    starting at ``floor``): of the runs whose whole-mesh error stays within ``budget`` of plain QSlim's,
    the one with the least saliency-weighted error, at about eight times the time (QSlim runs); None:
    the fixed mapping.  ``progress(fraction)`` is called about once a second.  Returns
    ``dict(faces_before, faces_after, ratio)`` (``ratio``: triangles after / before), with ``floor``,
    ``whole_ratio`` and ``weighted_ratio`` (the errors / plain QSlim's) when ``budget`` searched.  Raises
    ``ValueError`` with a one-line reason for bad input; the object is then left unchanged.
    """
    from .core import qslim as cq

    _check_target(obj, ratio, faces)
    old = obj.data
    faces_before = len(old.polygons)
    mesh = mesh_from_object(obj)
    if mesh.n_faces <= 3:
        raise ValueError(f"{obj.name}: the mesh has {mesh.n_faces} triangles; QSlim needs more than 3")
    if faces is not None and not 0 < faces <= mesh.n_faces:
        raise ValueError(f"face target must be between 1 and {mesh.n_faces} (the triangles), got {faces}")
    if budget is not None and not (np.isfinite(budget) and budget >= 0.0):
        raise ValueError(f"budget must be 0 or more, got {budget}")
    target = faces if faces is not None else max(4, int(ratio * mesh.n_faces))
    weights, searched = None, {}
    if strength > 0 and budget is not None:
        start = cq.SPREAD_FLOOR if floor is None else float(floor)
        if not 0.0 < start <= 1.0:
            raise ValueError(f"floor must be in (0, 1], got {floor}")
        weights_of = cq.floor_weights(mesh, _saliency(obj, saliency), spread=spread, gamma=gamma, strength=strength)
        ((V, F, original),), (info,) = cq.budgeted(mesh.vertices, mesh.faces, [target], weights_of, budget=budget,
                                                   start=start, ladder=cq.FLOOR_LADDER + (start,),
                                                   progress=progress, with_indices=True)
        searched = {k: info[k] for k in ("floor", "whole_ratio", "weighted_ratio")}
    else:
        if strength > 0:
            mapping = {k: v for k, v in dict(spread=spread, gamma=gamma, floor=floor).items() if v is not None}
            weights = cq.saliency_weights(mesh, _saliency(obj, saliency), strength=strength, **mapping)
        (V, F, original), = cq.QSlim(mesh.vertices, mesh.faces, weights).run([target], progress=progress,
                                                                            with_indices=True)
    carried = attributes.read_float(old)
    me = bpy.data.meshes.new(old.name)
    me.from_pydata(V.tolist(), [], F.tolist())
    me.update()
    for mat in old.materials:
        me.materials.append(mat)
    name = old.name
    obj.data = me  # the object keeps its transform
    if old.users == 0:
        bpy.data.meshes.remove(old)
        me.name = name
    mod = obj.modifiers.get(MODIFIER_NAME)
    if mod is not None:  # a live saliency modifier would decimate the result again
        obj.modifiers.remove(mod)
    _forget_old_mesh(obj)
    if carried is not None:
        attributes.write_values(obj, np.asarray(carried, dtype=np.float64)[original])
    return dict(faces_before=faces_before, faces_after=len(F), ratio=len(F) / mesh.n_faces, **searched)
