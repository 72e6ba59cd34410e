"""Learned models from surface properties to the Schelling distribution (paper section 6), and their safe
file format.

* :class:`SchellingRegressor` — an estimator in the scikit-learn shape (``fit``/``predict``, learned state
  ending in ``_``).  ``kind`` picks the learner: ``"boosting"`` (histogram gradient boosting), ``"forest"``
  (random forest), ``"tree"`` (one regression tree) or ``"model_tree"`` (a regression tree with a linear
  model in each leaf, in the spirit of the paper's M5P; :meth:`SchellingRegressor.export_text` prints it like
  the paper's Figure 7).  Whatever the learner, ``fit`` compiles it into a :class:`TreeEnsemble` of plain
  arrays, and ``predict`` uses that — the same code that runs a loaded model file.
* :class:`MeshModel` — a regressor plus what turns a mesh into its input and its output into a
  distribution: the feature names, and the post-processing (symmetrisation through the intrinsic symmetry
  map, clipping to [0, 1]).  ``predict_mesh(mesh)`` is what ``predict`` calls.
* :func:`save_model` / :func:`load_model` — an ``.npz`` of plain numeric arrays and one JSON string, read
  with ``allow_pickle=False``: loading a model file never executes code.  The file carries its format
  version and feature list; a mismatch with the running code is a clear error.

Prediction needs numpy only (no scikit-learn), so a model file also runs where scikit-learn is absent.
"""

from __future__ import annotations

import json
import re
import zipfile
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from .files import atomic_path

__all__ = ["MODEL_FORMAT", "MODEL_VERSION", "ModelError", "TreeEnsemble", "SchellingRegressor", "MeshModel",
           "save_model", "load_model", "required_properties", "default_model_path", "load_default_model"]

MODEL_FORMAT = "schelling-model"
MODEL_VERSION = 1
#: a model file larger than this once unpacked is refused before anything is read (the default model is ~1 MB)
MAX_MODEL_BYTES = 512 * 1024 * 1024


class ModelError(ValueError):
    """A model file that cannot be used, with the reason."""


# --- compiled trees ---------------------------------------------------------------------------------
@dataclass
class TreeEnsemble:
    """Binary regression trees as flat arrays; prediction = baseline + scale * sum of tree outputs.

    Node ``i`` of the concatenated arrays: ``feature[i]`` (-1 for a leaf), ``threshold[i]`` (go left when
    ``x[feature] <= threshold``), ``left[i]``/``right[i]`` (absolute node ids), ``value[i]`` (leaf output).
    ``roots`` holds each tree's root node.  Optional linear leaves: ``coef`` (n_nodes, n_linear) and the
    feature ids ``linear_features`` add ``coef[leaf] @ x[linear_features]`` to a leaf's value.
    """

    feature: np.ndarray
    threshold: np.ndarray
    left: np.ndarray
    right: np.ndarray
    value: np.ndarray
    roots: np.ndarray
    baseline: float = 0.0
    scale: float = 1.0
    coef: np.ndarray | None = None
    linear_features: np.ndarray | None = None

    @property
    def n_trees(self) -> int:
        return len(self.roots)

    def leaves(self, X: np.ndarray) -> np.ndarray:
        """(n, n_trees) leaf node id reached by each sample in each tree.

        All (sample, tree) pairs descend one level per step, and pairs that reached a leaf drop out of the
        working set, so the work is the total path length rather than the deepest path times n_trees
        (the previous default model on SHREC'07 37, 6,270 vertices: 0.22 CPU s, against 0.69 s for a walk
        that stepped every pair until the deepest had finished).
        """
        X = np.ascontiguousarray(X, dtype=np.float64)
        n, width = X.shape
        flat = X.ravel()
        node = np.tile(self.roots, n)  # pair i: sample i // n_trees, tree i % n_trees
        active = np.flatnonzero(self.feature[node] >= 0)
        while len(active):
            nd = node[active]
            f = self.feature[nd]
            go_left = flat[(active // self.n_trees) * width + f] <= self.threshold[nd]
            nxt = np.where(go_left, self.left[nd], self.right[nd])
            node[active] = nxt
            active = active[self.feature[nxt] >= 0]
        return node.reshape(n, self.n_trees)

    def predict(self, X, chunk: int | None = None) -> np.ndarray:
        """Predictions for the rows of ``X``, ``chunk`` rows at a time (default: about 500,000 (row, tree)
        pairs per chunk, small enough to stay in cache; larger chunks were slower, not faster)."""
        X = np.asarray(X, dtype=np.float64)
        chunk = chunk or max(128, 500_000 // max(self.n_trees, 1))
        out = np.empty(len(X))
        for s in range(0, len(X), chunk):
            xs = X[s:s + chunk]
            leaf = self.leaves(xs)
            v = self.value[leaf]
            if self.coef is not None:
                lin = xs[:, self.linear_features]  # (m, k)
                v = v + np.einsum("mtk,mk->mt", self.coef[leaf], lin)
            out[s:s + chunk] = self.baseline + self.scale * v.sum(axis=1)
        return out

    def arrays(self, prefix: str = "") -> dict:
        d = {"feature": self.feature, "threshold": self.threshold, "left": self.left, "right": self.right,
             "value": self.value, "roots": self.roots,
             "baseline": np.float64(self.baseline), "scale": np.float64(self.scale)}
        if self.coef is not None:
            d["coef"] = self.coef
            d["linear_features"] = self.linear_features
        return {prefix + k: np.asarray(v) for k, v in d.items()}

    @classmethod
    def from_arrays(cls, d: dict, prefix: str = "") -> "TreeEnsemble":
        g = lambda k: d[prefix + k]  # noqa: E731
        coef = d.get(prefix + "coef")
        t = cls(feature=g("feature").astype(np.int64), threshold=g("threshold").astype(np.float64),
                left=g("left").astype(np.int64), right=g("right").astype(np.int64),
                value=g("value").astype(np.float64), roots=g("roots").astype(np.int64),
                baseline=float(g("baseline")), scale=float(g("scale")),
                coef=None if coef is None else coef.astype(np.float64),
                linear_features=None if coef is None else d[prefix + "linear_features"].astype(np.int64))
        t.validate()
        return t

    def validate(self) -> None:
        """Refuse inconsistent arrays (a corrupt or crafted file) before they are indexed."""
        n = len(self.feature)
        for name in ("threshold", "left", "right", "value"):
            if len(getattr(self, name)) != n:
                raise ModelError(f"tree array {name!r} has {len(getattr(self, name))} entries, expected {n}")
        inner = self.feature >= 0
        if n == 0 or len(self.roots) == 0:
            raise ModelError("model has no trees")
        for name in ("left", "right"):
            a = getattr(self, name)[inner]
            if len(a) and (a.min() < 0 or a.max() >= n):
                raise ModelError(f"tree array {name!r} points outside the node table")
        if self.roots.min() < 0 or self.roots.max() >= n:
            raise ModelError("tree roots point outside the node table")
        # children must come after their parent, so traversal always ends
        ids = np.flatnonzero(inner)
        if np.any(self.left[ids] <= ids) or np.any(self.right[ids] <= ids):
            raise ModelError("tree nodes are not in parent-before-child order")
        if self.coef is not None and (self.coef.shape[0] != n or self.coef.shape[1] != len(self.linear_features)):
            raise ModelError("linear leaf coefficients have the wrong shape")

    def max_feature(self) -> int:
        f = int(self.feature.max()) if len(self.feature) else -1
        if self.linear_features is not None and len(self.linear_features):
            f = max(f, int(self.linear_features.max()))
        return f


def _concat_trees(trees, baseline=0.0, scale=1.0, coef=None, linear_features=None) -> TreeEnsemble:
    """trees: list of (feature, threshold, left, right, value) with tree-local child ids (-1 for none)."""
    offs, parts = 0, {k: [] for k in ("feature", "threshold", "left", "right", "value")}
    roots = []
    for f, t, l, r, v in trees:
        f = np.asarray(f, np.int64)
        leaf = f < 0
        roots.append(offs)
        parts["feature"].append(np.where(leaf, -1, f))
        parts["threshold"].append(np.where(leaf, 0.0, np.asarray(t, np.float64)))
        parts["left"].append(np.where(leaf, -1, np.asarray(l, np.int64) + offs))
        parts["right"].append(np.where(leaf, -1, np.asarray(r, np.int64) + offs))
        parts["value"].append(np.asarray(v, np.float64))
        offs += len(f)
    arr = {k: np.concatenate(v) for k, v in parts.items()}
    return TreeEnsemble(roots=np.asarray(roots, np.int64), baseline=float(baseline), scale=float(scale),
                        coef=coef, linear_features=linear_features, **arr)


def _average(a: TreeEnsemble, b: TreeEnsemble, b_columns) -> TreeEnsemble:
    """One ensemble predicting ``(a(x) + b(x[b_columns])) / 2``: b's feature ids are mapped back to x's."""
    if a.coef is not None or b.coef is not None or not np.isclose(a.scale, b.scale):
        raise ValueError("only ensembles without linear leaves and with equal scales can be averaged")
    cols = np.asarray(b_columns, dtype=np.int64)
    n = len(a.feature)
    inner = b.feature >= 0
    return TreeEnsemble(feature=np.concatenate([a.feature, np.where(inner, cols[np.maximum(b.feature, 0)], -1)]),
                        threshold=np.concatenate([a.threshold, b.threshold]),
                        left=np.concatenate([a.left, np.where(inner, b.left + n, -1)]),
                        right=np.concatenate([a.right, np.where(inner, b.right + n, -1)]),
                        value=np.concatenate([a.value, b.value]), roots=np.concatenate([a.roots, b.roots + n]),
                        baseline=0.5 * (a.baseline + b.baseline), scale=0.5 * a.scale)


def _sklearn_tree(tree_):
    f = tree_.feature.copy()
    f[tree_.children_left < 0] = -1
    return f, tree_.threshold, tree_.children_left, tree_.children_right, tree_.value[:, 0, 0]


def _compile(est) -> TreeEnsemble:
    """A fitted scikit-learn tree model as a :class:`TreeEnsemble` (checked against the original)."""
    from sklearn.ensemble import HistGradientBoostingRegressor, RandomForestRegressor
    from sklearn.tree import DecisionTreeRegressor

    if isinstance(est, HistGradientBoostingRegressor):
        trees = []
        for (p,) in est._predictors:
            nd = p.nodes
            f = np.where(nd["is_leaf"].astype(bool), -1, nd["feature_idx"])
            trees.append((f, nd["num_threshold"], nd["left"].astype(np.int64), nd["right"].astype(np.int64),
                          nd["value"]))
        return _concat_trees(trees, baseline=float(np.ravel(est._baseline_prediction)[0]))
    if isinstance(est, RandomForestRegressor):
        return _concat_trees([_sklearn_tree(e.tree_) for e in est.estimators_], scale=1.0 / len(est.estimators_))
    if isinstance(est, DecisionTreeRegressor):
        return _concat_trees([_sklearn_tree(est.tree_)])
    raise TypeError(f"cannot compile {type(est).__name__}")


# --- the estimator ----------------------------------------------------------------------------------
class SchellingRegressor:
    """Regression from per-vertex features to the Schelling distribution, in the scikit-learn shape.

    Parameters
    ----------
    kind : ``"boosting"``, ``"forest"``, ``"tree"`` or ``"model_tree"``
    max_iter, learning_rate, max_leaf_nodes, min_samples_leaf, l2_regularization : boosting parameters
    n_estimators, max_features : forest parameters
    max_depth : tree depth limit (tree, model_tree, forest)
    linear_features : int, number of features (by importance) used by the leaf models of ``model_tree``
    pair_columns : sequence of column ids or None.  When given, a second learner of the same kind is fitted
        on those columns alone and the prediction is the mean of the two (one compiled ensemble of both
        members' trees).  The shipped model pairs a member on every column with one on the paper's family
        alone (``training.DEFAULT_CONFIG``; docs/model.md).  Not for ``model_tree``.
    random_state : int
    """

    def __init__(self, kind="boosting", max_iter=300, learning_rate=0.05, max_leaf_nodes=31,
                 min_samples_leaf=40, l2_regularization=1.0, n_estimators=200, max_features=0.3,
                 max_depth=None, linear_features=8, pair_columns=None, random_state=0):
        self.kind = kind
        self.max_iter = max_iter
        self.learning_rate = learning_rate
        self.max_leaf_nodes = max_leaf_nodes
        self.min_samples_leaf = min_samples_leaf
        self.l2_regularization = l2_regularization
        self.n_estimators = n_estimators
        self.max_features = max_features
        self.max_depth = max_depth
        self.linear_features = linear_features
        self.pair_columns = pair_columns
        self.random_state = random_state

    def get_params(self, deep=True):
        return {k: getattr(self, k) for k in ("kind", "max_iter", "learning_rate", "max_leaf_nodes",
                                              "min_samples_leaf", "l2_regularization", "n_estimators",
                                              "max_features", "max_depth", "linear_features", "pair_columns",
                                              "random_state")}

    def set_params(self, **params):
        for k, v in params.items():
            if k not in self.get_params():
                raise ValueError(f"unknown parameter {k!r}")
            setattr(self, k, v)
        return self

    def fit(self, X, y, sample_weight=None):
        X = _check_X(X)
        y = np.asarray(y, dtype=np.float64).ravel()
        if len(y) != len(X):
            raise ValueError(f"X has {len(X)} rows but y has {len(y)} values")
        cols = None
        if self.pair_columns is not None:
            cols = np.asarray(self.pair_columns, dtype=np.int64).ravel()
            if self.kind == "model_tree":
                raise ValueError("pair_columns is not available for kind 'model_tree'")
            if len(cols) == 0 or cols.min() < 0 or cols.max() >= X.shape[1] or len(np.unique(cols)) != len(cols):
                raise ValueError(f"pair_columns must be distinct column ids in 0..{X.shape[1] - 1}")
        self._fit_member(X, y, sample_weight)
        if cols is not None:
            first = self.ensemble_
            self._fit_member(X[:, cols], y, sample_weight)
            self.ensemble_ = _average(first, self.ensemble_, cols)
        self.n_features_in_ = X.shape[1]
        return self

    def _fit_member(self, X, y, sample_weight):
        """Fit one learner of ``kind`` on ``X``; its compiled trees become ``ensemble_``."""
        if self.kind == "boosting":
            from sklearn.ensemble import HistGradientBoostingRegressor

            est = HistGradientBoostingRegressor(
                max_iter=self.max_iter, learning_rate=self.learning_rate, max_leaf_nodes=self.max_leaf_nodes,
                min_samples_leaf=self.min_samples_leaf, l2_regularization=self.l2_regularization,
                max_depth=self.max_depth, early_stopping=False, random_state=self.random_state)
            est.fit(X, y, sample_weight=sample_weight)
            self.ensemble_ = _compile(est)
        elif self.kind == "forest":
            from sklearn.ensemble import RandomForestRegressor

            est = RandomForestRegressor(n_estimators=self.n_estimators, max_features=self.max_features,
                                        min_samples_leaf=self.min_samples_leaf, max_depth=self.max_depth,
                                        n_jobs=2, random_state=self.random_state)
            est.fit(X, y, sample_weight=sample_weight)
            self.ensemble_ = _compile(est)
        elif self.kind in ("tree", "model_tree"):
            from sklearn.tree import DecisionTreeRegressor

            est = DecisionTreeRegressor(max_depth=self.max_depth or 6, min_samples_leaf=self.min_samples_leaf,
                                        random_state=self.random_state)
            est.fit(X, y, sample_weight=sample_weight)
            self.ensemble_ = _compile(est)
            if self.kind == "model_tree":
                self._fit_leaf_models(est, X, y, sample_weight)
        else:
            raise ValueError(f"unknown kind {self.kind!r} (boosting, forest, tree, model_tree)")

    def _fit_leaf_models(self, est, X, y, w):
        """M5P-style: a ridge regression on the strongest features in each leaf, shrunk towards the leaf mean."""
        from sklearn.linear_model import Ridge

        k = min(self.linear_features, X.shape[1])
        lin = np.argsort(est.feature_importances_)[::-1][:k]
        w = np.ones(len(y)) if w is None else np.asarray(w, float)
        leaf = self.ensemble_.leaves(X)[:, 0]
        coef = np.zeros((len(self.ensemble_.feature), k))
        for node in np.unique(leaf):
            sel = leaf == node
            if sel.sum() < max(10, 2 * k):
                continue
            Xl = X[sel][:, lin]
            mu = np.average(Xl, axis=0, weights=w[sel])
            r = Ridge(alpha=1.0).fit(Xl - mu, y[sel], sample_weight=w[sel])
            coef[node] = r.coef_
            # keep the leaf's weighted mean: value + coef @ (x - mu) = (value - coef @ mu) + coef @ x
            self.ensemble_.value[node] -= r.coef_ @ mu
        self.ensemble_.coef = coef
        self.ensemble_.linear_features = lin.astype(np.int64)

    def predict(self, X):
        if not hasattr(self, "ensemble_"):
            raise ValueError("this SchellingRegressor is not fitted yet; call fit first")
        X = _check_X(X)
        if X.shape[1] != self.n_features_in_:
            raise ValueError(f"X has {X.shape[1]} features, the model was fitted with {self.n_features_in_}")
        return self.ensemble_.predict(X)

    def export_text(self, feature_names, max_depth: int = 4) -> str:
        """The top of the (first) tree as indented text, like the paper's Figure 7."""
        e = self.ensemble_
        lines = []

        def walk(node, depth):
            f = e.feature[node]
            if f < 0:
                lines.append("|   " * depth + f"-> {e.value[node] * e.scale + e.baseline:.4f}")
                return
            if depth >= max_depth:
                lines.append("|   " * depth + "...")
                return
            name = feature_names[f] if f < len(feature_names) else f"x{f}"
            lines.append("|   " * depth + f"{name} <= {e.threshold[node]:.4g}")
            walk(e.left[node], depth + 1)
            lines.append("|   " * depth + f"{name} > {e.threshold[node]:.4g}")
            walk(e.right[node], depth + 1)

        walk(int(e.roots[0]), 0)
        return "\n".join(lines)


def _check_X(X) -> np.ndarray:
    X = np.asarray(X, dtype=np.float64)
    if X.ndim != 2:
        raise ValueError(f"X must be a 2D array (samples, features), got shape {X.shape}")
    if not np.all(np.isfinite(X)):
        raise ValueError("X contains NaN or infinite values")
    return X


# --- a model for whole meshes -----------------------------------------------------------------------
_NAME_TOKEN = re.compile(r"[A-Za-z0-9.]+")


def required_properties(feature_names) -> list:
    """Base property names the given feature columns are derived from (``%(Blur(|MinCurv|,1))`` -> MinCurv)."""
    from .features import is_shape_column
    from .properties import PROPERTY_NAMES

    known = set(PROPERTY_NAMES)
    out = []
    for name in feature_names:
        if is_shape_column(name):
            continue  # computed from the mesh itself
        base = [t for t in _NAME_TOKEN.findall(name) if t in known]
        if not base:
            raise ModelError(f"feature {name!r} names no known property")
        if base[0] not in out:
            out.append(base[0])
    return [p for p in PROPERTY_NAMES if p in out]


class MeshModel:
    """A :class:`SchellingRegressor` with its feature names and post-processing, applied to whole meshes.

    ``symmetrize``: average the prediction at v and at T(v) where the mesh has an intrinsic reflective
    symmetry map T (``SymmetryMap`` property; section 5C: people's point sets are mostly symmetric).
    """

    def __init__(self, regressor: SchellingRegressor, feature_names, symmetrize: bool = True,
                 name: str = "schelling-model", info: dict | None = None):
        self.regressor = regressor
        self.feature_names = list(feature_names)
        self.symmetrize = bool(symmetrize)
        self.name = name
        self.info = dict(info or {})

    @property
    def properties(self) -> list:
        needed = required_properties(self.feature_names)
        if self.symmetrize and "Symmetry" not in needed:
            needed.append("Symmetry")  # provides SymmetryMap
        return needed

    def features_of(self, mesh, props=None):
        """The model's feature matrix on ``mesh`` (computing the properties unless ``props`` is given)."""
        from .features import feature_matrix, is_shape_column
        from .properties import compute_properties

        if props is None:
            props = compute_properties(mesh, self.properties)
        shape = any(is_shape_column(n) for n in self.feature_names)
        X, names = feature_matrix(mesh, props.values, base_names=required_properties(self.feature_names),
                                  shape=shape)
        index = {n: i for i, n in enumerate(names)}
        missing = [n for n in self.feature_names if n not in index]
        if missing:
            raise ModelError(f"model needs features this version cannot compute: {', '.join(missing[:5])}")
        return X[:, [index[n] for n in self.feature_names]], props

    def predict_features(self, X, symmetry_map=None) -> np.ndarray:
        p = self.regressor.predict(X)
        if self.symmetrize and symmetry_map is not None:
            p = symmetrize(p, symmetry_map)
        return np.clip(p, 0.0, 1.0)

    def predict_mesh(self, mesh, props=None) -> np.ndarray:
        X, props = self.features_of(mesh, props)
        smap = props.products.get("SymmetryMap") if self.symmetrize else None
        return self.predict_features(X, smap)


def symmetrize(values, symmetry_map) -> np.ndarray:
    """``(v(x) + v(T(x))) / 2`` where ``T(x) >= 0``; unchanged where the map is undefined (-1)."""
    v = np.asarray(values, dtype=np.float64)
    t = np.asarray(symmetry_map, dtype=np.int64)
    ok = (t >= 0) & (t < len(v))
    out = v.copy()
    out[ok] = 0.5 * (v[ok] + v[t[ok]])
    return out


# --- files ------------------------------------------------------------------------------------------
def save_model(path, model: MeshModel) -> None:
    """Write ``model`` as an ``.npz`` of numeric arrays plus a JSON header (atomically)."""
    reg = model.regressor
    meta = {
        "format": MODEL_FORMAT, "version": MODEL_VERSION, "name": model.name,
        "features": model.feature_names, "symmetrize": model.symmetrize,
        "regressor": reg.get_params(), "n_features": int(reg.n_features_in_), "info": model.info,
    }
    arrays = reg.ensemble_.arrays("tree_")
    arrays["meta"] = np.frombuffer(json.dumps(meta).encode("utf-8"), dtype=np.uint8)
    with atomic_path(Path(path), suffix=".npz") as tmp:
        np.savez_compressed(tmp, **arrays)


def load_model(path) -> MeshModel:
    """Read a model file without executing anything from it (``allow_pickle=False``); validate it."""
    path = Path(path)
    if not path.is_file():
        raise ModelError(f"{path}: no such model file")
    if not zipfile.is_zipfile(path):
        raise ModelError(f"{path}: not a Schelling model file (expected an .npz archive; pickles are refused)")
    try:
        with zipfile.ZipFile(path) as zf:
            members = zf.infolist()
    except (OSError, zipfile.BadZipFile) as exc:
        raise ModelError(f"{path}: unreadable model file ({exc})") from None
    strange = [m.filename for m in members if not (m.filename == "meta.npy" or
                                                    (m.filename.startswith("tree_") and m.filename.endswith(".npy")))]
    if strange:
        raise ModelError(f"{path}: refused: unexpected member {strange[0]!r} (a model holds only numeric arrays)")
    if sum(m.file_size for m in members) > MAX_MODEL_BYTES:
        raise ModelError(f"{path}: refused: unpacks to more than {MAX_MODEL_BYTES >> 20} MiB")
    try:
        with np.load(path, allow_pickle=False) as z:
            data = {k: z[k] for k in z.files}
    except ValueError as exc:  # object arrays need pickle: refused
        raise ModelError(f"{path}: refused: the file holds Python objects ({exc})") from None
    except MemoryError:
        raise ModelError(f"{path}: refused: an array announces more memory than there is") from None
    except (OSError, zipfile.BadZipFile, EOFError) as exc:
        raise ModelError(f"{path}: unreadable model file ({exc})") from None
    if "meta" not in data:
        raise ModelError(f"{path}: not a Schelling model file (no header)")
    try:
        meta = json.loads(bytes(data["meta"].astype(np.uint8)).decode("utf-8"))
    except (UnicodeDecodeError, json.JSONDecodeError):
        raise ModelError(f"{path}: corrupt model header") from None
    if not isinstance(meta, dict) or meta.get("format") != MODEL_FORMAT:
        raise ModelError(f"{path}: not a Schelling model file (format {meta.get('format') if isinstance(meta, dict) else '?'!r})")
    if meta.get("version") != MODEL_VERSION:
        raise ModelError(f"{path}: model format version {meta.get('version')} is not supported by this "
                         f"Schelling (reads version {MODEL_VERSION})")
    features = meta.get("features")
    if not isinstance(features, list) or not all(isinstance(f, str) for f in features):
        raise ModelError(f"{path}: model header has no feature list")
    try:
        required_properties(features)
    except ModelError as exc:
        raise ModelError(f"{path}: {exc}; the model was made by another version of Schelling") from None
    try:
        ens = TreeEnsemble.from_arrays(data, "tree_")
    except KeyError as exc:
        raise ModelError(f"{path}: model file lacks array {exc}") from None
    except ModelError as exc:
        raise ModelError(f"{path}: {exc}") from None
    if ens.max_feature() >= len(features) or int(meta.get("n_features", -1)) != len(features):
        raise ModelError(f"{path}: trees use features beyond the model's feature list")
    params = {k: v for k, v in (meta.get("regressor") or {}).items() if k in SchellingRegressor().get_params()}
    reg = SchellingRegressor(**params)
    reg.ensemble_ = ens
    reg.n_features_in_ = len(features)
    return MeshModel(reg, features, symmetrize=bool(meta.get("symmetrize", False)),
                     name=str(meta.get("name", path.stem)), info=meta.get("info") or {})


def default_model_path() -> Path:
    """The model shipped inside the add-on."""
    return Path(__file__).resolve().parent.parent / "models" / "default.npz"


def load_default_model() -> MeshModel | None:
    p = default_model_path()
    return load_model(p) if p.is_file() else None
