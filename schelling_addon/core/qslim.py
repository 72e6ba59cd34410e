"""QSlim (Garland and Heckbert 1997) with per-vertex quadric scaling: the paper's saliency-guided simplification.

Section 9 and Figure 11 of the paper: "quadric errors used by QSlim were scaled by S_D^2".  Each vertex
starts with the area-weighted sum of the plane quadrics ``K_p = p p^T`` of its faces (Garland and
Heckbert's area weighting, so the error does not depend on how finely a region was meshed), multiplied
here by a per-vertex ``weight`` (:func:`paper_weights`: ``floor + (1 - floor) * (S_D / max S_D)^2``); a
collapse ``(a, b) -> x`` costs ``[x 1] (Q_a + Q_b) [x 1]^T`` at the optimal ``x`` (or the best of the two
ends and the midpoint when the 3x3 system is singular), and the survivor keeps ``Q_a + Q_b`` - so the
weights travel with the quadrics, as in QSlim.  Boundary edges get Garland and Heckbert's perpendicular
constraint planes.  A collapse is refused when it breaks the link condition (the mesh stays manifold) or
flips a face normal.

The literal ``S_D^2`` (``floor = 0``) gives zero quadrics wherever nobody clicked; those regions then
collapse at no cost and to arbitrary places, so :func:`paper_weights` keeps a floor (0.01 by default:
the salient peak weighs 100 times the rest, the range MeshLab's own quality weighting uses).

The budgeted search (:func:`budgeted`, the default of the headless ``decimate`` and of *Method → QSlim*)
runs QSlim several times per target: plain once, then with the floor of the weights walked along
``FLOOR_LADDER`` until the whole-mesh error would exceed ``1 + budget`` times plain QSlim's.  A fixed
mapping spends the whole-mesh budget unevenly (on the SHREC'07 meshes its whole-mesh error ranges from
0.74 to 2.06 times plain QSlim's); the search spends it all on every mesh, which is what brings the
salient-region error with a predicted S_D to about issue 9's 30 % (``docs/decimation.md``).

Speed, honestly: the greedy loop is Python (a heap of candidate collapses, sets of faces per vertex,
positions and faces in lists), with each edge's 3x3 solve and each flip check in plain floats, and numpy
batches only around vertices of high valence.  Measured on the shared 2-core machine
(``docs/decimation.md``, *Speed of QSlim*): 1.2-1.3 s per SHREC'07 mesh for all three targets of
``benchmarks/bench_decimation.py compare`` (6 s at most); mesh 9 subdivided to 42k vertices, to 10 %, in
7 s (15 s before this loop was rewritten), to 169k vertices in 136 s and 1.6 GB - so 200k vertices take a
few minutes.  Blender's and MeshLab's C implementations are much faster; the modifier path
(``schelling_addon.decimation.decimate_object``) stays for that.
"""

from __future__ import annotations

import heapq

import numpy as np

__all__ = ["PAPER_FLOOR", "SPREAD", "SPREAD_GAMMA", "SPREAD_FLOOR", "paper_weights", "saliency_weights",
           "vertex_quadrics", "QSlim", "simplify", "BUDGET", "FLOOR_LADDER", "REFINE", "PATIENCE",
           "SELECT", "NOISE_FLOOR",
           "floor_weights", "budgeted"]

PAPER_FLOOR = 0.01  #: weight where S_D is 0: the peak then weighs 100 times the rest (see the module docstring)
#: QSlim's own tuned mapping (``benchmarks/bench_decimation.py tune --tool qslim``, see :func:`saliency_weights`)
SPREAD, SPREAD_GAMMA, SPREAD_FLOOR = 0.03, 2.0, 0.02
#: the budgeted search (:func:`budgeted`): the whole-mesh error may rise this much above plain QSlim's at the
#: same face count (issue 9's bound), and the floors it walks, weakest first (1.0 is plain QSlim)
BUDGET = 0.15
FLOOR_LADDER = (1.0, 0.2, 0.1, 0.05, 0.02, 0.01, 0.005, 0.002, 0.001, 0.0005, 0.0002, 0.0001)
REFINE = 1  #: bisections of the budgeted search after the ladder walk
PATIENCE = 1  #: floors over the budget the stronger walk goes on past
SELECT = "weighted"  #: which run within the budget is kept: the least saliency-weighted error
#: errors below this many R are floating-point noise (a flat part decimates with errors of 1e-7 R)
NOISE_FLOOR = 1e-5
BOUNDARY_WEIGHT = 100.0  #: weight of the boundary constraint planes (Garland and Heckbert section 5)
_SINGULAR = 1e-10  #: relative determinant below which the optimal position is not trusted
#: above this many edges to re-cost, or faces to check, a collapse uses numpy's batch instead of plain Python
#: (the break-even points measured with cProfile: about 12 us per edge or 2.6 us per face in Python against
#: 340 us or 165 us per numpy batch)
_BATCH_EDGES, _BATCH_FACES = 28, 64
PROGRESS_EVERY = 2000  #: collapses between two progress calls (about a second)


def paper_weights(saliency, floor: float = PAPER_FLOOR) -> np.ndarray:
    """Quadric scales ``floor + (1 - floor) * (s / max s)^2`` from a Schelling distribution (section 9).

    Non-finite or negative values count as 0; an all-zero distribution gives weight 1 everywhere
    (plain QSlim).  Raises ``ValueError`` unless ``0 <= floor <= 1``.
    """
    if not 0.0 <= floor <= 1.0:
        raise ValueError(f"floor must be in [0, 1], got {floor}")
    s = np.asarray(saliency, dtype=np.float64).ravel()
    s = np.clip(np.where(np.isfinite(s), s, 0.0), 0.0, None)
    top = s.max() if len(s) else 0.0
    if not top > 0:
        return np.ones_like(s)
    return floor + (1.0 - floor) * (s / top) ** 2


def saliency_weights(mesh, saliency, spread: float = SPREAD, gamma: float = SPREAD_GAMMA,
                     floor: float = SPREAD_FLOOR, strength: float = 1.0) -> np.ndarray:
    """Quadric scales ``floor + (1 - floor) * s^gamma``, ``s`` the saliency spread over ``spread * R``.

    ``s = core.decimation.spread_saliency(mesh, saliency, spread)`` (a geodesic blur, relative to its
    maximum): the neighbourhoods people look at are protected, not only the peaks of ``S_D``.  The
    defaults are QSlim's tuned mapping (``docs/decimation.md``).  ``strength`` in [0, 1] blends towards
    plain QSlim (0: every weight 1).  Raises ``ValueError`` unless ``0 <= floor <= 1``, ``gamma > 0`` and
    ``0 <= strength <= 1``.
    """
    from .decimation import spread_saliency

    if not 0.0 <= floor <= 1.0:
        raise ValueError(f"floor must be in [0, 1], got {floor}")
    if not gamma > 0:
        raise ValueError(f"gamma must be positive, got {gamma}")
    if not 0.0 <= strength <= 1.0:
        raise ValueError(f"strength must be in [0, 1], got {strength}")
    w = floor + (1.0 - floor) * spread_saliency(mesh, saliency, spread) ** gamma
    return 1.0 - strength * (1.0 - w)


def floor_weights(mesh, saliency, spread: float | None = None, gamma: float | None = None,
                  strength: float = 1.0):
    """``weights_of(floor)``: :func:`saliency_weights` for any floor, the saliency spread once (for
    :func:`budgeted`).  ``spread`` and ``gamma`` default to the shipped mapping's; same errors."""
    from .decimation import spread_saliency

    spread = SPREAD if spread is None else spread
    gamma = SPREAD_GAMMA if gamma is None else gamma
    saliency_weights(mesh, np.zeros(mesh.n_vertices), spread, gamma, SPREAD_FLOOR, strength)  # checks the options
    s = spread_saliency(mesh, saliency, spread) ** gamma

    def weights_of(floor):
        if not 0.0 <= floor <= 1.0:
            raise ValueError(f"floor must be in [0, 1], got {floor}")
        return 1.0 - strength * (1.0 - (floor + (1.0 - floor) * s))

    return weights_of


def _plane_quadrics(normals, offsets, weights):
    """(k, 4, 4) ``w p p^T`` for planes ``n . x + d = 0``."""
    p = np.concatenate([normals, offsets[:, None]], axis=1)
    return weights[:, None, None] * p[:, :, None] * p[:, None, :]


def vertex_quadrics(vertices, faces, boundary_weight: float = BOUNDARY_WEIGHT) -> np.ndarray:
    """(n, 4, 4) area-weighted fundamental error quadrics per vertex, with boundary constraint planes."""
    v = np.asarray(vertices, dtype=np.float64)
    f = np.asarray(faces, dtype=np.int64)
    cross = np.cross(v[f[:, 1]] - v[f[:, 0]], v[f[:, 2]] - v[f[:, 0]])
    norm = np.linalg.norm(cross, axis=1)
    ok = norm > 0
    n = np.zeros_like(cross)
    n[ok] = cross[ok] / norm[ok, None]
    d = -np.einsum("ij,ij->i", n, v[f[:, 0]])
    kf = _plane_quadrics(n, d, 0.5 * norm)
    Q = np.zeros((len(v), 4, 4))
    for k in range(3):
        np.add.at(Q, f[:, k], kf)
    # boundary edges: a plane through the edge, perpendicular to its face, weighted by length^2
    he = np.concatenate([f[:, [0, 1]], f[:, [1, 2]], f[:, [2, 0]]])
    owner = np.tile(np.arange(len(f)), 3)
    key = np.sort(he, axis=1)
    _, inv, count = np.unique(key, axis=0, return_inverse=True, return_counts=True)
    lone = count[inv.ravel()] == 1
    if lone.any() and boundary_weight > 0:
        a, b = he[lone, 0], he[lone, 1]
        e = v[b] - v[a]
        pn = np.cross(e, n[owner[lone]])
        pl = np.linalg.norm(pn, axis=1)
        good = pl > 0
        pn = pn[good] / pl[good, None]
        a, b, e = a[good], b[good], e[good]
        kb = _plane_quadrics(pn, -np.einsum("ij,ij->i", pn, v[a]), boundary_weight * np.einsum("ij,ij->i", e, e))
        np.add.at(Q, a, kb)
        np.add.at(Q, b, kb)
    return Q


def _cross(u, v):
    """Row-wise cross product without ``np.cross``'s per-call overhead (the loop calls it for a few rows)."""
    return np.stack([u[:, 1] * v[:, 2] - u[:, 2] * v[:, 1], u[:, 2] * v[:, 0] - u[:, 0] * v[:, 2],
                     u[:, 0] * v[:, 1] - u[:, 1] * v[:, 0]], axis=1)


def _evaluate(Q, x):
    """``[x 1] Q [x 1]^T`` for (k, 4, 4) quadrics and (k, 3) points."""
    h = np.concatenate([x, np.ones((len(x), 1))], axis=1)
    return np.einsum("ki,kij,kj->k", h, Q, h)


def _optimal(Q, pa, pb):
    """Optimal positions and costs for merged quadrics ``Q`` (k, 4, 4) of edges with ends ``pa``, ``pb``."""
    A, b = Q[:, :3, :3], Q[:, :3, 3]
    # the adjugate solves the few small systems faster than LAPACK's per-call set-up
    c0, c1, c2 = _cross(A[:, 1], A[:, 2]), _cross(A[:, 2], A[:, 0]), _cross(A[:, 0], A[:, 1])
    det = np.einsum("ij,ij->i", A[:, 0], c0)
    scale = np.einsum("kii->k", A) ** 3 + 1e-300
    solvable = np.abs(det) > _SINGULAR * scale
    x = (pa + pb) / 2.0
    if solvable.any():
        adj = np.stack([c0, c1, c2], axis=2)[solvable]  # A^-1 = adj / det (A symmetric)
        x[solvable] = -np.einsum("kij,kj->ki", adj, b[solvable]) / det[solvable, None]
    cost = _evaluate(Q, x)
    # singular systems (flat or straight regions): the best of the two ends and the midpoint
    for cand in (pa, pb):
        c = _evaluate(Q, cand)
        better = ~solvable & (c < cost)
        x[better], cost[better] = cand[better], c[better]
    return x, np.maximum(cost, 0.0)


def _optimal_one(Q, pa, pb):
    """:func:`_optimal` for one edge, in plain Python floats: ``Q`` a 4x4 nested list, ``pa``/``pb`` 3-lists.

    The greedy loop re-costs a few edges per collapse; numpy's per-call overhead on such tiny arrays costs
    more than the arithmetic, so this is the same solve (the adjugate, the same singularity test, the
    same fall-backs) written out.
    """
    (a00, a01, a02, b0), (_, a11, a12, b1), (_, _, a22, b2), (_, _, _, d) = Q

    def cost_at(x, y, z):
        return (a00 * x * x + a11 * y * y + a22 * z * z + 2.0 * (a01 * x * y + a02 * x * z + a12 * y * z)
                + 2.0 * (b0 * x + b1 * y + b2 * z) + d)

    c00, c01, c02 = a11 * a22 - a12 * a12, a02 * a12 - a01 * a22, a01 * a12 - a02 * a11
    det = a00 * c00 + a01 * c01 + a02 * c02
    if abs(det) > _SINGULAR * ((a00 + a11 + a22) ** 3 + 1e-300):
        c11, c12, c22 = a00 * a22 - a02 * a02, a01 * a02 - a00 * a12, a00 * a11 - a01 * a01
        x = [-(c00 * b0 + c01 * b1 + c02 * b2) / det, -(c01 * b0 + c11 * b1 + c12 * b2) / det,
             -(c02 * b0 + c12 * b1 + c22 * b2) / det]
        cost = cost_at(*x)
    else:  # singular (flat or straight regions): the best of the midpoint and the two ends
        x = [(pa[0] + pb[0]) / 2.0, (pa[1] + pb[1]) / 2.0, (pa[2] + pb[2]) / 2.0]
        cost = cost_at(*x)
        for cand in (pa, pb):
            c = cost_at(*cand)
            if c < cost:
                x, cost = list(cand), c
    return x, max(cost, 0.0)


class QSlim:
    """Greedy quadric edge collapse on a triangle mesh, optionally with per-vertex quadric weights.

    ``QSlim(vertices, faces, weights=None).run(targets)`` returns, for each face target (any order),
    ``(vertices, faces)`` of the mesh when it first has at most that many faces - one pass gives all
    targets.  It stops early (returning what it reached) when no valid collapse is left.  The loop keeps
    positions, faces and stamps in Python lists (per-collapse work touches a handful of them), with
    numpy copies of positions and faces for the few vertices of high valence.
    """

    def __init__(self, vertices, faces, weights=None, boundary_weight: float = BOUNDARY_WEIGHT):
        v = np.array(vertices, dtype=np.float64)
        f = np.array(faces, dtype=np.int64)
        if v.ndim != 2 or v.shape[1] != 3 or f.ndim != 2 or f.shape[1] != 3:
            raise ValueError("QSlim needs (n, 3) vertices and (m, 3) triangles")
        if len(f) and (f.min() < 0 or f.max() >= len(v)):
            raise ValueError("a face refers to a vertex that does not exist")
        self.V, self.F = v.copy(), f.copy()
        self.Q = vertex_quadrics(v, f, boundary_weight)
        if weights is not None:
            w = np.asarray(weights, dtype=np.float64).ravel()
            if len(w) != len(v) or not np.all(np.isfinite(w)) or np.any(w < 0):
                raise ValueError(f"need {len(v)} finite non-negative weights, got {len(w)}")
            self.Q *= w[:, None, None]
        self.Vl, self.Fl = v.tolist(), f.tolist()
        self.face_alive = np.ones(len(f), dtype=bool)
        alive = np.zeros(len(v), dtype=bool)
        alive[np.unique(f)] = True
        self.alive = alive.tolist()
        self.stamp = [0] * len(v)
        self.vf = [set() for _ in range(len(v))]
        for i, tri in enumerate(self.Fl):
            for x in tri:
                self.vf[x].add(i)
        self.n_faces = len(f)
        self.collapses = 0
        e = np.unique(np.sort(np.concatenate([f[:, [0, 1]], f[:, [1, 2]], f[:, [2, 0]]]), axis=1), axis=0)
        a, b = e[:, 0], e[:, 1]
        x, cost = _optimal(self.Q[a] + self.Q[b], v[a], v[b]) if len(e) else (np.zeros((0, 3)), np.zeros(0))
        zeros = [0] * len(e)
        self.heap = list(zip(cost.tolist(), a.tolist(), b.tolist(), zeros, zeros, x.tolist()))
        heapq.heapify(self.heap)

    def _push_around(self, a, nb):
        """Re-cost the edges from ``a`` to each of ``nb`` (a list)."""
        if not nb:
            return
        pa, sa, V, stamp, heap = self.Vl[a], self.stamp[a], self.Vl, self.stamp, self.heap
        if len(nb) > _BATCH_EDGES:  # a high-valence vertex (flat fans): numpy's batch wins
            x, cost = _optimal(self.Q[a] + self.Q[nb], np.tile(pa, (len(nb), 1)), self.V[nb])
            for c, j, xj in zip(cost.tolist(), nb, x.tolist()):
                heapq.heappush(heap, (c, a, j, sa, stamp[j], xj))
            return
        for Q, j in zip((self.Q[a] + self.Q[nb]).tolist(), nb):
            x, cost = _optimal_one(Q, pa, V[j])
            heapq.heappush(heap, (cost, a, j, sa, stamp[j], x))

    def _neighbours(self, i):
        F = self.Fl
        out = set()
        for f in self.vf[i]:
            out.update(F[f])
        out.discard(i)
        return out

    def _flips(self, a, b, x):
        """Whether moving ``a`` and ``b`` to ``x`` flips (or degenerates) a face that survives."""
        V, F = self.Vl, self.Fl
        moving = self.vf[a] ^ self.vf[b]
        if len(moving) > _BATCH_FACES:  # numpy's batch wins
            tri = self.F[list(moving)]
            p = self.V[tri]
            before = _cross(p[:, 1] - p[:, 0], p[:, 2] - p[:, 0])
            q = p.copy()
            q[(tri == a) | (tri == b)] = x
            after = _cross(q[:, 1] - q[:, 0], q[:, 2] - q[:, 0])
            return bool(np.any(np.einsum("ij,ij->i", before, after) <= 1e-12 * np.einsum("ij,ij->i", before, before)))
        for f in moving:
            (p0, p1, p2) = (V[i] for i in F[f])
            (q0, q1, q2) = (x if i == a or i == b else V[i] for i in F[f])
            u0, u1, u2 = p1[0] - p0[0], p1[1] - p0[1], p1[2] - p0[2]
            w0, w1, w2 = p2[0] - p0[0], p2[1] - p0[1], p2[2] - p0[2]
            n0, n1, n2 = u1 * w2 - u2 * w1, u2 * w0 - u0 * w2, u0 * w1 - u1 * w0
            u0, u1, u2 = q1[0] - q0[0], q1[1] - q0[1], q1[2] - q0[2]
            w0, w1, w2 = q2[0] - q0[0], q2[1] - q0[1], q2[2] - q0[2]
            m0, m1, m2 = u1 * w2 - u2 * w1, u2 * w0 - u0 * w2, u0 * w1 - u1 * w0
            if n0 * m0 + n1 * m1 + n2 * m2 <= 1e-12 * (n0 * n0 + n1 * n1 + n2 * n2):
                return True
        return False

    def _collapse(self, a, b, x):
        F, vf = self.Fl, self.vf
        shared = vf[a] & vf[b]
        for f in shared:
            self.face_alive[f] = False
            for u in F[f]:
                vf[u].discard(f)
        moved = vf[b]
        for f in moved:
            F[f] = [a if u == b else u for u in F[f]]
        if moved:  # the numpy copies serve the batched steps of high-valence vertices
            rows = list(moved)
            self.F[rows] = [F[f] for f in rows]
        vf[a].update(moved)
        vf[b] = set()
        self.alive[b] = False
        self.Vl[a] = x
        self.V[a] = x
        self.Q[a] += self.Q[b]
        self.stamp[a] += 1
        self.n_faces -= len(shared)
        self.collapses += 1
        self._push_around(a, list(self._neighbours(a)))

    def _snapshot(self, with_indices=False):
        keep = np.asarray(self.Fl, dtype=np.int64).reshape(-1, 3)[self.face_alive]
        used, inv = np.unique(keep, return_inverse=True)
        shot = (np.asarray([self.Vl[i] for i in used.tolist()], dtype=np.float64).reshape(-1, 3),
                inv.reshape(-1, 3))
        return shot + (used,) if with_indices else shot

    def run(self, targets, progress=None, with_indices=False):
        """Collapse down to each of ``targets`` (face counts); returns ``[(vertices, faces), ...]`` in their order.

        ``with_indices``: ``(vertices, faces, original)`` instead, ``original[i]`` the input vertex that
        the output vertex ``i`` is (moved) - per-vertex data carries over through it.  ``progress(fraction)``
        is called every ``PROGRESS_EVERY`` collapses with the fraction of the way to the smallest target.
        """
        order = sorted(set(int(t) for t in targets), reverse=True)
        shots = {}
        start, total = self.n_faces, max(self.n_faces - min(order, default=self.n_faces), 1)
        report = self.collapses
        alive, stamp, vf, heap = self.alive, self.stamp, self.vf, self.heap
        for t in order:
            while self.n_faces > t and heap:
                if progress is not None and self.collapses >= report:
                    progress(min(1.0, (start - self.n_faces) / total))
                    report = self.collapses + PROGRESS_EVERY
                cost, a, b, sa, sb, x = heapq.heappop(heap)
                if not (alive[a] and alive[b]) or stamp[a] != sa or stamp[b] != sb:
                    continue  # stale: an end moved or vanished since this entry was made
                shared = len(vf[a] & vf[b])
                if shared == 0:
                    continue  # no longer an edge
                if len(self._neighbours(a) & self._neighbours(b)) != shared:
                    continue  # link condition: the collapse would pinch the surface
                if self._flips(a, b, x):
                    continue
                self._collapse(a, b, x)
            shots[t] = self._snapshot(with_indices)
        return [shots[int(t)] for t in targets]


def simplify(vertices, faces, targets, weights=None):
    """QSlim to each face target in one pass; ``weights`` scale the vertex quadrics (see :func:`paper_weights`)."""
    return QSlim(vertices, faces, weights).run(targets)


def budgeted(vertices, faces, targets, weights_of, budget: float = BUDGET, start: float = SPREAD_FLOOR,
             ladder=FLOOR_LADDER, refine: int = REFINE, patience: int = PATIENCE, select: str = SELECT,
             progress=None, with_indices=False, on_run=None):
    """The saliency weighting that keeps the salient parts best while the whole-mesh error stays within
    ``budget`` of plain QSlim's.

    ``weights_of(floor)`` gives the quadric weights for a floor (for example ``floor + (1 - floor) s^gamma``
    of the spread saliency ``s``).  Plain QSlim runs once to each of ``targets``: its error ``e0`` is the
    mean distance from the input vertices to its result (exact point-to-triangle distances,
    ``core.decimation.surface_distances``).  Then, per target, the search starts at floor ``start`` and
    walks ``ladder``: towards smaller floors (stronger protection) while the error ``e`` stays within
    ``e <= (1 + budget) e0``, going on past ``patience`` floors over it (the error is not monotone in the
    floor: a stronger floor can be within again); towards larger floors (weaker) until it is within;
    floor 1 is plain QSlim itself.  Then ``refine`` bisections: a run halfway (geometrically) between the
    strongest floor within and the nearest stronger floor over the budget.  Both errors are floored at
    ``NOISE_FLOOR`` R (R = sqrt of the surface area).

    Of the runs within the budget (plain QSlim among them) the search keeps, with ``select="weighted"``,
    the one with the smallest saliency-weighted error: the mean distance weighted by ``weights_of(0)``
    (the mapping at full contrast, ``s^gamma`` for strength 1) - what the weighting is for; with
    ``"strongest"``, the one with the smallest floor.  Measured on the 35 SHREC'07 meshes
    (``docs/decimation.md``, same machine, same held-out predictions): ``"weighted"`` with ``patience=1``
    against ``"strongest"`` with ``patience=0`` (the previous search) gives mean salient-region ratios of
    0.678 / 0.707 / 0.673 against 0.679 / 0.708 / 0.693 at 10 / 5 / 2 % with the predicted S_D, and 0.602
    / 0.622 / 0.595 against 0.602 / 0.625 / 0.606 with the human S_D, whole-mesh ratios equal or lower,
    for one QSlim run more per mesh (9.2 against 8.2 for the three targets together).

    Each step is one QSlim run for every target still walking that way, so a search to one target costs
    four to ten runs, about eight times the time of one (``bench_decimation.py cost``: 7.1 runs and 8.2
    times on average with the held-out predictions to 10 %).  Why: a fixed mapping spends the budget
    unevenly - protection that is cheap on one mesh is ruinous on another - while per mesh this keeps the
    bound that issue 9 sets on average, and spends it.

    Returns ``(results, info)``: the results as :meth:`QSlim.run` gives them, in the order of
    ``targets``, and per target ``dict(floor, whole_ratio, weighted_ratio, runs)`` (``whole_ratio`` = e /
    e0 of the result kept, ``weighted_ratio`` the same for the saliency-weighted error, ``runs`` the QSlim
    runs of the whole call).  ``progress(fraction)`` is called about once a second; ``on_run(target, floor,
    result, error, weighted_error, distances)`` after every QSlim run, once per target it ran to (errors
    in model units, as compared; ``distances`` per input vertex: for diagnostics such as
    ``bench_decimation.py choice``).  Raises
    ``ValueError`` for a negative budget or patience, an unknown ``select`` or a ``start`` that is not in
    ``ladder``.
    """
    from .decimation import surface_distances

    if not (np.isfinite(budget) and budget >= 0.0):
        raise ValueError(f"budget must be 0 or more, got {budget}")
    if int(patience) < 0:
        raise ValueError(f"patience must be 0 or more, got {patience}")
    if select not in ("weighted", "strongest"):
        raise ValueError(f"select must be 'weighted' or 'strongest', got {select!r}")
    ladder = sorted(set(float(f) for f in ladder) | {1.0}, reverse=True)
    if float(start) not in ladder:
        raise ValueError(f"start floor {start} is not one of the ladder's {ladder}")
    targets = [int(t) for t in targets]
    v = np.asarray(vertices, dtype=np.float64)
    f = np.asarray(faces, dtype=np.int64)
    e1, e2 = v[f[:, 1]] - v[f[:, 0]], v[f[:, 2]] - v[f[:, 0]]
    noise = NOISE_FLOOR * float(np.sqrt(0.5 * np.linalg.norm(np.cross(e1, e2), axis=1).sum()))
    c = np.clip(np.asarray(weights_of(0.0), dtype=np.float64), 0.0, None)
    c = c / c.sum() if c.sum() > 0 else np.full(len(v), 1.0 / len(v))
    runs = [0]
    expected = 7.0  # runs a search usually takes, for the progress bar

    def run(floor, ts):
        done = runs[0]
        runs[0] += 1
        report = None if progress is None else (lambda x: progress(min(0.99, (done + x) / expected)))
        w = None if floor == 1.0 else weights_of(floor)
        shots = QSlim(v, f, w).run(ts, progress=report, with_indices=with_indices)
        out = {}
        for t, s in zip(ts, shots):
            d = surface_distances(v, s[0], s[1])
            out[t] = (s, max(float(d.mean()), noise), max(float(c @ d), noise))
            if on_run is not None:
                on_run(t, floor, *out[t], d)
        return out

    plain = run(1.0, sorted(set(targets)))
    seen = {t: {1.0: plain[t]} for t in plain}  # floor -> (result, error, weighted error)

    def within(t, floor):
        return seen[t][floor][1] <= (1.0 + budget) * plain[t][1]

    index = {t: ladder.index(float(start)) for t in plain}
    step = {t: 0 for t in plain}  # +1 stronger, -1 weaker, 0 not yet decided, None finished
    misses = {t: 0 for t in plain}
    while True:
        todo: dict = {}
        for t in plain:
            if step[t] is None:
                continue
            i = index[t] + (step[t] or 0)
            if not 0 <= i < len(ladder) or ladder[i] == 1.0:
                step[t] = None  # past the strongest floor, or back at plain QSlim (already run)
                continue
            todo.setdefault(ladder[i], []).append(t)
        if not todo:
            break
        for floor, ts in sorted(todo.items()):
            got = run(floor, ts)
            for t in ts:
                seen[t][floor] = got[t]
                index[t] = ladder.index(floor)
                ok = within(t, floor)
                if step[t] == 0:
                    step[t] = 1 if ok else -1
                elif step[t] == 1 and not ok:
                    misses[t] += 1
                    if misses[t] > int(patience):
                        step[t] = None
                elif step[t] == -1 and ok:
                    step[t] = None
    # bisections between the strongest floor within and the nearest stronger floor over (on the log scale)
    for _ in range(int(refine)):
        todo = {}
        for t in plain:
            lo = min(fl for fl in seen[t] if within(t, fl))
            over = [fl for fl in seen[t] if fl < lo and not within(t, fl)]
            if over:
                todo.setdefault(float(np.sqrt(lo * max(over))), []).append(t)
        for floor, ts in sorted(todo.items()):
            got = run(floor, ts)
            for t in ts:
                seen[t][floor] = got[t]
    if progress is not None:
        progress(1.0)
    best = {}
    for t in plain:
        ok = [fl for fl in seen[t] if within(t, fl)]
        # ties (errors at the noise floor, as on flat parts) go to the stronger floor
        best[t] = min(ok, key=(lambda fl: (seen[t][fl][2], fl)) if select == "weighted" else (lambda fl: fl))
    info = [dict(floor=best[t], whole_ratio=round(seen[t][best[t]][1] / plain[t][1], 4),
                 weighted_ratio=round(seen[t][best[t]][2] / plain[t][2], 4), runs=runs[0]) for t in targets]
    return [seen[t][best[t]][0] for t in targets], info
