"""The sidebar panel: 3D View > N > Schelling, with sections Predict, Points, Decimate and Collect.

The panel only shows state and passes the scene settings (``scene.schelling``) to the operators.
"""

from __future__ import annotations

from pathlib import Path

import bpy

from .. import attributes
from ..core.session import SessionError, StudySession
from ..decimation import MODIFIER_NAME
from ..operators._common import active_mesh

_session_cache = {}  # session file -> (mtime, StudySession): the panel redraws often


def _session(out_dir, participant):
    if not (out_dir and participant.strip()):
        return None
    path = StudySession.path_for(Path(bpy.path.abspath(out_dir)), participant.strip())
    try:
        mtime = path.stat().st_mtime_ns
    except OSError:
        return None
    cached = _session_cache.get(path)
    if cached is None or cached[0] != mtime:
        try:
            cached = (mtime, StudySession.load(path))
        except SessionError:
            return None
        _session_cache[path] = cached
    return cached[1]


class _Section:
    bl_space_type = "VIEW_3D"
    bl_region_type = "UI"
    bl_category = "Schelling"


class VIEW3D_PT_schelling(_Section, bpy.types.Panel):
    bl_idname = "VIEW3D_PT_schelling"
    bl_label = "Schelling"

    def draw(self, context):
        obj = active_mesh(context)
        self.layout.label(text=obj.name if obj else "Select a mesh", icon="MESH_DATA" if obj else "INFO")


class VIEW3D_PT_schelling_predict(_Section, bpy.types.Panel):
    bl_idname = "VIEW3D_PT_schelling_predict"
    bl_label = "Predict"
    bl_parent_id = "VIEW3D_PT_schelling"

    def draw(self, context):
        layout = self.layout
        s = context.scene.schelling
        op = layout.operator("schelling.predict", icon="SHADING_RENDERED")
        op.points = s.points
        obj = active_mesh(context)
        if obj is None:
            return
        me = obj.data
        if attributes.FLOAT_ATTR not in me.attributes:
            layout.label(text="No prediction yet")
            return
        mods = [m.name for m in obj.modifiers if m.show_viewport and m.name != MODIFIER_NAME]
        if mods:
            layout.label(text=f"Modifiers change the view: {', '.join(mods)}", icon="ERROR")
        if attributes.display_name_clash(obj):
            box = layout.box()
            box.label(text="Solid view shows grey, not the colours:", icon="ERROR")
            box.label(text="Blender draws the vertex group 'schelling'")
            box.label(text="where the colour 'schelling' should be.")
            box.operator("schelling.show_colours", text="Show Colours", icon="COLOR")
        col = layout.column(align=True)
        col.label(text="Paint corrections, then sync:")
        row = col.row(align=True)
        row.operator("schelling.paint", text="Weights", icon="MOD_VERTEX_WEIGHT").target = "WEIGHTS"
        row.operator("schelling.paint", text="Colour", icon="VPAINT_HLT").target = "COLOR"
        row = col.row(align=True)
        row.prop(s, "sync_source", text="")
        row.operator("schelling.sync", text="Sync", icon="FILE_REFRESH").source = s.sync_source


class VIEW3D_PT_schelling_points(_Section, bpy.types.Panel):
    bl_idname = "VIEW3D_PT_schelling_points"
    bl_label = "Points"
    bl_parent_id = "VIEW3D_PT_schelling"

    def draw(self, context):
        layout = self.layout
        s = context.scene.schelling
        col = layout.column(align=True)
        col.prop(s, "points")
        col.prop(s, "separation")
        layout.prop(s, "output", text="")
        op = layout.operator("schelling.extract_points", icon="EMPTY_DATA")
        op.count, op.separation, op.output = s.points, s.separation, s.output
        obj = active_mesh(context)
        if obj is not None and "schelling_points" in obj:
            layout.label(text=f"{len(obj['schelling_points'])} points stored on {obj.name}")


class VIEW3D_PT_schelling_decimate(_Section, bpy.types.Panel):
    bl_idname = "VIEW3D_PT_schelling_decimate"
    bl_label = "Decimate"
    bl_parent_id = "VIEW3D_PT_schelling"

    def draw(self, context):
        layout = self.layout
        s = context.scene.schelling
        layout.row().prop(s, "decimate_method", expand=True)
        layout.row().prop(s, "decimate_target", expand=True)
        layout.prop(s, "decimate_ratio" if s.decimate_target == "RATIO" else "decimate_faces")
        layout.prop(s, "decimate_strength")
        if s.decimate_method == "MODIFIER":
            layout.prop(s, "decimate_apply")
        op = layout.operator("schelling.decimate", icon="MOD_DECIM")
        op.method, op.target, op.ratio, op.faces = s.decimate_method, s.decimate_target, s.decimate_ratio, \
            s.decimate_faces
        op.strength, op.apply = s.decimate_strength, s.decimate_apply
        obj = active_mesh(context)
        mod = obj.modifiers.get(MODIFIER_NAME) if obj is not None else None
        if mod is not None:
            box = layout.box()
            box.label(text=f"Live: ratio {mod.ratio:.4f}, {mod.face_count} faces", icon="MODIFIER")
            box.operator("object.modifier_apply", text="Apply Modifier").modifier = MODIFIER_NAME


class VIEW3D_PT_schelling_collect(_Section, bpy.types.Panel):
    bl_idname = "VIEW3D_PT_schelling_collect"
    bl_label = "Collect"
    bl_parent_id = "VIEW3D_PT_schelling"
    bl_options = {"DEFAULT_CLOSED"}

    def draw(self, context):
        layout = self.layout
        s = context.scene.schelling
        col = layout.column(align=True)
        col.prop(s, "participant")
        col.prop(s, "mesh_dir")
        col.prop(s, "out_dir")
        row = layout.row(align=True)
        for action, text, icon in (("PREVIOUS", "", "TRIA_LEFT"), ("START", "Start / Resume", "PLAY"),
                                   ("NEXT", "", "TRIA_RIGHT")):
            op = row.operator("schelling.study", text=text, icon=icon)
            op.action, op.participant, op.mesh_dir, op.out_dir = action, s.participant, s.mesh_dir, s.out_dir
        session = _session(s.out_dir, s.participant)
        if session is not None:
            done, total = session.progress
            layout.label(text=f"Mesh {session.index + 1} of {total}: {Path(session.current).name}")
            layout.label(text=f"{done} of {total} done")
            outcome = session.outcomes.get(session.current)
            if outcome is not None:
                if outcome.status != "finished":
                    layout.label(text="Last try cancelled", icon="CANCEL")
                elif outcome.verdict is None:
                    layout.label(text=f"{outcome.points} points (filters not checked)", icon="QUESTION")
                elif outcome.verdict:
                    for reason in outcome.verdict:
                        layout.label(text=reason, icon="ERROR")
                else:
                    layout.label(text=f"{outcome.points} points, passed the filters", icon="CHECKMARK")
        op = layout.operator("schelling.collect", icon="RESTRICT_SELECT_OFF")
        op.participant, op.out_dir = s.participant, s.out_dir


classes = (VIEW3D_PT_schelling, VIEW3D_PT_schelling_predict, VIEW3D_PT_schelling_points,
           VIEW3D_PT_schelling_decimate, VIEW3D_PT_schelling_collect)


def register():
    for cls in classes:
        bpy.utils.register_class(cls)


def unregister():
    _session_cache.clear()
    for cls in reversed(classes):
        bpy.utils.unregister_class(cls)
