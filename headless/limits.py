"""``--max-vertices N`` for the commands that compute on whole meshes (``predict``, ``features``, ``render``),
and what they tell the user about odd or large meshes: one place for ``core.limits`` and ``core.sanity``
on the command line.

Before a mesh is computed on, :func:`check_mesh` refuses it (one line, the estimate and what to do) when
it is above the vertex limit or needs more memory than the machine has, and prints the estimate on
stderr when the work will take longer than :data:`LONG_SECONDS`.  A mesh's oddities (``core.sanity``) go
into its summary record (``warnings``); the batch names the meshes with warnings in one stderr line at the
end (``headless/batch.py``).
"""

from __future__ import annotations

import sys

__all__ = ["LONG_SECONDS", "add_limit_argument", "check_mesh", "task_of"]

#: estimates above this are printed before the work starts
LONG_SECONDS = 60.0


def _count(text: str) -> int:
    import argparse

    try:
        n = int(str(text).replace("_", "").replace(",", ""))
    except ValueError:
        raise argparse.ArgumentTypeError(f"{text!r} is not a number of vertices") from None
    if n < 0:
        raise argparse.ArgumentTypeError("--max-vertices must be 0 (no limit) or more")
    return n


def add_limit_argument(parser) -> None:
    from schelling_addon.core.limits import DEFAULT_MAX_VERTICES, ENV_MAX_VERTICES

    parser.add_argument("--max-vertices", type=_count, metavar="N", default=None,
                        help=f"refuse meshes with more vertices (default {ENV_MAX_VERTICES} or "
                             f"{DEFAULT_MAX_VERTICES:,}; 0: no limit); the refusal gives the time and memory "
                             "estimate")


def task_of(model) -> tuple:
    """``(task, properties)`` of predicting with ``model`` (``core.limits.prediction_task``)."""
    from schelling_addon.core.limits import prediction_task

    return prediction_task(model)


def check_mesh(mesh, args, task: str, properties=None, key: str | None = None):
    """The estimate for ``mesh`` (a core mesh, or its number of vertices with ``key``), or ``SizeLimitError``
    (one line) above the limits; long work is announced on stderr (the progress stream, stdout, is silenced
    while a mesh is processed) unless ``--quiet``."""
    from schelling_addon.core.limits import check_size

    n = mesh if isinstance(mesh, int) else mesh.n_vertices
    key = key or mesh.name
    est = check_size(n, task, getattr(args, "max_vertices", None), properties, name=key)
    if est.seconds > LONG_SECONDS and not getattr(args, "quiet", False):
        print(f"{key}: {n:,} vertices: {task} will take {est.describe()}", file=sys.stderr, flush=True)
    return est
