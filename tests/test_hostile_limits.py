"""Size limits (issue 11): before large work an estimate of time and memory; above the configured size a
refusal that says so and how to go on, or (in Blender) a prediction on a decimated copy — never a silent
hour.  The 1M+ vertex cases test the estimate and the refusal, not a computation."""

import json
import subprocess
import sys

import bpy
import numpy as np
import pytest

import schelling_addon
from schelling_addon import attributes
from schelling_addon.core import limits
from schelling_addon.core.limits import (BUDGET_FACTOR, DEFAULT_MAX_VERTICES, ENV_MAX_VERTICES, SizeLimitError,
                                         check_size, estimate, max_vertices, steps_for)
from schelling_addon.core.meshio import write_off
from schelling_addon.mesh_data import new_mesh_object
from conftest import DATA, ROOT
from shapes import icosphere

MILLION = 1_048_576


def test_estimates_grow_and_name_their_steps():
    full = steps_for("predict")
    assert full[0] == "check" and full[-3:] == ["features", "model", "points"]
    assert {"laplacian", "heat_geodesic", "eigenpairs", "geodesic", "symmetry", "segmentation"} <= set(full)
    # a subset brings the shared pieces it needs, and nothing else
    assert steps_for("features", ["HKS1"]) == ["check", "laplacian", "eigenpairs", "hks"]
    assert steps_for("features", ["SegCenter"]) == ["check", "laplacian", "heat_geodesic", "sdf", "segmentation"]
    assert steps_for("interim") == ["check", "interim", "points"]
    with pytest.raises(ValueError, match="unknown task"):
        steps_for("dance")
    sizes = [1_000, 10_000, 100_000, MILLION]
    for task in ("interim", "predict", "features"):
        est = [estimate(n, task) for n in sizes]
        assert all(a.seconds < b.seconds and a.megabytes < b.megabytes for a, b in zip(est, est[1:]))
    e = estimate(MILLION, "predict")
    assert e.extrapolated and not estimate(50_000).extrapolated
    assert e.seconds > 600 and e.megabytes > 8 * 1024  # a million vertices: many minutes, many GB
    assert estimate(MILLION, "interim").seconds < e.seconds / 10
    assert set(e.steps) == set(full) and abs(sum(e.steps.values()) - e.seconds) < 1e-9
    assert "min" in e.describe() and "GB" in e.describe() and "extrapolated" in e.describe()


def test_a_million_vertices_is_refused_with_the_estimate(monkeypatch):
    monkeypatch.delenv(ENV_MAX_VERTICES, raising=False)
    assert max_vertices() == DEFAULT_MAX_VERTICES >= 200_000  # the 200k must work by default
    with pytest.raises(SizeLimitError) as e:
        check_size(MILLION, "predict", name="big")
    msg = str(e.value)
    assert msg.startswith("big: 1,048,576 vertices is above the limit of") and "\n" not in msg
    assert "about" in msg and "GB of memory" in msg and "decimate" in msg and "--max-vertices" in msg
    # the limit from the environment, from the caller (option or preference), or none at all
    monkeypatch.setenv(ENV_MAX_VERTICES, "2,000,000")
    assert max_vertices() == 2_000_000
    assert check_size(MILLION, "interim", memory_mb=None).vertices == MILLION
    with pytest.raises(SizeLimitError, match="above the limit of 1,000"):
        check_size(MILLION, limit=1000)
    assert check_size(MILLION, limit=0).vertices == MILLION  # 0: no limit, no memory test either
    monkeypatch.setenv(ENV_MAX_VERTICES, "lots")
    with pytest.raises(ValueError, match="SCHELLING_MAX_VERTICES='lots' is not a number"):
        max_vertices()
    with pytest.raises(ValueError, match="0 \\(none\\) or more"):
        max_vertices(-5)


def test_more_memory_than_the_machine_has_is_refused():
    with pytest.raises(SizeLimitError, match="would need .* of memory, the machine has 1.0 GB"):
        check_size(200_000, "predict", limit=10 ** 9, memory_mb=1024)
    assert check_size(200_000, "interim", limit=10 ** 9, memory_mb=64 * 1024).megabytes < 1024
    mem = limits.physical_memory_mb()
    assert mem is None or mem > 256


def _run(*args, env=None):
    import os

    return subprocess.run([sys.executable, str(ROOT / "headless" / "run.py"), *map(str, args)],
                          capture_output=True, text=True, timeout=600, env={**os.environ, **(env or {})})


def test_headless_refuses_warns_and_goes_on(tmp_path):
    """One batch: a mesh above the limit (refused with the estimate), a triangle soup (predicted, with a
    warning line and the oddity in the summary), a corrupt file (one line), and a good mesh."""
    big = icosphere(5)  # 10,242 vertices
    write_off(tmp_path / "big.off", big.vertices, big.faces)
    s = icosphere(2)
    soup = s.vertices[s.faces].reshape(-1, 3)
    lines = [f"v {x:.9g} {y:.9g} {z:.9g}" for x, y, z in soup]
    lines += [f"f {3 * i + 1} {3 * i + 2} {3 * i + 3}" for i in range(len(s.faces))]
    (tmp_path / "soup.obj").write_text("\n".join(lines) + "\n")
    (tmp_path / "broken.ply").write_bytes(b"ply\nformat ascii 1.0\nelement vertex 3\nend_header\n")
    out = tmp_path / "out"
    r = _run("predict", tmp_path / "big.off", tmp_path / "soup.obj", tmp_path / "broken.ply", DATA / "9.off",
             "--out", out, "--points", "5", env={ENV_MAX_VERTICES: "5000"})
    assert r.returncode == 1
    err = [x for x in r.stderr.splitlines() if x.strip() and "EGL" not in x and not x.startswith("Error:")]
    summary = json.loads((out / "predict-summary.json").read_text())
    by = {m["key"]: m for m in summary["meshes"]}
    assert by["big"]["status"] == "failed" and "10,242 vertices is above the limit of 5,000" in by["big"]["error"]
    assert "decimate" in by["big"]["error"] and "about" in by["big"]["error"]
    assert by["broken"]["status"] == "failed" and "broken.ply" in by["broken"]["error"]
    assert by["soup"]["status"] == "ok" and any("vertices at exactly the position" in w for w in by["soup"]["warnings"])
    assert by["9"]["status"] == "ok" and by["9"]["warnings"] == []
    assert len(err) == 1 and err[0].startswith("predict: 2 of 4 input(s) failed: big.off, broken.ply; ")
    assert "1 mesh(es) with warnings: soup (vertices at exactly the position of another: 798" in err[0]
    z = np.load(out / "soup.npz")
    assert z["distribution"].shape == (len(soup),) and np.all(np.isfinite(z["distribution"]))
    assert (out / "9.npz").exists() and not (out / "big.npz").exists()
    # the command-line option wins over the environment; features refuses the same way
    r = _run("features", DATA / "9.off", "--out", tmp_path / "f", "--max-vertices", "1000",
             env={ENV_MAX_VERTICES: "0"})
    assert r.returncode == 1
    rec = json.loads((tmp_path / "f" / "features-summary.json").read_text())["meshes"][0]
    assert "2,639 vertices is above the limit of 1,000: features would take about" in rec["error"]


@pytest.fixture
def addon():
    schelling_addon.register()
    yield
    schelling_addon.unregister()


def _select(obj):
    for o in bpy.context.scene.objects:
        o.select_set(o is obj)
    bpy.context.view_layer.objects.active = obj


def test_operator_refuses_a_million_vertices_at_once(addon, clean_scene, monkeypatch):
    monkeypatch.delenv(ENV_MAX_VERTICES, raising=False)
    g = np.linspace(0.0, 1.0, 1025)
    X, Y = np.meshgrid(g, g)
    pts = np.c_[X.ravel(), Y.ravel(), np.zeros(X.size)]  # 1,050,625 vertices (no faces: never computed on)
    obj = new_mesh_object("huge", pts, [[0, 1, 1026]])
    _select(obj)
    import time

    t0 = time.perf_counter()
    with pytest.raises(RuntimeError) as e:  # an operator's ERROR report, as Python sees it
        bpy.ops.schelling.predict()
    assert time.perf_counter() - t0 < 10  # refused before the mesh is even read
    text = str(e.value)
    assert "huge: 1,050,625 vertices is above the limit of 300,000" in text and "GB of memory" in text
    assert "Decimate a copy first" in text and "\n" not in text.strip()
    assert attributes.FLOAT_ATTR not in obj.data.attributes
    with pytest.raises(RuntimeError, match="above the limit of 300,000: qslim would take"):
        bpy.ops.schelling.decimate(method="QSLIM", ratio=0.5, strength=0.0)
    assert len(obj.data.vertices) == 1_050_625


def test_operator_predicts_on_a_decimated_copy_and_keeps_the_original(addon, clean_scene, monkeypatch):
    monkeypatch.setenv(ENV_MAX_VERTICES, "1000")
    s = icosphere(4)  # 2,562 vertices
    obj = new_mesh_object("ball", s.vertices, s.faces.tolist())
    _select(obj)
    before = len(obj.data.vertices)
    assert bpy.ops.schelling.predict(decimate_first=True) == {"FINISHED"}
    copy = bpy.data.objects["ball.decimated"]
    assert len(obj.data.vertices) == before and attributes.FLOAT_ATTR not in obj.data.attributes
    assert copy.data is not obj.data and 0 < len(copy.data.vertices) <= 1000
    sd = attributes.read_float(copy.data)
    assert sd is not None and sd.shape == (len(copy.data.vertices),) and 0 <= sd.min() and sd.max() <= 1
    # without the offer taken, the same mesh is refused and nothing is added
    _select(obj)
    n_objects = len(bpy.data.objects)
    with pytest.raises(RuntimeError, match="ball: 2,562 vertices is above the limit of 1,000"):
        bpy.ops.schelling.predict()
    assert len(bpy.data.objects) == n_objects


def test_decimate_refuses_a_mesh_above_the_limit_before_predicting(tmp_path):
    r = _run("decimate", DATA / "9.off", "--ratio", "0.5", "--saliency", "model", "--out", tmp_path / "d",
             "--max-vertices", "1000", env={ENV_MAX_VERTICES: "0"})
    assert r.returncode == 1
    rec = json.loads((tmp_path / "d" / "decimate-summary.json").read_text())["meshes"][0]
    assert rec["status"] == "failed" and "2,639 vertices is above the limit of 1,000" in rec["error"]
    assert not (tmp_path / "d" / "9.ply").exists()
    # without a saliency to predict, QSlim (the default method, Python) still has the limit, with its own
    # estimate and the way out; Blender's modifier does not need one
    r = _run("decimate", DATA / "9.off", "--ratio", "0.5", "--saliency", "none", "--out", tmp_path / "q",
             "--max-vertices", "1000", env={ENV_MAX_VERTICES: "0"})
    assert r.returncode == 1
    rec = json.loads((tmp_path / "q" / "decimate-summary.json").read_text())["meshes"][0]
    assert "2,639 vertices is above the limit of 1,000: qslim would take about" in rec["error"]
    assert "--method modifier" in rec["error"] and not (tmp_path / "q" / "9.ply").exists()
    r = _run("decimate", DATA / "9.off", "--ratio", "0.5", "--saliency", "none", "--method", "modifier",
             "--out", tmp_path / "n", "--max-vertices", "1000", env={ENV_MAX_VERTICES: "0"})
    assert r.returncode == 0, r.stderr
    rec = json.loads((tmp_path / "n" / "decimate-summary.json").read_text())["meshes"][0]
    assert rec["warnings"] == [] and (tmp_path / "n" / "9.ply").exists()


def test_qslim_estimate_and_refusal():
    assert steps_for("qslim") == ["qslim"]
    est = [estimate(n, "qslim") for n in (10_000, 42_194, 168_770, MILLION)]
    assert all(a.seconds < b.seconds and a.megabytes < b.megabytes for a, b in zip(est, est[1:]))
    assert 3 < est[1].seconds < 15 and 60 < est[2].seconds < 300  # measured 7.1 s and 136 s
    assert 1.2 * 1024 < est[2].megabytes < 2.2 * 1024  # measured 1.6 GB
    with pytest.raises(SizeLimitError, match="use Blender's Decimate modifier instead"):
        check_size(MILLION, "qslim", limit=DEFAULT_MAX_VERTICES, name="big")
    assert check_size(200_000, "qslim", limit=DEFAULT_MAX_VERTICES, memory_mb=None).seconds < 600  # 200k works
    # the budgeted search takes about eight times one QSlim run: the estimate says so, the refusal is the same
    assert steps_for("qslim-budget") == ["qslim"]
    assert estimate(42_194, "qslim-budget").seconds == pytest.approx(BUDGET_FACTOR * est[1].seconds)
    with pytest.raises(SizeLimitError, match="qslim-budget would take .*use Blender's Decimate modifier instead"):
        check_size(MILLION, "qslim-budget", limit=DEFAULT_MAX_VERTICES, name="big")
