"""Decimate each mesh, keeping detail where people look, and write it as PLY.

--method qslim (the default): the paper's method, QSlim with the quadrics scaled by the spread
distribution (``schelling_addon.decimation.qslim_object``, the add-on's Decimate with Method QSlim):
the strongest protection of the salient region measured (issue 9: docs/decimation.md); all triangles.
With --budget B (default 0.15) QSlim searches, per mesh, the protection that keeps the salient parts best
(the least saliency-weighted error) while the whole-mesh error stays within B of plain QSlim's
(``core.qslim.budgeted``, four to ten QSlim runs instead of one);
--budget off uses the fixed mapping (one run).
--method modifier: Blender's Decimate modifier (collapse) driven by the distribution
(``schelling_addon.decimation.decimate_object``, the add-on's default Decimate), applied: faster on very
large meshes, weaker protection, quads kept where Blender can.  Either way the result is written to
DIR/<key>.ply (binary PLY: positions and faces, in Blender's world coordinates).  The target is a
--ratio of the triangles (Blender's own measure) or a number of --faces.  --saliency says where the
distribution comes from: 'attribute' (the mesh's 'schelling_sd', as predict writes it or as painted),
'model' (predicted now; --model as in predict), 'none' (plain quadric decimation) or 'auto' (the
default: the attribute where the mesh has one, else the model).  The summary records per mesh
faces_before, faces_after and the method.  <key> is the file's stem, plus the object name for files
with several mesh objects.
"""

from __future__ import annotations

from pathlib import Path

from headless.batch import Batch, Outcome, expand_inputs, not_the_input
from headless.models import add_model_argument, load_model
from headless.limits import add_limit_argument, check_mesh, task_of

HELP = "decimate meshes guided by the Schelling distribution, to PLY"
SINGLE_MESH_FORMATS = (".off", ".ply", ".stl")  # one mesh per file: the output name is known beforehand
METHODS = ("qslim", "modifier")


def add_arguments(p):
    p.add_argument("meshes", nargs="+", metavar="MESH", help="mesh files, folders or glob patterns")
    p.add_argument("--out", required=True, metavar="DIR", help="output folder")
    target = p.add_mutually_exclusive_group(required=True)
    target.add_argument("--ratio", type=float, metavar="R", help="keep this fraction of the triangles, in (0, 1]")
    target.add_argument("--faces", type=int, metavar="N", help="aim at this many faces")
    p.add_argument("--saliency", choices=("auto", "model", "attribute", "none"), default="auto",
                   help="where the saliency comes from (default auto: the attribute if present, else the model)")
    p.add_argument("--strength", type=float, default=None, metavar="S",
                   help="how much saliency counts, in [0, 1] (default: the tuned mapping's)")
    p.add_argument("--method", choices=METHODS, default="qslim",
                   help="qslim (default): QSlim with saliency-scaled quadrics, the paper's method and the strongest "
                        "protection; modifier: Blender's Decimate modifier, faster on very large meshes")
    p.add_argument("--budget", type=_budget, default=None, metavar="B",
                   help=f"qslim: allow the whole-mesh error to rise this fraction above plain QSlim's and protect the "
                        f"salient region as much as that allows (default {BUDGET_DEFAULT:g}); 'off': the fixed mapping")
    add_model_argument(p)
    add_limit_argument(p)


BUDGET_DEFAULT = 0.15  #: ``core.qslim.BUDGET`` (not imported here: the parser is built before bpy is)


def _budget(text):
    """``--budget``: a fraction of 0 or more, or ``off`` (returned as -1)."""
    import argparse

    if text.strip().lower() in ("off", "none", "no"):
        return -1.0
    try:
        value = float(text)
    except ValueError:
        raise argparse.ArgumentTypeError(f"not a number or 'off': {text!r}") from None
    if not (value >= 0.0 and value != float("inf")):
        raise argparse.ArgumentTypeError(f"must be 0 or more (or 'off'), got {text}")
    return value


def export_ply(obj, path) -> None:
    """``obj`` alone as binary PLY (positions and faces), atomically."""
    import bpy

    from schelling_addon.core.files import atomic_path

    for o in bpy.context.scene.objects:
        o.select_set(o is obj)
    bpy.context.view_layer.objects.active = obj
    with atomic_path(Path(path), suffix=".ply") as tmp:
        result = bpy.ops.wm.ply_export(filepath=str(tmp), check_existing=False, export_selected_objects=True,
                                       apply_modifiers=True, export_normals=False, export_uv=False,
                                       export_colors="NONE", export_attributes=False, ascii_format=False)
        if "FINISHED" not in result:
            raise RuntimeError(f"{path}: Blender's PLY exporter failed ({', '.join(sorted(result))})")


def run(args) -> int:
    from schelling_addon import attributes
    from schelling_addon.core.decimation import DEFAULT_STRENGTH
    from schelling_addon.core.predict import predict_mesh
    from schelling_addon.core.qslim import BUDGET
    from schelling_addon.decimation import decimate_object, qslim_object
    from schelling_addon.importers import MESH_EXTENSIONS, import_mesh_file
    from schelling_addon.mesh_data import mesh_from_object

    from headless.scene import fresh_scene

    if args.ratio is not None and not 0.0 < args.ratio <= 1.0:
        raise ValueError(f"--ratio must be in (0, 1], got {args.ratio}")
    if args.faces is not None and args.faces < 1:
        raise ValueError(f"--faces must be 1 or more, got {args.faces}")
    strength = DEFAULT_STRENGTH if args.strength is None else args.strength
    budget = BUDGET if args.budget is None else None if args.budget < 0 else args.budget
    if not 0.0 <= strength <= 1.0:
        raise ValueError(f"--strength must be in [0, 1], got {strength}")
    model = load_model(args.model) if args.saliency in ("auto", "model") else None
    paths = expand_inputs(args.meshes, MESH_EXTENSIONS)
    batch = Batch("decimate", args.out, quiet=args.quiet, verbose=args.verbose)
    task, needed = task_of(model)

    def saliency_of(im):
        """``(values or None, strength, source, warnings)`` for one imported mesh."""
        if args.saliency == "none":
            return None, 0.0, "none", []
        values = attributes.read_float(im.obj.data) if args.saliency in ("auto", "attribute") else None
        if values is not None:
            return values, strength, "attribute", []
        if args.saliency == "attribute":
            raise ValueError(f"{im.key}: no '{attributes.FLOAT_ATTR}' attribute; run predict first, "
                             "or use --saliency model")
        mesh = im.mesh if im.mesh is not None else mesh_from_object(im.obj)
        check_mesh(mesh, args, task, needed, key=im.key)  # refuses (one line) before an hour of properties
        pred = predict_mesh(mesh, model=model, k=0)
        return pred.distribution, strength, pred.method, pred.warnings

    def process(path):
        fresh_scene()
        records = []
        for im in import_mesh_file(path):
            ply = not_the_input(batch.out_dir / f"{im.key}.ply", path)
            n_vertices, n_faces = len(im.obj.data.vertices), len(im.obj.data.polygons)
            if args.method == "qslim" and not (args.faces is not None and args.faces >= n_faces):
                # QSlim is Python: refuse (one line, the estimate) above the limit before predicting
                searching = budget is not None and strength > 0 and args.saliency != "none"
                check_mesh(n_vertices, args, "qslim-budget" if searching else "qslim", key=im.key)
            values, s, source, warnings = saliency_of(im)
            if args.faces is not None and args.faces >= n_faces:  # already at or below the target
                res = {"faces_before": n_faces, "faces_after": n_faces, "ratio": 1.0}
            elif args.method == "qslim":
                res = qslim_object(im.obj, saliency=values, ratio=args.ratio, faces=args.faces, strength=s,
                                   budget=budget)
            else:
                res = decimate_object(im.obj, saliency=values, ratio=args.ratio, faces=args.faces, strength=s,
                                      apply=True)
            export_ply(im.obj, ply)
            records.append({"key": im.key, "vertices": n_vertices,
                            "vertices_after": len(im.obj.data.vertices), "faces_before": res["faces_before"],
                            "faces_after": res["faces_after"], "ratio": round(res["ratio"], 6),
                            "saliency": source, "strength": s, "method": args.method, "outputs": [str(ply)],
                            "warnings": warnings})
            if "floor" in res:  # the budgeted search: what it kept
                records[-1].update(budget=budget, floor=res["floor"], whole_ratio=res["whole_ratio"],
                                   weighted_ratio=res["weighted_ratio"])
        return Outcome(records)

    def outputs(path):
        if path.suffix.lower() not in SINGLE_MESH_FORMATS:
            return None  # the keys depend on the objects inside: the summary of the earlier run tells
        return [batch.out_dir / f"{path.stem}.ply"]

    return batch.run(paths, process, outputs=outputs)
