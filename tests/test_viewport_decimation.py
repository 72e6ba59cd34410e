"""Saliency-guided decimation: the collapse-weight mapping (core) and the Decimate-modifier driver (real bpy)."""

import bpy
import numpy as np
import pytest
from scipy.spatial import cKDTree

from schelling_addon import attributes
from schelling_addon.core.decimation import (MAX_MODIFIER_FACTOR, collapse_weights, decimation_weights, modifier_factor,
                                             ratio_for_faces, surface_distances)
from schelling_addon.core.meshio import read_val
from schelling_addon.decimation import (COLLAPSE_GROUP, MODIFIER_NAME, decimate_object, evaluated_arrays,
                                        evaluated_face_count)
from schelling_addon.importers import import_mesh_file
from schelling_addon.mesh_data import mesh_from_object
from conftest import DATA


def test_collapse_weights_mapping():
    s = np.linspace(0, 1, 11)
    w = collapse_weights(s, strength=1.0, floor=0.05, gamma=1.0)
    assert w[0] == 1.0 and w[-1] == pytest.approx(0.05)  # nothing locked: the floor stays above 0
    assert np.all(np.diff(w) < 0)  # more salient, less allowed to collapse
    assert np.allclose(collapse_weights(s, strength=0.0), 1.0)  # strength 0: plain decimation
    half = collapse_weights(s, strength=0.5, floor=0.05, gamma=1.0)
    assert np.allclose(1 - half, 0.5 * (1 - w))  # the extra cost (2 - w_a - w_b) scales with strength
    peaky = collapse_weights(s, gamma=3.0)
    assert np.all(peaky[1:-1] > w[1:-1])  # gamma > 1 protects only the strongest peaks
    odd = collapse_weights([np.nan, -1.0, 2.0, np.inf])
    assert np.allclose(odd, [1.0, 1.0, 0.05, 1.0])
    for bad in (dict(strength=1.5), dict(floor=0.0), dict(gamma=0.0)):
        with pytest.raises(ValueError):
            collapse_weights(s, **bad)


def test_modifier_factor_scales_with_the_mesh_and_the_target():
    assert modifier_factor(0.02, 0.001, 0.25, 10.0) == pytest.approx(10.0 * 1e-6 / (0.02 * 0.5))
    # 100 x the size: the error^2 / edge term grows 100 x, like Blender's quadric error against its length term
    assert modifier_factor(2.0, 0.1, 0.25, 10.0) == pytest.approx(100 * modifier_factor(0.02, 0.001, 0.25, 10.0))
    assert modifier_factor(1e-3, 1e3, 0.1, 10.0) == MAX_MODIFIER_FACTOR
    assert modifier_factor(0.02, 0.0, 0.1) == 0.0  # nothing lost unweighted: nothing to protect
    for bad in ((0.0, 0.1, 0.1), (0.02, np.nan, 0.1), (0.02, 0.1, 0.0), (0.02, 0.1, 0.1, -1.0)):
        with pytest.raises(ValueError):
            modifier_factor(*bad)


def test_ratio_search_steps():
    assert ratio_for_faces(500, {}, 5000) == pytest.approx(0.1)
    assert ratio_for_faces(500, {0.1: 400, 0.2: 600}, 5000) == pytest.approx(0.15)  # interpolates the bracket
    assert ratio_for_faces(500, {0.1: 400}, 5000) == pytest.approx(0.125)  # scales a one-sided guess
    assert 0.0 <= ratio_for_faces(10, {0.001: 900}, 5000) <= 0.001


@pytest.fixture
def human(clean_scene):
    obj = import_mesh_file(DATA / "9.off")[0].obj
    sd = np.asarray(read_val(DATA / "9.val"), dtype=np.float64)
    return obj, sd / sd.max()


def test_saliency_keeps_salient_vertices(human):
    obj, s = human
    v = np.array([tuple(x.co) for x in obj.data.vertices])
    hi, lo = s > 0.3, s < 0.05
    assert hi.sum() >= 40 and lo.sum() > 1000
    kept, err = {}, {}
    for strength in (0.0, 1.0):
        res = decimate_object(obj, saliency=s, ratio=0.1, strength=strength)
        assert res["faces_before"] == 5274 and res["faces_after"] < 0.12 * 5274
        V, F = evaluated_arrays(obj)
        _, near = cKDTree(v).query(V)  # each remaining vertex stands for its nearest original one
        k = np.bincount(near, minlength=len(v)) > 0
        kept[strength] = (k[hi].mean(), k[lo].mean())
        err[strength] = surface_distances(v[hi], V, F).mean()
    (hi0, lo0), (hi1, lo1) = kept[0.0], kept[1.0]
    assert hi1 > 2 * lo1  # with saliency, salient vertices survive far more often than the rest
    assert hi1 > 1.5 * hi0  # and far more often than without saliency
    assert err[1.0] < 0.8 * err[0.0]  # the salient surface is reproduced more closely


def test_face_target_is_reached_and_the_modifier_stays_live(human):
    obj, s = human
    res = decimate_object(obj, saliency=s, faces=700)
    assert abs(res["faces_after"] - 700) <= 0.02 * 700
    mod = res["modifier"]
    assert mod.name == MODIFIER_NAME and mod.show_viewport and evaluated_face_count(obj) == res["faces_after"]
    assert len(obj.data.polygons) == 5274  # non-destructive
    assert 0 < res["vertex_group_factor"] <= MAX_MODIFIER_FACTOR
    assert res["evaluations"] >= 2  # the unweighted evaluation that sets the factor, then the search
    w = attributes.read_group(obj, COLLAPSE_GROUP)
    assert np.allclose(w, decimation_weights(mesh_from_object(obj), s), atol=0.5 / attributes.WEIGHT_BINS + 1e-6)
    # a second call reuses the modifier; apply makes it permanent
    res = decimate_object(obj, saliency=s, ratio=0.3, apply=True)
    assert res["modifier"] is None and not obj.modifiers and len(obj.data.polygons) == res["faces_after"]
    assert obj.vertex_groups.get(COLLAPSE_GROUP) is None


def test_default_saliency_is_the_attribute(human):
    obj, s = human
    with pytest.raises(ValueError, match="Predict first"):
        decimate_object(obj, ratio=0.5)
    attributes.write_values(obj, s)
    res = decimate_object(obj, ratio=0.5)
    assert res["faces_after"] < 5274


def test_bad_input_changes_nothing(human):
    obj, s = human
    cases = [dict(saliency=s[:-1], ratio=0.5), dict(saliency=s, ratio=0.0), dict(saliency=s, ratio=1.5),
             dict(saliency=s, ratio=0.5, faces=100), dict(saliency=s), dict(saliency=s, faces=10 ** 7),
             dict(saliency=s, ratio=0.5, floor=0.0)]
    for kw in cases:
        with pytest.raises(ValueError):
            decimate_object(obj, **kw)
        assert not obj.modifiers and obj.vertex_groups.get(COLLAPSE_GROUP) is None
    bpy.ops.object.empty_add()
    with pytest.raises(ValueError, match="not a mesh"):
        decimate_object(bpy.context.active_object, ratio=0.5)
    bpy.context.view_layer.objects.active = obj
    bpy.ops.object.mode_set(mode="EDIT")
    with pytest.raises(ValueError, match="Object Mode"):
        decimate_object(obj, saliency=s, ratio=0.5)
    bpy.ops.object.mode_set(mode="OBJECT")


def test_qslim_object_decimates_in_place_and_carries_the_saliency(human):
    from schelling_addon.decimation import qslim_object

    obj, s = human
    attributes.write_values(obj, s)
    mat = bpy.data.materials.new("skin")
    obj.data.materials.append(mat)
    obj.location = (1.0, 2.0, 3.0)
    decimate_object(obj, ratio=0.5)  # a live modifier first: QSlim replaces it
    v = np.array([tuple(x.co) for x in obj.data.vertices])
    name = obj.data.name
    calls = []
    res = qslim_object(obj, ratio=0.1, progress=calls.append)
    me = obj.data
    assert res["faces_before"] == 5274 and res["faces_after"] == len(me.polygons) and 520 <= len(me.polygons) <= 527
    assert {len(p.vertices) for p in me.polygons} == {3} and me.name == name and list(me.materials) == [mat]
    assert not obj.modifiers and obj.vertex_groups.get(COLLAPSE_GROUP) is None  # nothing decimates it again
    assert tuple(obj.location) == (1.0, 2.0, 3.0)
    assert calls and all(0.0 <= c <= 1.0 for c in calls) and calls == sorted(calls)
    # each surviving vertex keeps the saliency of the input vertex it came from
    carried = attributes.read_float(me)
    V = np.array([tuple(x.co) for x in me.vertices])
    _, near = cKDTree(v).query(V)
    assert carried is not None and attributes.read_group(obj) is not None
    moved = np.linalg.norm(V - v[near], axis=1)
    assert np.mean(np.abs(carried - s[near])[moved < 1e-6]) < 1e-6  # vertices QSlim did not move
    assert carried.max() > 0.9  # the peak survives: QSlim protects it
    bare = me.copy()
    bare.attributes.remove(bare.attributes[attributes.FLOAT_ATTR])
    with pytest.raises(ValueError, match="Predict first"):
        qslim_object(bpy.data.objects.new("bare", bare), ratio=0.5)


def test_qslim_object_bad_input_changes_nothing(human):
    from schelling_addon.decimation import qslim_object

    obj, s = human
    for kw in (dict(saliency=s[:-1], ratio=0.5), dict(saliency=s, ratio=0.0), dict(saliency=s, ratio=0.5, faces=9),
               dict(saliency=s), dict(saliency=s, faces=10 ** 7), dict(saliency=s, ratio=0.5, floor=2.0)):
        with pytest.raises(ValueError):
            qslim_object(obj, **kw)
        assert len(obj.data.polygons) == 5274
    for budget in (-0.5, float("nan")):
        with pytest.raises(ValueError, match="budget"):
            qslim_object(obj, saliency=s, ratio=0.5, budget=budget)
        assert len(obj.data.polygons) == 5274
    with pytest.raises(ValueError, match="floor"):
        qslim_object(obj, saliency=s, ratio=0.5, budget=0.15, floor=2.0)
    assert len(obj.data.polygons) == 5274
    res = qslim_object(obj, faces=1000, strength=0.0)  # plain QSlim, no saliency needed
    assert res["faces_after"] <= 1000 and attributes.read_float(obj.data) is None


def test_qslim_object_with_a_budget_reports_what_it_kept(human):
    from schelling_addon.decimation import qslim_object

    obj, s = human
    res = qslim_object(obj, saliency=s, ratio=0.1, budget=0.15)
    assert 520 <= res["faces_after"] <= 527 and 0.9 < res["whole_ratio"] <= 1.15
    assert res["floor"] < 0.02  # the human S_D on this mesh leaves budget: a stronger floor than the fixed one
