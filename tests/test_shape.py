"""Shape columns (core.shape): protrusion at several radii and the distance to the convex hull."""

import numpy as np
import pytest

from schelling_addon.core.features import derived_column, family_columns, feature_matrix, feature_names
from schelling_addon.core.filters import percentile
from schelling_addon.core.mesh import Mesh
from schelling_addon.core.model import required_properties
from schelling_addon.core.shape import (PROTRUSION_RADII, SHAPE_NAMES, hull_distance, protrusion, protrusions,
                                        shape_values)
from shapes import capsule, dumbbell, grid_surface, icosphere


def test_protrusion_on_a_sphere_is_a_quarter_of_the_radius_over_the_sphere_radius():
    """The ball of radius r R around a point of a sphere of radius rho cuts a cap of height (rR)^2 / 2rho
    whose centroid lies half as deep: Protrusion(r) = r R / (4 rho)."""
    rho = 2.0
    mesh = icosphere(5, radius=rho)  # 10,242 vertices: the surface is 4,000 area-drawn samples
    for r in PROTRUSION_RADII:
        got = protrusion(mesh, r)
        want = r * mesh.R / (4 * rho)
        assert abs(np.median(got) - want) < 0.03 * want, (r, np.median(got), want)
        # sampling noise: about 30 samples in a ball of 0.05R, 1,000 in one of 0.3R
        assert np.percentile(np.abs(got - want), 90) < (0.2 if r < 0.1 else 0.1) * want
    small = icosphere(4, radius=rho)  # 2,562 vertices: all of them, weighted by area
    assert abs(np.median(protrusion(small, 0.2)) / (0.2 * small.R / (4 * rho)) - 1) < 0.01
    assert np.abs(hull_distance(mesh)).max() < 1e-9  # every vertex of a convex mesh is on its hull


def test_protrusion_finds_the_ends_of_a_capsule():
    mesh = capsule(radius=0.5, length=3.0)
    z = mesh.vertices[:, 2]
    for r in (0.1, 0.2):
        p = protrusion(mesh, r)
        ends, body = p[np.abs(z) > 1.85], p[np.abs(z) < 1.0]
        # a cap is curved both ways, the body one way: about twice as much (less where the ball leaves the cap)
        assert ends.mean() > 1.4 * body.mean() > 0
        assert abs(z[np.argmax(p)]) > 1.7


def test_hull_distance_of_a_dumbbell_neck():
    """The hull of two unit balls 4 apart is a capsule of radius 1: the neck (radius 0.3) is 0.7 inside it."""
    mesh = dumbbell(ball=1.0, centre=2.0, neck=0.3)
    v = mesh.vertices
    d = hull_distance(mesh) * mesh.R
    rad = np.hypot(v[:, 0], v[:, 1])
    neck = (np.abs(v[:, 2]) < 0.5) & (rad < 0.35)
    assert neck.sum() > 50
    assert np.allclose(d[neck], 1.0 - rad[neck], atol=0.02)
    outer = np.abs(v[:, 2]) > 2.2
    assert d[outer].max() < 0.01


def test_shape_columns_are_seeded_and_degenerate_meshes_give_zeros():
    mesh = icosphere(3)
    a, b = shape_values(mesh), shape_values(mesh)
    assert list(a) == list(SHAPE_NAMES) and all(np.array_equal(a[k], b[k]) for k in a)
    big = icosphere(5)  # more vertices than samples: the draw depends on the seed, and only on it
    assert np.array_equal(protrusion(big, 0.05, seed=3), protrusion(big, 0.05, seed=3))
    assert not np.array_equal(protrusion(big, 0.05, seed=1), protrusion(big, 0.05))
    # all vertices of a small mesh: no draw at all
    assert np.array_equal(protrusion(mesh, 0.05, seed=1), a["Protrusion(0.05)"])
    # one query at the largest radius gives each radius what a query of its own gives
    together = protrusions(big, PROTRUSION_RADII)
    assert all(np.allclose(together[k], protrusion(big, r), rtol=0, atol=1e-12) for k, r in enumerate(PROTRUSION_RADII))
    # a flat sheet spans no volume: no hull, and nothing stands out of a plane
    flat = Mesh(*grid_surface(20, 20, lambda u, w: (u, w, np.zeros_like(u))))
    assert np.array_equal(hull_distance(flat), np.zeros(flat.n_vertices))
    assert np.abs(protrusion(flat, 0.1)).max() < 1e-12
    # fewer vertices than a hull needs; a ball smaller than any sample spacing gives zeros, not NaN
    tri = Mesh(np.eye(3), np.array([[0, 1, 2]]))
    assert np.array_equal(hull_distance(tri), np.zeros(3))
    tiny = protrusion(icosphere(2), 1e-6)
    assert np.all(np.isfinite(tiny))


def test_shape_columns_in_the_feature_matrix():
    mesh = icosphere(3)
    X, names = feature_matrix(mesh, {})
    assert names == feature_names([]) == [c for n in SHAPE_NAMES for c in (n, f"%({n})")]
    values = shape_values(mesh)
    for j, n in enumerate(SHAPE_NAMES):
        assert np.allclose(X[:, 2 * j], values[n], atol=1e-6)
        assert np.allclose(X[:, 2 * j + 1], percentile(values[n]), atol=1e-6)
        assert np.allclose(derived_column(mesh, {}, f"%({n})"), percentile(values[n]))
    # after the family and the tip columns; not part of the family; they need no property
    full = feature_names()
    assert full[-2 * len(SHAPE_NAMES):] == names
    assert len(family_columns(full)) == 202
    assert required_properties(["%(Protrusion(0.1))", "HullDist", "%(Blur(MinCurv,1))"]) == ["MinCurv"]
    # shape=False: the columns of the models trained before them
    X2, names2 = feature_matrix(mesh, {"MinCurv": np.zeros(mesh.n_vertices)}, base_names=["MinCurv"], shape=False)
    assert names2 == feature_names(["MinCurv"], shape=False) and not set(names2) & set(names)
    with pytest.raises(ValueError):
        derived_column(mesh, {}, "Protrusion(0.15)")
