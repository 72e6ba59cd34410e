"""Exploration (docs/model.md, "What was tried", footnote ³): variants of the previous default learner, OutClass.

Each variant changes one thing against the previous default (histogram gradient boosting, 400 trees,
learning rate 0.05, 31 leaves, 40 samples per leaf, symmetrised, on the paper's 202 columns: the tip
columns of ``core.features`` are left out here) and is scored like ``evaluate`` (class-averaged NIG, AUC,
LCC, NSS, 14 points within 0.05R):

``train`` variants, one model per held-out class (about 13-16 minutes each on one core; ``--part I/N`` splits
the classes over processes, ``--save`` keeps the raw held-out predictions, ``score`` merges parts):

* ``loss=poisson``: the Poisson deviance in place of squared error (S_D is a fraction of people, a count);
* ``negatives=N``: N low-S_D vertices sampled per mesh instead of 3,000;
* ``previous``: the previous default itself;
* ``tips``: 28 more columns, for 7 properties (AGD, HKS101, HKS51, 10GD, Blur(|MinCurv|,2),
  Blur(|GaussCurv|,2), Blur(Saliency0.5,1)) the geodesic distance to the nearest local maximum (within
  0.05R) and the ratio to that local maximum, with their percentiles: what ``core.features`` now computes,
  in this exploration's own column layout (all values, then all percentiles);
* ``context``: a second stage on the 202 columns plus 15 columns of context from a first-stage prediction
  (``--stage1``: its raw held-out predictions): the prediction, its mirror image, their mean, its blurs,
  local maxima within 0.02R and 0.05R and the ratio to them.  The first-stage predictions of the training
  meshes come from models that saw the held-out class, which favours this variant; it still lost.

With ``--columns all`` a variant runs on 230 columns of ``core.features``, the paper's 202 and the tip
columns (the shape columns of ``core.shape``, shipped after these measurements, are left out), with the
shipped learner's single ensemble (``training.make_regressor``, not paired) instead:

* ``base``: that ensemble itself (the 230-column member of the previous default pair);
* ``target=sym``: trained on the symmetrised S_D, ``(S_D + S_D(T(v))) / 2`` (the mirror image of each
  click counts as a second opinion);
* ``target=norm``: trained on S_D scaled per mesh to the mean peak of all meshes (every mesh's peak the
  same height, so meshes with less agreement weigh as much in the squared error);
* ``pair``: the previous default pair (the 230-column member averaged with one on the paper's 202);
* ``protrusion``: that pair with 10 more columns in its 230-column member: how far a vertex stands out of
  the surface within a ball of 0.05R, 0.1R, 0.2R and 0.3R (:func:`protrusion`), the distance to the convex
  hull, and their percentiles.  This is the first version of ``core.shape``'s columns: the surface mean
  is unweighted on meshes under 4,000 vertices, and the values come first, then the percentiles;
* ``max_features=F``: the pair with each split drawn from a random share F of the columns.

``curve``: the previous default pair OutClass, each held-out class predicted by a model trained on a random share of
the other classes (``--shares``, ``--seeds``): how the scores grow with the training data.

``post`` variants, on saved raw (unsymmetrised) held-out predictions, seconds each:

* ``blend``: ``(1 - a) p + a p(T(v))`` for several ``a`` (``a = 0.5`` is the shipped symmetrisation);
* ``dilate``: grey-scale dilation (maximum over a geodesic ring of r R, by edge hops) after symmetrising;
* ``power``: ``p^g`` after symmetrising, g chosen per held-out class on the other classes' LCC;
* ``blur``: the prediction blurred geodesically (σ = 0, 0.01R, 0.015R, 0.02R; ``core.blur.GeodesicBlur``),
  every metric: taking only the greedy points from the blurred one leaves the others as at σ = 0;
* ``sharpen``: ``p (p / m)^b``, m the local maximum of p over r R, for r = 0.02R, 0.05R, 0.1R and b = 0.5,
  1, 2: narrower peaks with the same heights, so the top bins of NIG can hold more of them;
* ``bins``: which of NIG's 20 equal-count bins of the prediction the human Schelling points fall in, by
  their S_D (weak points, picked by 12.5-20 % of the people, against strong ones);
* ``refine``: each greedy point moved to the prediction-weighted centroid of its r R neighbourhood, with
  the separation D kept around the moved point.

    .venv/bin/python benchmarks/model_variants.py train previous --save held_out.npz   # for post and context
    .venv/bin/python benchmarks/model_variants.py train tips --part 0/2 --save tips0.npz   # and 1/2 beside it
    .venv/bin/python benchmarks/model_variants.py score tips0.npz+tips1.npz
    .venv/bin/python benchmarks/model_variants.py post held_out.npz [--variants blur ...]
    .venv/bin/python benchmarks/model_variants.py train target=sym --columns all --part 0/2 --save sym0.npz
    .venv/bin/python benchmarks/model_variants.py curve --shares 0.25 0.5 0.75 --part 0/2 --save curve0
    .venv/bin/python benchmarks/model_variants.py score curve0-0.5-0.npz+curve1-0.5-0.npz
"""

from __future__ import annotations

import argparse
import dataclasses
import os
import sys
import time
from pathlib import Path

ROOT = Path(__file__).resolve().parent.parent
sys.path.insert(0, str(ROOT))
DATA = ROOT.parent / "shared" / "data" / "shrec07"

import numpy as np  # noqa: E402

from schelling_addon.core.features import TIP_SOURCES as TIP_COLUMNS  # noqa: E402


def mirror(e, p):
    """``p(T(v))`` where the symmetry map is defined, ``p(v)`` elsewhere."""
    q = np.array(p, dtype=np.float64)
    if e.symmetry_map is None:
        return q
    t = np.asarray(e.symmetry_map)
    ok = (t >= 0) & (t < len(q))
    q[ok] = np.asarray(p, dtype=np.float64)[t[ok]]
    return q


def ring_max(mesh, values, radius):
    """Maximum of ``values`` over the vertices within ``radius`` (in R) edge hops of each vertex."""
    from schelling_addon.core.features import ring_max as hop_max

    return hop_max(mesh, values, max(1, int(round(radius * mesh.R / mesh.mean_edge_length))))


def tip_columns(e):
    """The tip columns of ``core.features`` (values of every source, then their percentiles)."""
    from schelling_addon.core.features import tip_values
    from schelling_addon.core.filters import percentile

    index = {n: i for i, n in enumerate(e.names)}
    plain = np.stack([v for name in TIP_COLUMNS for v in tip_values(e.mesh, e.X[:, index[name]])], axis=1)
    return np.hstack([plain, percentile(plain)]).astype(np.float32)


def context_columns(e, p):
    from schelling_addon.core.blur import BlurSet
    from schelling_addon.core.filters import percentile

    p = np.clip(np.asarray(p, dtype=np.float64), 0.0, None)
    m = mirror(e, p)
    s = 0.5 * (p + m)
    b = BlurSet(e.mesh).blur_levels(s, (1, 2, 3, 4))
    cols = [p, m, s, p / max(p.max(), 1e-9), percentile(p[:, None])[:, 0]] + [b[k] for k in (1, 2, 3, 4)]
    for r in (0.02, 0.05):
        peak = ring_max(e.mesh, s, r)
        cols += [peak, s / np.maximum(peak, 1e-9)]
    cols += [s - b[2], s - b[4]]
    return np.stack(cols, axis=1).astype(np.float32)


def load_230(args):
    """The 35 examples with the columns of the pair before the shape columns: the paper's 202 and the 28 tip
    columns, in the core's layout (``core.shape``'s columns, appended last, are dropped)."""
    from schelling_addon.core.features import parse_column
    from schelling_addon.core.training import load_examples

    out = []
    for e in load_examples(DATA / "meshes", DATA / "distributions", DATA / "classes.csv", cache_dir=args.cache):
        cols = [i for i, n in enumerate(e.names) if "shape" not in parse_column(n)]
        out.append(dataclasses.replace(e, X=e.X[:, cols], names=[e.names[i] for i in cols]))
    return out


def load(args):
    """The 35 examples with the paper's 202 columns only (the previous default's)."""
    from schelling_addon.core.features import family_columns
    from schelling_addon.core.training import load_examples

    out = []
    for e in load_examples(DATA / "meshes", DATA / "distributions", DATA / "classes.csv", cache_dir=args.cache):
        cols = family_columns(e.names)
        out.append(dataclasses.replace(e, X=e.X[:, cols], names=[e.names[i] for i in cols]))
    return out


def score(examples, preds, name, symmetrise=True):
    from schelling_addon.core.evaluation import class_means, mesh_scores
    from schelling_addon.core.model import symmetrize

    per_mesh = {}
    for e in examples:
        p = np.asarray(preds[e.key], dtype=np.float64)
        if symmetrise and e.symmetry_map is not None:
            p = symmetrize(p, e.symmetry_map)
        per_mesh[e.key] = mesh_scores(e.mesh, e.sd, e.sp, np.clip(p, 0.0, 1.0))
    o, _ = class_means(per_mesh, {e.key: e.cls for e in examples})
    print(f"{name:34s} NIG {o['nig']:.3f} AUC {o['auc']:.3f} LCC {o['lcc']:.3f} NSS {o['nss']:.2f} "
          f"points {o['points']:.3f}", flush=True)
    return o


def read_parts(spec):
    out = {}
    for f in spec.split("+"):
        out.update(dict(np.load(f)))
    return out


def target_of(variant, examples):
    """``{key: training target}`` of a ``target=...`` variant."""
    from schelling_addon.core.model import symmetrize

    kind = variant.partition("=")[2]
    peaks = {e.key: float(np.max(e.sd)) for e in examples}
    mean_peak = float(np.mean(list(peaks.values())))
    out = {}
    for e in examples:
        y = np.asarray(e.sd, dtype=np.float64)
        if kind == "sym" and e.symmetry_map is not None:
            y = symmetrize(y, e.symmetry_map)
        elif kind == "norm":
            y = y * mean_peak / peaks[e.key]
        elif kind not in ("sym", "norm"):
            raise SystemExit(f"unknown target {kind!r} (sym or norm)")
        out[e.key] = y
    return out


def outclass(args, ex, rows_of, fit, trained_on=None, save=None, name=None, **rows):
    """One model per held-out class (``--part``: a share of them), ``fit(X, y, w)`` on the training rows of
    ``rows_of`` (``ex`` with its training target), predicting ``ex``; saves and scores as ``train`` says.

    ``trained_on(c)``: the classes the model for held-out class ``c`` trains on (default: all others);
    ``save`` and ``name`` default to ``--save`` and the variant.  Returns the mean number of training meshes."""
    from schelling_addon.core.training import training_rows

    classes = sorted({e.cls for e in ex})
    if args.part:
        i, n = map(int, args.part.split("/"))
        classes = classes[i::n]
    t0 = time.perf_counter()
    preds, sizes = {}, []
    for c in classes:
        kept = trained_on(c) if trained_on else {e.cls for e in rows_of} - {c}
        train_ex = [e for e in rows_of if e.cls in kept]
        X, y, w, _ = training_rows(train_ex, **rows)
        reg = fit(X, y, w)
        for e in ex:
            if e.cls == c:
                preds[e.key] = reg.predict(e.X).astype(np.float32)
        sizes.append(len(train_ex))
        print(f"{c}: {len(y)} rows [{time.perf_counter() - t0:.0f} s]", flush=True)
    save = args.save if save is None else save
    if save:
        np.savez_compressed(save, **preds)
    if not args.part:
        score(ex, preds, name or args.variant)
    return float(np.mean(sizes))


def train_all_columns(args):
    """``--columns all``: the 230 columns of the pair before the shape columns; the variants of the docstring."""
    from schelling_addon.core.training import make_regressor

    ex = load_230(args)
    names = ex[0].names

    def single(X, y, w):
        return make_regressor("boosting", random_state=0).fit(X, y, sample_weight=w)

    def pair(X, y, w):  # the shipped learner: the pair of a member on every column and one on the family
        return make_regressor("boosting", feature_names=names, random_state=0).fit(X, y, sample_weight=w)

    fit, rows_of = single, ex
    key, _, value = args.variant.partition("=")
    if args.variant == "base":
        pass
    elif key == "target":
        y = target_of(args.variant, ex)
        rows_of = [dataclasses.replace(e, sd=y[e.key]) for e in ex]
    elif args.variant == "pair":
        fit = pair
    elif args.variant == "protrusion":  # appended after the tip columns: the family keeps its ids 0..201
        ex = [dataclasses.replace(e, X=np.hstack([e.X, protrusion_columns(e.mesh)])) for e in ex]
        fit, rows_of = pair, ex
        if not args.part or args.part.startswith("0/"):  # each new column alone, as the best single property
            labels = [f"Protrusion({r:g}R)" for r in PROTRUSION_SCALES] + ["HullDistance"]
            for j, label in enumerate(labels):  # the percentile columns: in [0, 1], ranked as the values
                col = len(names) + len(labels) + j
                for flip, name in ((False, label), (True, "-" + label)):
                    score(ex, {e.key: 1.0 - e.X[:, col] if flip else e.X[:, col] for e in ex}, f"alone: {name}",
                          symmetrise=False)
    elif key == "max_features":
        fit = pair_subsampled(names, float(value))
    else:
        raise SystemExit(f"--columns all runs base, pair, protrusion, max_features=F, target=sym or target=norm, "
                         f"not {args.variant!r}")
    outclass(args, ex, rows_of, fit)
    return 0


PROTRUSION_SCALES = (0.05, 0.1, 0.2, 0.3)  #: ÷ R, the radii of the protrusion columns


def protrusion(mesh, radius, samples=4000, seed=0):
    """How far each vertex stands out of the surface around it: ``(v − c) · n / r``, with ``c`` the mean of
    the area-sampled surface points within the Euclidean ball of radius ``r`` around ``v`` (4,000 samples
    per mesh), ``n`` the vertex normal.  A multi-scale mean curvature of sorts: positive on tips and ridges.

    The first version of ``core.shape.protrusion`` (unweighted on small meshes, one query for the whole
    mesh), kept apart from it because its sums run in another order: so that the ``protrusion`` row of
    docs/model.md reproduces to the bit.  The same holds for :func:`hull_distance`."""
    import scipy.sparse as sp
    from scipy.spatial import cKDTree

    v, a = mesh.vertices, mesh.vertex_areas
    idx = np.random.default_rng(seed).choice(len(v), size=min(samples, len(v)), replace=False, p=a / a.sum())
    near = cKDTree(v).sparse_distance_matrix(cKDTree(v[idx]), radius * mesh.R, output_type="coo_matrix")
    ball = sp.csr_matrix((np.ones_like(near.data), (near.row, near.col)), shape=(len(v), len(idx)))
    count = np.asarray(ball.sum(axis=1)).ravel()
    centre = (ball @ v[idx]) / np.maximum(count, 1)[:, None]
    out = np.einsum("ij,ij->i", v - centre, mesh.vertex_normals) / (radius * mesh.R)
    out[count == 0] = 0.0
    return out


def hull_distance(mesh):
    """Distance ÷ R from each vertex to the boundary of the mesh's convex hull (0 on the hull)."""
    from scipy.spatial import ConvexHull

    v, eq = mesh.vertices, ConvexHull(mesh.vertices).equations  # n · x + d <= 0 inside
    out = np.concatenate([np.min(-(v[s:s + 2048] @ eq[:, :3].T + eq[:, 3]), axis=1)
                          for s in range(0, len(v), 2048)])
    return np.maximum(out, 0.0) / mesh.R


def protrusion_columns(mesh):
    """The ``protrusion`` variant's 10 columns: protrusion at each of ``PROTRUSION_SCALES`` and the hull
    distance, then their percentiles."""
    from schelling_addon.core.filters import percentile

    plain = np.stack([protrusion(mesh, r) for r in PROTRUSION_SCALES] + [hull_distance(mesh)], axis=1)
    return np.hstack([plain, percentile(plain)]).astype(np.float32)


def pair_subsampled(names, share):
    """The shipped pair, each member's boosting drawing ``share`` of the columns at every split
    (``HistGradientBoostingRegressor(max_features=share)``); predicts the mean of the two."""
    from sklearn.ensemble import HistGradientBoostingRegressor

    from schelling_addon.core.features import family_columns
    from schelling_addon.core.training import DEFAULT_CONFIG

    family = family_columns(names)
    params = dict(DEFAULT_CONFIG["params"]["boosting"], l2_regularization=1.0, max_features=share,
                  early_stopping=False, random_state=0)

    class Pair:
        def fit(self, X, y, w):
            self.all = HistGradientBoostingRegressor(**params).fit(X, y, sample_weight=w)
            self.family = HistGradientBoostingRegressor(**params).fit(X[:, family], y, sample_weight=w)
            return self

        def predict(self, X):
            return 0.5 * (self.all.predict(X) + self.family.predict(X[:, family]))

    return lambda X, y, w: Pair().fit(X, y, w)


def curve(args):
    """OutClass with a random share of the training classes: how the pair's scores grow with the data (the
    pair on the 230 columns before the shape columns)."""
    from schelling_addon.core.training import make_regressor

    ex = load_230(args)
    classes = sorted({e.cls for e in ex})

    def fit(X, y, w):
        return make_regressor("boosting", feature_names=ex[0].names, random_state=0).fit(X, y, sample_weight=w)

    for share in args.shares:
        for seed in args.seeds:
            def trained_on(c):
                others = [d for d in classes if d != c]
                rng = np.random.default_rng([seed, classes.index(c)])
                return set(rng.choice(others, size=max(1, int(round(share * len(others)))), replace=False).tolist())

            t0 = time.perf_counter()
            meshes = outclass(args, ex, ex, fit, trained_on=trained_on,
                              save=f"{args.save}-{share:g}-{seed}.npz" if args.save else "",
                              name=f"share {share:g} seed {seed}")
            print(f"share {share:g} seed {seed}: {meshes:.1f} training meshes on average "
                  f"[{time.perf_counter() - t0:.0f} s]", flush=True)
    return 0


def train(args):
    from sklearn.ensemble import HistGradientBoostingRegressor

    from schelling_addon.core.training import NEGATIVES_PER_MESH

    if args.columns == "all":
        return train_all_columns(args)
    ex = load(args)
    loss, negatives, extra = "squared_error", NEGATIVES_PER_MESH, None
    key, _, value = args.variant.partition("=")
    if key == "loss":
        loss = value
    elif key == "negatives":
        negatives = int(value)
    elif key == "tips":
        extra = {e.key: tip_columns(e) for e in ex}
    elif key == "context":
        if not args.stage1:
            raise SystemExit("context needs --stage1 (raw held-out predictions of the previous default)")
        first = read_parts(args.stage1)
        extra = {e.key: context_columns(e, first[e.key]) for e in ex}
    elif key != "previous":
        raise SystemExit(f"unknown variant {args.variant!r}")
    if extra is not None:
        ex = [dataclasses.replace(e, X=np.hstack([e.X, extra[e.key]])) for e in ex]
    outclass(args, ex, ex, lambda X, y, w: HistGradientBoostingRegressor(
        loss=loss, max_iter=400, learning_rate=0.05, max_leaf_nodes=31, min_samples_leaf=40, l2_regularization=1.0,
        early_stopping=False, random_state=0).fit(X, y, sample_weight=w), negatives=negatives)
    return 0


POST = ("blend", "power", "dilate", "blur", "refine", "sharpen", "bins")


def post(args):
    from schelling_addon.core.evaluation import CONSISTENCY_RADIUS, class_means, point_distances
    from schelling_addon.core.geodesic import distances_from
    from schelling_addon.core.model import symmetrize
    from schelling_addon.core.schelling import POINTS_D, POINTS_K

    raw = read_parts(args.predictions)
    ex = [e for e in load(args) if e.key in raw]  # InClass predictions leave out the single-mesh classes
    for a in (0.0, 0.2, 0.3, 0.4, 0.5) if "blend" in args.variants else ():
        score(ex, {e.key: (1 - a) * raw[e.key] + a * mirror(e, raw[e.key]) for e in ex}, f"blend a={a:g}",
              symmetrise=False)
    sym = {}
    for e in ex:
        p = raw[e.key].astype(np.float64)
        sym[e.key] = np.clip(symmetrize(p, e.symmetry_map) if e.symmetry_map is not None else p, 0.0, 1.0)
    # a power p^g for LCC, g chosen per held-out class on the other classes (ranks, hence the other
    # metrics, are unchanged)
    from schelling_addon.core.metrics import lcc

    if "power" in args.variants:
        powers = (0.6, 0.8, 1.0, 1.2, 1.4, 1.6, 2.0)
        by_class: dict = {}
        for e in ex:
            by_class.setdefault(e.cls, []).append([lcc(sym[e.key] ** g, e.sd) for g in powers])
        means = {c: np.mean(v, axis=0) for c, v in by_class.items()}
        chosen = {c: int(np.argmax(np.mean([m for d, m in means.items() if d != c], axis=0))) for c in means}
        print(f"{'power for LCC (nested)':34s} LCC {np.mean([means[c][chosen[c]] for c in means]):.3f} against "
              f"{np.mean([m[powers.index(1.0)] for m in means.values()]):.3f}, powers chosen "
              f"{sorted({powers[j] for j in chosen.values()})}", flush=True)
    for r in (0.01, 0.02) if "dilate" in args.variants else ():
        score(ex, {e.key: ring_max(e.mesh, sym[e.key], r) + 1e-3 * sym[e.key] for e in ex},
              f"dilate r={r:g}R", symmetrise=False)

    if "bins" in args.variants:  # which of NIG's 20 equal-count bins the human Schelling points fall in
        from scipy.stats import rankdata

        rows = []
        for e in ex:
            top = 1.0 - rankdata(sym[e.key], method="average")[e.sp] / e.mesh.n_vertices
            rows += zip(np.minimum(top * 20, 19).astype(int), e.sd[e.sp])
        b, h = np.array([r[0] for r in rows]), np.array([r[1] for r in rows])
        print(f"{len(b)} human Schelling points; share in the top bins (top 5 % of the vertices first): "
              + " ".join(f"{x:.3f}" for x in np.bincount(b, minlength=20)[:5] / len(b)), flush=True)
        for lo, hi in ((0.125, 0.2), (0.2, 0.3), (0.3, 1.01)):
            m = (h > lo if lo == 0.125 else h >= lo) & (h < hi)
            print(f"  S_D in [{lo:g}, {min(hi, 1):g}): {m.sum()} points ({m.mean():.0%}), in the top bin "
                  f"{np.mean(b[m] == 0):.3f}, in the top two {np.mean(b[m] <= 1):.3f}", flush=True)

    # narrower peaks, so that the top bins hold the cores of more of them: p (p / local maximum)^b, the
    # local maximum over r R (edge hops); the local maxima themselves keep their values
    for r in (0.02, 0.05, 0.1) if "sharpen" in args.variants else ():
        peaks = {e.key: ring_max(e.mesh, sym[e.key], r) for e in ex}
        for b in (0.5, 1, 2):
            score(ex, {e.key: sym[e.key] * (sym[e.key] / np.maximum(peaks[e.key], 1e-9)) ** b for e in ex},
                  f"sharpen r={r:g}R b={b:g}", symmetrise=False)

    def refined(mesh, s, r, q=0.5):
        order = np.lexsort((np.arange(len(s)), -s))
        blocked = np.zeros(len(s), dtype=bool)
        chosen = []
        for v in order:
            if len(chosen) >= POINTS_K:
                break
            if blocked[v]:
                continue
            u = v
            d = distances_from(mesh, [v], limit=r * mesh.R)[0]
            nb = np.flatnonzero(np.isfinite(d) & ~blocked)
            w = np.maximum(s[nb] - q * s[v], 0.0)
            if w.sum() > 0:
                c = (w[:, None] * mesh.vertices[nb]).sum(axis=0) / w.sum()
                u = nb[np.argmin(((mesh.vertices[nb] - c) ** 2).sum(axis=1))]
            chosen.append(u)
            blocked |= distances_from(mesh, [u], limit=POINTS_D * mesh.R)[0] < POINTS_D * mesh.R
            blocked[v] = True
        return np.asarray(chosen)

    classes = {e.key: e.cls for e in ex}
    if "blur" in args.variants:  # every metric of the blurred prediction: its points are the variant's
        from schelling_addon.core.blur import GeodesicBlur

        for sigma in (0.0, 0.01, 0.015, 0.02):
            score(ex, {e.key: GeodesicBlur(e.mesh, sigma * e.mesh.R)(sym[e.key]) if sigma else sym[e.key] for e in ex},
                  f"blur σ={sigma:g}R", symmetrise=False)
    for r in (0.03, 0.05, 0.08) if "refine" in args.variants else ():
        per_mesh = {}
        for e in ex:
            dist = point_distances(e.mesh, refined(e.mesh, sym[e.key], r), e.sp)
            per_mesh[e.key] = {"points": float(np.mean(dist <= CONSISTENCY_RADIUS))}
        o, _ = class_means(per_mesh, classes, metrics=("points",))
        print(f"{'refine r=' + format(r, 'g') + 'R':34s} points {o['points']:.3f} (other metrics unchanged)",
              flush=True)
    return 0


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--cache", default=str(ROOT / ".cache" / "properties"))
    sub = ap.add_subparsers(dest="command", required=True)
    t = sub.add_parser("train", help="train one variant, OutClass")
    t.add_argument("variant", help="previous, loss=poisson, negatives=N, tips or context; with --columns all: "
                                    "base, target=sym or target=norm")
    t.add_argument("--stage1", metavar="NPZ[+NPZ]", help="raw held-out predictions (context)")
    t.add_argument("--part", metavar="I/N", help="only every N-th held-out class from the I-th (0-based)")
    t.add_argument("--save", metavar="NPZ", help="write the raw held-out predictions")
    t.add_argument("--columns", choices=("family", "all"), default="family",
                   help="family: the paper's 202 columns, the previous default (default); all: the 230 columns")
    c = sub.add_parser("curve", help="OutClass with a share of the training classes (a learning curve)")
    c.add_argument("--shares", nargs="+", type=float, default=[0.25, 0.5, 0.75])
    c.add_argument("--seeds", nargs="+", type=int, default=[0])
    c.add_argument("--part", metavar="I/N", help="only every N-th held-out class from the I-th (0-based)")
    c.add_argument("--save", metavar="PREFIX", help="write PREFIX-<share>-<seed>.npz (raw held-out predictions)")
    s = sub.add_parser("score", help="score saved raw predictions (parts joined with +), symmetrised")
    s.add_argument("predictions")
    p = sub.add_parser("post", help="post-processing variants of saved raw predictions")
    p.add_argument("predictions")
    p.add_argument("--variants", nargs="+", default=list(POST), choices=POST, help="which (default: all)")
    args = ap.parse_args(argv)
    if args.command == "train":
        return train(args)
    if args.command == "curve":
        return curve(args)
    if args.command == "score":
        score(load(args), read_parts(args.predictions), args.predictions[-34:])
        return 0
    return post(args)


if __name__ == "__main__":
    os.environ.setdefault("OMP_NUM_THREADS", "1")
    sys.exit(main())
