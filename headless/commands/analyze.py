"""The paper's analysis of Schelling points (section 5) as tables, figures and one HTML report.

From the published distributions in --labels (<stem>.val for meshes in --meshes) and the meshes'
properties (every provider whose code is available; the others are listed in the report):

  Table 1      normalised information gain of S_P for every property and filter, the best filter per
               property, random-forest importance             table1.csv, table1_all_filters.csv, *.png
  Figure 6     which property's 14 strongest maxima explain each Schelling point      coverage.csv/.png
  Figure 5     segment centeredness at the Schelling points (automatic SDF segments; human segmentations
               from --segmentations, default <labels>/../segmentations)          segcenter.csv/.png
  A, estimate  consistency of point sets dealt out from the clicks the published S_D determines
                                                                       consistency_estimate.csv/.png

From collected records (--pointsets, after the study's filters): A consistency (Figure 3a), C symmetry
(Figure 3c, needs the Symmetry provider), D spacing per class (Figure 4).  Everything also in
analysis.json; report.html shows it beside the paper's numbers.  Properties are cached per mesh in
--cache (default DIR/cache).
"""

from __future__ import annotations

import sys
import time
from pathlib import Path

import numpy as np

from headless.batch import Batch, InputError, Outcome
from headless.commands.aggregate import add_filter_arguments, filter_config, group_records

HELP = "the paper's section-5 analysis: Table 1, Figures 3-6, report.html"
BATCH = False
#: the consistency estimate accepts recovered clicks that miss a published S_D by up to this much somewhere
ESTIMATE_TOLERANCE = 0.1


def add_arguments(p):
    p.add_argument("--meshes", required=True, metavar="DIR", help="folder (or glob) of the meshes")
    p.add_argument("--labels", required=True, metavar="DIR", help="folder of published distributions <stem>.val")
    p.add_argument("--pointsets", metavar="DIR", help="folder of collected point-set records (*.json)")
    p.add_argument("--classes", metavar="CSV", help="mesh classes (columns mesh,class); default "
                                                    "<labels>/../classes.csv if it exists")
    p.add_argument("--segmentations", metavar="DIR", help="human segmentations <stem>.seg (default "
                                                          "<labels>/../segmentations if it exists)")
    p.add_argument("--out", required=True, metavar="DIR", help="output folder")
    p.add_argument("--providers", metavar="KEYS", help="comma-separated property providers to use "
                                                       "(default: every available one)")
    p.add_argument("--cache", metavar="DIR", help="property cache folder (default DIR/cache)")
    p.add_argument("--no-cache", action="store_true", help="compute every property afresh, store nothing")
    p.add_argument("--trees", type=int, default=100, metavar="N", help="random-forest trees (0: no forest)")
    p.add_argument("--rows-per-mesh", type=int, default=2000, metavar="N",
                   help="vertices per mesh the forest is trained on (default 2000)")
    p.add_argument("--no-estimate", action="store_true",
                   help="skip consistency estimated from the published distributions")
    p.add_argument("--seed", type=int, default=0, help="random seed (forest, random baselines)")
    add_filter_arguments(p)


def _default(path_arg, labels, name):
    if path_arg:
        return Path(path_arg)
    p = Path(labels).resolve().parent / name
    return p if p.exists() else None


def run(args) -> int:
    from schelling_addon.core import analysis as A
    from schelling_addon.core.aggregation import recover_selections
    from schelling_addon.core.features import feature_matrix
    from schelling_addon.core.meshio import read_val
    from schelling_addon.core.records import read_records
    from schelling_addon.core.schelling import schelling_points
    from schelling_addon.core.study import filter_records

    from headless import report
    from schelling_addon.core.cache import PropertyCache

    from headless.studydata import (available_providers, label_file, mesh_files, mesh_properties, read_classes,
                                    read_face_labels, read_meshes, segmentation_file)

    if args.trees < 0 or args.rows_per_mesh < 1:
        raise InputError("--trees must be 0 or more and --rows-per-mesh at least 1")
    if not Path(args.labels).is_dir():
        raise InputError(f"{args.labels}: no such folder of distributions")
    config = filter_config(args)
    out = Path(args.out)
    classes_csv = _default(args.classes, args.labels, "classes.csv")
    classes = read_classes(classes_csv) if classes_csv else {}
    seg_dir = _default(args.segmentations, args.labels, "segmentations")
    wanted = None if not args.providers else {k.strip() for k in args.providers.split(",") if k.strip()}
    providers, missing = available_providers(wanted)
    if wanted:
        unknown = wanted - {p.key for p in providers} - set(missing)
        if unknown:
            raise InputError(f"--providers: unknown provider(s) {', '.join(sorted(unknown))}")
    cache = None if args.no_cache else PropertyCache(Path(args.cache or out / "cache"))
    meshes = mesh_files(args.meshes)
    labelled = {k for k in meshes if label_file(args.labels, k)}

    notes, errors, failed = [], [], {}
    records_by_key, rejected, n_records = {}, [], 0
    if args.pointsets:
        records, bad = read_records(args.pointsets)
        errors += bad
        n_records = len(records) + len(bad)
        accepted, rejected = filter_records(records, config)
        records_by_key, unmatched = group_records(accepted, meshes)
        errors += unmatched
    keys = sorted(labelled | set(records_by_key), key=lambda k: str(meshes[k]))
    if not keys:
        raise InputError(f"{args.labels}: no distribution <stem>.val matches a mesh in {args.meshes}"
                         + (" and no record names one" if args.pointsets else ""))
    items, pointsets, estimates = [], [], []
    rng = np.random.default_rng(args.seed)
    batch = Batch("analyze", out, quiet=args.quiet, verbose=args.verbose)

    def process(path):
        key = path.stem
        mesh = read_meshes(path)[0][1]
        cls = classes.get(key, "all")
        info = {"key": key, "vertices": mesh.n_vertices, "class": cls}
        products = {}
        if key in labelled:
            sd = read_val(label_file(args.labels, key), mesh.n_vertices)
            sp = schelling_points(mesh, sd)
            values, products, warn = mesh_properties(mesh, providers, cache, failed)
            notes.extend(warn)
            X, names = feature_matrix(mesh, values, shape=False)  # the paper's analysis: its own columns
            extra = {}
            seg = segmentation_file(seg_dir, key)
            if seg is not None:
                from schelling_addon.core.segmentation import segment_centeredness

                extra["SegCenter (human)"] = segment_centeredness(mesh, read_face_labels(seg, mesh))[0]
            items.append(A.MeshData(key, mesh, sd, sp, X, names, cls, extra))
            info["schelling_points"] = int(len(sp))
            if not args.no_estimate:
                try:
                    rec = recover_selections(mesh, sd, tol=ESTIMATE_TOLERANCE)
                    estimates.append(A.MeshPointSets(key, mesh, A.pseudo_point_sets(rec.counts, rec.n_sets, rng), cls))
                    info.update(people=rec.n_sets, clicks=int(rec.counts.sum()))
                    if rec.mismatched:
                        notes.append(f"consistency estimate: {key}: the recovered clicks reproduce S_D except at "
                                     f"{rec.mismatched} vertices (max error {rec.max_error:.2g})")
                except ValueError as exc:
                    notes.append(f"consistency estimate: {exc}")
        if key in records_by_key:
            smap = products.get("SymmetryMap")
            if smap is None and any(p.key == "symmetry" for p in providers):
                smap = mesh_properties(mesh, [p for p in providers if p.key == "symmetry"], cache, failed)[1].get(
                    "SymmetryMap")
            recs = records_by_key[key]
            pointsets.append(A.MeshPointSets(key, mesh, [np.asarray(r.points) for r in recs], cls, smap))
            info["point_sets"] = len(recs)
        return Outcome([info])

    code = batch.run([meshes[k] for k in keys], process)
    for k, why in failed.items():
        notes.append(f"provider {k} failed and is left out: {why}")
    for k, why in missing.items():
        notes.append(f"provider {k}: {why}")

    results = {"meshes": len(items), "classes": sorted({it.cls for it in items}), "notes": notes,
               "parameters": {"bins": A.IG_BINS, "k": 14, "spread": 0.02, "radius": A.CONSISTENT,
                              "trees": args.trees, "rows_per_mesh": args.rows_per_mesh, "seed": args.seed},
               "providers": [p.key for p in providers if p.key not in failed]}
    def stage(name, fn):
        t0 = time.perf_counter()
        value = fn()
        batch.log(f"analyze: {name} in {time.perf_counter() - t0:.1f} s")
        return value

    if items:
        rows = stage("Table 1 (information gain)", lambda: A.information_table(items))
        best = A.best_filters(rows)
        results["table1_all"] = rows
        results["table1"] = best
        if args.trees > 0 and len(items) >= 2:
            results["importance"] = stage("random-forest importance", lambda: A.forest_importance(
                items, best, trees=args.trees, rows_per_mesh=args.rows_per_mesh, seed=args.seed))
        order = [(p, best[p]["filter"]) for p in A.PAPER_ORDER if p in best]
        results["coverage"] = stage("Figure 6 (coverage)", lambda: A.coverage(items, order))
        results["segcenter"] = {name: A.segcenter_histogram(items, name)
                                for name in ("SegCenter", "SegCenter (human)")}
        if estimates:
            results["consistency_estimate"] = stage("consistency estimate", lambda: A.consistency(
                estimates, seed=args.seed, by_order=False))
    if args.pointsets:
        results["records"] = {"read": n_records, "malformed": len(errors), "rejected": [
            {"record": r.source, "reasons": [x.reason for x in why]} for r, why in rejected]}
        if pointsets:
            results["consistency"] = stage("A (consistency)", lambda: A.consistency(pointsets, seed=args.seed))
            results["symmetry"] = A.symmetry_consistency(pointsets)
            results["spacing"] = A.spacing(pointsets)
        else:
            notes.append("no accepted point sets: analyses A, C and D need collected records")
    report.write_all(results, out)
    if not batch.quiet:
        print(f"analyze: report {out / 'report.html'}")
    for e in errors:
        print(f"analyze: {e}", file=sys.stderr)
    return 1 if errors else code
