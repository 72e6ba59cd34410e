"""Learned models (issue 6): the compiled tree format predicts exactly what scikit-learn fitted, training
rows weigh classes and meshes equally, leave-one-out never sees the held-out data, the shipped default model
loads fast and predicts, and the train/evaluate commands work end to end on real meshes with human data."""

import json
import subprocess
import sys
import time

import numpy as np
import pytest

from conftest import DATA, ROOT, SHARED
from schelling_addon.core.model import (MeshModel, SchellingRegressor, default_model_path, load_model,
                                        required_properties, save_model, symmetrize)

SHREC = SHARED / "shrec07"
#: three classes of small real meshes with human data (Octopus, Bearing, Glasses), 1.3k-2.0k vertices
SMALL = {"125": "Octopus", "121": "Octopus", "353": "Bearing", "342": "Bearing", "52": "Glasses", "47": "Glasses"}
FEW = ["MinCurv", "MaxCurv", "MeanCurv", "Symmetry"]


@pytest.fixture(scope="module")
def examples(tmp_path_factory):
    from schelling_addon.core.training import load_examples

    return load_examples(SHREC / "meshes", SHREC / "distributions", SMALL, properties=FEW,
                         cache_dir=tmp_path_factory.mktemp("pcache"))


@pytest.fixture(scope="module")
def regression_data():
    rng = np.random.default_rng(3)
    X = rng.normal(size=(3000, 6))
    y = np.clip(0.3 * np.tanh(X[:, 0]) + 0.2 * (X[:, 1] > 0.5) * X[:, 2] ** 2 + 0.05 * rng.normal(size=3000), 0, 1)
    return X, y, rng.random(3000) + 0.5


def test_compiled_boosting_predicts_what_sklearn_fitted(regression_data):
    from sklearn.ensemble import HistGradientBoostingRegressor

    X, y, w = regression_data
    ours = SchellingRegressor(kind="boosting", max_iter=60, learning_rate=0.1, max_leaf_nodes=15,
                              min_samples_leaf=20).fit(X, y, sample_weight=w)
    ref = HistGradientBoostingRegressor(max_iter=60, learning_rate=0.1, max_leaf_nodes=15, min_samples_leaf=20,
                                        l2_regularization=1.0, early_stopping=False, random_state=0)
    ref.fit(X, y, sample_weight=w)
    Xt = np.random.default_rng(4).normal(size=(500, 6)) * 1.5
    np.testing.assert_allclose(ours.predict(Xt), ref.predict(Xt), rtol=0, atol=1e-9)


def test_pair_predicts_the_mean_of_its_two_members(regression_data, tmp_path):
    from sklearn.ensemble import HistGradientBoostingRegressor

    X, y, w = regression_data
    cols = [0, 2, 5]
    settings = dict(max_iter=40, learning_rate=0.1, max_leaf_nodes=15, min_samples_leaf=20)
    pair = SchellingRegressor(kind="boosting", pair_columns=cols, **settings).fit(X, y, sample_weight=w)
    refs = [HistGradientBoostingRegressor(l2_regularization=1.0, early_stopping=False, random_state=0, **settings)
            .fit(Z, y, sample_weight=w) for Z in (X, X[:, cols])]
    Xt = np.random.default_rng(6).normal(size=(500, 6)) * 1.5
    want = 0.5 * (refs[0].predict(Xt) + refs[1].predict(Xt[:, cols]))
    np.testing.assert_allclose(pair.predict(Xt), want, rtol=0, atol=1e-9)
    assert pair.ensemble_.n_trees == 80
    # the pair survives the model file
    save_model(tmp_path / "pair.npz", MeshModel(pair, ["HKS1", "HKS26", "HKS51", "HKS76", "HKS101", "AGD"]))
    back = load_model(tmp_path / "pair.npz")
    np.testing.assert_allclose(back.regressor.predict(Xt), want, rtol=0, atol=1e-9)
    for bad in ([], [0, 0], [6]):
        with pytest.raises(ValueError):
            SchellingRegressor(kind="boosting", pair_columns=bad, max_iter=5).fit(X, y)
    with pytest.raises(ValueError):
        SchellingRegressor(kind="model_tree", pair_columns=cols).fit(X, y)


def test_the_shipped_learner_pairs_family_and_tip_columns():
    from schelling_addon.core.features import SHAPE_NAMES, feature_names
    from schelling_addon.core.training import make_regressor

    names = feature_names()
    reg = make_regressor(feature_names=names)
    assert reg.kind == "boosting" and len(reg.pair_columns) == 202 and list(reg.pair_columns) == list(range(202))
    assert all("Tip" not in names[i] and "Protrusion" not in names[i] and "Hull" not in names[i]
               for i in reg.pair_columns)
    assert len(names) - 202 == 28 + 2 * len(SHAPE_NAMES) == 38
    assert make_regressor(feature_names=names, pair_columns=None).pair_columns is None
    assert make_regressor("forest", feature_names=names).pair_columns is None
    assert make_regressor(feature_names=names[:202]).pair_columns is None  # nothing to pair without tips


@pytest.mark.parametrize("kind", ["forest", "tree"])
def test_compiled_forest_and_tree_predict_what_sklearn_fitted(regression_data, kind):
    from sklearn.ensemble import RandomForestRegressor
    from sklearn.tree import DecisionTreeRegressor

    X, y, w = regression_data
    if kind == "forest":
        ours = SchellingRegressor(kind="forest", n_estimators=20, min_samples_leaf=10, max_features=0.5)
        ref = RandomForestRegressor(n_estimators=20, min_samples_leaf=10, max_features=0.5, random_state=0)
    else:
        ours = SchellingRegressor(kind="tree", max_depth=6, min_samples_leaf=10)
        ref = DecisionTreeRegressor(max_depth=6, min_samples_leaf=10, random_state=0)
    ours.fit(X, y, sample_weight=w)
    ref.fit(X, y, sample_weight=w)
    Xt = np.random.default_rng(5).normal(size=(500, 6))
    np.testing.assert_allclose(ours.predict(Xt), ref.predict(Xt), rtol=0, atol=1e-9)


def test_model_tree_beats_its_plain_tree_and_prints_like_figure_7(regression_data):
    X, y, w = regression_data
    plain = SchellingRegressor(kind="tree", max_depth=3, min_samples_leaf=50).fit(X, y)
    m5p = SchellingRegressor(kind="model_tree", max_depth=3, min_samples_leaf=50, linear_features=4).fit(X, y)
    err = lambda m: float(np.mean((m.predict(X) - y) ** 2))  # noqa: E731
    assert err(m5p) < 0.9 * err(plain)
    text = m5p.export_text([f"f{i}" for i in range(6)], max_depth=2)
    assert text.splitlines()[0].startswith("f") and "<=" in text and ">" in text


def test_save_load_round_trip_predicts_identically(tmp_path, regression_data):
    X, y, w = regression_data
    names = ["MinCurv", "%(MinCurv)", "Blur(MinCurv,1)", "MaxCurv", "%(AGD)", "Symmetry"]
    for kind in ("boosting", "forest", "model_tree"):
        reg = SchellingRegressor(kind=kind, max_iter=20, n_estimators=5, max_depth=4).fit(X, y, sample_weight=w)
        path = tmp_path / f"{kind}.npz"
        save_model(path, MeshModel(reg, names, symmetrize=True, name=kind, info={"meshes": ["x"]}))
        back = load_model(path)
        assert back.feature_names == names and back.symmetrize and back.name == kind
        assert back.info == {"meshes": ["x"]}
        np.testing.assert_array_equal(back.regressor.predict(X), reg.predict(X))


def test_symmetrize_makes_mirror_vertices_equal():
    v = np.array([0.1, 0.5, 0.9, 0.3])
    out = symmetrize(v, np.array([2, 1, 0, -1]))
    assert out[0] == out[2] == pytest.approx(0.5)
    assert out[1] == 0.5 and out[3] == 0.3


def test_training_rows_weigh_classes_and_meshes_equally(examples):
    from schelling_addon.core.training import SAMPLE_FLOOR, training_rows

    X, y, w, g = training_rows(examples, negatives=500)
    assert X.shape == (len(y), examples[0].X.shape[1]) and np.all(w > 0)
    per_mesh = np.array([w[g == i].sum() for i in range(len(examples))])
    np.testing.assert_allclose(per_mesh, per_mesh[0], rtol=1e-9)  # 3 classes of 2 meshes each
    for i, e in enumerate(examples):
        # every vertex above the floor is a row, at unit relative weight; the rest are sampled
        assert (y[g == i] > SAMPLE_FLOOR).sum() == (e.sd > SAMPLE_FLOOR).sum()
        assert (g == i).sum() == (e.sd > SAMPLE_FLOOR).sum() + min(500, (e.sd <= SAMPLE_FLOOR).sum())


def _rows(X) -> set:
    """The rows of ``X`` as a set of bytes, to tell which vertices a model was trained on."""
    return {r.tobytes() for r in np.asarray(X, np.float64)}


class Recorder:
    """An estimator that remembers the rows of each fit in ``log`` and predicts its fit number / 10."""

    def __init__(self, log):
        self.log = log

    def fit(self, X, y, sample_weight=None):
        self.rows = _rows(X)
        self.log.append(self)
        self.number = len(self.log)
        return self

    def predict(self, X):
        return np.full(len(X), self.number / 10.0)


def test_outclass_leave_one_out_never_trains_on_the_held_out_class(examples):
    from schelling_addon.core.training import leave_one_out

    seen = []
    preds = leave_one_out(examples, lambda: Recorder(seen), "outclass", symmetrize=False)
    assert sorted(preds) == sorted(e.key for e in examples) and len(seen) == 3
    for e in examples:
        model = seen[int(round(preds[e.key][0] * 10)) - 1]
        mates = set().union(*(_rows(o.X) for o in examples if o.cls == e.cls))
        others = set().union(*(_rows(o.X) for o in examples if o.cls != e.cls))
        assert not (model.rows & mates) and _rows(e.X) <= mates and model.rows <= others


def test_inclass_leave_one_out_trains_on_the_class_mate_only(examples):
    from schelling_addon.core.training import leave_one_out

    fitted = []
    leave_one_out(examples, lambda: Recorder(fitted), "inclass", symmetrize=False)
    assert len(fitted) == len(examples)
    for e, model in zip(examples, fitted):
        mate = next(o for o in examples if o.cls == e.cls and o is not e)
        assert model.rows <= _rows(mate.X)


def test_all_protocol_trains_on_every_other_mesh_and_held_out_splits_a_run(examples):
    from schelling_addon.core.training import leave_one_out

    fitted = []
    preds = leave_one_out(examples, lambda: Recorder(fitted), "all", symmetrize=False, held_out=["125", "52"])
    assert sorted(preds) == ["125", "52"] and len(fitted) == 2
    by_key = {e.key: _rows(e.X) for e in examples}
    order = [e.key for e in examples if e.key in ("125", "52")]  # held-out meshes are trained in file order
    for key, model in zip(order, fitted):
        assert not (model.rows & by_key[key])
        assert all(model.rows & by_key[o] for o in by_key if o != key)  # class mates included
    with pytest.raises(ValueError, match="protocol must be one of"):
        leave_one_out(examples, lambda: Recorder(fitted), "everything")


def test_a_model_learned_on_two_classes_ranks_the_third_classs_points(examples):
    """A real OutClass check on real meshes: trained on two other classes only (four meshes, curvature and
    symmetry features), the model still ranks a class's human Schelling points above chance (measured:
    AUC 0.61, NIG 0.18, LCC 0.58; the full data and property set reach far more, docs/model.md)."""
    from schelling_addon.core.evaluation import class_means, mesh_scores
    from schelling_addon.core.training import leave_one_out, make_regressor

    preds = leave_one_out(examples, lambda: make_regressor("boosting", max_iter=60), "outclass")
    scores = {e.key: mesh_scores(e.mesh, e.sd, e.sp, preds[e.key]) for e in examples}
    overall, per_class = class_means(scores, {e.key: e.cls for e in examples})
    assert overall["auc"] > 0.58 and overall["lcc"] > 0.3 and overall["nig"] > 0.1
    assert set(per_class) == {"Octopus", "Bearing", "Glasses"}
    for s in scores.values():
        assert 0.0 <= s["points"] <= 1.0 and len(s["point_distances"]) <= 14


# --- the shipped default model ------------------------------------------------------------------------
def test_the_default_model_is_shipped_small_and_loads_in_under_a_second():
    path = default_model_path()
    assert path.is_file(), "schelling_addon/models/default.npz is missing: run the command in docs/model.md"
    assert path.stat().st_size < 2 * 1024 * 1024
    t0 = time.perf_counter()
    model = load_model(path)
    assert time.perf_counter() - t0 < 1.0
    assert model.symmetrize and len(model.feature_names) > 100
    assert len(model.info["meshes"]) == 35 and len(model.info["classes"]) == 19
    assert set(required_properties(model.feature_names)) >= {"MinCurv", "Symmetry", "SDF", "AGD"}


def test_predict_uses_the_default_model_and_it_finds_the_human_points_of_a_training_mesh(human_mesh):
    from schelling_addon.core.meshio import read_val
    from schelling_addon.core.metrics import auc, indicator
    from schelling_addon.core.predict import predict_mesh
    from schelling_addon.core.schelling import schelling_points

    pred = predict_mesh(human_mesh)
    assert pred.method == load_model(default_model_path()).name and not pred.method.startswith("interim")
    sd = read_val(DATA / "9.val", human_mesh.n_vertices)
    sp = schelling_points(human_mesh, sd)
    interim = predict_mesh(human_mesh, interim=True)
    lab = indicator(human_mesh.n_vertices, sp)
    assert auc(lab, pred.distribution) > max(0.9, auc(lab, interim.distribution))
    assert np.corrcoef(pred.distribution, sd)[0, 1] > 0.6
    assert pred.distribution.dtype == np.float32 and 0 <= pred.distribution.min() <= pred.distribution.max() <= 1


# --- commands -----------------------------------------------------------------------------------------
def _run(*args, timeout=900):
    return subprocess.run([sys.executable, str(ROOT / "headless" / "run.py"), *map(str, args)],
                          capture_output=True, text=True, timeout=timeout)


@pytest.fixture(scope="module")
def small_data(tmp_path_factory):
    """Four small real meshes (two classes) with their human distributions, and a classes CSV."""
    import shutil

    d = tmp_path_factory.mktemp("small")
    (d / "m").mkdir()
    (d / "l").mkdir()
    keys = {"125": "Octopus", "121": "Octopus", "353": "Bearing", "342": "Bearing"}
    for k in keys:
        shutil.copy(SHREC / "meshes" / f"{k}.off", d / "m")
        shutil.copy(SHREC / "distributions" / f"{k}.val", d / "l")
    (d / "classes.csv").write_text("mesh,class\n" + "".join(f"{k},{c}\n" for k, c in keys.items()))
    return d


def test_train_then_evaluate_commands_end_to_end(small_data, tmp_path):
    d = small_data
    model = tmp_path / "m.npz"
    r = _run("train", "--meshes", d / "m", "--labels", d / "l", "--classes", d / "classes.csv",
             "--out", model, "--cache", d / "cache", "--kind", "tree", "--print-tree")
    assert r.returncode == 0, r.stderr
    assert "<=" in r.stdout and model.is_file()
    m = load_model(model)
    assert m.info["meshes"] == ["121", "125", "342", "353"] and m.regressor.kind == "tree"

    out = tmp_path / "eval.json"
    fig = tmp_path / "fig9.png"
    r = _run("evaluate", "--meshes", d / "m", "--labels", d / "l", "--classes", d / "classes.csv",
             "--protocol", "outclass", "--kind", "tree", "--cache", d / "cache", "--out", out, "--figure", fig)
    assert r.returncode == 0, r.stderr
    assert "Table 2" in r.stdout and "Regression OutClass" in r.stdout
    res = json.loads(out.read_text())
    assert res["meshes"] == 4 and res["classes"] == 2 and set(res["per_mesh"]) == {"121", "125", "342", "353"}
    for key in ("nig", "auc", "lcc", "nss", "points"):
        assert np.isfinite(res["mean"][key])
    assert 0.5 < res["mean"]["auc"] <= 1.0
    assert fig.read_bytes()[:8] == b"\x89PNG\r\n\x1a\n"
    t = res["figure9"]["fraction"]
    assert all(a <= b for a, b in zip(t, t[1:]))  # a cumulative curve

    # the fixed trained model scored on its own training meshes does better than held-out training
    out2 = tmp_path / "fixed.json"
    r = _run("evaluate", "--meshes", d / "m", "--labels", d / "l", "--classes", d / "classes.csv",
             "--model", model, "--cache", d / "cache", "--out", out2)
    assert r.returncode == 0, r.stderr
    fixed = json.loads(out2.read_text())
    assert fixed["protocol"] == "fixed-model" and fixed["mean"]["lcc"] > res["mean"]["lcc"]


def test_evaluate_scores_saved_predictions_of_a_split_run(small_data, tmp_path):
    """--predictions joins the parts of a split run and scores them as leave-one-out would (here the human
    S_D itself, the oracle: its scores are those of mesh_scores on S_D); a bad file is one line of error."""
    from schelling_addon.core.evaluation import mesh_scores
    from schelling_addon.core.meshio import read_off, read_val
    from schelling_addon.core.schelling import schelling_points

    d = small_data
    sd, want = {}, {}
    for k in ("121", "125", "342", "353"):
        mesh = read_off(d / "m" / f"{k}.off")
        sd[k] = read_val(d / "l" / f"{k}.val", mesh.n_vertices)
        want[k] = mesh_scores(mesh, sd[k], schelling_points(mesh, sd[k]), sd[k])
    np.savez(tmp_path / "a.npz", **{k: sd[k] for k in ("121", "342")})
    np.savez(tmp_path / "b.npz", **{k: sd[k] for k in ("125", "353")})
    out = tmp_path / "saved.json"
    r = _run("evaluate", "--meshes", d / "m", "--labels", d / "l", "--classes", d / "classes.csv",
             "--predictions", f"{tmp_path / 'a.npz'}+{tmp_path / 'b.npz'}", "--no-symmetrize",
             "--cache", d / "cache", "--out", out)
    assert r.returncode == 0, r.stderr
    res = json.loads(out.read_text())
    assert set(res["per_mesh"]) == set(want) and res["protocol"] == "outclass"
    for k, w in want.items():
        for m in ("nig", "auc", "lcc", "points"):
            assert res["per_mesh"][k][m] == pytest.approx(w[m], abs=1e-9)
    np.savez(tmp_path / "bad.npz", **{"121": sd["121"][:-1]})
    r = _run("evaluate", "--meshes", d / "m", "--labels", d / "l", "--classes", d / "classes.csv",
             "--predictions", tmp_path / "bad.npz", "--cache", d / "cache", "--out", tmp_path / "bad.json")
    assert r.returncode != 0 and "121" in r.stderr and "vertices" in r.stderr
    assert len([ln for ln in r.stderr.splitlines() if ln.strip()]) == 1 and not (tmp_path / "bad.json").exists()


def test_train_refuses_a_non_npz_output_and_missing_labels_in_one_line(small_data, tmp_path):
    d = small_data
    r = _run("train", "--meshes", d / "m", "--labels", d / "l", "--out", tmp_path / "m.pkl")
    assert r.returncode != 0 and ".npz" in r.stderr and not (tmp_path / "m.pkl").exists()
    r = _run("train", "--meshes", d / "m", "--labels", tmp_path, "--out", tmp_path / "m.npz")
    assert r.returncode != 0 and "no meshes with labels" in r.stderr
    assert len([ln for ln in r.stderr.splitlines() if ln.strip()]) == 1


# --- the Blender side: the preference "Model file" ----------------------------------------------------
@pytest.fixture
def enabled_addon():
    """The add-on enabled as Blender enables it (so its preferences exist), on an empty scene."""
    import os

    import addon_utils
    import bpy

    import schelling_addon

    bpy.ops.wm.read_factory_settings(use_empty=True)
    # the package is imported already: tell addon_utils so, or it reloads it ("module changed on disk")
    schelling_addon.__time__ = os.path.getmtime(schelling_addon.__file__)
    addon_utils.enable("schelling_addon", default_set=True, handle_error=None)
    yield bpy.context.preferences.addons["schelling_addon"].preferences
    addon_utils.disable("schelling_addon", default_set=True)


def test_predict_operator_uses_the_model_file_of_the_preferences(enabled_addon, tmp_path, human_mesh):
    import bpy

    from schelling_addon import attributes
    from schelling_addon.core.predict import predict_mesh
    from schelling_addon.mesh_data import mesh_from_object, new_mesh_object

    # a small real model: a tree on curvature features, trained on mesh 9's human distribution
    from schelling_addon.core.features import feature_matrix
    from schelling_addon.core.meshio import read_val
    from schelling_addon.core.properties import compute_properties

    props = compute_properties(human_mesh, ["MinCurv", "MaxCurv"])
    X, names = feature_matrix(human_mesh, {k: props.values[k] for k in ("MinCurv", "MaxCurv")})
    sd = read_val(DATA / "9.val", human_mesh.n_vertices)
    reg = SchellingRegressor(kind="tree", max_depth=5, min_samples_leaf=20).fit(X, sd)
    path = tmp_path / "curv.npz"
    save_model(path, MeshModel(reg, names, symmetrize=False, name="curvature-tree"))

    obj = new_mesh_object("nine", human_mesh.vertices, human_mesh.faces)
    bpy.context.view_layer.objects.active = obj
    obj.select_set(True)
    enabled_addon.model_path = str(path)
    assert bpy.ops.schelling.predict() == {"FINISHED"}
    got = attributes.read_float(obj.data)
    want = predict_mesh(mesh_from_object(obj), model=load_model(path), k=0).distribution
    np.testing.assert_allclose(got, want, atol=1e-6)
    default = predict_mesh(human_mesh, k=0).distribution
    assert not np.allclose(got, default, atol=1e-3)  # not the shipped model's answer

    # a file that is not a model: a clear error, nothing written over the earlier result
    bad = tmp_path / "bad.npz"
    bad.write_bytes(b"not a model")
    enabled_addon.model_path = str(bad)
    with pytest.raises(RuntimeError, match="bad.npz"):
        bpy.ops.schelling.predict()
    np.testing.assert_allclose(attributes.read_float(obj.data), got, atol=0)
