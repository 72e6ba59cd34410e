"""QSlim's speed and memory at scale (docs/decimation.md, *Speed of QSlim*).

SHREC'07 mesh 9 (2,639 vertices), midpoint-subdivided ``--subdivide`` times (each time x4 faces: 2 ->
42k vertices, 3 -> 169k), its human S_D carried to the new vertices (the mean of the edge's ends), the
shipped QSlim mapping (``core.qslim.saliency_weights``), decimated to ``--ratio`` of the faces:

    .venv/bin/python benchmarks/bench_qslim.py --subdivide 2 3 [--ratio 0.1]

prints the seconds for the weights (the spread's factorisation), the set-up, the collapses, the
collapses per second and the peak memory of the process.
"""

from __future__ import annotations

import argparse
import resource
import sys
import time
from pathlib import Path

ROOT = Path(__file__).resolve().parent.parent
sys.path.insert(0, str(ROOT))

import numpy as np  # noqa: E402

from schelling_addon.core import qslim as cq  # noqa: E402
from schelling_addon.core.mesh import Mesh  # noqa: E402
from schelling_addon.core.meshio import read_off, read_val  # noqa: E402

SHREC = ROOT.parent / "shared" / "data" / "shrec07"


def subdivide(v, f, values):
    """One midpoint subdivision: each triangle into four; per-vertex ``values`` averaged onto the midpoints."""
    e = np.sort(np.concatenate([f[:, [0, 1]], f[:, [1, 2]], f[:, [2, 0]]]), axis=1)
    edges, inv = np.unique(e, axis=0, return_inverse=True)
    mid = len(v) + inv.ravel().reshape(3, -1).T  # per face: the midpoints of edges 01, 12, 20
    a, b, c = f.T
    ab, bc, ca = mid.T
    faces = np.concatenate([np.stack(t, axis=1) for t in ((a, ab, ca), (ab, b, bc), (ca, bc, c), (ab, bc, ca))])
    return (np.concatenate([v, (v[edges[:, 0]] + v[edges[:, 1]]) / 2]), faces,
            np.concatenate([values, (values[edges[:, 0]] + values[edges[:, 1]]) / 2]))


def main(argv=None):
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--subdivide", nargs="+", type=int, default=[2])
    ap.add_argument("--ratio", type=float, default=0.1)
    args = ap.parse_args(argv)
    base = read_off(SHREC / "meshes" / "9.off")
    sd0 = np.asarray(read_val(SHREC / "distributions" / "9.val"), dtype=np.float64)
    for times in args.subdivide:
        v, f, sd = base.vertices, base.faces, sd0
        for _ in range(times):
            v, f, sd = subdivide(v, f, sd)
        mesh = Mesh(v, f, name=f"9x{times}")
        t0 = time.perf_counter()
        w = cq.saliency_weights(mesh, sd)
        t1 = time.perf_counter()
        q = cq.QSlim(v, f, w)
        t2 = time.perf_counter()
        (V, F), = q.run([int(args.ratio * len(f))])
        t3 = time.perf_counter()
        print(f"{mesh.name}: {len(v)} vertices, {len(f)} faces -> {len(F)}: weights {t1 - t0:.1f} s, set-up "
              f"{t2 - t1:.1f} s, collapses {t3 - t2:.1f} s ({q.collapses} collapses, {q.collapses / (t3 - t2):.0f}/s); "
              f"peak memory {resource.getrusage(resource.RUSAGE_SELF).ru_maxrss / 1e6:.2f} GB", flush=True)


if __name__ == "__main__":
    main()
