"""Estimates of time and memory before large work, and the mesh size above which Schelling refuses.

Every step of ``features`` and ``predict`` was timed at three sizes of one real mesh (SHREC'07 37 at
6,270, 25,080 and 100,320 vertices, ``benchmarks/limits_costs.py``, which prints the tables below) and
a power law ``seconds = a * (n / 10,000) ** p`` fitted to each.  The measurements ran on the shared
2-core machine while other jobs ran (load average 1 to 3.5; wall time up to 1.5 times the CPU time at
100k) and the fit takes the larger of CPU and wall seconds, so the estimates are on the long side of
what an idle machine takes (at 100,320 vertices all steps took 78 s CPU, 117 s wall).  Memory is the peak resident
memory above the process's own (bpy included in neither), fitted the same way, for the full property
set and for the interim estimate.  Estimates beyond the sizes measured are extrapolations and say so.

:func:`check_size` refuses a mesh above the vertex limit — :data:`DEFAULT_MAX_VERTICES`, or the
``SCHELLING_MAX_VERTICES`` environment variable, or the caller's own (``--max-vertices`` on the command
line, the add-on preference in Blender; 0 means no limit) — and one whose estimated memory exceeds the
machine's, with one line that gives the estimate and says how to go on (decimate first, or raise the
limit).  Nothing runs for an hour without having said so first.
"""

from __future__ import annotations

import os
from dataclasses import dataclass, field

from .mesh import MeshError

__all__ = ["STEPS", "NEEDS", "MEMORY_ALL", "MEMORY_INTERIM", "MEASURED_UP_TO", "DEFAULT_MAX_VERTICES",
           "ENV_MAX_VERTICES", "Estimate", "SizeLimitError", "estimate", "max_vertices", "check_size",
           "physical_memory_mb", "steps_for", "prediction_task"]

#: (seconds at 10,000 vertices, exponent) of each step, from ``benchmarks/limits_costs.py``
STEPS = {
    "check": (0.0272, 1.32),
    "laplacian": (0.0191, 1.31),
    "heat_geodesic": (0.174, 1.79),
    "eigenpairs": (1.04, 1.00),
    "curvature": (0.0491, 1.26),
    "saliency": (0.408, 1.17),
    "up": (0.00122, 1.00),
    "geodesic": (2.39, 1.32),
    "sdf": (0.909, 1.28),
    "hks": (0.00766, 1.24),
    "symmetry": (1.6, 1.00),
    "segmentation": (0.696, 1.00),
    # re-measured 2026-12-24 with the shape columns (core.shape; 1.09 / 4.46 / 19.1 s at the three sizes, on
    # a lightly loaded machine, where the other steps took 0.6-0.7 of the times above)
    "features": (1.78, 1.03),
    # the default model's trees (two members of 400 trees) on every vertex: 0.67-1.0 CPU seconds per 10k
    # vertices on SHREC'07 37, 121 and 200 (the larger figure, on a busy machine); linear in the vertices
    "model": (1.0, 1.00),
    "points": (0.00667, 1.08),
    "interim": (0.166, 1.23),
}
#: (MB at 10,000 vertices, exponent): peak memory of all properties + features + points, and of the interim estimate.
#: With the shape columns (2026-12-24) the peak was 423 / 618 / 1,767 MB at the three sizes: MEMORY_ALL went from
#: 228 to 250 so that the law stays above every measured size but the smallest (where 0.4 GB never matters)
MEMORY_ALL = (250.0, 1.00)
MEMORY_INTERIM = (23.5, 1.00)
#: QSlim (``core.qslim``, the headless decimate's default method) to 10 %: (seconds at 10,000 vertices,
#: exponent) fitted to SHREC'07 9 subdivided to 42,194 and 168,770 vertices (``benchmarks/bench_qslim.py
#: --subdivide 2 3``: 7.1 s and 136 s, the time grows faster than the collapses as valences grow), and its
#: peak memory (0.56 GB and 1.6 GB)
QSLIM_TIME = (0.33, 2.13)
#: time of the budgeted search (``core.qslim.budgeted``, task ``"qslim-budget"``) over one plain QSlim run: 8.2 on
#: average over the 35 SHREC'07 meshes to 10 % with held-out predictions (7.1 QSlim runs, 4 to 10, plus the
#: saliency's blur and the error measurements; 7.4 with the human S_D; ``bench_decimation.py cost``,
#: ``docs/decimation.md``)
BUDGET_FACTOR = 8.2
MEMORY_QSLIM = (96.0, 1.00)
#: the largest mesh the constants were measured on (beyond it, estimates are extrapolated)
MEASURED_UP_TO = 100_320

#: the shared pieces each property provider needs (computed once, by the first that asks)
NEEDS = {
    "geodesic": ("laplacian", "heat_geodesic"),
    "hks": ("laplacian", "eigenpairs"),
    "symmetry": ("laplacian", "eigenpairs"),
    "segmentation": ("laplacian", "heat_geodesic", "sdf"),
}

#: meshes with more vertices are refused unless the limit is raised (200k must work: the issue's size)
DEFAULT_MAX_VERTICES = 300_000
ENV_MAX_VERTICES = "SCHELLING_MAX_VERTICES"


class SizeLimitError(MeshError):
    """A mesh too large for the configured limit or for the machine's memory (one line, with the estimate)."""


@dataclass
class Estimate:
    """Estimated ``seconds`` and peak ``megabytes`` of a task on ``vertices`` vertices."""

    vertices: int
    task: str
    seconds: float
    megabytes: float
    steps: dict = field(default_factory=dict)

    @property
    def extrapolated(self) -> bool:
        return self.vertices > MEASURED_UP_TO

    def describe(self) -> str:
        """e.g. ``about 12 min and 6.1 GB of memory``."""
        text = f"about {_duration(self.seconds)} and {_size(self.megabytes)} of memory"
        return text + (" (extrapolated)" if self.extrapolated else "")


def _duration(s: float) -> str:
    if s < 90:
        return f"{max(s, 1):.0f} s"
    if s < 5400:
        return f"{s / 60:.0f} min"
    return f"{s / 3600:.1f} h"


def _size(mb: float) -> str:
    return f"{mb:.0f} MB" if mb < 1024 else f"{mb / 1024:.1f} GB"


def _law(law, n: int) -> float:
    a, p = law
    return a * (max(n, 1) / 1e4) ** p


def steps_for(task: str, properties=None) -> list:
    """The steps (``STEPS`` keys) a task runs: ``"interim"`` (the interim estimate and points), ``"predict"``
    (properties, feature matrix, the model's trees, points) or ``"features"`` (properties only);
    ``properties``: base property names (default all)."""
    if task == "interim":
        return ["check", "interim", "points"]
    if task in ("qslim", "qslim-budget"):
        return ["qslim"]
    if task not in ("predict", "features"):
        raise ValueError(f"unknown task {task!r} (interim, predict, features, qslim or qslim-budget)")
    from .properties import PROPERTY_NAMES, provider_of

    keys = []
    for name in (PROPERTY_NAMES if properties is None else properties):
        p = provider_of(name)
        for k in NEEDS.get(p.key, ()) + (p.key,):
            if k not in keys:
                keys.append(k)
    order = list(STEPS)
    out = ["check"] + sorted(keys, key=order.index)
    return out + (["features", "model", "points"] if task == "predict" else [])


def prediction_task(model=None) -> tuple:
    """``(task, properties)`` of predicting with ``model``: the given one, else the shipped default, else
    (no model file) the interim estimate — what :func:`estimate` and :func:`check_size` take."""
    from .predict import default_model

    model = model or default_model()
    if model is None:
        return "interim", None
    return "predict", list(getattr(model, "properties", None) or []) or None


def estimate(n_vertices: int, task: str = "predict", properties=None) -> Estimate:
    """Estimated time and peak memory of ``task`` (see :func:`steps_for`) on a mesh of ``n_vertices``."""
    n = int(n_vertices)
    steps = {k: _law(QSLIM_TIME if k == "qslim" else STEPS[k], n) for k in steps_for(task, properties)}
    if task == "qslim-budget":
        steps["qslim"] *= BUDGET_FACTOR
    mem = _law(MEMORY_QSLIM if task.startswith("qslim") else MEMORY_INTERIM if task == "interim" else MEMORY_ALL, n)
    return Estimate(vertices=n, task=task, seconds=sum(steps.values()), megabytes=mem, steps=steps)


def max_vertices(value=None) -> int:
    """The vertex limit: ``value`` if given (an option or preference; 0 = none), else the
    ``SCHELLING_MAX_VERTICES`` environment variable, else :data:`DEFAULT_MAX_VERTICES`."""
    if value is None:
        env = os.environ.get(ENV_MAX_VERTICES, "").strip()
        if env:
            try:
                value = int(env.replace("_", "").replace(",", ""))
            except ValueError:
                raise ValueError(f"{ENV_MAX_VERTICES}={env!r} is not a number of vertices") from None
        else:
            value = DEFAULT_MAX_VERTICES
    value = int(value)
    if value < 0:
        raise ValueError(f"the vertex limit must be 0 (none) or more, got {value}")
    return value


def physical_memory_mb() -> float | None:
    """The machine's physical memory in MB, or None where it cannot be told."""
    try:
        return os.sysconf("SC_PAGE_SIZE") * os.sysconf("SC_PHYS_PAGES") / 2 ** 20
    except (AttributeError, ValueError, OSError):
        pass
    try:  # Windows
        import ctypes

        class _Status(ctypes.Structure):
            _fields_ = [("dwLength", ctypes.c_ulong), ("dwMemoryLoad", ctypes.c_ulong),
                        ("ullTotalPhys", ctypes.c_ulonglong), ("rest", ctypes.c_ulonglong * 6)]

        st = _Status()
        st.dwLength = ctypes.sizeof(_Status)
        if ctypes.windll.kernel32.GlobalMemoryStatusEx(ctypes.byref(st)):
            return st.ullTotalPhys / 2 ** 20
    except (AttributeError, OSError):
        pass
    return None


def check_size(n_vertices: int, task: str = "predict", limit=None, properties=None, name: str = "mesh",
               memory_mb: float | None = -1.0) -> Estimate:
    """The estimate of ``task`` on ``n_vertices``, or :class:`SizeLimitError` when the mesh is above the
    vertex limit (:func:`max_vertices` of ``limit``) or needs more memory than 90 % of the machine's
    (``memory_mb``; default: :func:`physical_memory_mb`, None to skip the test).  A limit of 0 tests
    neither."""
    est = estimate(n_vertices, task, properties)
    lim = max_vertices(limit)
    first = ("use Blender's Decimate modifier instead (Blender: Saliency Decimate, Method Modifier; command line: "
             "run.py decimate --method modifier)" if task.startswith("qslim") else
             "decimate it first (Blender: Saliency Decimate with Strength 0; command line: run.py decimate MESH "
             "--faces N --saliency none --method modifier)")
    way = (f"{first}, or raise the limit (--max-vertices, {ENV_MAX_VERTICES}, or the add-on's "
           "preference Largest mesh; 0 = none)")
    if lim and est.vertices > lim:
        raise SizeLimitError(f"{name}: {est.vertices:,} vertices is above the limit of {lim:,}: {task} would "
                             f"take {est.describe()}; {way}")
    if not lim:
        return est  # no limit: the user takes the risk
    mem = physical_memory_mb() if memory_mb == -1.0 else memory_mb
    if mem and est.megabytes > 0.9 * mem:
        raise SizeLimitError(f"{name}: {est.vertices:,} vertices: {task} would need {_size(est.megabytes)} of "
                             f"memory, the machine has {_size(mem)}; {first} (or set the limit to 0 to try anyway)")
    return est
