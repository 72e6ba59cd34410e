"""Render the README's picture: the predicted Schelling distribution of a SHREC'07 human.

    .venv/bin/python tools/readme_picture.py [--out docs/images/predict_human.png]

Runs the same code as ``headless/run.py predict`` on ``tests/data/9.off`` and renders the heat map with
Workbench from three directions into one PNG.  The human Schelling distribution of the same mesh (the
published data, ``tests/data/9.val``) is rendered alongside for comparison.
"""

from __future__ import annotations

import argparse
import sys
import tempfile
from pathlib import Path

ROOT = Path(__file__).resolve().parent.parent
sys.path.insert(0, str(ROOT))


def main(argv=None) -> int:
    ap = argparse.ArgumentParser()
    ap.add_argument("--out", default=str(ROOT / "docs" / "images" / "predict_human.png"))
    ap.add_argument("--mesh", default=str(ROOT / "tests" / "data" / "9.off"))
    ap.add_argument("--human", default=str(ROOT / "tests" / "data" / "9.val"))
    ap.add_argument("--size", type=int, default=300)
    args = ap.parse_args(argv)

    import bpy

    from schelling_addon import attributes
    from schelling_addon.core.meshio import read_val
    from schelling_addon.core.predict import predict_mesh
    from schelling_addon.importers import import_mesh_file
    from schelling_addon.render import contact_sheet, render_views

    views = ("front", "three_quarter", "back")
    tiles = []
    with tempfile.TemporaryDirectory() as tmp:
        for label in ("predicted", "human"):
            bpy.ops.wm.read_factory_settings(use_empty=True)
            im = import_mesh_file(args.mesh)[0]
            values = (predict_mesh(im.mesh).distribution if label == "predicted"
                      else read_val(args.human, im.mesh.n_vertices))
            # one scale for both: human peaks are near 0.5 (fraction of people), a prediction's lower
            vmax = 0.5
            attributes.write_values(im.obj, values)
            attributes.write_color(im.obj.data, values, vmax=vmax)
            tiles += render_views(Path(tmp) / f"{label}_{{view}}.png", views=views, size=(args.size, args.size))
        contact_sheet(tiles, args.out, columns=len(views))
    print(f"wrote {args.out}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
