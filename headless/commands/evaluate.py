"""Evaluate Schelling-distribution prediction by leave-one-out, as the paper's Table 2 (section 6).

Protocols: inclass (each mesh predicted by a model trained on the other meshes of its class; meshes alone
in their class are skipped), outclass (trained only on meshes of other classes) and all (trained on every
other mesh: how the shipped model, trained on all the data, does on a new mesh of a class it knows).
Per mesh: normalised information gain of S_P given the prediction in 20 equal-count bins,
(H - H|bins) / H; AUC of S_P; LCC (Pearson with S_D); NSS; and the fraction of the 14 greedy predicted
points (D = 0.05) within 0.05R of a human Schelling point.  Means are taken per class, then over classes.  The best single property (the
feature column with the highest mean information gain, scored the same way) is reported beside it.
With --model, that fixed model is scored on every mesh instead (no training); with --predictions, saved
raw held-out predictions of a split run are scored (no training).
"""

from __future__ import annotations

import time
from pathlib import Path

HELP = "leave-one-out evaluation (Table 2, Figure 9)"
BATCH = False

def add_arguments(p):
    from schelling_addon.core.training import DEFAULT_CONFIG, PROTOCOLS

    p.add_argument("--meshes", required=True, metavar="DIR", help="folder of meshes <stem>.off")
    p.add_argument("--labels", required=True, metavar="DIR", help="folder of distributions <stem>.val")
    p.add_argument("--classes", required=True, metavar="CSV", help="mesh classes (mesh,class)")
    p.add_argument("--protocol", choices=PROTOCOLS, default="outclass",
                   help="outclass: trained on other classes only; inclass: on the other meshes of the class; "
                        "all: on every other mesh (a new mesh of a known class)")
    p.add_argument("--out", required=True, metavar="FILE.json", help="per-mesh and mean metrics")
    p.add_argument("--cache", metavar="DIR", help="property cache folder")
    p.add_argument("--kind", default=DEFAULT_CONFIG["kind"], choices=["boosting", "forest", "tree", "model_tree"])
    p.add_argument("--no-symmetrize", action="store_true")
    p.add_argument("--model", metavar="PATH", help="score this model file instead of leave-one-out training")
    p.add_argument("--predictions", metavar="NPZ[+NPZ...]",
                   help="score saved raw held-out predictions of the --protocol instead of training (one array "
                        "per mesh stem, e.g. the parts of a split benchmarks/bench_model.py --save-predictions "
                        "run joined with +); symmetrised and clipped as the model does unless --no-symmetrize")
    p.add_argument("--figure", metavar="PNG", help="write Figure 9 (point consistency) as a PNG (needs matplotlib)")


def run(args) -> int:
    import numpy as np

    from schelling_addon.core.evaluation import (PAPER, class_means, column_gains, consistency_curve, mesh_scores,
                                                 point_distances)
    from schelling_addon.core.files import atomic_write_json
    from schelling_addon.core.model import load_model
    from schelling_addon.core.schelling import POINTS_D, POINTS_K, greedy_points
    from schelling_addon.core.training import leave_one_out, load_examples, make_regressor

    t0 = time.perf_counter()
    log = (lambda *a, **k: None) if args.quiet else print
    examples = load_examples(args.meshes, args.labels, args.classes, cache_dir=args.cache,
                             progress=lambda k, i, n: log(f"[{i + 1}/{n}] properties of {k}", flush=True))
    classes = {e.key: e.cls for e in examples}
    if args.model and args.predictions:
        raise SystemExit("evaluate: give --model or --predictions, not both")
    if args.predictions:
        preds = _saved_predictions(args.predictions, examples, symmetrize=not args.no_symmetrize)
        method = f"saved {args.protocol} predictions {args.predictions}"
    elif args.model:
        model = load_model(args.model)
        preds = {e.key: model.predict_features(_columns(e, model.feature_names), e.symmetry_map) for e in examples}
        method = f"model {args.model}"
    else:
        preds = leave_one_out(examples, lambda: make_regressor(args.kind, examples[0].names), args.protocol,
                              symmetrize=not args.no_symmetrize,
                              progress=lambda k, i, n: log(f"training without {k} ({i + 1}/{n})", flush=True))
        method = f"{args.kind} {args.protocol} leave-one-out"
    per_mesh = {e.key: mesh_scores(e.mesh, e.sd, e.sp, preds[e.key]) for e in examples if e.key in preds}
    overall, per_class = class_means(per_mesh, classes)

    # the best single property, scored on the same meshes with the same averaging
    names = examples[0].names
    scored = [e for e in examples if e.key in preds]
    gains = column_gains(scored)
    best = int(np.argmax(gains))
    t, curve = consistency_curve(per_mesh, classes)
    # Figure 9's lower curve: the greedy points of the best single property, scored the same way
    single = {e.key: {"point_distances": point_distances(
        e.mesh, greedy_points(e.mesh, e.X[:, best], k=POINTS_K, separation=POINTS_D), e.sp).tolist()}
        for e in scored}
    _, single_curve = consistency_curve(single, classes)

    result = {
        "method": method, "protocol": "fixed-model" if args.model else args.protocol,
        "meshes": len(per_mesh), "classes": len(per_class), "mean": overall, "per_class": per_class,
        "per_mesh": per_mesh,
        "best_single_property": {"feature": names[best], "nig": float(gains[best]),
                                 "points": float(np.interp(0.05, t, single_curve))},  # class-averaged
        "figure9": {"thresholds": t.tolist(), "fraction": curve.tolist(),
                    "best_single_property": single_curve.tolist()},
        "paper": PAPER, "seconds": round(time.perf_counter() - t0, 1),
    }
    atomic_write_json(args.out, result)
    label = {"inclass": "InClass", "outclass": "OutClass", "all": "all others"}.get(result["protocol"], "model")
    print(f"Table 2 ({len(per_mesh)} meshes, {len(per_class)} classes; information gain x1000 as the paper)")
    print(f"  {'method':<34} {'IG':>6} {'AUC':>6} {'LCC':>6} {'NSS':>6} {'pts':>6}")
    print(f"  {'Regression ' + label:<34} {overall['nig'] * 1000:6.0f} {overall['auc']:6.3f} {overall['lcc']:6.3f} "
          f"{overall['nss']:6.2f} {overall['points']:6.2f}")
    print(f"  {'best single ' + names[best]:<34} {gains[best] * 1000:6.0f} {'':>6} {'':>6} {'':>6} "
          f"{result['best_single_property']['points']:6.2f}")
    if result["protocol"] in PAPER:
        print(f"  {'paper: Regression ' + label:<34} {PAPER[result['protocol']] * 1000:6.0f}")
    print(f"  {'paper: best single (GaussCurv)':<34} {PAPER['best_single_property'] * 1000:6.0f}")
    if args.figure:
        figure9(args.figure, t, {f"predicted points ({label})": curve,
                                 f"greedy points of {names[best]}": single_curve})
    log(f"evaluate: wrote {args.out} in {result['seconds']:.0f} s")
    return 0


def _saved_predictions(spec: str, examples, symmetrize: bool) -> dict:
    """``{key: prediction}`` from raw held-out predictions in NPZ files joined with ``+``, post-processed as
    :class:`MeshModel` does (mirror-averaged where the mesh has a symmetry map, clipped to [0, 1])."""
    import numpy as np

    from schelling_addon.core.model import symmetrize as mirror_average

    raw = {}
    for part in spec.split("+"):
        try:
            with np.load(part, allow_pickle=False) as z:
                raw.update({k: z[k] for k in z.files})
        except (OSError, ValueError) as exc:
            raise SystemExit(f"evaluate: cannot read predictions {part}: {exc}") from None
    out = {}
    for e in examples:
        if e.key not in raw:
            continue
        p = np.asarray(raw[e.key], dtype=np.float64)
        if p.shape != (e.mesh.n_vertices,):
            raise SystemExit(f"evaluate: predictions for {e.key} have shape {p.shape}, the mesh has "
                             f"{e.mesh.n_vertices} vertices")
        if symmetrize and e.symmetry_map is not None:
            p = mirror_average(p, e.symmetry_map)
        out[e.key] = np.clip(p, 0.0, 1.0)
    if not out:
        raise SystemExit(f"evaluate: {spec} holds predictions for none of the meshes")
    return out


def _columns(e, feature_names):
    index = {n: i for i, n in enumerate(e.names)}
    missing = [n for n in feature_names if n not in index]
    if missing:
        raise ValueError(f"{e.key}: the model needs features not computed here: {', '.join(missing[:3])}")
    return e.X[:, [index[n] for n in feature_names]]


def figure9(path, t, curves: dict):
    """Figure 9 as a PNG: for each labelled curve, the fraction of points within each normalised distance
    of the nearest human Schelling point (the first curve is drawn strongest)."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    from schelling_addon.core.files import atomic_path

    fig, ax = plt.subplots(figsize=(5.6, 3.8), dpi=120)
    styles = [dict(color="#c1272d", lw=2.2), dict(color="#555555", lw=1.4, ls="--"), dict(color="#2e5b8c", lw=1.4)]
    for (name, curve), style in zip(curves.items(), styles * 3):
        ax.plot(t, curve, label=name, **style)
    ax.axvline(0.05, color="grey", lw=0.8, ls=":")
    ax.set_xlabel("distance to the nearest human Schelling point / R")
    ax.set_ylabel("fraction of the 14 points")
    ax.set_ylim(0, 1)
    ax.set_xlim(t[0], t[-1])
    ax.legend(loc="lower right", frameon=False, fontsize=8)
    ax.set_title("Figure 9: consistency of predicted points")
    fig.tight_layout()
    with atomic_path(Path(path), suffix=".png") as tmp:
        fig.savefig(tmp)
    plt.close(fig)
