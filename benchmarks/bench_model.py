"""Leave-one-out comparison of Schelling learners on the shared data: the measurement behind the default model.

Prints, per learner configuration and protocol, the paper's Table 2 metrics (normalised information gain,
AUC, LCC, NSS, fraction of the 14 greedy points within 0.05R of a human Schelling point), class-averaged,
beside the best single feature column and the paper's numbers, and writes everything as JSON.

    python benchmarks/bench_model.py --cache .cache/properties --configs boosting forest tree model_tree
    python benchmarks/bench_model.py --configs "boosting:max_iter=400,learning_rate=0.05" --protocols outclass

A configuration is ``kind[:key=value,...]``; keys are the learner's settings (see
``schelling_addon.core.training.DEFAULT_CONFIG``) plus ``symmetrize=0|1``.  Each OutClass run trains one
model per class (19); InClass trains one per mesh on the rest of its class.  With OMP_NUM_THREADS=1 an
OutClass boosting run takes about 5 minutes on one core of the development machine; run two invocations
side by side to use two cores.
"""

from __future__ import annotations

import argparse
import json
import os
import sys
import time
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT))

DATA = ROOT.parent / "shared" / "data" / "shrec07"


def parse_config(text: str):
    kind, _, rest = text.partition(":")
    params, sym = {}, None
    for item in filter(None, rest.split(",")):
        key, _, value = item.partition("=")
        value = value.strip()
        try:
            val = int(value)
        except ValueError:
            try:
                val = float(value)
            except ValueError:
                val = value
        if key == "symmetrize":
            sym = bool(val)
        else:
            params[key.strip()] = val
    return kind, params, sym


def best_single(examples):
    import numpy as np

    from schelling_addon.core.evaluation import column_gains

    gains = column_gains(examples)
    j = int(np.argmax(gains))
    return examples[0].names[j], float(gains[j])


def main(argv=None) -> int:
    from schelling_addon.core.training import PROTOCOLS

    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--meshes", default=str(DATA / "meshes"))
    ap.add_argument("--labels", default=str(DATA / "distributions"))
    ap.add_argument("--classes", default=str(DATA / "classes.csv"))
    ap.add_argument("--cache", default=str(ROOT / ".cache" / "properties"))
    ap.add_argument("--configs", nargs="+", default=["boosting", "forest", "tree", "model_tree"])
    ap.add_argument("--protocols", nargs="+", default=["outclass", "inclass"], choices=PROTOCOLS)
    ap.add_argument("--part", default=None, metavar="I/N",
                    help="predict only every N-th held-out mesh from the I-th (0-based), to split a run")
    ap.add_argument("--seed", type=int, default=0)
    ap.add_argument("--out", default=None, help="JSON file for all results")
    ap.add_argument("--save-predictions", metavar="DIR", default=None,
                    help="also write each run's held-out predictions as DIR/<config>-<protocol>.npz")
    args = ap.parse_args(argv)

    from schelling_addon.core.evaluation import PAPER, class_means, mesh_scores
    from schelling_addon.core.training import leave_one_out, load_examples, make_regressor

    t0 = time.perf_counter()
    examples = load_examples(args.meshes, args.labels, args.classes, cache_dir=args.cache)
    classes = {e.key: e.cls for e in examples}
    print(f"{len(examples)} meshes, {len(set(classes.values()))} classes, {examples[0].X.shape[1]} features, "
          f"loaded in {time.perf_counter() - t0:.0f} s", flush=True)
    held_out = None
    if args.part:
        i, n = map(int, args.part.split("/"))
        held_out = [e.key for e in examples][i::n]
    name, gain = best_single(examples)
    print(f"best single feature column: {name} NIG {gain:.3f} "
          f"(paper's best single property {PAPER['best_single_property']})")
    results = {"best_single": {"feature": name, "nig": gain}, "runs": []}
    header = f"{'configuration':<44} {'protocol':<9} {'NIG':>6} {'AUC':>6} {'LCC':>6} {'NSS':>6} {'pts':>6} {'s':>6}"
    rows = []
    for text in args.configs:
        kind, params, sym = parse_config(text)
        for protocol in args.protocols:
            t1 = time.perf_counter()
            preds = leave_one_out(examples,
                                  lambda: make_regressor(kind, examples[0].names, random_state=args.seed, **params),
                                  protocol, seed=args.seed, symmetrize=sym, held_out=held_out)
            per_mesh = {e.key: mesh_scores(e.mesh, e.sd, e.sp, preds[e.key]) for e in examples if e.key in preds}
            if args.save_predictions:
                import numpy as np

                Path(args.save_predictions).mkdir(parents=True, exist_ok=True)
                safe = "".join(c if c.isalnum() or c in "._=" else "_" for c in text)
                np.savez_compressed(Path(args.save_predictions) / f"{safe}-{protocol}.npz",
                                    **{k: np.asarray(v, np.float32) for k, v in preds.items()})
            overall, per_class = class_means(per_mesh, classes)
            secs = time.perf_counter() - t1
            row = (f"{text:<44} {protocol:<9} {overall['nig']:6.3f} {overall['auc']:6.3f} {overall['lcc']:6.3f} "
                   f"{overall['nss']:6.2f} {overall['points']:6.3f} {secs:6.0f}")
            rows.append(row)
            print(row, flush=True)
            results["runs"].append({"config": text, "protocol": protocol, "mean": overall, "per_class": per_class,
                                    "ratio_to_best_single": overall["nig"] / gain if gain > 0 else None,
                                    "seconds": round(secs, 1),
                                    "per_mesh": {k: {m: v for m, v in s.items() if m != "point_distances"}
                                                 for k, s in per_mesh.items()}})
    print()
    print(header)
    for row in rows:
        print(row)
    print(f"{'paper: regression':<44} {'inclass':<9} {PAPER['inclass']:6.3f}")
    print(f"{'paper: regression':<44} {'outclass':<9} {PAPER['outclass']:6.3f}")
    print(f"{'best single feature ' + name:<44} {'':<9} {gain:6.3f}")
    if args.out:
        Path(args.out).write_text(json.dumps(results, indent=1))
    return 0


if __name__ == "__main__":
    os.environ.setdefault("OMP_NUM_THREADS", "1")
    sys.exit(main())
