"""The registry's derived family and the feature matrix: names, values, percentiles."""

import numpy as np
import pytest

from schelling_addon.core.blur import BlurSet
from schelling_addon.core.features import (LEVELS, SHAPE_NAMES, TIP_SOURCES, derived_column, derived_names, feature_matrix,
                                           feature_names, parse_column, ring_max, tip_names, tip_values)
from schelling_addon.core.filters import percentile
from schelling_addon.core.properties import BLURRED, PROPERTY_NAMES, SIGNED, compute_properties


def test_percentile_is_the_fraction_of_smaller_values():
    v = np.array([3.0, 1.0, 3.0, 2.0, np.nan, 5.0])
    # smaller-than counts: 3 -> 3 (1, 2, nan), 1 -> 1 (nan), 2 -> 2, nan -> 0 (ranks lowest), 5 -> 5
    assert np.allclose(percentile(v), np.array([3, 1, 3, 2, 0, 5]) / 6.0)
    cols = np.stack([v, -v], axis=1)
    assert np.allclose(percentile(cols)[:, 0], percentile(v)) and np.allclose(percentile(cols)[:, 1], percentile(-v))
    rng = np.random.default_rng(0)
    x = rng.integers(0, 20, 500).astype(float)
    brute = np.array([(x < xi).mean() for xi in x])
    assert np.array_equal(percentile(x), brute)
    assert percentile(np.zeros(0)).shape == (0,)


def test_names_follow_the_paper():
    assert feature_names(["MinCurv"])[:6] == ["MinCurv", "%(MinCurv)", "|MinCurv|", "%(|MinCurv|)",
                                              "Blur(MinCurv,1)", "%(Blur(MinCurv,1))"]
    assert "%(Blur(|MinCurv|,1))" in feature_names(["MinCurv"])
    # HKS and the geodesic distances are not blurred (paper: "already very smooth"), nor signed
    assert derived_names("HKS1") == ["HKS1"] and derived_names("AGD") == ["AGD"]
    assert derived_names("CurvDiff") == ["CurvDiff"] + [f"Blur(CurvDiff,{k})" for k in LEVELS]
    assert {"MinCurv", "MaxCurv", "MeanCurv", "GaussCurv"} <= SIGNED and "CurvDiff" not in SIGNED
    assert "Saliency0.3" in BLURRED and len(PROPERTY_NAMES) == 25
    n_cols = sum(2 * len(derived_names(p)) for p in PROPERTY_NAMES)
    assert n_cols == 202  # the paper's family; the tip columns follow it
    assert len(feature_names()) == n_cols + 4 * len(TIP_SOURCES) + 2 * len(SHAPE_NAMES) == len(set(feature_names()))
    assert feature_names()[n_cols:n_cols + 4] == ["TipDist(AGD)", "%(TipDist(AGD))", "TipRatio(AGD)",
                                                  "%(TipRatio(AGD))"]
    # a tip column comes with the property it is taken of, and only then
    assert tip_names(["MinCurv"]) == ["TipDist(Blur(|MinCurv|,2))", "TipRatio(Blur(|MinCurv|,2))"]
    assert tip_names(["MaxCurv", "SDF"]) == []


def test_column_names_parse():
    assert parse_column("%(Blur(|MinCurv|,1))") == {"base": "MinCurv", "abs_inside": True, "abs_outside": False,
                                                    "level": 1, "percentile": True}
    assert parse_column("%(|Blur(MinCurv,1)|)")["abs_outside"]
    assert parse_column("Saliency0.7") == {"base": "Saliency0.7", "abs_inside": False, "abs_outside": False,
                                           "level": None, "percentile": False}
    assert parse_column("%(TipRatio(Blur(|MinCurv|,2)))") == {
        "base": "MinCurv", "abs_inside": True, "abs_outside": False, "level": 2, "percentile": True,
        "tip": "TipRatio", "source": "Blur(|MinCurv|,2)"}
    assert parse_column("TipDist(AGD)")["tip"] == "TipDist" and not parse_column("TipDist(AGD)")["percentile"]
    for bad in ("%(MinCurv", "Blur(MinCurv)", "|MinCurv", "", "TipDist(%(AGD))"):
        with pytest.raises(ValueError):
            parse_column(bad)


@pytest.fixture(scope="module")
def local_props(request):
    from schelling_addon.core.meshio import read_off
    from conftest import DATA

    mesh = read_off(DATA / "9.off")
    return mesh, compute_properties(mesh, ["MinCurv", "Saliency0.3", "ZNormal"])


def test_feature_matrix_columns(local_props):
    mesh, props = local_props
    base = ["MinCurv", "Saliency0.3", "ZNormal"]
    blurs = BlurSet(mesh)
    X, names = feature_matrix(mesh, props.values, base_names=base, blurs=blurs)
    assert names == feature_names(base) and X.shape == (mesh.n_vertices, len(names)) and X.dtype == np.float32
    col = {n: X[:, i] for i, n in enumerate(names)}
    k = props.values["MinCurv"]
    assert np.allclose(col["MinCurv"], k) and np.allclose(col["|MinCurv|"], np.abs(k))
    assert np.allclose(col["Blur(|MinCurv|,2)"], blurs[2](np.abs(k)), atol=1e-6)
    assert np.allclose(col["%(Blur(MinCurv,3))"], percentile(col["Blur(MinCurv,3)"].astype(np.float64)), atol=1e-6)
    for n in names:
        if n.startswith("%("):
            assert col[n].min() >= 0 and col[n].max() < 1
    # blurring smooths: the blurred curvature varies less than the raw one
    assert col["Blur(MinCurv,4)"].std() < col["Blur(MinCurv,1)"].std() < k.std()
    # a property the values do not hold is skipped, not invented
    X2, names2 = feature_matrix(mesh, {"MinCurv": k}, base_names=["MinCurv", "SDF"], blurs=blurs)
    assert names2 == feature_names(["MinCurv"])
    with pytest.raises(ValueError):
        feature_matrix(mesh, {"MinCurv": k[:-1]})


def test_derived_column_outside_the_family(local_props):
    mesh, props = local_props
    v = derived_column(mesh, props.values, "%(|Blur(MinCurv,1)|)")
    blurred = BlurSet(mesh, levels=(1,))[1](props.values["MinCurv"].astype(np.float64))
    assert np.allclose(v, percentile(np.abs(blurred)))
    with pytest.raises(KeyError):
        derived_column(mesh, props.values, "SDF")


def test_tip_columns(local_props):
    """TipDist is the graph distance to the nearest hop-ring maximum, TipRatio the value over that maximum;
    on the human mesh the tips of AGD (hands, feet, head) are where people click."""
    from schelling_addon.core.geodesic import distances_from
    from schelling_addon.core.meshio import read_val
    from schelling_addon.core.schelling import schelling_points
    from conftest import DATA

    mesh, _ = local_props
    props = compute_properties(mesh, ["AGD"])
    agd = props.values["AGD"].astype(np.float64)
    hops = max(1, round(0.05 * mesh.R / mesh.mean_edge_length))
    # the ring maximum against a brute force over hop distances
    a = mesh.adjacency.tocsr()
    for v in (0, 100, 2000):
        ring, frontier = {v}, {v}
        for _ in range(hops):
            frontier = {int(u) for w in frontier for u in a.indices[a.indptr[w]:a.indptr[w + 1]]} - ring
            ring |= frontier
        assert ring_max(mesh, agd, hops)[v] == agd[sorted(ring)].max()
    dist, ratio = tip_values(mesh, agd)
    shifted = agd - agd.min()
    tips = np.flatnonzero(np.isclose(ratio, 1.0))
    assert 2 <= len(tips) <= 60 and np.all(dist[tips] == 0) and ratio.max() <= 1.0 and ratio.min() >= 0.0
    assert np.allclose(dist, distances_from(mesh, tips).min(axis=0) / mesh.R)
    assert np.allclose(ratio * ring_max(mesh, shifted, hops), shifted)
    sp = schelling_points(mesh, read_val(DATA / "9.val", mesh.n_vertices))
    # 7 of the 26 Schelling points lie within 0.05R of an AGD tip, where 3 % of the vertices do
    assert np.mean(dist[sp] <= 0.05) > 5 * np.mean(dist <= 0.05)
    X, names = feature_matrix(mesh, props.values, base_names=["AGD"], shape=False)
    assert names == ["AGD", "%(AGD)", "TipDist(AGD)", "%(TipDist(AGD))", "TipRatio(AGD)", "%(TipRatio(AGD))"]
    assert np.allclose(X[:, 2], dist, atol=1e-6) and np.allclose(X[:, 4], ratio, atol=1e-6)
    assert np.allclose(derived_column(mesh, props.values, "%(TipRatio(AGD))"), X[:, 5], atol=1e-6)
