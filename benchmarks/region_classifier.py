"""Exploration (docs/model.md, "What was tried"): classify "within 0.05R of a human Schelling point" instead
of regressing S_D, and mix the two.

OutClass leave-one-out on the 35 SHREC'07 meshes with the shipped learner's settings (histogram gradient
boosting, 400 trees, learning rate 0.05, 31 leaves, 40 samples per leaf), symmetrised as shipped; the
training rows are ``core.training.training_rows(target=region)``: its rows plus every vertex of the
region, labelled by the region.  The regression it is compared with is read from ``--regression`` (held-out predictions saved by
``bench_model.py --save-predictions``, symmetrised).  About 12-17 minutes on the shared 2-core machine, plus
the properties when the cache is cold.

    .venv/bin/python benchmarks/region_classifier.py --regression held_out.npz [--save classifier.npz]

``--save`` writes the classifier's held-out probabilities per mesh, for ``bench_decimation.py compare
--sources predicted --predictions classifier.npz`` (docs/decimation.md: the same trade-off further along the curve).
"""

from __future__ import annotations

import argparse
import os
import sys
import time
from pathlib import Path

ROOT = Path(__file__).resolve().parent.parent
sys.path.insert(0, str(ROOT))
DATA = ROOT.parent / "shared" / "data" / "shrec07"

import numpy as np  # noqa: E402


def main(argv=None) -> int:
    from sklearn.ensemble import HistGradientBoostingClassifier

    from schelling_addon.core.evaluation import class_means, mesh_scores
    from schelling_addon.core.geodesic import distances_from
    from schelling_addon.core.model import MeshModel
    from schelling_addon.core.training import load_examples, training_rows

    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--regression", required=True, metavar="NPZ", help="held-out regression predictions per mesh")
    ap.add_argument("--cache", default=str(ROOT / ".cache" / "properties"))
    ap.add_argument("--save", metavar="NPZ", help="write the classifier's held-out probabilities here")
    ap.add_argument("--weights", nargs="+", type=float, default=[0.3, 0.5, 0.7], help="classifier weights of the mix")
    args = ap.parse_args(argv)
    t0 = time.perf_counter()
    ex = load_examples(DATA / "meshes", DATA / "distributions", DATA / "classes.csv", cache_dir=args.cache)
    region = {e.key: np.isfinite(distances_from(e.mesh, e.sp, limit=0.05 * e.mesh.R)).any(axis=0) for e in ex}
    print(f"{len(ex)} meshes loaded in {time.perf_counter() - t0:.0f} s", flush=True)

    class Probability:
        def __init__(self, clf):
            self.clf = clf

        def predict(self, X):
            return self.clf.predict_proba(X)[:, 1]

    preds = {}
    for cls in sorted({e.cls for e in ex}):
        X, y, w, _ = training_rows([e for e in ex if e.cls != cls], target=region)
        clf = HistGradientBoostingClassifier(max_iter=400, learning_rate=0.05, max_leaf_nodes=31,
                                             min_samples_leaf=40, random_state=0).fit(X, y, sample_weight=w)
        for e in ex:
            if e.cls == cls:
                preds[e.key] = MeshModel(Probability(clf), e.names, symmetrize=True).predict_features(e.X, e.symmetry_map)
        print(f"{cls} [{time.perf_counter() - t0:.0f} s]", flush=True)
    if args.save:
        np.savez_compressed(args.save, **{k: np.asarray(v, np.float32) for k, v in preds.items()})
    reg = dict(np.load(args.regression))
    classes = {e.key: e.cls for e in ex}

    def score(p, name):
        o, _ = class_means({e.key: mesh_scores(e.mesh, e.sd, e.sp, p[e.key]) for e in ex}, classes)
        print(f"{name:30s} NIG {o['nig']:.3f} AUC {o['auc']:.3f} LCC {o['lcc']:.3f} NSS {o['nss']:.2f} "
              f"points {o['points']:.3f}", flush=True)

    score(reg, "regression")
    score(preds, "classifier")
    for a in args.weights:
        score({k: (reg[k] / max(reg[k].max(), 1e-12)) ** (1 - a) * (preds[k] / max(preds[k].max(), 1e-12)) ** a
               for k in reg}, f"geometric mix, classifier {a:g}")
    return 0


if __name__ == "__main__":
    os.environ.setdefault("OMP_NUM_THREADS", "2")
    sys.exit(main())
