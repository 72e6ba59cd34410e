"""The shape columns (``core.shape``): the sampling error of Protrusion, and the cost of all five columns.

Protrusion's surface mean over the ball is taken over ``PROTRUSION_SAMPLES`` (4,000) area-drawn vertices
on meshes with more vertices than that.  The exact discrete definition uses every vertex, weighted by its
area.  On the real meshes named (default: the three largest SHREC'07 meshes of our data, 11.5k-15k
vertices) this prints, per radius, the sampled value's error against the exact one: the median and the 90th
percentile of |sampled − exact| over the spread (standard deviation) of the exact values, and the Pearson
and rank correlation of the two, and the seconds of all five columns.  Then the seconds of ``shape_values`` (all five columns) on SHREC 37
midpoint-subdivided to about 100k and 400k vertices, with the peak memory of the process.

    .venv/bin/python benchmarks/bench_shape.py [--meshes 293 327 337] [--rounds 2 3]
"""

from __future__ import annotations

import argparse
import resource
import sys
import time
from pathlib import Path

ROOT = Path(__file__).resolve().parent.parent
sys.path.insert(0, str(ROOT))
sys.path.insert(0, str(ROOT / "benchmarks"))
SHREC = ROOT.parent / "shared" / "data" / "shrec07" / "meshes"

import numpy as np  # noqa: E402


def main(argv=None) -> int:
    from scipy.stats import spearmanr

    from schelling_addon.core.meshio import read_off
    from schelling_addon.core.shape import PROTRUSION_RADII, _samples, protrusion, shape_values

    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--meshes", nargs="+", default=["293", "327", "337"])
    ap.add_argument("--rounds", nargs="+", type=int, default=[2, 3], help="subdivisions of SHREC 37 to time")
    args = ap.parse_args(argv)
    print("Protrusion, 4,000 samples against every vertex weighted by area "
          "(|error| / std of the exact values: median, 90th percentile; Pearson; rank correlation)")
    for key in args.meshes:
        mesh = read_off(SHREC / f"{key}.off")
        every = (np.arange(mesh.n_vertices), mesh.vertex_areas)
        drawn = _samples(mesh, 4000, 0)
        for r in PROTRUSION_RADII:
            exact = protrusion(mesh, r, surface=every)
            got = protrusion(mesh, r, surface=drawn)
            err = np.abs(got - exact) / exact.std()
            print(f"  mesh {key:>4} ({mesh.n_vertices:,} vertices) r = {r:<4g}R: {np.median(err):.3f} "
                  f"{np.percentile(err, 90):.3f}  Pearson {np.corrcoef(got, exact)[0, 1]:.4f}  "
                  f"rank {spearmanr(got, exact)[0]:.4f}", flush=True)
        t0 = time.perf_counter()
        shape_values(mesh)
        print(f"  shape_values (all five columns) on mesh {key}: {time.perf_counter() - t0:.2f} s", flush=True)
    from bench_global_geodesic_sdf_seg import subdivide

    base = read_off(SHREC / "37.off")
    for rounds in args.rounds:
        mesh = subdivide(base, rounds)
        t0 = time.perf_counter()
        shape_values(mesh)
        print(f"shape_values on SHREC 37 x{4 ** rounds} ({mesh.n_vertices:,} vertices): "
              f"{time.perf_counter() - t0:.1f} s, peak memory {resource.getrusage(resource.RUSAGE_SELF).ru_maxrss / 1024:.0f} MB",
              flush=True)
    return 0


if __name__ == "__main__":
    sys.exit(main())
