"""Training data and leave-one-out evaluation for Schelling models (paper section 6).

* :func:`load_examples` — meshes with their human Schelling distributions (``N.off`` + ``N.val``), the
  feature matrix of every mesh (base properties cached on disk, :mod:`.cache`), S_P and classes.
* :func:`training_rows` — the vertices a model is trained on.  S_D is sparse (most vertices are near 0), so
  every vertex with S_D above ``SAMPLE_FLOOR`` is kept and the rest are sampled; sampled vertices carry the
  inverse of their sampling rate as weight, and each mesh's weights are scaled so that every class, and
  every mesh within its class, weighs the same (the paper weighs meshes and classes equally).
* :func:`leave_one_out` — the paper's protocols: **InClass** (train on the other meshes of the held-out
  mesh's class) and **OutClass** (train only on meshes of other classes).
"""

from __future__ import annotations

import csv
import time
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np

from .cache import cached_properties
from .features import feature_matrix
from .mesh import Mesh
from .meshio import MeshFileError, read_off, read_val
from .properties import PROPERTY_NAMES
from .schelling import schelling_points

__all__ = ["DEFAULT_CONFIG", "Example", "read_classes", "load_examples", "training_rows", "make_regressor",
           "fit_mesh_model", "leave_one_out", "PROTOCOLS"]

#: the shipped learner and its settings (chosen by ``benchmarks/bench_model.py``; see docs/model.md)
DEFAULT_CONFIG = {
    "kind": "boosting",
    "params": {
        "boosting": {"max_iter": 400, "learning_rate": 0.05, "min_samples_leaf": 40, "max_leaf_nodes": 31},
        "forest": {"n_estimators": 100, "min_samples_leaf": 20, "max_features": 0.3},
        "tree": {"max_depth": 8, "min_samples_leaf": 40},
        "model_tree": {"max_depth": 5, "min_samples_leaf": 200, "linear_features": 8},
    },
    # learners that get a second member on the paper's family of columns alone (without the tip columns),
    # averaged with the member on every column (``SchellingRegressor(pair_columns=...)``; docs/model.md)
    "pair_family": ("boosting",),
    "symmetrize": True,
}

PROTOCOLS = ("outclass", "inclass", "all")  #: leave-one-out protocols (:func:`leave_one_out`)
SAMPLE_FLOOR = 0.02  # S_D above this is always a training row
NEGATIVES_PER_MESH = 3000


@dataclass
class Example:
    key: str
    mesh: Mesh
    sd: np.ndarray  # human S_D per vertex
    sp: np.ndarray  # human Schelling points (vertex ids)
    cls: str
    X: np.ndarray = None  # (n, k) float32 features
    names: list = field(default_factory=list)
    symmetry_map: np.ndarray | None = None
    seconds: float = 0.0


def read_classes(path) -> dict:
    """``{mesh key: class}`` from a CSV with columns ``mesh,class`` (the shared data's ``classes.csv``)."""
    out = {}
    with open(path, newline="", encoding="utf-8") as fh:
        rows = list(csv.reader(fh))
    if not rows:
        raise ValueError(f"{path}: empty classes file")
    start = 1 if rows[0] and rows[0][0].strip().lower() in ("mesh", "id", "name") else 0
    for no, row in enumerate(rows[start:], start + 1):
        if not row or not row[0].strip():
            continue
        if len(row) < 2:
            raise ValueError(f"{path}:{no}: expected 'mesh,class'")
        out[row[0].strip()] = row[1].strip()
    return out


def _features(mesh: Mesh, properties, cache_dir):
    """Feature matrix and symmetry map of ``mesh``; base properties come from the on-disk cache when present."""
    props, _ = cached_properties(mesh, properties, cache=cache_dir)
    X, names = feature_matrix(mesh, props.values)
    return X, names, props.products.get("SymmetryMap")


def load_examples(meshes_dir, labels_dir, classes=None, properties=None, cache_dir=None, keys=None,
                  progress=None) -> list[Example]:
    """Every mesh of ``meshes_dir`` (``<key>.off``) that has ``<key>.val`` in ``labels_dir``.

    ``classes``: a dict or a CSV path; meshes not in it get class ``"?"`` (or are skipped if ``keys`` is
    None and a classes mapping is given: only listed meshes are used).  ``properties``: base property
    names to compute (default all).  ``progress(key, i, n)`` is called per mesh.
    """
    meshes_dir, labels_dir = Path(meshes_dir), Path(labels_dir)
    if isinstance(classes, (str, Path)):
        classes = read_classes(classes)
    props = list(PROPERTY_NAMES if properties is None else properties)
    files = sorted(meshes_dir.glob("*.off"), key=lambda p: (len(p.stem), p.stem))
    if keys is not None:
        keys = [str(k) for k in keys]
        files = [f for f in files if f.stem in keys]
    elif classes:
        files = [f for f in files if f.stem in classes]
    out = []
    for i, f in enumerate(files):
        label = labels_dir / f"{f.stem}.val"
        if not label.is_file():
            continue
        if progress:
            progress(f.stem, i, len(files))
        t0 = time.perf_counter()
        mesh = read_off(f)
        sd = read_val(label, mesh.n_vertices)
        X, names, smap = _features(mesh, props, cache_dir)
        out.append(Example(key=f.stem, mesh=mesh, sd=sd, sp=schelling_points(mesh, sd),
                           cls=(classes or {}).get(f.stem, "?"), X=X, names=names, symmetry_map=smap,
                           seconds=time.perf_counter() - t0))
    if not out:
        raise MeshFileError(f"{meshes_dir}: no meshes with labels in {labels_dir}")
    return out


def training_rows(examples, seed: int = 0, negatives: int = NEGATIVES_PER_MESH, floor: float = SAMPLE_FLOOR,
                  target=None):
    """``(X, y, w, group)``: sampled training rows of ``examples`` with balancing weights.

    ``y`` is S_D; ``target`` (``{key: per-vertex values}``) regresses or classifies those instead, and
    every vertex where they are non-zero is sampled too (as the vertices with S_D above ``floor`` are).
    """
    rng = np.random.default_rng(seed)
    by_class: dict = {}
    for e in examples:
        by_class.setdefault(e.cls, []).append(e)
    Xs, ys, ws, gs = [], [], [], []
    for ci, (cls, group) in enumerate(sorted(by_class.items())):
        for e in group:
            keep = e.sd > floor if target is None else (e.sd > floor) | (np.asarray(target[e.key]) != 0)
            pos = np.flatnonzero(keep)
            rest = np.flatnonzero(~keep)
            take = rng.choice(rest, size=min(negatives, len(rest)), replace=False) if len(rest) else rest
            rows = np.concatenate([pos, take])
            w = np.concatenate([np.ones(len(pos)), np.full(len(take), len(rest) / max(len(take), 1))])
            # every class weighs 1, every mesh of a class 1/len(group)
            w = w / w.sum() / len(group) / len(by_class)
            Xs.append(e.X[rows])
            ys.append(e.sd[rows] if target is None else np.asarray(target[e.key])[rows])
            ws.append(w)
            gs.append(np.full(len(rows), examples.index(e)))
    return (np.concatenate(Xs), np.concatenate(ys), np.concatenate(ws) * 1e6, np.concatenate(gs))


def make_regressor(kind: str | None = None, feature_names=None, **overrides):
    """A fresh :class:`.model.SchellingRegressor` with the default settings of ``kind``.

    With ``feature_names`` (the columns it will be fitted on), a learner listed in
    ``DEFAULT_CONFIG["pair_family"]`` is paired with a member on the paper's family of columns alone,
    when the names hold both family and tip columns (``pair_columns=None`` in ``overrides``: no pair).
    """
    from .features import family_columns
    from .model import SchellingRegressor

    kind = kind or DEFAULT_CONFIG["kind"]
    params = dict(DEFAULT_CONFIG["params"].get(kind, {}))
    if feature_names is not None and kind in DEFAULT_CONFIG["pair_family"]:
        family = family_columns(feature_names)
        if 0 < len(family) < len(feature_names):
            params["pair_columns"] = family
    params.update(overrides)
    return SchellingRegressor(kind=kind, **params)


def fit_mesh_model(examples, kind: str | None = None, symmetrize: bool | None = None, seed: int = 0,
                   name: str = "schelling-default", **overrides):
    """Train a :class:`.model.MeshModel` on all ``examples`` (what ``train`` writes)."""
    import datetime

    from .model import MeshModel

    X, y, w, _ = training_rows(examples, seed=seed)
    t0 = time.perf_counter()
    reg = make_regressor(kind, feature_names=examples[0].names, random_state=seed, **overrides)
    reg.fit(X, y, sample_weight=w)
    sym = DEFAULT_CONFIG["symmetrize"] if symmetrize is None else bool(symmetrize)
    info = {
        "trained": datetime.datetime.now(datetime.timezone.utc).isoformat(timespec="seconds"),
        "meshes": [e.key for e in examples],
        "classes": sorted({e.cls for e in examples}),
        "rows": int(len(y)),
        "negatives_per_mesh": NEGATIVES_PER_MESH,
        "sample_floor": SAMPLE_FLOOR,
        "seconds": round(time.perf_counter() - t0, 1),
    }
    return MeshModel(reg, examples[0].names, symmetrize=sym, name=name, info=info)


def leave_one_out(examples, make_model=None, protocol: str = "outclass", seed: int = 0, progress=None,
                  symmetrize: bool | None = None, held_out=None) -> dict:
    """Predictions for every example from a model trained without it.

    ``make_model()`` returns a fresh estimator with ``fit(X, y, sample_weight)`` and ``predict(X)``
    (default :func:`make_regressor` for the examples' columns); predictions are post-processed as
    :class:`.model.MeshModel` does (symmetrised when ``symmetrize``, default ``DEFAULT_CONFIG``; clipped
    to [0, 1]).
    OutClass trains one model per class (on all other classes) and uses it for each mesh of the class;
    InClass trains per mesh on the other meshes of its class (meshes alone in their class are skipped);
    ``all`` trains per mesh on every other mesh, class mates included: what the shipped model, trained on
    all the data, meets on a new mesh of a class it knows.  ``held_out``: only these keys are predicted
    (to split a run over processes).  Returns ``{key: prediction}``.
    """
    from .model import MeshModel

    make_model = make_model or (lambda: make_regressor(feature_names=examples[0].names))
    sym = DEFAULT_CONFIG["symmetrize"] if symmetrize is None else bool(symmetrize)

    def predict(model, e):
        return MeshModel(model, e.names, symmetrize=sym).predict_features(e.X, e.symmetry_map)

    protocol = protocol.lower()
    if protocol not in PROTOCOLS:
        raise ValueError(f"protocol must be one of {', '.join(PROTOCOLS)}, got {protocol!r}")
    wanted = None if held_out is None else {str(k) for k in held_out}
    out = {}
    if protocol == "outclass":
        classes = sorted({e.cls for e in examples})
        for i, cls in enumerate(classes):
            train = [e for e in examples if e.cls != cls]
            test = [e for e in examples if e.cls == cls and (wanted is None or e.key in wanted)]
            if not test:
                continue
            if progress:
                progress(cls, i, len(classes))
            X, y, w, _ = training_rows(train, seed=seed)
            model = make_model().fit(X, y, sample_weight=w)
            for e in test:
                out[e.key] = predict(model, e)
    else:
        for i, e in enumerate(examples):
            if wanted is not None and e.key not in wanted:
                continue
            if protocol == "inclass":
                train = [o for o in examples if o.cls == e.cls and o is not e]
            else:
                train = [o for o in examples if o is not e]
            if not train:
                continue
            if progress:
                progress(e.key, i, len(examples))
            X, y, w, _ = training_rows(train, seed=seed)
            model = make_model().fit(X, y, sample_weight=w)
            out[e.key] = predict(model, e)
    return out
