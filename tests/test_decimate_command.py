"""``decimate``: saliency-guided decimation to PLY with face counts in the summary (issue 8)."""

import json
import subprocess
import sys

import bpy
import numpy as np
import pytest

from conftest import DATA, ROOT
from blends import save_sd_blend
from shapes import icosphere
from headless.cli import main


def ply_header_counts(path):
    """``{element: count}`` from a PLY header: what the file holds (Blender's importer drops duplicate faces)."""
    counts = {}
    with open(path, "rb") as fh:
        for line in fh:
            words = line.decode("ascii").split()
            if words[:1] == ["element"]:
                counts[words[1]] = int(words[2])
            if words[:1] == ["end_header"]:
                return counts
    raise AssertionError(f"{path}: no PLY header")


def read_ply(path):
    """Vertices and face count of a PLY as Blender's importer reads it."""
    bpy.ops.wm.read_factory_settings(use_empty=True)
    bpy.ops.wm.ply_import(filepath=str(path), merge_verts=False)
    obj = [o for o in bpy.data.objects if o.type == "MESH"][0]
    co = np.empty(len(obj.data.vertices) * 3, np.float32)
    obj.data.vertices.foreach_get("co", co)
    return co.reshape(-1, 3), len(obj.data.polygons)


@pytest.fixture(scope="module")
def cap_blend(tmp_path_factory):
    """A sphere whose cap z > 0.5 carries schelling_sd = 1 (0 elsewhere), as a .blend."""
    path = tmp_path_factory.mktemp("cap") / "cap.blend"
    m = icosphere(4)
    save_sd_blend(path, [("ball", m.vertices, m.faces, m.vertices[:, 2] > 0.5)])
    return path


def test_ratio_writes_ply_and_face_counts(tmp_path):
    out = tmp_path / "out"
    p = subprocess.run([sys.executable, str(ROOT / "headless" / "run.py"), "decimate", str(DATA / "9.off"),
                        "--ratio", "0.25", "--out", str(out)], capture_output=True, text=True, timeout=600)
    assert p.returncode == 0, p.stderr
    m = json.loads((out / "decimate-summary.json").read_text())["meshes"][0]
    assert (m["key"], m["vertices"], m["faces_before"]) == ("9", 2639, 5274)
    assert abs(m["faces_after"] / m["faces_before"] - 0.25) < 0.03
    assert m["saliency"] != "none" and m["outputs"] == [str(out / "9.ply")]
    co, faces = read_ply(out / "9.ply")
    assert ply_header_counts(out / "9.ply") == {"vertex": m["vertices_after"], "face": m["faces_after"]}
    assert len(co) == m["vertices_after"] < 2639 and faces <= m["faces_after"]
    from schelling_addon.core.meshio import read_off

    src = read_off(DATA / "9.off")
    assert np.allclose(co.min(axis=0), src.vertices.min(axis=0), atol=0.05 * src.R)  # same place and scale


def test_face_target(tmp_path):
    assert main(["decimate", str(DATA / "ant.ply"), "--faces", "300", "--out", str(tmp_path), "--quiet"]) == 0
    m = json.loads((tmp_path / "decimate-summary.json").read_text())["meshes"][0]
    assert m["faces_before"] == 912 and abs(m["faces_after"] - 300) <= 15
    assert ply_header_counts(tmp_path / "ant.ply")["face"] == m["faces_after"]


def test_saliency_keeps_the_salient_region(cap_blend, tmp_path):
    kept, runs = {}, {}
    for mode, extra in (("attribute", ["--budget", "off"]), ("attribute", []), ("none", [])):
        out = tmp_path / f"{mode}{len(extra)}"
        assert main(["decimate", str(cap_blend), "--ratio", "0.1", "--saliency", mode, "--out", str(out),
                     "--quiet", *extra]) == 0
        m = json.loads((out / "decimate-summary.json").read_text())["meshes"][0]
        assert m["saliency"] == mode and m["strength"] == (0.0 if mode == "none" else m["strength"])
        co, _ = read_ply(out / "cap.ply")
        assert ply_header_counts(out / "cap.ply") == {"vertex": len(co), "face": m["faces_after"]}
        kept[out.name], runs[out.name] = (co[:, 2] > 0.5).mean(), m
    # the cap is 25 % of the sphere's area; guided decimation keeps far more of its vertices there
    assert kept["attribute2"] > 2 * kept["none0"], kept
    # on a sphere every protected vertex costs whole-mesh accuracy: the default budget (15 % over plain
    # QSlim's error) buys less (measured 0.41 of the kept vertices in the cap, against 0.24 plain and 0.57
    # with the fixed mapping), and says what it spent
    assert 1.5 * kept["none0"] < kept["attribute0"] < kept["attribute2"], kept
    assert runs["attribute0"]["whole_ratio"] <= 1.15 and "budget" not in runs["attribute2"]


def test_missing_attribute_and_bad_targets(tmp_path):
    assert main(["decimate", str(DATA / "ant.ply"), "--ratio", "0.5", "--saliency", "attribute",
                 "--out", str(tmp_path), "--quiet"]) == 1
    m = json.loads((tmp_path / "decimate-summary.json").read_text())["meshes"][0]
    assert m["status"] == "failed" and "no 'schelling_sd' attribute" in m["error"]
    assert not (tmp_path / "ant.ply").exists()
    assert main(["decimate", str(DATA / "ant.ply"), "--ratio", "0.5", "--faces", "10", "--out", str(tmp_path)]) == 2
    assert main(["decimate", str(DATA / "ant.ply"), "--out", str(tmp_path)]) == 2  # a target is required
    assert main(["decimate", str(DATA / "ant.ply"), "--ratio", "1.5", "--out", str(tmp_path)]) == 1


def test_budget_is_the_default_and_can_be_turned_off(cap_blend, tmp_path):
    got = {}
    for extra in ([], ["--budget", "0.05"], ["--budget", "off"]):
        out = tmp_path / (extra[-1] if extra else "default")
        assert main(["decimate", str(cap_blend), "--ratio", "0.1", "--saliency", "attribute", "--out", str(out),
                     "--quiet", *extra]) == 0
        got[out.name] = json.loads((out / "decimate-summary.json").read_text())["meshes"][0]
    from headless.commands.decimate import BUDGET_DEFAULT
    from schelling_addon.core.qslim import BUDGET

    assert BUDGET_DEFAULT == BUDGET == got["default"]["budget"] == 0.15  # the help text says the core's default
    assert 0 < got["default"]["whole_ratio"] <= 1.15
    # plain QSlim is one of the runs the search chooses from, by the least weighted error
    assert 0 < got["default"]["weighted_ratio"] <= 1.0 and got["0.05"]["weighted_ratio"] <= 1.0
    assert got["0.05"]["budget"] == 0.05 and got["0.05"]["whole_ratio"] <= 1.05
    # on this cap a smaller budget affords less protection (measured; the search keeps the least weighted error
    # within the budget, so this is not a law for every mesh)
    assert got["0.05"]["floor"] >= got["default"]["floor"]
    assert "budget" not in got["off"] and "floor" not in got["off"]
    for bad in ("-0.1", "many"):
        assert main(["decimate", str(cap_blend), "--ratio", "0.1", "--budget", bad, "--out", str(tmp_path)]) == 2
