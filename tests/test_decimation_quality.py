"""Decimation quality (issue 9): the error measure, the spread, QSlim with S_D^2 and spread, the shipped mapping."""

import numpy as np
import pytest

from conftest import DATA
from shapes import grid_surface, icosphere
from schelling_addon.core.decimation import (collapse_weights, decimation_weights, relative_saliency, salient_region,
                                             spread_saliency, surface_distances)
from schelling_addon.core.meshio import read_val
from schelling_addon.core.qslim import QSlim, paper_weights, saliency_weights, simplify, vertex_quadrics
from schelling_addon.core.schelling import schelling_points


@pytest.fixture(scope="module")
def human_sd():
    return np.asarray(read_val(DATA / "9.val"), dtype=np.float64)


def _closed_manifold(faces):
    e = np.sort(np.concatenate([faces[:, [0, 1]], faces[:, [1, 2]], faces[:, [2, 0]]]), axis=1)
    _, count = np.unique(e, axis=0, return_counts=True)
    return bool(np.all(count == 2))


def test_surface_distances_are_point_to_triangle():
    sphere = icosphere(3)  # unit vertices; its flat faces sag at most 1 - cos(5 deg) inside the sphere
    d = surface_distances(np.array([[0.0, 0.0, 0.0], [0.0, 0.0, 2.0], *sphere.vertices[:5]]),
                          sphere.vertices, sphere.faces)
    assert 0.99 < d[0] < 1.0  # the centre: the inscribed radius, less than a vertex's distance
    assert 1.0 <= d[1] < 1.01  # a point at radius 2: one unit off, a little more where a face sags
    assert np.allclose(d[2:], 0.0, atol=1e-9)  # the mesh's own vertices lie on it


def test_salient_region_is_the_neighbourhood_of_the_points(human_mesh, human_sd):
    sal = salient_region(human_mesh, human_sd)
    sp = schelling_points(human_mesh, human_sd)
    assert sal[sp].all() and 0.05 < sal.mean() < 0.2  # 296 of 2639 vertices
    assert salient_region(human_mesh, np.zeros(human_mesh.n_vertices)).sum() == 0  # no points, no region
    assert salient_region(human_mesh, human_sd, radius=0.1).sum() > sal.sum()


def test_relative_saliency_and_weights():
    s = np.array([0.0, 0.1, 0.2, 0.4, np.nan, -1.0])
    assert np.allclose(relative_saliency(s, "max"), [0, 0.25, 0.5, 1, 0, 0])
    assert np.allclose(relative_saliency(s, "rank"), [0.5, 4 / 6, 5 / 6, 1, 0.5, 0.5])  # ties share the top rank
    assert np.allclose(relative_saliency(s, "none"), [0, 0.1, 0.2, 0.4, 0, 0])
    # a painted mask of ones stays fully protected under the default normalisation
    assert np.allclose(collapse_weights([0.0, 1.0, 1.0], floor=0.05), [1.0, 0.05, 0.05])
    with pytest.raises(ValueError):
        relative_saliency(s, "log")


def test_spread_is_a_geodesic_gaussian_of_the_saliency():
    sphere = icosphere(5)  # 10242 vertices; sigma = 0.04 R = 0.14 on the unit sphere, 8 degrees
    spike = np.zeros(sphere.n_vertices)
    spike[0] = 0.3
    s = spread_saliency(sphere, spike)
    d = np.arccos(np.clip(sphere.vertices @ sphere.vertices[0], -1.0, 1.0))  # great-circle distance
    sigma = 0.04 * sphere.R
    near = d <= 3 * sigma
    assert s.max() == pytest.approx(1.0) and s.min() >= 0.0  # relative to its own maximum
    # measured within 0.012 of exp(-d^2 / 2 sigma^2) out to 3 sigma, below 5e-4 beyond 4 sigma
    assert np.abs(s[near] - np.exp(-d[near] ** 2 / (2 * sigma ** 2))).max() < 0.05
    assert s[d > 4 * sigma].max() < 2e-3
    assert np.array_equal(spread_saliency(sphere, spike, spread=0.0), relative_saliency(spike))
    for bad in (dict(spread=-0.01), dict(spread=np.nan), dict(normalise="log")):
        with pytest.raises(ValueError):
            spread_saliency(sphere, spike, **bad)
    with pytest.raises(ValueError, match="saliency values"):
        spread_saliency(sphere, spike[:-1])


def test_spread_protects_the_neighbourhood_people_look_at(human_mesh, human_sd):
    sal = salient_region(human_mesh, human_sd)
    raw = (1 - decimation_weights(human_mesh, human_sd, spread=0.0)) / 0.95  # protection in [0, 1]
    spread = (1 - decimation_weights(human_mesh, human_sd)) / 0.95
    assert np.allclose(raw, (1 - collapse_weights(human_sd)) / 0.95)  # no spread: the first-pass mapping
    # measured: mean protection over the region 0.054 raw, 0.20 spread; 0.010 outside it
    assert spread[sal].mean() > 3 * raw[sal].mean()
    assert spread[~sal].mean() < 0.1 * spread[sal].mean()
    for bad in (dict(strength=2.0), dict(floor=0.0), dict(gamma=-1.0), dict(spread=-1.0)):
        with pytest.raises(ValueError):
            decimation_weights(human_mesh, human_sd, **bad)


def test_paper_weights():
    w = paper_weights([0.0, 0.25, 0.5, np.nan])
    assert np.allclose(w, [0.01, 0.01 + 0.99 * 0.25, 1.0, 0.01])
    assert np.allclose(paper_weights([0.0, 0.0]), 1.0)  # nothing salient: plain QSlim
    assert np.allclose(paper_weights([0.0, 2.0], floor=0.0), [0.0, 1.0])  # the literal S_D^2
    with pytest.raises(ValueError):
        paper_weights([1.0], floor=1.5)


def test_quadrics_measure_squared_distance_to_the_planes():
    # a flat square grid: every vertex quadric is (area around it) x (z distance)^2
    P, F = grid_surface(9, 9, lambda u, v: (u, v, 0 * u))
    Q = vertex_quadrics(P, F, boundary_weight=0.0)
    h = np.array([0.3, 0.4, 0.5, 1.0])
    per_vertex = np.einsum("i,kij,j->k", h, Q, h)
    area = np.zeros(len(P))
    tri = 0.5 * (1 / 8) ** 2
    np.add.at(area, F.ravel(), tri)
    assert np.allclose(per_vertex, area * 0.25)  # z = 0.5 -> 0.25 per unit area


def test_qslim_reaches_targets_and_keeps_a_closed_manifold():
    sphere = icosphere(4)  # 5120 faces
    shots = simplify(sphere.vertices, sphere.faces, [1000, 200])
    for (V, F), target in zip(shots, (1000, 200)):
        assert target - 2 <= len(F) <= target and _closed_manifold(F)
        assert np.all(np.abs(np.linalg.norm(V, axis=1) - 1.0) < 0.05)  # optimal placement hugs the sphere
        assert surface_distances(sphere.vertices, V, F).max() < 0.05
    with pytest.raises(ValueError):
        QSlim(sphere.vertices, sphere.faces, weights=np.ones(3))


def test_one_edge_solve_matches_the_batched_one():
    from schelling_addon.core.qslim import _optimal, _optimal_one, _plane_quadrics

    rng = np.random.default_rng(4)
    n = rng.normal(size=(60, 3))
    n /= np.linalg.norm(n, axis=1)[:, None]
    planes = _plane_quadrics(n, rng.normal(size=60), rng.random(60))
    Q = np.stack([planes[3 * i:3 * i + 3].sum(axis=0) for i in range(20)])  # three planes: a corner, solvable
    Q[:5] = planes[:5] + planes[5:10]  # two planes: a crease, singular
    Q[5:8] = 0.0  # nothing at all
    pa, pb = rng.normal(size=(20, 3)), rng.normal(size=(20, 3))
    x, cost = _optimal(Q, pa, pb)
    for i in range(20):
        xi, ci = _optimal_one(Q[i].tolist(), pa[i].tolist(), pb[i].tolist())
        assert np.allclose(xi, x[i], atol=1e-9) and ci == pytest.approx(cost[i], abs=1e-12)


def test_qslim_reports_progress_and_where_each_vertex_came_from(human_mesh):
    calls = []
    (V, F, original), = QSlim(human_mesh.vertices, human_mesh.faces).run([500], progress=calls.append,
                                                                         with_indices=True)
    assert len(F) <= 500 and len(original) == len(V) == len(np.unique(F))
    assert len(np.unique(original)) == len(original) and original.max() < human_mesh.n_vertices
    assert len(calls) >= 2 and calls == sorted(calls) and 0.0 <= calls[0] and calls[-1] <= 1.0
    # a surviving vertex sits near where it started: within an edge of the decimated mesh
    moved = np.linalg.norm(V - human_mesh.vertices[original], axis=1)
    edge = np.linalg.norm(V[F[:, 0]] - V[F[:, 1]], axis=1).mean()
    assert np.median(moved) < 0.5 * edge and np.mean(moved < edge) > 0.9


def test_paper_weighting_keeps_salient_detail(human_mesh, human_sd):
    sal = salient_region(human_mesh, human_sd)
    target = human_mesh.n_faces // 10
    err = {}
    weights = dict(plain=None, sd2=paper_weights(human_sd), spread=saliency_weights(human_mesh, human_sd))
    for name, w in weights.items():
        (V, F), = QSlim(human_mesh.vertices, human_mesh.faces, w).run([target])
        assert len(F) <= target and _closed_manifold(F)
        d = surface_distances(human_mesh.vertices, V, F) / human_mesh.R
        err[name] = (d[sal].mean(), d.mean())
    assert err["sd2"][0] < 0.95 * err["plain"][0]  # measured 0.89 at 10 % on this mesh
    assert err["sd2"][1] < 1.2 * err["plain"][1]
    # QSlim's spread mapping: measured 0.62 / 1.04 of plain, issue 9's targets are 0.70 / 1.15
    assert err["spread"][0] < 0.75 * err["plain"][0] and err["spread"][0] < 0.85 * err["sd2"][0]
    assert err["spread"][1] < 1.15 * err["plain"][1]
    with pytest.raises(ValueError):
        saliency_weights(human_mesh, human_sd, floor=2.0)


def test_default_mapping_lowers_the_salient_error(clean_scene, human_mesh, human_sd):
    from schelling_addon.decimation import decimate_object, evaluated_arrays
    from schelling_addon.mesh_data import new_mesh_object

    sal = salient_region(human_mesh, human_sd)
    obj = new_mesh_object("human", human_mesh.vertices, human_mesh.faces)
    for ratio, faces, bound in ((0.1, 526, 0.80), (0.05, 262, 0.85)):
        err = {}
        for strength in (0.0, 1.0):  # unweighted, then the shipped mapping
            res = decimate_object(obj, saliency=human_sd, ratio=ratio, strength=strength)
            V, F = evaluated_arrays(obj)
            assert res["faces_after"] == len(F) == faces  # Blender keeps about ratio x 5274 faces
            d = surface_distances(human_mesh.vertices, V, F) / human_mesh.R
            err[strength] = (d[sal].mean(), d.mean())
        assert err[1.0][0] < bound * err[0.0][0]  # salient region: measured 0.71 (10 %) and 0.76 (5 %) here
        assert err[1.0][1] < 1.15 * err[0.0][1]  # whole mesh, issue 9's bound: measured 1.08 and 1.12


def test_headless_qslim_method_protects_more_than_the_modifier(human_mesh, human_sd, tmp_path):
    import json

    import bpy

    from blends import save_sd_blend
    from headless.cli import main

    blend = tmp_path / "human.blend"
    save_sd_blend(blend, [("nine", human_mesh.vertices, human_mesh.faces, human_sd)])
    sal = salient_region(human_mesh, human_sd)
    err = {}
    for method in ("modifier", "qslim"):
        out = tmp_path / method
        assert main(["decimate", str(blend), "--ratio", "0.1", "--saliency", "attribute", "--method", method,
                     "--out", str(out), "--quiet"]) == 0
        m = json.loads((out / "decimate-summary.json").read_text())["meshes"][0]
        assert m["method"] == method and m["faces_before"] == 5274 and abs(m["faces_after"] - 527) <= 2
        bpy.ops.wm.read_factory_settings(use_empty=True)
        bpy.ops.wm.ply_import(filepath=m["outputs"][0], merge_verts=False)
        me = bpy.context.selected_objects[0].data
        co = np.empty(len(me.vertices) * 3, np.float32)
        me.vertices.foreach_get("co", co)
        polys = [p.vertices[:] for p in me.polygons]
        assert method == "modifier" or {len(p) for p in polys} == {3}  # QSlim writes triangles only
        tris = np.array([(p[0], p[i], p[i + 1]) for p in polys for i in range(1, len(p) - 1)])  # Blender's quads too
        d = surface_distances(human_mesh.vertices, co.reshape(-1, 3), tris) / human_mesh.R
        err[method] = d[sal].mean()
    assert err["qslim"] < 0.9 * err["modifier"]  # measured 0.80 at 10 % on this mesh (human S_D)


def test_budgeted_search_spends_the_whole_mesh_budget(human_mesh, human_sd):
    from schelling_addon.core.qslim import budgeted, floor_weights

    sal = salient_region(human_mesh, human_sd)
    target = human_mesh.n_faces // 10
    (plain,) = QSlim(human_mesh.vertices, human_mesh.faces).run([target])
    (fixed,) = QSlim(human_mesh.vertices, human_mesh.faces, saliency_weights(human_mesh, human_sd)).run([target])
    calls = []
    (found,), (info,) = budgeted(human_mesh.vertices, human_mesh.faces, [target], floor_weights(human_mesh, human_sd),
                                 budget=0.15, progress=calls.append)
    assert len(found[1]) <= target and _closed_manifold(found[1])
    runs = dict(plain=plain, fixed=fixed, found=found)
    err = {k: surface_distances(human_mesh.vertices, *v) for k, v in runs.items()}
    whole = err["found"].mean() / err["plain"].mean()
    assert whole <= 1.15 and abs(whole - info["whole_ratio"]) < 1e-3  # the bound holds, as reported
    assert 0 < info["floor"] < 0.02  # stronger than the fixed floor (a ladder floor, or a bisection between two)
    assert 3 <= info["runs"] <= 12
    # it spends the budget the fixed mapping leaves: measured 0.55 of plain's salient error (fixed 0.62)
    assert err["found"][sal].mean() < 0.95 * err["fixed"][sal].mean()
    assert calls and calls == sorted(calls) and calls[-1] == 1.0
    # budget 0: no worse than plain QSlim anywhere on average, still weighted (measured floor 0.2)
    (none,), (info0,) = budgeted(human_mesh.vertices, human_mesh.faces, [target],
                                 floor_weights(human_mesh, human_sd), budget=0.0)
    assert surface_distances(human_mesh.vertices, *none).mean() <= err["plain"].mean() * (1 + 1e-9)
    assert info0["whole_ratio"] <= 1.0 and info0["floor"] < 1.0
    # the walk does not depend on the choice, so "weighted" keeps a run at least as good by its criterion
    seen = []
    (strong,), (info_s,) = budgeted(human_mesh.vertices, human_mesh.faces, [target],
                                    floor_weights(human_mesh, human_sd), select="strongest",
                                    on_run=lambda *a: seen.append(a))
    assert info_s["runs"] == info["runs"] and info_s["floor"] <= info["floor"]
    # on_run sees every run (one target: one call per run), plain QSlim first, with the errors compared
    assert len(seen) == info_s["runs"] and seen[0][:2] == (target, 1.0)
    e0, w0 = seen[0][3], seen[0][4]
    assert np.allclose(seen[0][5], err["plain"])  # and each run's distances per vertex
    within = [a for a in seen if a[3] <= 1.15 * e0]
    assert min(a[1] for a in within) == info_s["floor"]
    best = min(within, key=lambda a: (a[4], a[1]))
    assert best[1] == info["floor"] and abs(best[4] / w0 - info["weighted_ratio"]) < 1e-3
    assert info["weighted_ratio"] <= info_s["weighted_ratio"] and info_s["whole_ratio"] <= 1.15
    c = floor_weights(human_mesh, human_sd)(0.0)
    got = [c @ surface_distances(human_mesh.vertices, *r) / (c @ err["plain"]) for r in (found, strong)]
    assert abs(got[0] - info["weighted_ratio"]) < 1e-3 and abs(got[1] - info_s["weighted_ratio"]) < 1e-3
    # a criterion that weighs only the rest of the mesh: protecting the salient part costs it accuracy
    # (measured 1.21 at the strongest floor), so "weighted" keeps plain QSlim and "strongest" does not
    rest = (~sal).astype(np.float64)
    base = floor_weights(human_mesh, human_sd)
    elsewhere = lambda fl: rest if fl == 0.0 else base(fl)  # noqa: E731
    (_,), (kept,) = budgeted(human_mesh.vertices, human_mesh.faces, [target], elsewhere)
    (_,), (forced,) = budgeted(human_mesh.vertices, human_mesh.faces, [target], elsewhere, select="strongest")
    assert kept["floor"] == 1.0 and kept["weighted_ratio"] == 1.0
    assert forced["floor"] < 0.02 and forced["weighted_ratio"] > 1.0
    for kw in (dict(budget=-0.1), dict(start=0.03), dict(patience=-1), dict(select="best")):
        with pytest.raises(ValueError):
            budgeted(human_mesh.vertices, human_mesh.faces, [target], floor_weights(human_mesh, human_sd), **kw)
    with pytest.raises(ValueError):
        floor_weights(human_mesh, human_sd, gamma=0.0)


def test_budgeted_ties_at_the_noise_floor_go_to_the_stronger_floor():
    # a flat square decimates exactly: every error is at the noise floor, so every run is within the budget
    # and ties on the weighted error; the search keeps the strongest floor, as "strongest" does
    from schelling_addon.core.mesh import Mesh
    from schelling_addon.core.qslim import FLOOR_LADDER, budgeted, floor_weights

    mesh = Mesh(*grid_surface(20, 20, lambda u, v: (u, v, 0.0 * u)))
    s = np.exp(-((mesh.vertices[:, 0] - 0.5) ** 2 + (mesh.vertices[:, 1] - 0.5) ** 2) / 0.02)
    for select in ("weighted", "strongest"):
        (got,), (info,) = budgeted(mesh.vertices, mesh.faces, [100], floor_weights(mesh, s), select=select)
        assert len(got[1]) <= 100
        assert info["floor"] == min(FLOOR_LADDER) and info["whole_ratio"] == info["weighted_ratio"] == 1.0
