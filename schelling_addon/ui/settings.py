"""Per-scene settings the panel edits and passes to the operators (``scene.schelling``)."""

from __future__ import annotations

import bpy
from bpy.props import BoolProperty, EnumProperty, FloatProperty, IntProperty, PointerProperty, StringProperty

from ..core.decimation import DEFAULT_STRENGTH
from ..core.schelling import POINTS_D, POINTS_K


class SchellingSceneSettings(bpy.types.PropertyGroup):
    points: IntProperty(name="Points", description="Number of Schelling points (the paper: 14)",
                        default=POINTS_K, min=1, max=1000)
    separation: FloatProperty(name="Separation", description="Smallest distance between points, as a "
                              "fraction of the square root of the surface area (the paper: 0.05)",
                              default=POINTS_D, min=0.0, max=1.0, precision=3)
    output: EnumProperty(name="Output", default="OBJECT", items=[
        ("OBJECT", "Point Object", "A new mesh object with one vertex per point, parented to the mesh"),
        ("EMPTIES", "Empties", "One empty per point, parented to the mesh"),
        ("SELECT", "Vertex Selection", "Select the points' vertices on the mesh"),
    ])
    sync_source: EnumProperty(name="Source", default="AUTO", items=[
        ("AUTO", "Automatic", "Whichever of colour and weights was painted"),
        ("COLOR", "Colour", "The colour attribute 'schelling'"),
        ("WEIGHTS", "Weights", "The vertex group 'schelling'"),
        ("ATTRIBUTE", "Attribute", "The float attribute 'schelling_sd'"),
    ])
    decimate_method: EnumProperty(name="Method", default="MODIFIER", items=[
        ("MODIFIER", "Modifier", "Blender's Decimate modifier driven by the saliency: fast, live until applied"),
        ("QSLIM", "QSlim", "The paper's method: keeps more detail where people look; destructive (all "
                           "triangles, UVs are not kept), slower"),
    ])
    decimate_target: EnumProperty(name="Target", default="RATIO", items=[
        ("RATIO", "Ratio", "Keep this fraction of the triangles"),
        ("FACES", "Faces", "Reach this many faces"),
    ])
    decimate_ratio: FloatProperty(name="Ratio", default=0.1, min=0.0001, max=1.0, precision=4)
    decimate_faces: IntProperty(name="Faces", default=1000, min=4)
    decimate_strength: FloatProperty(name="Strength", description="How much saliency protects detail",
                                     default=DEFAULT_STRENGTH, min=0.0, max=1.0)
    decimate_apply: BoolProperty(name="Apply", description="Apply the modifier instead of keeping it live",
                                 default=False)
    participant: StringProperty(name="Participant", description="Participant id of the study session")
    mesh_dir: StringProperty(name="Meshes", description="Folder of the study's meshes", subtype="DIR_PATH")
    out_dir: StringProperty(name="Output", description="Folder for sessions, journals and point sets",
                            subtype="DIR_PATH")


classes = (SchellingSceneSettings,)


def register():
    for cls in classes:
        bpy.utils.register_class(cls)
    bpy.types.Scene.schelling = PointerProperty(type=SchellingSceneSettings)


def unregister():
    del bpy.types.Scene.schelling
    for cls in reversed(classes):
        bpy.utils.unregister_class(cls)
