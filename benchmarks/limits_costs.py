"""The per-vertex costs behind ``schelling_addon/core/limits.py``: seconds and peak memory of every step of
``features`` and ``predict`` at several mesh sizes, and the power laws fitted to them.

    .venv/bin/python benchmarks/limits_costs.py                 # SHREC'07 37 at 6k, 25k and 100k vertices
    .venv/bin/python benchmarks/limits_costs.py --rounds 0 1    # only the two smaller sizes (faster)
    .venv/bin/python benchmarks/limits_costs.py --check 1000000 # the estimate and refusal at 1M vertices

Each size runs in fresh processes (one for all properties, the feature matrix and the point extraction;
one for the interim estimate alone), so the peak resident memory (``ru_maxrss``, bpy included, minus the
process's memory before the mesh is read) is that size's own.  Shared pieces (Laplacian, heat-method
factorisations, eigenpairs) are timed as steps of their own, so a subset of the properties is
estimated from the steps it needs.  The mesh is SHREC'07 37 (6,270 vertices) with 0, 1 and 2 rounds of
midpoint subdivision (25,080 and 100,320 vertices).  Seconds are the process's CPU seconds of the step
(the fairer figure on a shared machine) and wall seconds; the fit uses the larger of the two, so the
estimates stay on the safe side of an idle machine's wall time on a loaded one.  The script prints the
``STEPS`` table of ``core/limits.py`` at the end.
"""

from __future__ import annotations

import argparse
import json
import resource
import subprocess
import sys
import time
from pathlib import Path

ROOT = Path(__file__).resolve().parent.parent
sys.path.insert(0, str(ROOT))
sys.path.insert(0, str(ROOT / "benchmarks"))

import numpy as np  # noqa: E402

SHREC = ROOT.parent / "shared" / "data" / "shrec07" / "meshes"
BASE = "37"


def _rss_mb() -> float:
    return resource.getrusage(resource.RUSAGE_SELF).ru_maxrss / 1024.0  # KiB on Linux


def _mesh(rounds: int):
    from bench_global_geodesic_sdf_seg import subdivide

    from schelling_addon.core.meshio import read_off

    m = read_off(SHREC / f"{BASE}.off")
    return subdivide(m, rounds) if rounds else m


def _timed(out, name, fn):
    c0, w0 = time.process_time(), time.perf_counter()
    r = fn()
    out[name] = {"cpu": time.process_time() - c0, "wall": time.perf_counter() - w0, "peak_mb": _rss_mb()}
    return r


def child(rounds: int, what: str) -> dict:
    import bpy  # noqa: F401  (mathutils, for the SDF)

    from schelling_addon.core import properties as P
    from schelling_addon.core.features import feature_matrix
    from schelling_addon.core.geodesic import heat_geodesic
    from schelling_addon.core.model import load_default_model
    from schelling_addon.core.predict import interim_distribution
    from schelling_addon.core.sanity import check
    from schelling_addon.core.schelling import greedy_points
    from schelling_addon.core.spectral import shared_eigenpairs

    base = _rss_mb()
    mesh = _mesh(rounds)
    steps = {}
    _timed(steps, "check", lambda: check(mesh))
    if what == "interim":
        sd = _timed(steps, "interim", lambda: interim_distribution(mesh))
        _timed(steps, "points", lambda: greedy_points(mesh, sd, k=14))
    else:
        ctx = P.PropertyContext(mesh)
        _timed(steps, "laplacian", lambda: ctx.laplacian)
        _timed(steps, "heat_geodesic", lambda: heat_geodesic(ctx))
        _timed(steps, "eigenpairs", lambda: shared_eigenpairs(ctx))
        values = {}
        for p in P.PROVIDERS:
            res = _timed(steps, p.key, lambda p=p: p.load()(ctx))
            values.update({k: np.asarray(v, float) for k, v in res.items() if k in p.names})
        X, names = _timed(steps, "features", lambda: feature_matrix(mesh, values))
        model = load_default_model()
        cols = [names.index(n) for n in model.feature_names]
        sd = _timed(steps, "model", lambda: model.predict_features(X[:, cols]))
        _timed(steps, "points", lambda: greedy_points(mesh, sd, k=14))
    return {"vertices": mesh.n_vertices, "base_mb": base, "steps": steps}


def run_child(rounds: int, what: str) -> dict:
    p = subprocess.run([sys.executable, __file__, "--child", str(rounds), what], capture_output=True, text=True)
    if p.returncode != 0:
        raise SystemExit(p.stderr[-3000:])
    return json.loads(p.stdout.strip().splitlines()[-1])


def fit(ns, ys):
    """``(value at 10k, exponent)`` of the power law through the points (least squares in log-log)."""
    x = np.log(np.asarray(ns, float) / 1e4)
    y = np.log(np.maximum(np.asarray(ys, float), 1e-4))
    if len(ns) == 1:
        return float(np.exp(y[0] - x[0])), 1.0
    p, c = np.polyfit(x, y, 1)
    p = float(np.clip(p, 1.0, 2.0))  # no step is cheaper than linear; none we run is worse than quadratic
    c = float(np.mean(y - p * x))
    return float(np.exp(c)), p


def main():
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--rounds", type=int, nargs="+", default=[0, 1, 2], help="subdivision rounds of SHREC 37")
    ap.add_argument("--child", nargs=2, help=argparse.SUPPRESS)
    ap.add_argument("--check", type=int, metavar="N", help="print the estimate and the refusal for N vertices")
    args = ap.parse_args()
    if args.child:
        print(json.dumps(child(int(args.child[0]), args.child[1])))
        return
    if args.check:
        from schelling_addon.core.limits import SizeLimitError, check_size, estimate

        for task in ("interim", "predict", "features"):
            print(f"{task}: {estimate(args.check, task).describe()}")
        try:
            check_size(args.check, "predict", name="mesh")
        except SizeLimitError as exc:
            print(f"refused: {exc}")
        return
    runs = []
    for r in args.rounds:
        full = run_child(r, "all")
        interim = run_child(r, "interim")
        runs.append((full, interim))
        n = full["vertices"]
        print(f"\n{BASE} with {r} subdivision(s): {n:,} vertices "
              f"(peak RSS all {full['steps']['points']['peak_mb'] - full['base_mb']:.0f} MB, "
              f"interim {interim['steps']['points']['peak_mb'] - interim['base_mb']:.0f} MB above the "
              f"{full['base_mb']:.0f} MB before the mesh)")
        print(f"| step | CPU s | wall s | peak RSS MB |\n|---|---:|---:|---:|")
        for src in (full, interim):
            for k, s in src["steps"].items():
                if src is interim and k == "check":
                    continue
                name = k if not (src is interim and k == "points") else "points (interim run)"
                print(f"| {name} | {s['cpu']:.2f} | {s['wall']:.2f} | {s['peak_mb'] - src['base_mb']:.0f} |")
    ns = [f["vertices"] for f, _ in runs]
    print("\nSTEPS = {  # (seconds at 10k vertices, exponent): max(CPU, wall) fitted over "
          + ", ".join(f"{n:,}" for n in ns) + " vertices")
    names = list(runs[0][0]["steps"]) + ["interim"]
    for name in names:
        src = [(i if name == "interim" else f) for f, i in runs]
        ys = [max(s["steps"][name]["cpu"], s["steps"][name]["wall"]) for s in src]
        a, p = fit(ns, ys)
        print(f"    {name!r}: ({a:.3g}, {p:.2f}),")
    print("}")
    for label, idx in (("MEMORY_ALL", 0), ("MEMORY_INTERIM", 1)):
        ys = [r[idx]["steps"]["points"]["peak_mb"] - r[idx]["base_mb"] for r in runs]
        a, p = fit(ns, ys)
        print(f"{label} = ({a:.3g}, {p:.2f})  # MB above the process's own at 10k vertices, exponent")


if __name__ == "__main__":
    main()
