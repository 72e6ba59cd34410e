"""Intrinsic reflective symmetry (paper section 5F, ``Symmetry``; the map ``SymmetryMap`` for section 5C).

The paper uses Xu et al.'s (2009) intrinsic reflective symmetry axis.  We find the intrinsic reflection
``T`` itself, after Ovsjanikov, Sun and Guibas 2008 ("Global intrinsic symmetries of shapes"): an
intrinsic symmetry is an isometry, so it maps each Laplacian eigenspace onto itself, and an
eigenfunction of a simple eigenvalue can only keep or flip its sign (``phi_i o T = +-phi_i``).  In the
embedding ``x -> (phi_1(x) / sqrt(lambda_1), ..., phi_d(x) / sqrt(lambda_d))`` (the global point
signature) a symmetry is a sign flip of some coordinates, and ``T(x)`` is the vertex whose embedding is
nearest the flipped embedding of ``x``.  In general ``T`` acts on the coefficients of functions as an
orthogonal involution ``C`` (the functional map, ``Phi[T] ~ Phi C``).

Steps (:func:`reflective_symmetry`, on the mesh's largest component):

1. Candidates from signs: group eigenvalues closer than :data:`GROUP_GAP` (relative) into eigenspaces;
   on a simple one ``T`` acts as +1 or -1 (-1 only if the function's values are distributed
   symmetrically about 0), on a pair as +-identity or one of 8 reflections of the plane.  A beam search
   over these actions for the first :data:`SEARCH_MODES` eigenfunctions keeps the choices whose mapped
   sample lies closest to the shape's own embedding relative to how far the choice moves it.
2. One candidate from descriptors (Ren, Poulenard, Liu, Ovsjanikov 2018): the ``C`` that keeps heat
   kernel signatures, commutes with the Laplacian and *anti*-commutes with the orientation operators, by
   linear least squares.  It needs no clean eigenfunction signs, so it also works where the symmetry is
   only approximate and eigenfunctions mix (a posed animal, a teddy's slightly different limbs).
3. Each candidate is refined on :data:`REFINE_MODES` eigenfunctions by alternating nearest neighbours
   and the nearest orthogonal involution ``C`` (Procrustes), like functional-map ICP.
4. A candidate counts as a reflection if it moves the shape (mean displacement >= 0.05 R), reverses the
   orientation (``C^T O C = -O`` for the orientation operators ``O_kl = integral h n.(grad phi_k x grad
   phi_l)`` weighted by invariant functions ``h``; a rotation gives ``+O``) and swaps the two sides of
   its axis (the lowest-frequency function it flips changes sign under ``T`` on >= 75 % of the area).
   The one with the smallest mean geodesic distortion ``|d(s, v) - d(T s, T v)| / R`` (16 sources:
   eigenfunction extremes and random vertices, against a sample of vertices) wins, and is accepted if
   that distortion is at most :data:`MAX_DISTORTION`.  Otherwise the mesh has no (detected) reflective
   symmetry: ``SymmetryMap`` is -1 and ``Symmetry`` 0 everywhere, with a warning.

Measured on the 35 SHREC'07 meshes (``benchmarks/bench_global_spectral.py``, docs/properties_spectral.md):
27 accepted; for 26 of them the best rigid reflection of the mesh onto its image under ``T`` confirms the
map (mean residual <= 0.06 R, 0.09 R for a posed human); one (ant 92) is a partial map.  Not found:
chair 114, both octopi, the teddy, the armadillo and the four-legged animal (posed or approximately
symmetric shapes); the two hands, which have no reflective symmetry, are rightly rejected.

``Symmetry(v) = d(v, T(v)) / R``, zero on the axis.  For an isometric involution ``d(v, T v) <= 2 d(v,
F)`` with ``F`` the fixed set (the path through the nearest fixed point has that length), with equality
when ``F`` separates ``v`` from ``T v`` (a reflection's axis separates the two mirror halves), so we
compute ``2 d(v, F) / R`` with one multi-source Dijkstra from ``F`` (vertices ``T`` moves less than two
mean edge lengths, each starting at half its own displacement) instead of one per vertex.  Against the
direct per-vertex ``d(v, T v)`` on 150 random vertices (``bench_global_spectral.py axis``): Spearman
0.996 on SHREC'07 mesh 9 (the human), 0.999 on 36 (cup), 1.000 on 47 (glasses) and 152 (table), mean
absolute difference 0.003-0.013 R.  Distances are Dijkstra on the edge graph plus the chord across every pair of
adjacent triangles (:func:`_chord_graph`), within 1.2-1.7 % of the true geodesic on a unit sphere (the
plain edge graph: 4-9 %).

Only the largest connected component (by area) is analysed; other components get -1 and 0.
"""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np
import scipy.sparse as sp
from scipy.sparse.csgraph import dijkstra
from scipy.spatial import cKDTree

from .mesh import Mesh
from .spectral import Eigenpairs, shared_eigenpairs, single_thread_blas

#: bump when the definition changes (the property cache then recomputes these values)
PROVIDER_VERSION = 2

__all__ = ["ReflectiveSymmetry", "reflective_symmetry", "symmetry_properties", "symmetry_provider",
           "SEARCH_MODES", "REFINE_MODES", "GROUP_GAP", "MAX_DISTORTION"]

#: eigenfunctions whose sign (or eigenspace action) is searched
SEARCH_MODES = 12
#: eigenfunctions of the refined functional map and of the final nearest-neighbour map
REFINE_MODES = 24
#: eigenvalues closer than this (relative) form one eigenspace
GROUP_GAP = 0.02
#: largest accepted mean geodesic distortion of the map, in units of R
MAX_DISTORTION = 0.035
_SAMPLE = 800  # sample vertices of the refinement
_SEARCH_SAMPLE = 150  # the first of them score the search
_REFERENCE = 5000  # vertices the candidates' nearest neighbours are searched among
_SEARCH_REFERENCE = 1200  # ... during the search
_BEAM = 12  # partial sign choices kept per level
_CANDIDATES = 6  # refined candidates
_PAIR_ANGLES = 8  # reflections tried on a 2-dimensional eigenspace
_ICP_STEPS = 6
_MIN_SWAP = 0.75  # a reflection maps at least this (area) fraction of the sample to the other side
_MIN_MOTION = 0.05  # a candidate moving the sample less than this (mean, / R) is the identity
_SOURCES = 8  # geodesic sources of the distortion check
_SEED = 20120805


@dataclass
class ReflectiveSymmetry:
    """The intrinsic reflection of a mesh, or why none was accepted.

    ``map`` (n,) vertex ids ``T(v)``, -1 where none; ``distance`` (n,) ``d(v, T(v)) / R`` (0 where
    none); ``found``; ``distortion`` mean geodesic distortion / R of the best candidate; ``orientation``
    +1 for an orientation-reversing map (a reflection), -1 for a rotation; ``spectral_error`` the
    mapped embedding's mean distance to the nearest vertex embedding relative to the embedding's size;
    ``swap`` the area fraction the map moves to the other side of its axis; ``functional_map`` ``C``;
    ``reason`` a one-line explanation when nothing was found.
    """

    map: np.ndarray
    distance: np.ndarray
    found: bool
    distortion: float = np.inf
    orientation: float = 0.0
    spectral_error: float = np.inf
    swap: float = 0.0
    reason: str = ""
    functional_map: np.ndarray | None = field(default=None, repr=False)


# --- spectral pieces --------------------------------------------------------------------------------

def _groups(lam, gap):
    """Index arrays of eigenvalues closer than ``gap`` (relative) to their predecessor."""
    out, start = [], 0
    for i in range(1, len(lam)):
        if (lam[i] - lam[i - 1]) > gap * lam[i]:
            out.append(np.arange(start, i))
            start = i
    out.append(np.arange(start, len(lam)))
    return out


def _antisymmetric_possible(phi, w, tol=0.15):
    """Whether ``phi``'s area-weighted value distribution is symmetric about 0 (needed for phi o T = -phi)."""
    order = np.argsort(phi)
    cw = np.cumsum(w[order]) / w.sum()
    p = np.linspace(0.02, 0.98, 49)
    q = np.interp(p, cw, phi[order])
    spread = q[-1] - q[0]
    return spread > 0 and np.mean(np.abs(q + q[::-1])) <= tol * spread


def _actions(size, antisym_ok):
    if size == 1:
        return [np.eye(1)] + ([-np.eye(1)] if antisym_ok else [])
    acts = [np.eye(size), -np.eye(size)]
    if size == 2:
        for a in np.arange(_PAIR_ANGLES) * np.pi / _PAIR_ANGLES:
            c, s = np.cos(2 * a), np.sin(2 * a)
            acts.append(np.array([[c, s], [s, -c]]))
    return acts


def _block_diag(blocks):
    n = sum(b.shape[0] for b in blocks)
    C = np.zeros((n, n))
    i = 0
    for b in blocks:
        C[i:i + len(b), i:i + len(b)] = b
        i += len(b)
    return C


def _involution(B):
    """The nearest symmetric orthogonal matrix (eigenvalues +-1) to the orthogonal ``B``."""
    g, V = np.linalg.eigh(0.5 * (B + B.T))
    return (V * np.where(g >= 0, 1.0, -1.0)) @ V.T


def _procrustes(X, Y, w):
    """The orthogonal involution ``C`` nearest the minimiser of ``sum_x w_x |X_x C - Y_x|^2``."""
    U, _, Vt = np.linalg.svd(X.T @ (w[:, None] * Y))
    return _involution(U @ Vt)


def _orientation_matrices(V, F, Phi, weights):
    """``O_kl = integral h n . (grad phi_k x grad phi_l)`` (antisymmetric, d x d) for each column h of
    ``weights`` (per vertex).  Without a weight the integral of the 2-form ``d phi_k ^ d phi_l`` over a
    closed surface is zero (Stokes); with a function every isometry keeps (``h o T = h``) it changes sign
    exactly under orientation-reversing maps."""
    e = [V[F[:, (k + 2) % 3]] - V[F[:, (k + 1) % 3]] for k in range(3)]  # edge opposite corner k
    cross = np.cross(e[1], e[2])  # = 2 A n (right-hand rule)
    dbl = np.linalg.norm(cross, axis=1)
    ok = dbl > 0
    n = cross[ok] / dbl[ok, None]
    # grad f = sum_k f_k (n x e_k) / (2A); times the area A that is g / (2 * 2A) below
    g = sum(np.cross(n, e[k][ok])[:, :, None] * Phi[F[ok, k]][:, None, :] for k in range(3))
    ng = np.cross(n[:, :, None], g, axis=1) / (2.0 * dbl[ok, None, None])
    h_face = weights[F[ok]].mean(axis=1)  # (faces, columns)
    d = Phi.shape[1]
    ng = ng.reshape(-1, d)
    return [-((g * h_face[:, j, None, None]).reshape(-1, d).T @ ng) for j in range(weights.shape[1])]


def _orientation(C, Os):
    """+1 when the functional map ``C`` reverses orientation (``C^T O C = -O``), -1 when it keeps it."""
    num = sum(float(np.sum((C.T @ O @ C) * O)) for O in Os)
    den = sum(float(np.sum(O * O)) for O in Os)
    return -num / den if den > 0 else 0.0


def _nearest(Q, E, E2, chunk=512):
    """Index of the nearest row of ``E`` for each row of ``Q`` and the distance, by brute force in
    blocks (faster than a k-d tree for points far from the data, which most candidates produce)."""
    idx = np.empty(len(Q), dtype=np.int64)
    dist = np.empty(len(Q))
    for start in range(0, len(Q), chunk):
        q = Q[start:start + chunk]
        d2 = E2[None, :] - 2.0 * (q @ E.T)
        j = np.argmin(d2, axis=1)
        idx[start:start + chunk] = j
        dist[start:start + chunk] = np.sqrt(np.maximum(d2[np.arange(len(q)), j] + (q * q).sum(axis=1), 0.0))
    return idx, dist


# --- the search -------------------------------------------------------------------------------------

class _Embedding:
    """The component's eigenfunctions and weights, a sample of its vertices and a reference subset
    that nearest neighbours are searched in (the candidates' maps are judged on these; only the
    accepted map is computed for every vertex)."""

    def __init__(self, Phi, lam, mass, rng):
        self.Phi, self.lam, self.mass = Phi, lam, mass
        self.w = 1.0 / np.sqrt(lam)
        n = len(Phi)
        order = rng.permutation(n)
        self.sample = order[:min(_SAMPLE, n)]
        self.search_sample = self.sample[:_SEARCH_SAMPLE]
        self.ref = order[:min(_REFERENCE, n)]
        self._cache = {}

    def _ref(self, dims, count):
        key = (tuple(dims), count)
        if key not in self._cache:
            E = self.Phi[self.ref[:count]][:, dims] * self.w[dims]
            self._cache[key] = (E, (E * E).sum(axis=1))
        return self._cache[key]

    def nearest(self, ids, dims, C, count=None):
        """``(T, dist, X, Y)``: nearest reference vertex to the mapped embedding of vertices ``ids``."""
        count = count or len(self.ref)
        X = self.Phi[ids][:, dims] * self.w[dims]
        Y = (self.Phi[ids][:, dims] @ C) * self.w[dims]
        E, E2 = self._ref(dims, count)
        j, d = _nearest(Y, E, E2)
        return self.ref[j], d, X, Y

    def residual(self, dims, C):
        """Mean distance of the sample's mapped embedding to its nearest vertex embedding, relative to
        the embedding's RMS size."""
        _, d, X, _ = self.nearest(self.sample, dims, C)
        return float(d.mean() / (np.sqrt((X * X).sum(axis=1).mean()) or 1.0))

    def ratios(self, dims, Cs):
        """For each map in ``Cs``: the search sample's mapped embedding's distance to its nearest
        vertex embedding relative to how far the map moves it (small for a symmetry that moves much,
        about 1 for a near-identity or a non-symmetry).  All maps in one nearest-neighbour pass."""
        S = self.search_sample
        X = self.Phi[S][:, dims] * self.w[dims]
        Ys = [(self.Phi[S][:, dims] @ C) * self.w[dims] for C in Cs]
        E, E2 = self._ref(dims, _SEARCH_REFERENCE)
        _, d = _nearest(np.vstack(Ys), E, E2, chunk=4096)
        d = d.reshape(len(Cs), len(S))
        out = []
        for k, Y in enumerate(Ys):
            move = float(np.linalg.norm(Y - X, axis=1).mean())
            out.append(float(d[k].mean() / move) if move > 0 else np.inf)
        return out


def _search(emb, groups):
    """Beam search over the eigenspace actions; returns the best non-identity (C, dims) candidates."""
    units, dims_used = [], 0
    for g in groups:
        if dims_used >= SEARCH_MODES:
            break
        anti = len(g) > 1 or _antisymmetric_possible(emb.Phi[:, g[0]], emb.mass)
        units.append((g, _actions(len(g), anti)))
        dims_used += len(g)
    identity = []  # the all-identity prefix always survives: a symmetry may keep the first modes
    beam = []
    for j, (g, acts) in enumerate(units):
        dims = np.concatenate([u[0] for u in units[:j + 1]])
        states = []
        for blocks in [identity] + [b for b, _ in beam]:
            for a in acts:
                nb = blocks + [a]
                if not np.allclose(_block_diag(nb), np.eye(len(dims))):
                    states.append(nb)
        scored = list(zip(states, emb.ratios(dims, [_block_diag(b) for b in states]))) if states else []
        identity = identity + [np.eye(len(g))]
        scored.sort(key=lambda s: s[1])
        beam = scored[:_BEAM]
    dims = np.concatenate([u[0] for u in units])
    return [(_block_diag(b), dims, r) for b, r in beam[:_CANDIDATES]]


def _descriptor_candidate(emb, Os, descriptors, dims):
    """An orientation-reversing functional map from descriptors alone (Ren, Poulenard, Liu and
    Ovsjanikov 2018): the ``C`` that keeps symmetric descriptors (``C a = a``), commutes with the
    Laplacian and anticommutes with the orientation operators (``C O + O C = 0``), by linear least
    squares.  It does not rely on clean eigenfunction signs, so it also starts the refinement on shapes
    whose symmetry is only approximate."""
    d = len(dims)
    I = np.eye(d)
    A = emb.Phi[:, dims].T @ (emb.mass[:, None] * descriptors)
    A = A / np.linalg.norm(A, axis=0, keepdims=True)
    rows = [np.kron(I, a[None, :]) for a in A.T]
    rhs = list(A.T)
    lam = emb.lam[dims]
    # a light commutativity term: on an approximate symmetry the eigenspaces mix a little
    rows.append(np.diag(0.03 * (lam[None, :] - lam[:, None]).ravel() / lam.max()))
    rhs.append(np.zeros(d * d))
    for O in Os:
        O = O / (np.linalg.norm(O) or 1.0)
        rows.append(np.kron(I, O.T) + np.kron(O, I))  # vec(C O + O C), row-major
        rhs.append(np.zeros(d * d))
    c = np.linalg.lstsq(np.vstack(rows), np.concatenate(rhs), rcond=None)[0]
    U, _, Vt = np.linalg.svd(c.reshape(d, d))
    return _involution(U @ Vt)


def _refine(emb, C0, dims0):
    """Alternate NN maps and involutive orthogonal Procrustes on the first :data:`REFINE_MODES`
    eigenfunctions (a full orthogonal map, so nearly equal eigenvalues whose eigenfunctions mix on an
    imperfectly symmetric shape can exchange).  Returns ``(C, dims, T on the sample)``."""
    dims = np.arange(min(REFINE_MODES, emb.Phi.shape[1]))
    S = emb.sample
    T = emb.nearest(S, dims0, C0)[0]
    X = emb.Phi[S][:, dims]
    w = emb.mass[S]
    C = None
    for _ in range(_ICP_STEPS):
        C = _procrustes(X, emb.Phi[T][:, dims], w)
        T_new = emb.nearest(S, dims, C)[0]
        if np.array_equal(T_new, T):
            break
        T = T_new
    return C, dims, T


# --- geometry of the accepted map -------------------------------------------------------------------

def _axis_distance(graph, V, T, h):
    """Graph distance from every vertex to the fixed set of ``T``, or None when nothing is fixed.

    The fixed set is taken as the vertices ``T`` moves less than ``h``; each starts at half its own
    displacement (its distance to the axis when the two sides mirror each other), which removes the
    band's width from the result."""
    shift = np.linalg.norm(V[T] - V, axis=1)
    fixed = np.flatnonzero(shift < h)
    if len(fixed) == 0:
        return None
    n = len(V)
    # one virtual source joined to the fixed vertices by half their displacement
    start = sp.coo_matrix((np.maximum(0.5 * shift[fixed], np.finfo(float).tiny), (np.full(len(fixed), n), fixed)),
                          shape=(n + 1, n + 1))
    G = sp.bmat([[graph, None], [None, sp.csr_matrix((1, 1))]]).tocsr() + start.tocsr()
    return dijkstra(G, directed=False, indices=n)[:n]


def _chord_graph(V, F, adj):
    """The edge graph plus, for every pair of triangles sharing an edge, the straight chord between
    their far corners: paths can then cut across quads instead of zig-zagging along edges, which
    removes most of the edge graph's direction-dependent overestimate of geodesic distances (the
    distortion test compares distances measured on the two mirror halves, triangulated differently)."""
    n = len(V)
    e = np.concatenate([F[:, [0, 1]], F[:, [1, 2]], F[:, [2, 0]]])
    far = np.concatenate([F[:, 2], F[:, 0], F[:, 1]])  # the corner opposite each directed edge
    key = np.minimum(e[:, 0], e[:, 1]) * n + np.maximum(e[:, 0], e[:, 1])
    order = np.argsort(key, kind="stable")
    k = key[order]
    pair = np.flatnonzero(k[1:] == k[:-1])  # consecutive equal keys: two faces on one edge
    a, b = far[order[pair]], far[order[pair + 1]]
    ok = a != b
    a, b = a[ok], b[ok]
    w = np.maximum(np.linalg.norm(V[a] - V[b], axis=1), np.finfo(float).tiny)
    chords = sp.coo_matrix((np.concatenate([w, w]), (np.concatenate([a, b]), np.concatenate([b, a]))),
                           shape=(n, n)).tocsr()
    return _shorter(adj, chords)


def _shorter(A, B):
    """Elementwise minimum of two sparse weight matrices where either has an entry."""
    A, B = A.tocoo(), B.tocoo()
    rows = np.concatenate([A.row, B.row])
    cols = np.concatenate([A.col, B.col])
    vals = np.concatenate([A.data, B.data])
    order = np.lexsort((vals, cols, rows))
    rows, cols, vals = rows[order], cols[order], vals[order]
    first = np.ones(len(rows), dtype=bool)
    first[1:] = (rows[1:] != rows[:-1]) | (cols[1:] != cols[:-1])
    return sp.csr_matrix((vals[first], (rows[first], cols[first])), shape=A.shape)


def _spread_sources(Phi, count):
    """Well-spread vertices: the extremes of the first eigenfunctions (a shape's extremities)."""
    out = []
    for j in range(Phi.shape[1]):
        for v in (int(np.argmax(Phi[:, j])), int(np.argmin(Phi[:, j]))):
            if v not in out:
                out.append(v)
            if len(out) == count:
                return np.array(out)
    return np.array(out)


def _antisymmetric(C, Phi, lam):
    """The lowest-frequency function the functional map ``C`` flips (``psi o T = -psi``), or None."""
    g, U = np.linalg.eigh(0.5 * (C + C.T))
    anti = U[:, g < 0]
    if anti.shape[1] == 0:
        return None
    energy = np.einsum("ij,i,ij->j", anti, lam, anti)
    return Phi @ anti[:, int(np.argmin(energy))]


class _Component:
    """The largest component of a mesh as a sub-mesh (local vertex ids) with its eigenpairs."""

    def __init__(self, mesh: Mesh, eig: Eigenpairs):
        comp = eig.components
        labels = np.unique(comp[comp >= 0])
        if len(labels) == 0:
            raise ValueError("the mesh has no faces")
        areas = np.array([eig.mass[comp == c].sum() for c in labels])
        main = labels[np.argmax(areas)]
        self.idx = np.flatnonzero(comp == main)
        owner = comp[np.argmax(np.abs(eig.vectors), axis=0)]
        cols = np.flatnonzero((owner == main) & ~eig.zero)
        if len(cols) < 4:
            raise ValueError("too few eigenpairs for a symmetry search")
        self.Phi = eig.vectors[np.ix_(self.idx, cols)]
        self.lam = eig.values[cols]
        self.mass = eig.mass[self.idx]
        local = np.full(mesh.n_vertices, -1, dtype=np.int64)
        local[self.idx] = np.arange(len(self.idx))
        F = local[mesh.faces]
        self.F = F[(F >= 0).all(axis=1)]
        self.V = mesh.vertices[self.idx]
        self.R = mesh.R or 1.0
        self.h = mesh.mean_edge_length
        self.graph = _chord_graph(self.V, self.F, mesh.adjacency[self.idx][:, self.idx].tocsr())


def reflective_symmetry(mesh: Mesh, eig: Eigenpairs, max_distortion: float = MAX_DISTORTION) -> ReflectiveSymmetry:
    """The intrinsic reflective symmetry of ``mesh``'s largest component (see the module docstring)."""
    if eig.vectors.shape[0] != mesh.n_vertices:
        raise ValueError(f"{mesh.name}: eigenpairs are for {eig.vectors.shape[0]} vertices, "
                         f"the mesh has {mesh.n_vertices}")
    with single_thread_blas():  # many small BLAS calls: threads only contend on a busy machine
        return _reflective_symmetry(mesh, eig, max_distortion)


def _reflective_symmetry(mesh, eig, max_distortion):
    n = mesh.n_vertices
    none = ReflectiveSymmetry(map=np.full(n, -1, dtype=np.int64), distance=np.zeros(n), found=False)
    try:
        c = _Component(mesh, eig)
    except ValueError as exc:
        none.reason = str(exc)
        return none
    Phi, lam, mass, V, R = c.Phi, c.lam, c.mass, c.V, c.R
    emb = _Embedding(Phi, lam, mass, np.random.default_rng(_SEED))
    dims = np.arange(min(REFINE_MODES, len(lam)))
    # symmetric weights for the orientation test: heat kernel diagonals at three times (invariant)
    times = 1.0 / lam[[0, min(3, len(lam) - 1), min(15, len(lam) - 1)]]
    h = (Phi ** 2) @ np.exp(-np.outer(lam, times))
    Os = _orientation_matrices(V, c.F, Phi[:, dims], h - (mass @ h) / mass.sum())
    descriptors = (Phi ** 2) @ np.exp(-np.outer(lam, np.geomspace(times[-1] / 4, times[0], 16)))
    candidates = _search(emb, _groups(lam, GROUP_GAP))
    candidates.append((_descriptor_candidate(emb, Os, descriptors, dims), dims, 0.0))

    # extremities (the eigenfunctions' extremes) and random vertices: limb tips alone cannot tell a
    # reflection from a map that only flips the trunk
    sources = np.unique(np.concatenate([_spread_sources(Phi, _SOURCES), emb.sample[:_SOURCES]]))
    D = dijkstra(c.graph, directed=False, indices=sources)
    best, seen = None, []
    for C0, d0, _ in candidates:
        C, _, T_s = _refine(emb, C0, d0)
        if any(np.allclose(C, other) for other in seen):
            continue
        seen.append(C)
        score = _judge(c, emb, C, T_s, dims, Os, sources, D)
        if score is not None and (best is None or score[0] < best[0]):
            best = score + (C,)
    if best is None:
        none.reason = "no candidate is an orientation-reversing map that swaps the shape's two sides"
        return none
    dist, rho, swap, C = best
    none.distortion, none.orientation, none.swap = dist, rho, swap
    none.spectral_error = emb.residual(dims, C)
    if dist > max_distortion:
        none.reason = (f"best reflection candidate distorts geodesics by {dist:.3f} R on average "
                       f"(accepted up to {max_distortion} R)")
        return none
    # the accepted map for every vertex (its mapped points lie near the data: a k-d tree is fast)
    T = cKDTree(Phi[:, dims] * emb.w[dims]).query((Phi[:, dims] @ C) * emb.w[dims], k=1)[1]
    d_axis = _axis_distance(c.graph, V, T, 2.0 * c.h)
    if d_axis is None:
        none.reason = "the map fixes no vertex (no symmetry axis)"
        return none
    out_map = np.full(n, -1, dtype=np.int64)
    out_map[c.idx] = c.idx[T]
    distance = np.zeros(n)
    distance[c.idx] = np.where(np.isfinite(d_axis), 2.0 * d_axis / R, 0.0)
    return ReflectiveSymmetry(map=out_map, distance=distance, found=True, distortion=dist, orientation=rho,
                              spectral_error=none.spectral_error, swap=swap, functional_map=C)


def _judge(c, emb, C, T_s, dims, Os, sources, D):
    """``(distortion, orientation, swap)`` of a refined candidate, or None when it is no reflection."""
    S = emb.sample
    if float(np.linalg.norm(c.V[T_s] - c.V[S], axis=1).mean()) / c.R < _MIN_MOTION:
        return None  # refined back to (nearly) the identity
    rho = _orientation(C, Os)
    if rho <= 0:  # a rotation (or no orientation at all), not a reflection
        return None
    # a reflection swaps the two sides of its axis: the sign of the lowest antisymmetric function
    psi = _antisymmetric(C, c.Phi[:, dims], c.lam[dims])
    if psi is None:
        return None
    swap = float(c.mass[S] @ (psi[S] * psi[T_s] < 0)) / float(c.mass[S].sum())
    if swap < _MIN_SWAP:
        return None
    # geodesic distortion |d(s, v) - d(T s, T v)| over the sources and the sample
    DT = dijkstra(c.graph, directed=False, indices=emb.nearest(sources, dims, C)[0])
    err = np.abs(D[:, S] - DT[:, T_s])
    return float(err[np.isfinite(err)].mean()) / c.R, rho, swap


def symmetry_properties(mesh: Mesh, eig: Eigenpairs, warn=None) -> dict:
    """``Symmetry`` (float) and the product ``SymmetryMap`` (int32) of ``mesh``."""
    s = reflective_symmetry(mesh, eig)
    if not s.found and warn is not None:
        warn(f"{mesh.name}: no reflective symmetry: {s.reason}")
    return {"Symmetry": s.distance, "SymmetryMap": s.map.astype(np.int32)}


def symmetry_provider(ctx) -> dict:
    """Registry provider (``properties.PROVIDERS``): Symmetry and SymmetryMap from the shared eigenpairs."""
    return symmetry_properties(ctx.mesh, shared_eigenpairs(ctx), warn=ctx.warn)
