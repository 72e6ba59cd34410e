"""Saliency-guided decimation against unweighted decimation, MeshLab and the paper's QSlim (issue 9).

For the SHREC'07 meshes with a human Schelling distribution (``../shared/data/shrec07``), every mesh is
decimated to 10 %, 5 % and 2 % of its faces, at equal face count (Blender's unweighted result sets the
count), unweighted and weighted by each tool's own best mapping of the saliency.  The arms:

* ``blender``: Blender's Decimate modifier (COLLAPSE) through ``schelling_addon.decimation.decimate_object``
  - the add-on's own way - with the shipped mapping (``core.decimation`` defaults: the saliency spread by a
  geodesic blur, then the curve, floor and error-scaled factor);
* ``blender-raw``: the same modifier with issue 9's first-pass mapping (no spread, gamma 2, factor 300);
* ``meshlab``: MeshLab's quadric edge collapse (``pymeshlab``, ``meshing_decimation_quadric_edge_collapse``,
  its defaults) with ``qualityweight``: MeshLab scales each vertex quadric by ``1 + 99 q^2``, q the vertex
  quality mapped to [0, 1]; the quality is the spread saliency to the power ``MESHLAB_GAMMA / 2`` (so the
  scale is ``1 + 99 s^MESHLAB_GAMMA``);
* ``meshlab-raw``: MeshLab with the saliency itself as quality;
* ``qslim``: our QSlim (``core.qslim``) with ``saliency_weights`` (the spread saliency, QSlim's own curve
  and floor);
* ``qslim-budget``: the same QSlim with the floor searched per mesh and target (``core.qslim.budgeted``,
  the headless default): of the runs whose whole-mesh error stays within 15 % of plain QSlim's, the one
  with the least saliency-weighted error (each row records the floor kept, its weighted ratio and the
  QSlim runs of the joint search of the three targets; ``--select strongest --patience 0`` is the
  search before 2026-12-24);
* ``paper``: QSlim with the quadrics scaled by the literal ``S_D^2`` (``paper_weights``, floor 0.01) - the
  paper's own method (section 9, Figure 11);

each with the human S_D and, separately, the predicted one (``core.predict.predict_mesh``, ``--model`` as
in the headless commands; the summary says which predictor ran).  The error is the mean distance from the
original vertices to the decimated surface, divided by R, over the salient region (vertices within 0.05R
of the human Schelling points S_P) and over the whole mesh; the salient region at 0.03R and 0.1R is also
recorded, to show how much the gain depends on the measure's radius.  Ratios are per mesh (weighted /
unweighted of the same tool, or between tools), then averaged over meshes; the meshes are split in two
halves (alternate rows of classes.csv, so each class with two meshes has one in each) - every mapping is
tuned on ``tune`` and reported on ``test`` too.

    .venv/bin/python benchmarks/bench_decimation.py compare [--meshes 9 12 ...] [--sources human predicted]
                                                            [--model PATH] [--json FILE]
    .venv/bin/python benchmarks/bench_decimation.py summary FILE     # the tables again from compare's JSON
    .venv/bin/python benchmarks/bench_decimation.py tune --tool blender|meshlab|qslim [--spreads ...] ...
    .venv/bin/python benchmarks/bench_decimation.py bound [--half tune]   # weights = the salient region itself
    .venv/bin/python benchmarks/bench_decimation.py cost [--predictions NPZ]   # the budgeted search's cost
    .venv/bin/python benchmarks/bench_decimation.py render [--meshes 9 81] [--ratio 0.05]

``compare --arms qslim qslim-budget`` runs only those weighted arms (the unweighted ones always run).
``compare --sources predicted --predictions NPZ --json out.json`` runs the predicted arm alone with
OutClass leave-one-out predictions (``bench_model.py --save-predictions``); ``--model PATH`` (or nothing:
the shipped model) predicts instead, optimistically on the meshes the shipped model was trained on.
``pymeshlab`` is a benchmark-only dependency (``benchmarks/requirements.txt``);
without it the MeshLab arms are skipped.  ``bpy`` must be imported before ``pymeshlab``: the two ship
clashing Embree libraries.
"""

from __future__ import annotations

import argparse
import csv
import itertools
import json
import sys
import time
from dataclasses import dataclass
from pathlib import Path

ROOT = Path(__file__).resolve().parent.parent
sys.path.insert(0, str(ROOT))

import bpy  # noqa: E402  (before pymeshlab, see the docstring)
import numpy as np  # noqa: E402

try:
    import pymeshlab  # noqa: E402
except ImportError:  # the MeshLab arms are optional
    pymeshlab = None

from headless.models import load_model  # noqa: E402
from schelling_addon.core import decimation as cd  # noqa: E402
from schelling_addon.core import qslim as cq  # noqa: E402
from schelling_addon.core.geodesic import distances_from  # noqa: E402
from schelling_addon.core.meshio import read_off, read_val  # noqa: E402
from schelling_addon.core.predict import predict_mesh  # noqa: E402
from schelling_addon.core.schelling import schelling_points  # noqa: E402
from schelling_addon.decimation import decimate_object, evaluated_arrays  # noqa: E402
from schelling_addon.mesh_data import new_mesh_object  # noqa: E402

SHREC = ROOT.parent / "shared" / "data" / "shrec07"
RATIOS = (0.1, 0.05, 0.02)
SOURCES = ("human", "predicted")
RADII = (0.03, 0.05, 0.1)  #: salient-region radii recorded (issue 9's measure is 0.05R)
TARGET_SALIENT, TARGET_WHOLE = 0.70, 1.15  #: issue 9: salient error >= 30 % lower, whole error <= 15 % higher
#: errors below this (in R) are floating-point noise: a flat CAD part (table 152, 10 %) decimates with salient
#: errors of 1e-7 R, and the ratio of two such errors says nothing; the robust summary floors both errors here
NOISE_FLOOR = cq.NOISE_FLOOR
RAW_BLENDER = dict(spread=0.0, gamma=2.0, factor=300.0)  #: issue 9's first-pass mapping, for reference
#: MeshLab's best mapping (``tune --tool meshlab``): quality = spread saliency ** (MESHLAB_GAMMA / 2)
MESHLAB_SPREAD, MESHLAB_GAMMA = 0.04, 3.0
ARMS = ("blender", "blender-raw", "meshlab", "meshlab-raw", "qslim", "qslim-budget", "paper")
TOOL = {"blender": "blender", "blender-raw": "blender", "meshlab": "meshlab", "meshlab-raw": "meshlab",
        "qslim": "qslim", "qslim-budget": "qslim", "paper": "qslim"}
LABEL = {"blender": "Blender, shipped mapping", "blender-raw": "Blender, first-pass mapping (no spread)",
         "meshlab": "MeshLab, spread", "meshlab-raw": "MeshLab, S_D as quality", "qslim": "QSlim, spread",
         "qslim-budget": "QSlim, spread, budgeted", "paper": "QSlim·S_D² (paper)"}


@dataclass
class Case:
    key: str
    cls: str
    half: str
    mesh: object
    sd: dict  # source -> per-vertex distribution
    regions: dict  # radius -> boolean mask (the salient region at that radius)
    method: str

    @property
    def salient(self):
        return self.regions[cd.SALIENT_RADIUS]


def mesh_keys():
    """``[(key, class, half), ...]`` in classes.csv order; halves alternate rows."""
    with open(SHREC / "classes.csv", newline="") as fh:
        rows = list(csv.DictReader(fh))
    return [(r["mesh"], r["class"], "tune" if i % 2 == 0 else "test") for i, r in enumerate(rows)]


def regions_of(mesh, human):
    """``{radius: mask}``: vertices within each of RADII (times R) of the human Schelling points."""
    sp = schelling_points(mesh, human)
    if len(sp) == 0:
        return {}
    d = np.min(distances_from(mesh, sp, limit=max(RADII) * mesh.R), axis=0)
    return {r: d <= r * mesh.R for r in RADII}


def load_cases(keys=None, sources=SOURCES, model=None, predictions=None):
    """``predictions``: ``{key: S_D}`` held out from training (``bench_model.py --save-predictions``), used for
    the predicted arm instead of ``model``: the shipped model was trained on these very meshes."""
    cases = []
    for key, cls, half in mesh_keys():
        if keys and key not in keys:
            continue
        mesh = read_off(SHREC / "meshes" / f"{key}.off")
        human = np.asarray(read_val(SHREC / "distributions" / f"{key}.val"), dtype=np.float64)
        sd, method = {}, ""
        if "human" in sources:
            sd["human"] = human
        if "predicted" in sources and predictions is not None:
            sd["predicted"], method = np.asarray(predictions[key], dtype=np.float64), "held-out predictions"
        elif "predicted" in sources:
            pred = predict_mesh(mesh, model=model, k=0)
            sd["predicted"], method = np.asarray(pred.distribution, dtype=np.float64), pred.method
        regions = regions_of(mesh, human)
        if not regions:
            print(f"mesh {key}: no human Schelling point, skipped", flush=True)
            continue
        cases.append(Case(key, cls, half, mesh, sd, regions, method))
    return cases


def errors(case, V, F):
    """``({radius: salient error}, whole-mesh error)``: mean distance of the original vertices to ``(V, F)`` / R."""
    d = cd.surface_distances(case.mesh.vertices, V, F) / case.mesh.R
    return {r: float(d[m].mean()) for r, m in case.regions.items()}, float(d.mean())


class Blender:
    """One Blender object per mesh, decimated again for each setting (the modifier is replaced)."""

    def __init__(self, case):
        bpy.ops.wm.read_factory_settings(use_empty=True)
        self.obj = new_mesh_object(case.key, case.mesh.vertices, case.mesh.faces)

    def run(self, ratio, saliency=None, **mapping):
        if saliency is None:
            decimate_object(self.obj, ratio=ratio, strength=0.0)
        else:
            decimate_object(self.obj, saliency=saliency, ratio=ratio, **mapping)
        return evaluated_arrays(self.obj)


def meshlab(case, faces, quality=None):
    ms = pymeshlab.MeshSet()
    if quality is None:
        ms.add_mesh(pymeshlab.Mesh(case.mesh.vertices, case.mesh.faces))
    else:
        ms.add_mesh(pymeshlab.Mesh(case.mesh.vertices, case.mesh.faces, v_scalar_array=np.asarray(quality, float)))
    ms.apply_filter("meshing_decimation_quadric_edge_collapse", targetfacenum=int(faces),
                    qualityweight=quality is not None)
    m = ms.current_mesh()
    return m.vertex_matrix(), m.face_matrix()


def meshlab_quality(mesh, sd, spread=MESHLAB_SPREAD, gamma=MESHLAB_GAMMA):
    """MeshLab's quality for a saliency: the spread saliency ** (gamma / 2) (MeshLab squares it, see the docstring)."""
    return cd.spread_saliency(mesh, sd, spread) ** (gamma / 2.0)


def _mean(rows, arm, source, ratio, half, field):
    v = [r[field] for r in rows if (r["arm"], r["source"], r["ratio"]) == (arm, source, ratio)
         and (half == "all" or r["half"] == half)]
    return (float(np.mean(v)), len(v)) if v else (float("nan"), 0)


# --- compare ---------------------------------------------------------------------------------------
def weighted_runs(case, bl, source, faces, arms=ARMS, search=None):
    """``{arm: ([(V, F) per ratio], seconds)}`` for every weighted arm in ``arms`` with saliency ``source``
    (``search``: keyword options of ``core.qslim.budgeted`` for the budgeted arm, default the core's)."""
    sd = case.sd[source]
    out = {}
    if "blender" in arms:
        out["blender"] = ([bl.run(r, saliency=sd) for r in RATIOS], 0.0)
    if "blender-raw" in arms:
        out["blender-raw"] = ([bl.run(r, saliency=sd, **RAW_BLENDER) for r in RATIOS], 0.0)
    if pymeshlab is not None and "meshlab" in arms:
        q = meshlab_quality(case.mesh, sd)
        out["meshlab"] = ([meshlab(case, faces[r], quality=q) for r in RATIOS], 0.0)
    if pymeshlab is not None and "meshlab-raw" in arms:
        out["meshlab-raw"] = ([meshlab(case, faces[r], quality=sd) for r in RATIOS], 0.0)
    if "qslim-budget" in arms:
        t = time.perf_counter()
        shots, info = cq.budgeted(case.mesh.vertices, case.mesh.faces, [faces[r] for r in RATIOS],
                                  cq.floor_weights(case.mesh, sd), **(search or {}))
        out["qslim-budget"] = (shots, time.perf_counter() - t, info)
    for arm, weights in (("qslim", cq.saliency_weights(case.mesh, sd)), ("paper", cq.paper_weights(sd))):
        if arm not in arms:
            continue
        t = time.perf_counter()
        shots = cq.QSlim(case.mesh.vertices, case.mesh.faces, weights).run([faces[r] for r in RATIOS])
        out[arm] = (shots, time.perf_counter() - t)
    return out


def search_options(args) -> dict:
    """The budgeted search's options given on the command line (the others stay the core's defaults)."""
    return {k: getattr(args, k) for k in ("refine", "patience", "select") if getattr(args, k, None) is not None}


def compare(args):
    model = load_model(args.model) if args.model else None
    predictions = dict(np.load(args.predictions)) if args.predictions else None
    cases = load_cases(args.meshes, args.sources, model, predictions)
    rows, t0 = [], time.perf_counter()
    for case in cases:
        bl = Blender(case)
        plain, faces = {}, {}
        for ratio in RATIOS:
            V, F = bl.run(ratio)
            faces[ratio] = len(F)
            plain[("blender", ratio)] = errors(case, V, F)
        t = time.perf_counter()
        for ratio, (V, F) in zip(RATIOS, cq.QSlim(case.mesh.vertices, case.mesh.faces).run([faces[r] for r in RATIOS])):
            plain[("qslim", ratio)] = errors(case, V, F)
        qslim_seconds = time.perf_counter() - t
        if pymeshlab is not None:
            for ratio in RATIOS:
                plain[("meshlab", ratio)] = errors(case, *meshlab(case, faces[ratio]))

        def row(arm, source, ratio, n_faces, err, seconds):
            (sal, whole), (p_sal, p_whole) = err, plain[(TOOL[arm], ratio)]
            b_sal, b_whole = plain[("blender", ratio)]
            rec = dict(key=case.key, cls=case.cls, half=case.half, arm=arm, source=source, ratio=ratio,
                       faces=n_faces, target=faces[ratio], salient=sal[cd.SALIENT_RADIUS], whole=whole,
                       sal_ratio=sal[cd.SALIENT_RADIUS] / p_sal[cd.SALIENT_RADIUS], whole_ratio=whole / p_whole,
                       sal_vs_blender=sal[cd.SALIENT_RADIUS] / b_sal[cd.SALIENT_RADIUS],
                       whole_vs_blender=whole / b_whole, seconds=seconds)
            for r in RADII:
                rec[f"sal_ratio_{r:g}"] = sal[r] / p_sal[r]
            rows.append(rec)

        for tool in ("blender", "qslim", "meshlab"):
            if (tool, RATIOS[0]) in plain:
                for ratio in RATIOS:
                    row(tool, "none", ratio, faces[ratio], plain[(tool, ratio)],
                        qslim_seconds if tool == "qslim" else 0.0)
        for source in case.sd:
            for arm, (shots, seconds, *info) in weighted_runs(case, bl, source, faces, args.arms,
                                                                    search_options(args)).items():
                for i, (ratio, (V, F)) in enumerate(zip(RATIOS, shots)):
                    row(arm, source, ratio, len(F), errors(case, V, F), seconds)
                    if info:  # the budgeted search: the floor it kept and how many QSlim runs it took
                        rows[-1].update({k: info[0][i][k] for k in ("floor", "runs", "weighted_ratio")})
        print(f"mesh {case.key:>4} {case.cls:<9} ({case.half}, {case.mesh.n_vertices} vertices, "
              f"{case.salient.sum()} salient)  qslim {qslim_seconds:.1f} s  [{time.perf_counter() - t0:.0f} s]",
              flush=True)
    predictor = next((c.method for c in cases if c.method), "")
    summarise(rows, predictor)
    if args.json:
        Path(args.json).write_text(json.dumps(dict(rows=rows, predictor=predictor, mapping=mappings()), indent=1))
        print(f"rows written to {args.json}")


def mappings() -> str:
    """The mappings this run uses, for the summary and the JSON."""
    return (f"shipped Blender mapping: spread={cd.DEFAULT_SPREAD:g}R gamma={cd.DEFAULT_GAMMA:g} "
            f"factor={cd.DEFAULT_FACTOR:g} floor={cd.DEFAULT_FLOOR:g}; MeshLab: spread={MESHLAB_SPREAD:g}R "
            f"gamma={MESHLAB_GAMMA:g}; QSlim: spread={cq.SPREAD:g}R gamma={cq.SPREAD_GAMMA:g} "
            f"floor={cq.SPREAD_FLOOR:g}")


def summarise(rows, predictor="", mapping=None):
    sources = [s for s in SOURCES if any(r["source"] == s for r in rows)]
    arms = [a for a in ARMS if any(r["arm"] == a for r in rows)]
    print(f"\npredicted S_D: {predictor or '-'}; {mapping or mappings()}")
    print(f"\nMean over meshes of per-mesh weighted / unweighted errors of the same tool, salient / whole "
          f"(target: <= {TARGET_SALIENT} / <= {TARGET_WHOLE}).")
    for half in ("all", "tune", "test"):
        n = len({r["key"] for r in rows if half == "all" or r["half"] == half})
        if not n:
            continue
        print(f"\n### {half} ({n} meshes)\n")
        print("| arm | S_D | " + " | ".join(f"{r:.0%}" for r in RATIOS) + " |")
        print("|---|---|" + "---|" * len(RATIOS))
        for source, arm in itertools.product(sources, arms):
            cells = [f"{_mean(rows, arm, source, r, half, 'sal_ratio')[0]:.3f} / "
                     f"{_mean(rows, arm, source, r, half, 'whole_ratio')[0]:.3f}" for r in RATIOS]
            if _mean(rows, arm, source, RATIOS[0], half, "sal_ratio")[1]:
                print(f"| {LABEL[arm]} | {source} | " + " | ".join(cells) + " |")
    print(f"\nRobustness (all meshes), weighted / unweighted salient error per mesh: the mean with both errors "
          f"floored at {NOISE_FLOOR:g} R; the median; the ratio of the mean errors:")
    for source, arm in itertools.product(sources, arms):
        cells = []
        for ratio in RATIOS:
            rr = [r for r in rows if (r["arm"], r["source"], r["ratio"]) == (arm, source, ratio)]
            if not rr:
                break
            w = np.array([r["salient"] for r in rr])
            u = w / np.array([r["sal_ratio"] for r in rr])
            cells.append(f"{ratio:.0%}: {np.mean(np.maximum(w, NOISE_FLOOR) / np.maximum(u, NOISE_FLOOR)):.3f} "
                         f"{np.median(w / u):.3f} {w.mean() / u.mean():.3f}")
        if cells:
            print(f"  {arm:12s} {source:9s} " + "   ".join(cells))
    print("\nThe salient region at other radii (all meshes; weighted / unweighted salient error at "
          + ", ".join(f"{r:g}R" for r in RADII) + "):")
    for source, arm in itertools.product(sources, arms):
        if _mean(rows, arm, source, RATIOS[0], "all", "sal_ratio")[1]:
            print(f"  {arm:12s} {source:9s} " + "   ".join(
                f"{r:.0%}: " + " ".join(f"{_mean(rows, arm, source, r, 'all', f'sal_ratio_{x:g}')[0]:.3f}"
                                        for x in RADII)
                for r in RATIOS))
    print("\nUnweighted tools against Blender's unweighted modifier (salient / whole, all meshes):")
    for arm in ("meshlab", "qslim"):
        if _mean(rows, arm, "none", RATIOS[0], "all", "salient")[1]:
            print(f"  {arm:8s} " + "  ".join(
                f"{ratio:.0%}: {_mean(rows, arm, 'none', ratio, 'all', 'sal_vs_blender')[0]:.3f} / "
                f"{_mean(rows, arm, 'none', ratio, 'all', 'whole_vs_blender')[0]:.3f}" for ratio in RATIOS))
    print("\nMean absolute errors x 1000 R (all meshes), salient / whole:")
    pairs = [(tool, "none") for tool in ("blender", "meshlab", "qslim")] + list(itertools.product(arms, sources))
    for arm, source in pairs:
        if not _mean(rows, arm, source, RATIOS[0], "all", "salient")[1]:
            continue
        cells = [f"{_mean(rows, arm, source, r, 'all', 'salient')[0] * 1e3:.2f} / "
                 f"{_mean(rows, arm, source, r, 'all', 'whole')[0] * 1e3:.2f}" for r in RATIOS]
        name = f"{TOOL[arm]} unweighted" if source == "none" else f"{arm} ({source})"
        print(f"  {name:26s} " + "   ".join(cells))
    print("\nPer mesh (the meshes every arm ran on): median weighted/unweighted salient and whole (meshes with "
          f"salient ratio <= {TARGET_SALIENT}); meshes where one tool's weighted salient error <= another's, and "
          "the median ratio of those errors:")
    for source, ratio in itertools.product(sources, RATIOS):
        by = {arm: {r["key"]: r for r in rows if (r["arm"], r["source"], r["ratio"]) == (arm, source, ratio)}
              for arm in arms}
        by = {arm: v for arm, v in by.items() if v}
        if not by:
            continue
        keys = sorted(set.intersection(*(set(v) for v in by.values())))
        line = f"  {source:9s} {ratio:4.0%}: " + "; ".join(
            f"{arm} {np.median([by[arm][k]['sal_ratio'] for k in keys]):.3f}/"
            f"{np.median([by[arm][k]['whole_ratio'] for k in keys]):.3f} "
            f"({sum(by[arm][k]['sal_ratio'] <= TARGET_SALIENT for k in keys)})"
            for arm in ("blender", "meshlab", "qslim", "qslim-budget") if arm in by)
        b, ml = by.get("blender"), by.get("meshlab")
        if b and ml:
            line += (f"; Blender <= MeshLab on {sum(b[k]['salient'] <= ml[k]['salient'] for k in keys)}/{len(keys)}"
                     f"; MeshLab/Blender {np.median([ml[k]['salient'] / b[k]['salient'] for k in keys]):.3f}")
        for arm, name in (("qslim", "QSlim"), ("qslim-budget", "budgeted")):
            q = by.get(arm)
            if q and b:
                line += f"; {name}/Blender {np.median([q[k]['salient'] / b[k]['salient'] for k in keys]):.3f}"
            if q and ml:
                line += (f"; {name} <= MeshLab on {sum(q[k]['salient'] <= ml[k]['salient'] for k in keys)}/{len(keys)}"
                         f"; {name}/MeshLab {np.median([q[k]['salient'] / ml[k]['salient'] for k in keys]):.3f}")
        print(line)
    budget = [r for r in rows if r["arm"] == "qslim-budget" and r["ratio"] == RATIOS[0]]
    if budget:
        print(f"\nBudgeted QSlim, per mesh and saliency, the joint search of the three targets: "
              f"{np.mean([r['runs'] for r in budget]):.1f} QSlim runs on average ({max(r['runs'] for r in budget)} "
              f"at most), {np.mean([r['seconds'] for r in budget]):.1f} s "
              f"(max {max(r['seconds'] for r in budget):.1f})")
    q = [r["seconds"] for r in rows if r["arm"] == "qslim" and r["source"] == "none" and r["ratio"] == RATIOS[0]]
    if q:
        print(f"\nQSlim (Python) seconds per mesh and run to all three targets: mean {np.mean(q):.1f}, max {max(q):.1f}"
              " (the machine is shared: pessimistic)")


def summary(args):
    data = json.loads(Path(args.json).read_text())
    summarise(data["rows"], data.get("predictor", ""), data.get("mapping"))


# --- cost ------------------------------------------------------------------------------------------
def cost(args):
    """The budgeted search to one target against one plain QSlim run: runs and time, per mesh and mean."""
    predictions = dict(np.load(args.predictions)) if args.predictions else None
    source = "predicted" if predictions is not None else "human"
    runs, ratio = [], []
    for case in load_cases(args.meshes, (source,), None, predictions):
        target = int(args.ratio * case.mesh.n_faces)
        t = time.perf_counter()
        cq.QSlim(case.mesh.vertices, case.mesh.faces).run([target])
        plain = time.perf_counter() - t
        t = time.perf_counter()
        _, (info,) = cq.budgeted(case.mesh.vertices, case.mesh.faces, [target],
                                 cq.floor_weights(case.mesh, case.sd[source]))
        searched = time.perf_counter() - t
        runs.append(info["runs"])
        ratio.append(searched / plain)
        print(f"mesh {case.key:>4}: {info['runs']} runs, floor {info['floor']:g}, whole {info['whole_ratio']:.3f}, "
              f"{searched:.1f} s against {plain:.1f} s plain", flush=True)
    print(f"\n{source} S_D, {args.ratio:.0%}: {np.mean(runs):.1f} QSlim runs on average ({min(runs)} to {max(runs)}); "
          f"the search takes {np.mean(ratio):.1f} times one plain run on average (per mesh)")


CHOICE_SPREADS, CHOICE_GAMMAS = (0.02, 0.03, 0.05), (1.0, 2.0, 4.0)


def choice(args):
    """How much the budgeted search's choice among its runs could give.  Every run of one search per mesh
    is kept (``budgeted(on_run=...)``); then, of the runs within the budget, each criterion keeps the one
    with its least weighted error, scored by the true salient error / plain QSlim's.  Criteria: the spread
    saliency ``s^gamma`` for several spreads and gammas (the search's own is 0.03R and 2), uniform (the
    least whole-mesh error), the strongest floor (the search before 2026-12-24) and the oracle (the
    least salient error itself, which no criterion can know)."""
    predictions = dict(np.load(args.predictions)) if args.predictions else None
    source = "predicted" if predictions is not None else "human"
    res: dict = {}  # (criterion, half, ratio) -> salient ratios
    t0 = time.perf_counter()
    for case in load_cases(args.meshes, (source,), None, predictions):
        bl = Blender(case)
        targets = {len(bl.run(r)[1]): r for r in RATIOS}
        seen: dict = {t: [] for t in targets}  # target -> [(floor, whole error, distances)]
        cq.budgeted(case.mesh.vertices, case.mesh.faces, list(targets), cq.floor_weights(case.mesh, case.sd[source]),
                    on_run=lambda t, floor, _shot, err, _werr, d: seen[t].append((floor, err, d)))
        crits = {f"s^{g:g}, spread {sp:g}R": cd.spread_saliency(case.mesh, case.sd[source], sp) ** g
                 for sp in CHOICE_SPREADS for g in CHOICE_GAMMAS}
        crits["uniform"] = np.ones(case.mesh.n_vertices)
        noise = cq.NOISE_FLOOR * case.mesh.R
        for t, ratio in targets.items():
            plain = next(x for x in seen[t] if x[0] == 1.0)
            ok = [x for x in seen[t] if x[1] <= (1.0 + cq.BUDGET) * plain[1]]

            def sal(x):
                return float(x[2][case.salient].mean())

            picks = {name: min(ok, key=lambda x: (max(float(c @ x[2]) / c.sum(), noise), x[0]))
                     for name, c in crits.items()}
            picks.update(strongest=min(ok, key=lambda x: x[0]), oracle=min(ok, key=sal))
            for name, x in picks.items():
                for half in ("all", case.half):
                    res.setdefault((name, half, ratio), []).append(sal(x) / sal(plain))
        print(f"mesh {case.key:>4} ({case.half}) [{time.perf_counter() - t0:.0f} s]", flush=True)
    print(f"\n{source} S_D: salient ratio of the run each criterion keeps among the budgeted search's runs "
          f"within the budget (mean over meshes, {', '.join(f'{r:.0%}' for r in RATIOS)})")
    for half in ("all", "tune", "test"):
        names = [k[0] for k in res if k[1] == half and k[2] == RATIOS[0]]
        if not names:
            continue
        print(f"\n  {half} ({len(res[(names[0], half, RATIOS[0])])} meshes)")
        for name in names:
            cells = "  ".join(f"{np.mean(res[(name, half, r)]):.3f}" for r in RATIOS)
            print(f"    {name:24s} {cells}")


# --- tune ------------------------------------------------------------------------------------------
def tune(args):
    """A grid over one tool's mapping; the selection (lowest worst salient ratio among the settings whose
    whole-mesh ratio stays <= TARGET_WHOLE at every target) uses the tune half only."""
    keys = args.meshes or [k for k, _, half in mesh_keys() if args.half in ("all", half)]
    cases = load_cases(keys, args.sources)
    if args.tool == "blender":
        grid = [dict(spread=s, gamma=g, factor=f, floor=fl) for s, g, f, fl in
                itertools.product(args.spreads, args.gammas, args.factors, args.floors)]
    else:
        grid = [dict(spread=s, gamma=g, floor=fl) for s, g, fl in
                itertools.product(args.spreads, args.gammas, args.floors if args.tool == "qslim" else [0.01])]
    res = {}  # (config index, source, half, ratio) -> list of (sal ratio, whole ratio)
    t0 = time.perf_counter()
    for case in cases:
        bl = Blender(case)
        shots = [bl.run(ratio) for ratio in RATIOS]
        faces = [len(F) for _, F in shots]
        if args.tool == "qslim":
            shots = cq.QSlim(case.mesh.vertices, case.mesh.faces).run(faces)
        elif args.tool == "meshlab":
            shots = [meshlab(case, f) for f in faces]
        plain = [errors(case, V, F) for V, F in shots]
        for source in args.sources:
            spread = {}
            for i, cfg in enumerate(grid):
                if cfg["spread"] not in spread:
                    spread[cfg["spread"]] = cd.spread_saliency(case.mesh, case.sd[source], cfg["spread"])
                s = spread[cfg["spread"]]
                if args.tool == "blender":  # s is spread already: the modifier gets it as it is
                    curve = dict(gamma=cfg["gamma"], factor=cfg["factor"], floor=cfg["floor"])
                    runs = [bl.run(r, saliency=s, normalise="none", spread=0.0, **curve) for r in RATIOS]
                elif args.tool == "meshlab":
                    runs = [meshlab(case, f, quality=s ** (cfg["gamma"] / 2)) for f in faces]
                else:
                    w = cfg["floor"] + (1 - cfg["floor"]) * s ** cfg["gamma"]
                    runs = cq.QSlim(case.mesh.vertices, case.mesh.faces, w).run(faces)
                for ratio, (V, F), (p_sal, p_whole) in zip(RATIOS, runs, plain):
                    sal, whole = errors(case, V, F)
                    res.setdefault((i, source, case.half, ratio), []).append(
                        (sal[cd.SALIENT_RADIUS] / p_sal[cd.SALIENT_RADIUS], whole / p_whole))
        print(f"mesh {case.key:>4} ({case.half}) [{time.perf_counter() - t0:.0f} s]", flush=True)

    def table(i, source, half):
        return {r: np.mean(res[(i, source, half, r)], axis=0) for r in RATIOS if (i, source, half, r) in res}

    scored = []
    for i, cfg in enumerate(grid):
        ts = [table(i, source, "tune") for source in args.sources]
        if any(len(t) < len(RATIOS) for t in ts):
            continue
        ok = all(t[r][1] <= TARGET_WHOLE for t in ts for r in RATIOS)
        scored.append((not ok, float(max(t[r][0] for t in ts for r in RATIOS)), i))
    scored.sort()
    print(f"\n{args.tool}: settings by the worst salient ratio on the tune half over {', '.join(args.sources)} "
          f"(whole <= {TARGET_WHOLE} everywhere first, '!' otherwise); sal/whole at 10 % 5 % 2 %")
    for bad, score, i in scored[:args.top]:
        line = " ".join(f"{k}={v:g}" for k, v in grid[i].items())
        print(f"{'!' if bad else ' '} {score:.3f}  {line}")
        for source, half in itertools.product(args.sources, ("tune", "test")):
            t = table(i, source, half)
            if t:
                cells = "  ".join(f"{t[r][0]:.3f}/{t[r][1]:.3f}" for r in RATIOS if r in t)
                print(f"      {source:9s} {half}  {cells}")


# --- bound -----------------------------------------------------------------------------------------
def bound(args):
    """What each kind of weight can do when the weights ARE the salient region (an oracle, not a mapping).

    Blender's Decimate adds ``L (2 - w_a - w_b) factor`` to a collapse's cost; QSlim multiplies the quadric.
    With the 0.05R region itself as the saliency (1 inside, 0 outside), the best trade-off each mechanism
    can reach bounds what any mapping of a saliency can do with it.
    """
    keys = args.meshes or [k for k, _, half in mesh_keys() if args.half in ("all", half)]
    cases = load_cases(keys, ())
    res = {}
    t0 = time.perf_counter()
    for case in cases:
        bl = Blender(case)
        shots = [bl.run(r) for r in RATIOS]
        faces = [len(F) for _, F in shots]
        plain = {"blender": [errors(case, V, F) for V, F in shots],
                 "qslim": [errors(case, V, F) for V, F in cq.QSlim(case.mesh.vertices, case.mesh.faces).run(faces)]}
        region = case.salient.astype(float)
        runs = {f"blender factor {f:g}": ("blender", [bl.run(r, saliency=region, spread=0.0, gamma=1.0, factor=f)
                                                       for r in RATIOS]) for f in args.factors}
        for k in args.scales:
            shots = cq.QSlim(case.mesh.vertices, case.mesh.faces, 1 + k * region).run(faces)
            runs[f"qslim x{1 + k:g}"] = ("qslim", shots)
        for name, (tool, shots) in runs.items():
            for ratio, (V, F), (p_sal, p_whole) in zip(RATIOS, shots, plain[tool]):
                sal, whole = errors(case, V, F)
                res.setdefault((name, ratio), []).append((sal[cd.SALIENT_RADIUS] / p_sal[cd.SALIENT_RADIUS],
                                                          whole / p_whole))
        print(f"mesh {case.key:>4} [{time.perf_counter() - t0:.0f} s]", flush=True)
    print(f"\nweights = the salient region ({len(cases)} meshes, half {args.half}); weighted / unweighted "
          "salient / whole at 10 % 5 % 2 %")
    for name in dict.fromkeys(n for n, _ in res):
        print(f"  {name:20s} " + "  ".join("%.3f / %.3f" % tuple(np.mean(res[(name, r)], axis=0)) for r in RATIOS))


# --- render ----------------------------------------------------------------------------------------
def render(args):
    from scipy.spatial import cKDTree

    from schelling_addon import attributes
    from schelling_addon.render import contact_sheet, render_views

    out = ROOT / "docs" / "images"
    out.mkdir(parents=True, exist_ok=True)
    cases = load_cases(args.meshes, ("human",))
    for case in cases:
        bl = Blender(case)
        sd = case.sd["human"]
        s = sd / sd.max()
        panels = [("original", case.mesh.vertices, case.mesh.faces, s)]
        tree = cKDTree(case.mesh.vertices)
        for label, sal in (("unweighted", None), ("saliency", sd)):
            V, F = bl.run(args.ratio, saliency=sal)
            panels.append((label, V, F, s[tree.query(V)[1]]))  # each new vertex coloured as its nearest original
        ((V, F),), _ = cq.budgeted(case.mesh.vertices, case.mesh.faces, [len(F)], cq.floor_weights(case.mesh, sd))
        panels.append(("qslim", V, F, s[tree.query(V)[1]]))  # the headless default: spread, budget 0.15
        tiles = []
        for label, V, F, values in panels:
            bpy.ops.wm.read_factory_settings(use_empty=True)
            obj = new_mesh_object(f"{case.key}_{label}", V, F)
            obj.data.polygons.foreach_set("use_smooth", np.zeros(len(obj.data.polygons), dtype=bool))  # show facets
            attributes.write_values(obj, values)
            tiles += render_views(out / f"_tile_{case.key}_{label}_{{view}}.png", [obj], views=(args.view,),
                                  size=(args.size, args.size))
        sheet = contact_sheet(tiles, out / f"decimation_{case.key}.png", columns=len(tiles))
        for t in tiles:
            t.unlink()
        print(f"{sheet}: original ({case.mesh.n_faces} faces); at {args.ratio:.0%} ({len(F)} faces): Blender "
              "unweighted, Blender with the shipped mapping, QSlim with the spread and the budget (human S_D)")


def main(argv=None):
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    sub = ap.add_subparsers(dest="cmd", required=True)
    c = sub.add_parser("compare", help="all arms side by side, human and predicted S_D")
    c.add_argument("--meshes", nargs="+")
    c.add_argument("--sources", nargs="+", default=list(SOURCES), choices=SOURCES)
    c.add_argument("--model", metavar="PATH", help="model file for the predicted S_D (default: predict_mesh's own)")
    c.add_argument("--predictions", metavar="NPZ",
                   help="held-out predicted S_D per mesh key (bench_model.py --save-predictions), for the "
                        "predicted arm instead of --model")
    c.add_argument("--json", help="write every row to this JSON file")
    c.add_argument("--refine", type=int, metavar="N", help="bisections of the budgeted search (default: the core's)")
    c.add_argument("--patience", type=int, metavar="N",
                   help="floors over the budget the budgeted search walks past (default: the core's)")
    c.add_argument("--select", choices=("weighted", "strongest"),
                   help="the run the budgeted search keeps (default: the core's)")
    c.add_argument("--arms", nargs="+", default=list(ARMS), choices=ARMS, help="weighted arms to run (default: all)")
    t = sub.add_parser("tune", help="grid over one tool's mapping (selection on the tune half)")
    t.add_argument("--tool", default="blender", choices=("blender", "meshlab", "qslim"))
    t.add_argument("--meshes", nargs="+")
    t.add_argument("--spreads", nargs="+", type=float, default=[0.03, 0.04, 0.05, 0.06])
    t.add_argument("--gammas", nargs="+", type=float, default=[1.5, 2.0, 2.5])
    t.add_argument("--factors", nargs="+", type=float, default=[120.0, 150.0, 200.0], help="blender only")
    t.add_argument("--floors", nargs="+", type=float, default=[cd.DEFAULT_FLOOR], help="blender and qslim")
    t.add_argument("--top", type=int, default=15)
    t.add_argument("--sources", nargs="+", default=["human"], choices=SOURCES)
    t.add_argument("--half", default="all", choices=("all", "tune", "test"), help="which meshes to run")
    b = sub.add_parser("bound", help="weights = the salient region itself: what each mechanism can reach")
    b.add_argument("--meshes", nargs="+")
    b.add_argument("--half", default="tune", choices=("all", "tune", "test"))
    b.add_argument("--factors", nargs="+", type=float, default=[30.0, 50.0, 70.0, 100.0])
    b.add_argument("--scales", nargs="+", type=float, default=[3.0, 10.0], help="QSlim: quadrics x (1 + scale)")
    k = sub.add_parser("cost", help="the budgeted search's QSlim runs and time against one plain run")
    k.add_argument("--meshes", nargs="+")
    k.add_argument("--ratio", type=float, default=0.1)
    k.add_argument("--predictions", metavar="NPZ", help="held-out predictions (default: the human S_D)")
    h = sub.add_parser("choice", help="how much the budgeted search's choice among its runs could give")
    h.add_argument("--meshes", nargs="+")
    h.add_argument("--predictions", metavar="NPZ", help="held-out predictions (default: the human S_D)")
    s = sub.add_parser("summary", help="the tables again from the JSON that compare --json wrote")
    s.add_argument("json")
    r = sub.add_parser("render", help="before/after Workbench renders into docs/images/")
    r.add_argument("--meshes", nargs="+", default=["9", "81"])
    r.add_argument("--ratio", type=float, default=0.05)
    r.add_argument("--view", default="front")
    r.add_argument("--size", type=int, default=420)
    args = ap.parse_args(argv)
    commands = {"compare": compare, "tune": tune, "bound": bound, "render": render, "summary": summary, "cost": cost,
                "choice": choice}
    commands[args.cmd](args)


if __name__ == "__main__":
    main()
