"""``schelling.decimate``: decimation that keeps detail where people look (section 9).

Method *Modifier* (the default): a thin wrapper of :func:`schelling_addon.decimation.decimate_object`, a
Decimate modifier (COLLAPSE) kept live unless Apply is ticked.  Method *QSlim*: the paper's method,
:func:`schelling_addon.decimation.qslim_object`, destructive (undo restores the mesh) and stronger in
the salient region (docs/decimation.md).  The headless ``decimate`` command calls the same functions.
Target as a ratio or a face count, a strength, face counts reported.
"""

from __future__ import annotations

import time

import bpy
from bpy.props import BoolProperty, EnumProperty, FloatProperty, IntProperty

from .. import attributes
from ..core.decimation import DEFAULT_FACTOR, DEFAULT_FLOOR, DEFAULT_GAMMA, DEFAULT_SPREAD, DEFAULT_STRENGTH
from ..core.qslim import BUDGET as QSLIM_BUDGET, SPREAD as QSLIM_SPREAD, SPREAD_FLOOR as QSLIM_FLOOR
from ..core.qslim import SPREAD_GAMMA as QSLIM_GAMMA
from ..core.limits import SizeLimitError, check_size, max_vertices
from ..decimation import MAX_STEPS, MODIFIER_NAME, decimate_object, qslim_object
from ..preferences import pref
from ._common import Mode, active_mesh


class SCHELLING_OT_decimate(bpy.types.Operator):
    """Decimate the mesh, collapsing edges where people would not look first, guided by the 'schelling_sd'
    saliency: a live Decimate modifier, or QSlim (destructive, keeps more where people look)"""

    bl_idname = "schelling.decimate"
    bl_label = "Saliency Decimate"
    bl_options = {"REGISTER", "UNDO"}

    method: EnumProperty(name="Method", default="MODIFIER", items=[
        ("MODIFIER", "Modifier", "Blender's Decimate modifier driven by the saliency: fast, live until applied"),
        ("QSLIM", "QSlim", "The paper's method, quadric errors scaled by the saliency: keeps more detail where "
                           "people look; destructive (all triangles; UVs are not kept), slower"),
    ])
    target: EnumProperty(name="Target", default="RATIO", items=[
        ("RATIO", "Ratio", "Keep this fraction of the triangles (Blender's Decimate ratio)"),
        ("FACES", "Face Count", "Reach this many faces (within 2 %, by a short search on the result)"),
    ])
    ratio: FloatProperty(name="Ratio", description="Fraction of the triangles to keep", default=0.1,
                         min=0.0001, max=1.0, precision=4)
    faces: IntProperty(name="Faces", description="Number of faces to reach", default=1000, min=4)
    strength: FloatProperty(name="Strength", description="How much the saliency protects detail "
                            "(0: plain quadric decimation)", default=DEFAULT_STRENGTH, min=0.0, max=1.0)
    spread: FloatProperty(name="Spread", description="Spread the saliency over the neighbourhood people look "
                          "at: geodesic blur radius (sigma) as a fraction of the mesh size R = sqrt(area); "
                          "0 uses the saliency as it is", default=DEFAULT_SPREAD, min=0.0, soft_max=0.1,
                          precision=3, step=0.1)
    factor: FloatProperty(name="Factor", description="Weight of saliency against geometric error: the modifier's "
                          "vertex group factor is Factor x e0^2 / (mean edge length x sqrt(ratio)), e0 the error "
                          "of unweighted decimation to the same target (measured first)",
                          default=DEFAULT_FACTOR, min=0.0, soft_max=1000.0)
    floor: FloatProperty(name="Floor", description="Smallest collapse weight (0 would lock vertices)",
                         default=DEFAULT_FLOOR, min=0.001, max=1.0)
    gamma: FloatProperty(name="Gamma", description="Curve of the spread saliency to weight (above 1 protects "
                         "the strongest peaks more than their shoulders)", default=DEFAULT_GAMMA, min=0.05, max=10.0)
    qslim_spread: FloatProperty(name="Spread", description="QSlim: geodesic blur radius (sigma) of the saliency "
                                "as a fraction of R = sqrt(area); 0 uses the saliency as it is",
                                default=QSLIM_SPREAD, min=0.0, soft_max=0.1, precision=3, step=0.1)
    qslim_floor: FloatProperty(name="Floor", description="QSlim: quadric scale where nobody looks (the most "
                               "salient vertex has 1)", default=QSLIM_FLOOR, min=0.001, max=1.0, precision=3)
    qslim_gamma: FloatProperty(name="Gamma", description="QSlim: curve of the spread saliency to quadric scale",
                               default=QSLIM_GAMMA, min=0.05, max=10.0)
    qslim_use_budget: BoolProperty(name="Error Budget", description="QSlim: search the protection that keeps "
                                   "the salient parts best while the whole-mesh error stays within the budget of "
                                   "plain QSlim's (4-10 QSlim runs; Floor is where the search starts)", default=True)
    qslim_budget: FloatProperty(name="Budget", description="QSlim: how much more whole-mesh error than plain QSlim "
                                "the protection may cost (0.15: 15 %)", default=QSLIM_BUDGET, min=0.0, soft_max=0.5,
                                precision=2, subtype="FACTOR")
    apply: BoolProperty(name="Apply", description="Apply the modifier (destructive) instead of keeping it live",
                        default=False)

    @classmethod
    def poll(cls, context):
        return active_mesh(context) is not None

    def draw(self, context):
        layout = self.layout
        layout.prop(self, "method", expand=True)
        layout.prop(self, "target", expand=True)
        layout.prop(self, "ratio" if self.target == "RATIO" else "faces")
        layout.prop(self, "strength")
        col = layout.column(align=True)
        if self.method == "QSLIM":
            for name in ("qslim_spread", "qslim_floor", "qslim_gamma"):
                col.prop(self, name)
            row = layout.row(align=True)
            row.prop(self, "qslim_use_budget")
            sub = row.row(align=True)
            sub.enabled = self.qslim_use_budget
            sub.prop(self, "qslim_budget")
        else:
            for name in ("spread", "factor", "floor", "gamma"):
                col.prop(self, name)
            layout.prop(self, "apply")

    def execute(self, context):
        obj = active_mesh(context)
        if obj is None:
            self.report({"ERROR"}, "Select a mesh object")
            return {"CANCELLED"}
        if self.strength > 0 and attributes.FLOAT_ATTR not in obj.data.attributes:
            self.report({"ERROR"}, f"{obj.name}: no '{attributes.FLOAT_ATTR}' attribute; run Predict first, "
                                   "or set Strength to 0")
            return {"CANCELLED"}
        qslim = self.method == "QSLIM"
        if qslim:
            try:  # QSlim is Python: refuse (with the estimate) above the add-on's Largest mesh
                task = "qslim-budget" if self.qslim_use_budget and self.strength > 0 else "qslim"
                check_size(len(obj.data.vertices), task, max_vertices(pref("max_vertices", None)), name=obj.name)
            except SizeLimitError as exc:
                self.report({"ERROR"}, str(exc))
                return {"CANCELLED"}
        t0 = time.perf_counter()
        wm = context.window_manager
        wm.progress_begin(0, 100 if qslim else MAX_STEPS)
        target = dict(ratio=self.ratio if self.target == "RATIO" else None,
                      faces=self.faces if self.target == "FACES" else None)
        try:
            with Mode(context, obj, "OBJECT"):  # modifiers and vertex groups need Object Mode
                if qslim:
                    res = qslim_object(obj, strength=self.strength, spread=self.qslim_spread,
                                       floor=self.qslim_floor, gamma=self.qslim_gamma,
                                       budget=self.qslim_budget if self.qslim_use_budget else None,
                                       progress=lambda fraction: wm.progress_update(int(100 * fraction)), **target)
                else:
                    res = decimate_object(obj, strength=self.strength, apply=self.apply, floor=self.floor,
                                          gamma=self.gamma, factor=self.factor, spread=self.spread,
                                          progress=lambda done, total: wm.progress_update(done), **target)
        except (ValueError, RuntimeError) as exc:
            self.report({"ERROR"}, str(exc).strip().splitlines()[-1])
            return {"CANCELLED"}
        finally:
            wm.progress_end()
        others = [m.name for m in obj.modifiers if m.show_viewport and m.name != MODIFIER_NAME]
        if others and not (self.apply or qslim):
            self.report({"WARNING"}, f"{obj.name}: face counts include modifiers {', '.join(others)}")
        how = "QSlim, applied" if qslim else "applied" if self.apply else f"modifier '{MODIFIER_NAME}'"
        if "floor" in res:
            how += (f"; floor {res['floor']:g}, whole-mesh error {res['whole_ratio']:.2f} x plain QSlim's, "
                    f"saliency-weighted {res['weighted_ratio']:.2f} x")
        self.report({"INFO"}, f"Schelling: {obj.name} {res['faces_before']} -> {res['faces_after']} faces "
                              f"({how}, ratio {res['ratio']:.4f}) in {time.perf_counter() - t0:.2f} s")
        return {"FINISHED"}


classes = (SCHELLING_OT_decimate,)


def register():
    for cls in classes:
        bpy.utils.register_class(cls)


def unregister():
    for cls in reversed(classes):
        bpy.utils.unregister_class(cls)
