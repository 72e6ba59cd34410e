"""The add-on inside Blender (real bpy module): registration and the predict operator."""

import bpy
import numpy as np
import pytest

import schelling_addon
from schelling_addon import attributes


@pytest.fixture
def addon():
    schelling_addon.register()
    yield
    schelling_addon.unregister()


def test_register_unregister_twice():
    for _ in range(2):
        schelling_addon.register()
        assert hasattr(bpy.ops.schelling, "predict")
        assert bpy.ops.schelling.predict.idname() == "SCHELLING_OT_predict"
        schelling_addon.unregister()
        assert "SCHELLING_OT_predict" not in dir(bpy.types)


def test_predict_operator_on_suzanne(addon, clean_scene):
    bpy.ops.mesh.primitive_monkey_add()
    obj = bpy.context.active_object
    assert bpy.ops.schelling.predict() == {"FINISHED"}
    me = obj.data
    sd = attributes.read_float(me)
    assert sd is not None and len(sd) == 507
    assert np.all((sd >= 0) & (sd <= 1)) and sd.max() > 3 * np.median(sd)
    # what the operator wrote is the shipped model's prediction on the object's mesh
    from schelling_addon.core.predict import predict_mesh
    from schelling_addon.mesh_data import mesh_from_object

    ref = predict_mesh(mesh_from_object(obj), k=0)
    assert not ref.method.startswith("interim")
    np.testing.assert_allclose(sd, ref.distribution, atol=1e-6)
    assert me.color_attributes.active_color.name == "schelling"
    rgba = attributes.read_color(me)
    hi, lo = np.argmax(sd), np.argmin(sd)
    assert not np.allclose(rgba[hi], rgba[lo])
    w = attributes.read_group(obj)
    assert np.allclose(w, sd, atol=1e-3)
    pts = list(obj["schelling_points"])
    assert len(pts) == 14 and pts[0] == int(np.argmax(sd))


def test_predict_operator_in_edit_mode_and_undo_flag(addon, clean_scene):
    bpy.ops.mesh.primitive_uv_sphere_add()
    obj = bpy.context.active_object
    bpy.ops.object.mode_set(mode="EDIT")
    assert bpy.ops.schelling.predict(points=5) == {"FINISHED"}
    assert obj.mode == "EDIT"
    bpy.ops.object.mode_set(mode="OBJECT")
    assert attributes.read_float(obj.data) is not None
    assert "UNDO" in bpy.types.SCHELLING_OT_predict.bl_options


def test_predict_operator_needs_a_mesh(addon, clean_scene):
    bpy.ops.object.empty_add()
    with pytest.raises(RuntimeError):
        bpy.ops.schelling.predict()  # poll fails: nothing to predict on
