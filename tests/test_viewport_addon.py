"""The add-on in the viewport (real bpy module, background): registration, panel, menus, and the operators
predict, extract, sync and decimate on the real SHREC'07 human; the gpu path guarded in background mode."""

import bpy
import bmesh  # importable only once bpy is (in the bpy module)
import numpy as np
import pytest

import schelling_addon
from schelling_addon import attributes, drawing
from schelling_addon.core.colormap import apply_ramp, invert_ramp, RAMPS
from schelling_addon.core.meshio import read_val
from schelling_addon.decimation import COLLAPSE_GROUP, MODIFIER_NAME, evaluated_face_count
from schelling_addon.importers import import_mesh_file
from schelling_addon.operators.sync import VIEW_COLOR, SyncError, reconcile
from conftest import DATA

OPERATORS = ("predict", "extract_points", "sync", "decimate", "collect", "study", "paint", "show_colours")
PANELS = ("VIEW3D_PT_schelling", "VIEW3D_PT_schelling_predict", "VIEW3D_PT_schelling_points",
          "VIEW3D_PT_schelling_decimate", "VIEW3D_PT_schelling_collect")


@pytest.fixture
def addon():
    schelling_addon.register()
    yield
    schelling_addon.unregister()


@pytest.fixture
def human(addon, clean_scene):
    obj = import_mesh_file(DATA / "9.off")[0].obj
    bpy.context.view_layer.objects.active = obj
    obj.select_set(True)
    return obj


def _menu_ids(menu):
    return {getattr(f, "__module__", "") for f in menu._dyn_ui_initialize()}


def test_register_unregister_the_whole_addon_twice():
    for _ in range(2):
        schelling_addon.register()
        for name in OPERATORS:
            op = getattr(bpy.ops.schelling, name)
            assert op.idname() == f"SCHELLING_OT_{name}"
            rna = op.get_rna_type()
            assert rna.name and len(rna.description) > 40  # searchable (F3) with a tooltip
        for p in PANELS:
            assert hasattr(bpy.types, p)
            assert getattr(bpy.types, p).bl_category == "Schelling"
        assert hasattr(bpy.types.Scene, "schelling") and hasattr(bpy.types, "VIEW3D_MT_schelling")
        assert "schelling_addon.ui.menus" in _menu_ids(bpy.types.VIEW3D_MT_object)
        schelling_addon.unregister()
        for name in OPERATORS:
            assert f"SCHELLING_OT_{name}" not in dir(bpy.types)
        for p in PANELS:
            assert not hasattr(bpy.types, p)
        assert not hasattr(bpy.types.Scene, "schelling")
        assert "schelling_addon.ui.menus" not in _menu_ids(bpy.types.VIEW3D_MT_object)


def test_undo_flags():
    from schelling_addon.operators import collect, decimate, points, sync

    for cls in (points.SCHELLING_OT_extract_points, sync.SCHELLING_OT_sync, decimate.SCHELLING_OT_decimate):
        assert {"REGISTER", "UNDO"} <= cls.bl_options
    assert "UNDO" not in collect.SCHELLING_OT_collect.bl_options  # it changes no data


def test_extract_points_three_ways(human):
    obj = human
    assert bpy.ops.schelling.predict() == {"FINISHED"}
    sd = attributes.read_float(obj.data)
    assert bpy.ops.schelling.extract_points(count=10, separation=0.05, output="OBJECT") == {"FINISHED"}
    ids = list(obj["schelling_points"])
    assert len(ids) == 10 and ids[0] == int(np.argmax(sd))
    child = next(c for c in obj.children if c.type == "MESH")
    assert child.parent == obj and len(child.data.vertices) == 10
    vid = np.empty(10, dtype=np.int32)
    child.data.attributes["vertex"].data.foreach_get("value", vid)
    assert vid.tolist() == ids
    co = np.array([tuple(v.co) for v in child.data.vertices])
    me_co = np.array([tuple(obj.data.vertices[i].co) for i in ids])
    assert np.allclose(co, me_co, atol=1e-6)
    # moving the mesh moves the points with it (parented in the mesh's object space)
    obj.location = (1.0, 2.0, 3.0)
    bpy.context.view_layer.update()
    assert np.allclose(np.array(child.matrix_world.translation), [1, 2, 3])
    # re-running replaces the previous points; empties mode
    assert bpy.ops.schelling.extract_points(count=6, output="EMPTIES") == {"FINISHED"}
    kids = list(obj.children)
    assert len(kids) == 6 and all(k.type == "EMPTY" for k in kids)
    assert sorted(k["vertex"] for k in kids) == sorted(obj["schelling_points"])
    # vertex selection mode: exactly the points selected, visible in Edit Mode
    assert bpy.ops.schelling.extract_points(count=8, output="SELECT") == {"FINISHED"}
    assert not obj.children
    bpy.ops.object.mode_set(mode="EDIT")
    bm = bmesh.from_edit_mesh(obj.data)
    sel = sorted(v.index for v in bm.verts if v.select)
    bpy.ops.object.mode_set(mode="OBJECT")
    assert sel == sorted(obj["schelling_points"]) and len(sel) == 8


def test_extract_needs_a_prediction(human):
    with pytest.raises(RuntimeError):  # poll fails without 'schelling_sd'
        bpy.ops.schelling.extract_points()


def _paint_weights(obj, ids, w):
    vg = obj.vertex_groups[attributes.GROUP]
    vg.add([int(i) for i in ids], w, "REPLACE")


def _paint_colour(obj, ids, rgba):
    col = obj.data.color_attributes[attributes.COLOR_ATTR]
    for i in ids:
        col.data[int(i)].color = rgba


def test_sync_from_weight_paint_and_from_vertex_paint(human):
    obj = human
    sd = np.asarray(read_val(DATA / "9.val"), dtype=np.float64)
    attributes.write_values(obj, sd, ramp="heat")  # written with another ramp than the preference
    rng = np.random.default_rng(1)
    wids = rng.choice(len(sd), 40, replace=False)
    _paint_weights(obj, wids, 0.9)
    assert bpy.ops.schelling.sync() == {"FINISHED"}
    new = attributes.read_float(obj.data)
    assert np.allclose(new[wids], 0.9, atol=1e-6)
    rest = np.setdiff1d(np.arange(len(sd)), wids)
    assert np.allclose(new[rest], sd[rest], atol=1e-6)
    rgba = attributes.read_color(obj.data)
    assert np.allclose(rgba[wids], apply_ramp(np.full(40, 0.9), "heat"), atol=1e-5)  # the heat ramp kept
    # vertex paint: a black brush on the heat ramp is the lowest value; any colour maps by lightness
    cids = np.setdiff1d(rng.choice(len(sd), 60, replace=False), wids)
    _paint_colour(obj, cids, (0.0, 0.0, 0.0, 1.0))
    grey = cids[:10]
    _paint_colour(obj, grey, (0.3, 0.3, 0.3, 1.0))
    assert bpy.ops.schelling.sync() == {"FINISHED"}
    after = attributes.read_float(obj.data)
    assert np.allclose(after[cids[10:]], 0.0, atol=1e-6)
    expect_grey = invert_ramp(np.array([[0.3, 0.3, 0.3, 1.0]]), "heat")[0]
    assert 0.05 < expect_grey < 0.95 and np.allclose(after[grey], expect_grey, atol=1e-6)
    w = attributes.read_group(obj)
    assert np.allclose(w, after, atol=0.5 / attributes.WEIGHT_BINS + 1e-6)  # the group follows the colour


def test_sync_conflict_changes_nothing(human):
    obj = human
    sd = np.asarray(read_val(DATA / "9.val"), dtype=np.float64)
    attributes.write_values(obj, sd)
    _paint_weights(obj, [10, 11], 0.8)
    _paint_colour(obj, [10, 11], (0.0, 0.0, 0.0, 1.0))  # both painted, to different values
    with pytest.raises(RuntimeError, match="painted differently"):
        bpy.ops.schelling.sync()
    assert np.allclose(attributes.read_float(obj.data), sd, atol=1e-6)  # nothing was written
    assert bpy.ops.schelling.sync(source="WEIGHTS") == {"FINISHED"}  # the artist chooses
    assert np.allclose(attributes.read_float(obj.data)[[10, 11]], 0.8, atol=1e-6)


def test_reconcile_cases():
    sd = np.linspace(0, 1, 50)
    rgba = apply_ramp(sd, "ocean")
    w = sd.copy()
    res = reconcile(sd, rgba, w)
    assert res.source == "nothing" and res.changed == 0 and res.ramp == "ocean"
    res = reconcile(None, rgba, None, ramp="ocean")  # only a colour: read back through the ramp
    assert res.source == "colour" and np.allclose(res.values, sd, atol=1e-6)
    w2 = w.copy()
    w2[::3] = 0.5
    res = reconcile(None, apply_ramp(w2, "paper"), w2, ramp="paper")  # colour and weights agree
    assert np.allclose(res.values, w2, atol=1e-3)
    with pytest.raises(SyncError, match="choose the source"):
        reconcile(None, rgba, np.zeros(50))
    with pytest.raises(SyncError, match="matches no colour ramp"):
        reconcile(sd, np.random.default_rng(0).random((50, 4)), w)
    for name in RAMPS:  # the inverse of each ramp on its own colours
        t = np.random.default_rng(2).random(500)
        assert np.abs(invert_ramp(apply_ramp(t, name), name) - t).max() < 1e-3


def test_decimate_operator_ratio_faces_apply(human):
    obj = human
    attributes.write_values(obj, np.asarray(read_val(DATA / "9.val")))
    n = len(obj.data.polygons)
    assert bpy.ops.schelling.decimate(target="RATIO", ratio=0.25) == {"FINISHED"}
    mod = obj.modifiers[MODIFIER_NAME]
    assert mod.type == "DECIMATE" and mod.decimate_type == "COLLAPSE" and mod.vertex_group == COLLAPSE_GROUP
    assert len(obj.data.polygons) == n  # live: the mesh data is untouched
    assert evaluated_face_count(obj) < 0.3 * n
    assert bpy.ops.schelling.decimate(target="FACES", faces=800) == {"FINISHED"}
    assert len(obj.modifiers) == 1  # the same modifier, updated
    assert abs(evaluated_face_count(obj) - 800) <= 0.02 * 800
    assert bpy.ops.schelling.decimate(target="FACES", faces=800, apply=True) == {"FINISHED"}
    assert not obj.modifiers and abs(len(obj.data.polygons) - 800) <= 0.02 * 800
    assert obj.vertex_groups.get(COLLAPSE_GROUP) is None
    assert attributes.read_float(obj.data) is not None  # the saliency is carried onto the decimated mesh


def test_decimate_operator_qslim_method(human):
    obj = human
    sd = np.asarray(read_val(DATA / "9.val"))
    attributes.write_values(obj, sd)
    assert bpy.ops.schelling.decimate(method="QSLIM", target="FACES", faces=600) == {"FINISHED"}
    me = obj.data
    assert not obj.modifiers and 590 <= len(me.polygons) <= 600  # destructive, triangles
    assert {len(p.vertices) for p in me.polygons} == {3}
    carried = attributes.read_float(me)  # carried over from the input vertices, so the heat map still shows
    assert np.isin(carried, sd.astype(np.float32)).all() and carried.max() > 0.8 * sd.max()
    with pytest.raises(RuntimeError, match="between 1 and"):
        bpy.ops.schelling.decimate(method="QSLIM", target="FACES", faces=5000)
    assert len(obj.data.polygons) == len(me.polygons)


def test_decimate_operator_qslim_budget_is_on_by_default_and_optional(human):
    from schelling_addon.core.decimation import salient_region, surface_distances
    from schelling_addon.core.meshio import read_off

    obj = human
    sd = np.asarray(read_val(DATA / "9.val"))
    src = read_off(DATA / "9.off")
    sal = salient_region(src, sd)
    err = {}
    for use in (True, False):
        me = obj.data.copy()
        attributes.write_values(obj, sd)
        assert bpy.ops.schelling.decimate(method="QSLIM", ratio=0.1, qslim_use_budget=use) == {"FINISHED"}
        V = np.array([tuple(v.co) for v in obj.data.vertices])
        F = np.array([tuple(p.vertices) for p in obj.data.polygons])
        assert 520 <= len(F) <= 527
        d = surface_distances(src.vertices, V, F)
        err[use] = (d[sal].mean(), d.mean())
        obj.data = me  # the original mesh again for the other setting
    # the budget buys salient-region accuracy with whole-mesh error (measured 0.55 / 1.09 against 0.62 / 1.04
    # of plain QSlim's on this mesh)
    assert err[True][0] < 0.95 * err[False][0] and err[True][1] > err[False][1]


def test_decimate_needs_saliency_unless_strength_zero(human):
    obj = human
    with pytest.raises(RuntimeError, match="Predict first"):
        bpy.ops.schelling.decimate(ratio=0.5)
    assert not obj.modifiers
    assert bpy.ops.schelling.decimate(ratio=0.5, strength=0.0) == {"FINISHED"}
    assert obj.modifiers[MODIFIER_NAME].vertex_group == ""


def test_decimate_works_from_edit_mode(human):
    obj = human
    bpy.ops.schelling.predict()
    bpy.ops.object.mode_set(mode="EDIT")
    assert bpy.ops.schelling.decimate(ratio=0.5) == {"FINISHED"}
    assert obj.mode == "EDIT" and MODIFIER_NAME in obj.modifiers
    n = len(obj.data.polygons)
    assert bpy.ops.schelling.decimate(method="QSLIM", ratio=0.25) == {"FINISHED"}
    assert obj.mode == "EDIT" and MODIFIER_NAME not in obj.modifiers
    bpy.ops.object.mode_set(mode="OBJECT")
    assert len(obj.data.polygons) < 0.3 * n and attributes.read_float(obj.data) is not None


def test_paint_operator_sets_the_active_layers(human):
    obj = human
    bpy.ops.schelling.predict()
    obj.vertex_groups.new(name="other")
    assert bpy.ops.schelling.paint(target="WEIGHTS") == {"FINISHED"}
    assert obj.mode == "WEIGHT_PAINT" and obj.vertex_groups.active.name == attributes.GROUP
    bpy.ops.object.mode_set(mode="OBJECT")
    assert bpy.ops.schelling.paint(target="COLOR") == {"FINISHED"}
    # Vertex Paint paints the drawn copy: 'schelling' itself would make Blender add a colour "Attribute"
    me = obj.data
    assert obj.mode == "VERTEX_PAINT" and me.color_attributes.active_color.name == VIEW_COLOR
    assert sorted(c.name for c in me.color_attributes) == [attributes.COLOR_ATTR, VIEW_COLOR]
    bpy.ops.object.mode_set(mode="OBJECT")


def test_show_colours_fixes_the_display_and_sync_reads_the_painted_copy(human, tmp_path):
    obj = human
    x = np.array([v.co.x for v in obj.data.vertices])
    sd = (x - x.min()) / (x.max() - x.min())  # the whole ramp, left to right
    attributes.write_values(obj, sd)
    assert attributes.display_name_clash(obj)
    # Workbench draws the group's weights in grey where the ramp should be
    grey = _render_colours(obj, tmp_path / "clash.png")
    assert bpy.ops.schelling.show_colours() == {"FINISHED"}
    assert not attributes.display_name_clash(obj)
    me = obj.data
    assert me.color_attributes.active_color.name == VIEW_COLOR
    assert obj.vertex_groups.get(attributes.GROUP) and me.color_attributes.get(attributes.COLOR_ATTR)
    assert np.allclose(attributes.read_color(me, VIEW_COLOR), attributes.read_color(me))
    fixed = _render_colours(obj, tmp_path / "fixed.png")
    assert grey < 0.01 and fixed > 0.1  # the ramp's colours appear only with the fix
    # paint the drawn copy black (the paper ramp's darkest = most salient), then sync
    col = me.color_attributes[VIEW_COLOR]
    for i in (5, 6, 7):
        col.data[i].color = (0.0, 0.0, 0.0, 1.0)
    assert bpy.ops.schelling.sync() == {"FINISHED"}
    new = attributes.read_float(me)
    assert np.allclose(new[[5, 6, 7]], 1.0) and np.allclose(np.delete(new, [5, 6, 7]), np.delete(sd, [5, 6, 7]),
                                                             atol=1e-6)
    assert me.color_attributes.active_color.name == VIEW_COLOR  # still showing the colours
    assert np.allclose(attributes.read_color(me, VIEW_COLOR), attributes.read_color(me))
    assert np.allclose(attributes.read_group(obj)[[5, 6, 7]], 1.0)


def _render_colours(obj, path):
    """Mean saturation (max - min channel) of the object's pixels in a small Workbench render."""
    import contextlib

    from schelling_addon import render

    real = render.colour_display
    render.colour_display = lambda objs: contextlib.nullcontext()  # draw what the viewport would draw
    try:
        out = render.render_views(str(path), [obj], views=("front",), size=(96, 96), background=None)[0]
    finally:
        render.colour_display = real
    img = bpy.data.images.load(str(out))
    px = np.array(img.pixels[:]).reshape(-1, 4)
    bpy.data.images.remove(img)
    px = px[px[:, 3] > 0.5]
    return float(np.mean(px[:, :3].max(axis=1) - px[:, :3].min(axis=1)))


def test_gpu_drawing_is_guarded_in_background():
    assert bpy.app.background and not drawing.available()
    calls = []
    ov = drawing.Overlay(lambda: calls.append(1), lambda: calls.append(2))
    assert ov.add() is False and not ov.active  # no handler registered, no gpu touched
    ov.remove()
    p = drawing.lift_points([[0, 0, 0], [1, 1, 1]], [[0, 0, 1], [1, 0, 0]], 0.5)
    assert np.allclose(p, [[0, 0, 0.5], [1.5, 1, 1]])


def test_collect_refuses_without_participant_or_window(human, tmp_path):
    # the bpy module has no window: the operator cannot run, and says why instead of crashing
    with pytest.raises(RuntimeError):
        bpy.ops.schelling.collect("INVOKE_DEFAULT", participant="P1", out_dir=str(tmp_path))
    assert not list(tmp_path.iterdir())  # nothing written


def test_study_operator_loads_meshes_in_session_order(addon, clean_scene, tmp_path):
    meshes = tmp_path / "meshes"
    meshes.mkdir()
    for name in ("9.off", "ant.ply"):
        (meshes / name).write_bytes((DATA / name).read_bytes())
    out = tmp_path / "out"
    assert bpy.ops.schelling.study(action="START", participant="P5", mesh_dir=str(meshes),
                                   out_dir=str(out)) == {"FINISHED"}
    from schelling_addon.core.session import StudySession

    s = StudySession.load(StudySession.path_for(out, "P5"))
    first = bpy.context.view_layer.objects.active
    assert first["schelling_study_mesh"] == s.current
    assert bpy.ops.schelling.study(action="NEXT", participant="P5", out_dir=str(out)) == {"FINISHED"}
    second = bpy.context.view_layer.objects.active
    s = StudySession.load(StudySession.path_for(out, "P5"))
    assert second["schelling_study_mesh"] == s.meshes[1] and s.index == 1
    coll = bpy.data.collections["Schelling Study"]
    assert [o.name for o in coll.objects] == [second.name]  # one study mesh at a time
    # collecting on the study mesh stores the outcome and the filters' verdict in the session
    from schelling_addon.operators import collect

    win, area, region = _view3d()
    with bpy.context.temp_override(window=win, area=area, region=region):
        bpy.context.scene.schelling.participant = "P5"
        bpy.context.scene.schelling.out_dir = str(out)
        assert bpy.ops.schelling.collect(seed=1) == {"RUNNING_MODAL"}  # settings from the panel
        op = next(iter(collect._running))
        op.modal(bpy.context, _event(region, "A"))
        assert op.modal(bpy.context, _event(region, "RET")) == {"FINISHED"}
    s = StudySession.load(StudySession.path_for(out, "P5"))
    outcome = s.outcomes[s.meshes[1]]
    assert outcome.status == "finished" and outcome.points == len(op.collector.points)
    assert outcome.record == op.collector.record_path.name and (out / outcome.record).exists()
    assert any("fewer than 10" in r for r in outcome.verdict) and s.progress == (1, 2)
    with pytest.raises(RuntimeError, match="start one first"):
        bpy.ops.schelling.study(action="NEXT", participant="nobody", out_dir=str(out))


# --- the modal collect operator, driven with plain event data --------------------------------------------
def _view3d():
    win = bpy.context.window
    area = next(a for a in win.screen.areas if a.type == "VIEW_3D")
    region = next(r for r in area.regions if r.type == "WINDOW")
    return win, area, region


def _event(region, kind, value="PRESS", dx=0, dy=0, **mods):
    """What Blender hands a modal operator, as plain data: type, value, modifiers, window mouse position."""
    from types import SimpleNamespace

    d = dict(type=kind, value=value, ctrl=False, shift=False, alt=False, oskey=False,
             mouse_x=region.x + region.width // 2 + dx, mouse_y=region.y + region.height // 2 + dy)
    d.update(mods)
    return SimpleNamespace(**d)


def _picked_by_blender(obj, region, rv3d, dx, dy):
    """The vertex Blender's own Object.ray_cast finds under the mouse (nearest corner of the hit face)."""
    from mathutils import Vector

    from schelling_addon.core.collect import mouse_ray, view_matrix

    vm = view_matrix(rv3d.view_location, rv3d.view_rotation, rv3d.view_distance)
    o, d = mouse_ray(region.width // 2 + dx, region.height // 2 + dy, region.width, region.height,
                     np.array(rv3d.window_matrix), vm)
    bpy.context.view_layer.update()  # Object.ray_cast reads the evaluated mesh: modifiers are off now
    inv = obj.matrix_world.inverted()
    ok, loc, _n, face = obj.ray_cast(inv @ Vector(o), (inv.to_3x3() @ Vector(d)).normalized())
    if not ok:
        return None
    verts = list(obj.data.polygons[face].vertices)
    return min(verts, key=lambda v: (obj.data.vertices[v].co - loc).length)


def test_view_matrix_and_mouse_ray_match_blender(addon, clean_scene):
    """On the saved start-up view (its matrices are those of its last redraw) our matrix and rays agree."""
    from bpy_extras import view3d_utils
    from mathutils import Vector

    from schelling_addon.core.collect import mouse_ray, view_matrix

    _win, _area, region = _view3d()
    rv3d = _area.spaces.active.region_3d
    from mathutils import Matrix, Quaternion

    loc, rot, dist = Vector(rv3d.view_location), Quaternion(rv3d.view_rotation), rv3d.view_distance
    vm = view_matrix(loc, rot, dist)
    eye = Matrix.Translation(loc) @ rot.to_matrix().to_4x4() @ Matrix.Translation(Vector((0, 0, dist)))
    assert np.allclose(vm, np.array(eye.inverted()), atol=1e-5)
    # the start-up file stores the matrix of its last redraw, a hair off its stored rotation; a wrong
    # convention (sign of the location, inverse rotation, distance) would be off by whole units
    assert np.allclose(vm, np.array(rv3d.view_matrix), atol=0.02)
    stored = np.array(rv3d.view_matrix)  # the unprojection, on the matrices Blender's helpers use
    for x, y in ((0, 0), (region.width - 1, 17), (region.width // 3, region.height - 5)):
        o, d = mouse_ray(x, y, region.width, region.height, np.array(rv3d.window_matrix), stored)
        bd = np.array(view3d_utils.region_2d_to_vector_3d(region, rv3d, Vector((x, y))))
        bo = np.array(view3d_utils.region_2d_to_origin_3d(region, rv3d, Vector((x, y))))
        # Blender's helper aims from the eye at a point 0.02 units in front of it through float32
        # matrices (an error near 1e-4); ours spans the near and far planes
        assert np.allclose(d, bd, atol=1e-3)
        assert np.linalg.norm(np.cross(o - bo, d)) < 1e-3 * np.linalg.norm(o - bo) + 1e-4  # the same line


def test_collect_modal_end_to_end(human, tmp_path):
    from schelling_addon.core.journal import read_journal
    from schelling_addon.core.records import read_record
    from schelling_addon.operators import collect

    obj = human
    obj.location = (0.5, -1.0, 0.25)  # picking works in object space, wherever the object is
    other = bpy.data.objects.new("bystander", None)
    bpy.context.scene.collection.objects.link(other)
    bpy.ops.schelling.predict()
    bpy.ops.schelling.decimate(ratio=0.5)
    win, area, region = _view3d()
    space = area.spaces.active
    space.shading.color_type = "VERTEX"
    prefs = bpy.context.preferences.inputs
    prefs.view_rotate_method = "TURNTABLE"
    with bpy.context.temp_override(window=win, area=area, region=region):
        assert bpy.ops.schelling.collect(participant="P1", out_dir=str(tmp_path), seed=5) == {"RUNNING_MODAL"}
        op = next(iter(collect._running))
        rv3d = op.rv3d
        # staged: the study's neutral view, the original mesh, nothing else to see
        assert space.shading.color_type == "SINGLE" and prefs.view_rotate_method == "TRACKBALL"
        assert not obj.modifiers[MODIFIER_NAME].show_viewport and not other.visible_get()
        first_view = tuple(rv3d.view_rotation)
        ctx = bpy.context
        picked = []
        for dx, dy in ((0, 0), (12, 30), (-15, -40), (20, -10)):
            expect = _picked_by_blender(obj, region, rv3d, dx, dy)
            assert op.modal(ctx, _event(region, "A", dx=dx, dy=dy)) == {"RUNNING_MODAL"}
            if expect is not None and expect not in picked:
                picked.append(expect)
            assert op.collector.points == picked
        assert len(picked) >= 3
        assert op.modal(ctx, _event(region, "A", value="RELEASE")) == {"RUNNING_MODAL"}  # releases do nothing
        assert op.modal(ctx, _event(region, "G")) == {"RUNNING_MODAL"}  # blocked: the object cannot move
        assert op.modal(ctx, _event(region, "MIDDLEMOUSE")) == {"PASS_THROUGH"}  # orbiting is Blender's
        assert op.modal(ctx, _event(region, "X", dx=12, dy=30)) == {"RUNNING_MODAL"}  # the point there goes
        assert op.collector.points == [p for p in picked if p != picked[1]]
        assert op.modal(ctx, _event(region, "Z", ctrl=True)) == {"RUNNING_MODAL"}  # Ctrl+Z: the latest goes
        final = [p for p in picked[:-1] if p != picked[1]]
        assert op.collector.points == final
        rv3d.view_rotation = (first_view[0], first_view[2], -first_view[1], first_view[3])  # the view turned
        op.modal(ctx, _event(region, "MOUSEMOVE"))
        assert op.collector.rotation_degrees > 36
        assert op.modal(ctx, _event(region, "RET")) == {"FINISHED"}
    # everything the session changed is back; the record and the journal are on disk
    assert space.shading.color_type == "VERTEX" and prefs.view_rotate_method == "TURNTABLE"
    assert obj.modifiers[MODIFIER_NAME].show_viewport and other.visible_get()
    assert not collect._running
    rec = read_record(op.collector.record_path)
    assert rec.points == final and rec.participant == "P1" and rec.mesh.name == "9"
    # each added point lies under the mouse: its position projects back to the pixel it was added at
    mw = np.array(obj.matrix_world)
    for e, (dx, dy) in zip(rec.events[:3], ((0, 0), (12, 30), (-15, -40))):
        p = np.append(mw[:3, :3] @ np.array(e.position) + mw[:3, 3], 1.0)
        clip = np.array(rv3d.window_matrix) @ np.array(e.camera.view_matrix) @ p
        px = (clip[:2] / clip[3] + 1) / 2 * [region.width, region.height]
        assert np.allclose(px, [region.width // 2 + dx, region.height // 2 + dy], atol=0.5)
    assert [e.kind for e in rec.events] == ["add"] * len(picked) + ["remove", "remove"]
    assert rec.events[0].camera.view_rotation == pytest.approx(list(first_view), abs=1e-6)
    j = read_journal(op.collector.journal.path)
    assert j.entries[-1]["type"] == "finish" and j.entries[-1]["rotation_degrees"] > 36


def test_collect_modal_escape_cancels_and_restores(human, tmp_path):
    from schelling_addon.core.collect import recover
    from schelling_addon.operators import collect

    obj = human
    win, area, region = _view3d()
    space = area.spaces.active
    before = space.shading.color_type
    rv3d = space.region_3d
    view = (tuple(rv3d.view_location), tuple(rv3d.view_rotation), rv3d.view_distance)
    with bpy.context.temp_override(window=win, area=area, region=region):
        assert bpy.ops.schelling.collect(participant="P2", out_dir=str(tmp_path)) == {"RUNNING_MODAL"}
        op = next(iter(collect._running))
        with pytest.raises(RuntimeError, match="already running"):  # one session at a time
            bpy.ops.schelling.collect(participant="P3", out_dir=str(tmp_path))
        op.modal(bpy.context, _event(region, "A"))
        assert op.modal(bpy.context, _event(region, "ESC")) == {"CANCELLED"}
    assert space.shading.color_type == before and not collect._running
    assert np.allclose(rv3d.view_location, view[0]) and np.allclose(rv3d.view_rotation, view[1])
    assert not list(tmp_path.glob("*.pointset.json"))  # no record
    rec, _rot, status = recover(op.collector.journal.path)
    assert status == "cancelled" and len(rec.events) == len(op.collector.events)
    assert obj.name in bpy.data.objects


class _Layout:
    """Records what a panel's draw() asks of its layout (the bpy module cannot draw a real one)."""

    def __init__(self, log):
        self.log = log

    def _child(self, *a, **k):
        return _Layout(self.log)

    row = column = box = _child

    def label(self, text="", icon="NONE"):
        self.log.append(("label", text))

    def prop(self, data, name, **k):
        assert hasattr(data, name), name  # a real property of real data
        self.log.append(("prop", name))

    def operator(self, idname, **k):
        self.log.append(("operator", idname))
        mod, name = idname.split(".")
        names = set(getattr(getattr(bpy.ops, mod), name).get_rna_type().properties.keys())
        log = self.log

        class Props:
            def __setattr__(self, key, value):
                assert key in names, f"{idname} has no property {key}"
                log.append(("set", idname, key, value))

        return Props()

    def separator(self, **k):
        pass


def _draw_all(context):
    from types import SimpleNamespace

    from schelling_addon.ui import panel

    log = []
    for cls in panel.classes:
        cls.draw(SimpleNamespace(layout=_Layout(log)), context)
    return log


def test_panel_sections_draw_on_real_data(human, tmp_path):
    from types import SimpleNamespace

    log = _draw_all(bpy.context)
    assert ("label", "No prediction yet") in log and ("operator", "schelling.predict") in log
    bpy.ops.schelling.predict()
    bpy.ops.schelling.decimate(ratio=0.5)
    s = bpy.context.scene.schelling
    s.participant, s.out_dir = "P3", str(tmp_path)
    from schelling_addon.core.session import MeshOutcome, StudySession

    sess = StudySession.start("P3", ["/m/a.off", "/m/b.off"], tmp_path)
    sess.record_outcome(sess.current, MeshOutcome("finished", points=7, verdict=["too few points (7 < 10)"]))
    log = _draw_all(bpy.context)
    ops = [e[1] for e in log if e[0] == "operator"]
    for op in ("schelling.predict", "schelling.extract_points", "schelling.sync", "schelling.decimate",
               "schelling.collect", "schelling.study", "schelling.show_colours", "object.modifier_apply"):
        assert op in ops
    labels = [e[1] for e in log if e[0] == "label"]
    assert any("Solid view shows grey" in t for t in labels)  # the name clash is explained, with its fix
    assert "too few points (7 < 10)" in labels and any("of 2 done" in t for t in labels)
    assert ("set", "schelling.collect", "participant", "P3") in log
    bpy.ops.schelling.show_colours()
    labels = [e[1] for e in _draw_all(bpy.context) if e[0] == "label"]
    assert not any("Solid view shows grey" in t for t in labels)
    menu = []
    bpy.types.VIEW3D_MT_schelling.draw(SimpleNamespace(layout=_Layout(menu)), bpy.context)
    assert {e[1] for e in menu if e[0] == "operator"} >= {f"schelling.{n}" for n in OPERATORS}
