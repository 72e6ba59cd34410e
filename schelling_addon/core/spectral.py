"""The low eigenpairs of the cotangent Laplacian, shared by the heat kernel signature and the intrinsic
symmetry (paper section 5F, ``HKS*`` and ``Symmetry``).

We solve the generalised problem ``L phi = lambda M phi`` with the positive semi-definite cotangent
Laplacian ``L`` and the lumped mixed-Voronoi mass matrix ``M`` (:mod:`.laplacian`).  Eigenvectors are
M-orthonormal (``Phi^T M Phi = I``), so ``phi_i`` approximates the L2-normalised eigenfunction of the
Laplace-Beltrami operator and the constant mode is ``1 / sqrt(area)``.  Eigenvalues scale as
``1 / area``; everything built on them here chooses its times and radii from the eigenvalues, so it does
not depend on the mesh's size or units.

Robustness on real meshes:

* Each connected component is solved on its own (``L`` is block diagonal); a mesh with several parts
  gets ``k`` eigenpairs in total, shared in proportion to the parts' areas (largest remainders; a part
  whose share is one gets only its constant mode, one whose share is zero none, so its rows are zero).
  Vertices used by no face get no modes either.
* Vertices of zero area (all their faces degenerate) get a tiny mass, so ``M`` stays positive definite.

Two solvers, both shift-invert around a small negative shift (``L - sigma M`` is then positive
definite, so the constant modes and several components need no special treatment):

* **exact** (components up to :data:`EXACT_MAX_VERTICES` vertices): ARPACK's Lanczos
  (``scipy.sparse.linalg.eigsh``) on the sparse LU factors of ``L - sigma M``; small parts dense.
* **reduced** (larger components): Galerkin projection onto about :data:`COARSE_BASIS` smooth
  partition-of-unity functions centred at well-spread vertices (the idea of Nasikun, Brandt and
  Hildebrandt 2018, "Fast approximation of Laplace-Beltrami eigenproblems"), 20 % extra Ritz pairs,
  then one step of shift-invert subspace iteration on the full mesh and a Rayleigh-Ritz solve in the
  doubled space.  The projection alone is 2-4 % off in the eigenvalues; the refinement step removes
  almost all of that.  Measured against the exact solver (``benchmarks/bench_global_spectral.py
  accuracy``): on SHREC'07 mesh 175 (9,480 vertices) the largest relative eigenvalue error of the 100
  eigenpairs is 1.5e-4 (2.9e-6 for the first 20), on mesh 37 subdivided to 100,320 vertices 5.6e-4
  (1.0e-5); the first 20 eigenfunctions span the same space (smallest principal cosine >= 0.999999);
  the HKS differ by at most 4.9e-4 (relative L2, every time) with Spearman >= 0.9996.  On the 100k mesh
  it takes 6.1 s CPU against the exact solver's 20.4 s.

:class:`Eigenpairs` holds plain arrays (:meth:`Eigenpairs.to_arrays` / :meth:`Eigenpairs.from_arrays`)
so a per-mesh cache can store them.
"""

from __future__ import annotations

import contextlib
from dataclasses import dataclass

import numpy as np
import scipy.linalg as sla
import scipy.sparse as sp
import scipy.sparse.linalg as spla
from scipy.sparse.csgraph import connected_components, dijkstra

from .laplacian import cotangent_laplacian, mass_matrix
from .mesh import Mesh, MeshError

__all__ = ["Eigenpairs", "eigenpairs", "DEFAULT_EIGENPAIRS", "EXACT_MAX_VERTICES", "COARSE_BASIS", "single_thread_blas",
           "shared_eigenpairs"]

#: eigenpairs per mesh (the constant mode included); HKS's shortest time is 4 ln 10 / lambda_max
DEFAULT_EIGENPAIRS = 100
#: components up to this many vertices use the exact Lanczos solver, larger ones the reduced one
EXACT_MAX_VERTICES = 15000
#: target number of coarse basis functions of the reduced solver (at least 10 per eigenpair)
COARSE_BASIS = 1000
_DENSE_MAX = 400  # parts this small are solved densely
_RADIUS = 1.6  # support radius of the coarse basis functions, in sample spacings
_SHIFT = 1e-3  # shift -_SHIFT / area: far below the first non-zero eigenvalue of any sensible shape
#: most Lanczos restarts: shift-invert converges in a few; a shape that needs hundreds fails with one line
#: (``MeshError``) instead of running on for ARPACK's default 10 n restarts
_MAX_RESTARTS = 300
_SEED = 20120805  # fixed start vectors and sample order: the same mesh always gives the same eigenpairs


@dataclass
class Eigenpairs:
    """The low spectrum of one mesh.

    ``values`` (k,) ascending; ``vectors`` (n, k), M-orthonormal; ``zero`` (k,) bool, the constant mode
    of each component; ``mass`` (n,) the lumped mass used; ``components`` (n,) component label per
    vertex (-1 for vertices used by no face); ``method`` how they were computed.
    """

    values: np.ndarray
    vectors: np.ndarray
    zero: np.ndarray
    mass: np.ndarray
    components: np.ndarray
    method: str = "exact"

    @property
    def k(self) -> int:
        return len(self.values)

    @property
    def area(self) -> float:
        return float(self.mass.sum())

    def to_arrays(self) -> dict:
        """Plain arrays for a cache (``np.savez``); :meth:`from_arrays` restores them."""
        return {"values": self.values, "vectors": self.vectors, "zero": self.zero, "mass": self.mass,
                "components": self.components, "method": np.array(self.method)}

    @classmethod
    def from_arrays(cls, arrays) -> "Eigenpairs":
        return cls(values=np.asarray(arrays["values"], np.float64),
                   vectors=np.asarray(arrays["vectors"], np.float64),
                   zero=np.asarray(arrays["zero"], bool), mass=np.asarray(arrays["mass"], np.float64),
                   components=np.asarray(arrays["components"], np.int64), method=str(arrays["method"]))


def single_thread_blas():
    """Limit BLAS to one thread: ARPACK's many small BLAS calls run ten times slower with threads on a
    busy machine (measured: 18 s against 1.9 s for 100 eigenpairs of a 10k mesh at load 7 on 2 cores)."""
    try:
        from threadpoolctl import threadpool_limits  # installed with scikit-learn
    except ImportError:  # pragma: no cover - the solver still works, only slower on busy machines
        return contextlib.nullcontext()
    return threadpool_limits(limits=1, user_api="blas")


def _normalise_signs(vectors: np.ndarray) -> np.ndarray:
    """Make each eigenvector's entry of largest magnitude positive (eigenvectors are defined up to sign)."""
    idx = np.argmax(np.abs(vectors), axis=0)
    s = np.sign(vectors[idx, np.arange(vectors.shape[1])])
    s[s == 0] = 1.0
    return vectors * s


def _dense(L, mass, k):
    w, U = sla.eigh(L.toarray(), np.diag(mass), subset_by_index=(0, k - 1))
    return w, U


def _lanczos(L, mass, k, sigma):
    n = L.shape[0]
    M = sp.diags(mass)
    lu = spla.splu(sp.csc_matrix(L - sigma * M))
    op = spla.LinearOperator((n, n), matvec=lu.solve, dtype=np.float64)
    v0 = np.random.default_rng(_SEED).standard_normal(n)  # not the constant: that is an eigenvector
    try:
        return spla.eigsh(L, k=k, M=M, sigma=sigma, OPinv=op, v0=v0, maxiter=_MAX_RESTARTS)
    except spla.ArpackNoConvergence:
        # a wider Krylov space and more restarts; a second failure is an error worth reporting
        return spla.eigsh(L, k=k, M=M, sigma=sigma, OPinv=op, v0=v0, ncv=min(n, 4 * k + 1),
                          maxiter=_MAX_RESTARTS)


def _coarse_samples(V, adj, h, rng):
    """Well-spread vertices about ``h`` apart (one per voxel of side h, then any vertex farther than h
    along the surface from every sample joins), their geodesic Voronoi labels and the distances."""
    lo = V.min(axis=0)

    def one_per_voxel(ids):
        key = np.floor((V[ids] - lo) / h).astype(np.int64)
        _, first = np.unique(key, axis=0, return_index=True)
        return ids[np.sort(first)]

    S = one_per_voxel(rng.permutation(len(V)))
    for _ in range(20):
        d, _, src = dijkstra(adj, directed=False, indices=S, min_only=True, return_predecessors=True)
        far = np.flatnonzero(~(d <= h))
        if len(far) == 0:
            break
        S = np.concatenate([S, one_per_voxel(far[rng.permutation(len(far))])])
    pos = np.full(len(V), -1, dtype=np.int64)
    pos[S] = np.arange(len(S))
    return S, pos[src], d


def _coarse_basis(V, adj, edges, area, n_basis, rng):
    """(n, m) sparse partition of unity: smooth bumps ``(1 - x)^2 (1 + 2x)`` of the Euclidean distance
    to each sample, restricted to the sample's geodesic Voronoi cell and the cells next to it (so thin
    parts do not couple their two sides)."""
    n = len(V)
    h = np.sqrt(area / n_basis)
    S, label, _ = _coarse_samples(V, adj, h, rng)
    m = len(S)
    a, b = label[edges[:, 0]], label[edges[:, 1]]
    cut = a != b
    G = sp.coo_matrix((np.ones(2 * cut.sum() + m), (np.concatenate([a[cut], b[cut], np.arange(m)]),
                                                     np.concatenate([b[cut], a[cut], np.arange(m)]))),
                      shape=(m, m)).tocsr()
    own = sp.csr_matrix((np.ones(n), (np.arange(n), label)), shape=(n, m))
    cand = (own @ (G @ G)).tocoo()  # vertex x sample pairs: cells up to two cells away
    rows, cols = cand.row, cand.col
    dist = np.linalg.norm(V[rows] - V[S[cols]], axis=1)
    # every vertex must lie well inside its own sample's support
    rho = np.zeros(m)
    np.maximum.at(rho, label, np.linalg.norm(V - V[S[label]], axis=1))
    radius = np.maximum(_RADIUS * h, 1.25 * rho)[cols]
    x = dist / radius
    keep = x < 1.0
    vals = (1.0 - x[keep]) ** 2 * (1.0 + 2.0 * x[keep])
    P = sp.csr_matrix((vals, (rows[keep], cols[keep])), shape=(n, m))
    s = np.asarray(P.sum(axis=1)).ravel()
    return sp.diags(1.0 / s) @ P


def _reduced(V, L, mass, adj, edges, k, sigma, n_basis):
    want = k
    k = k + max(10, k // 5)  # the highest Ritz pairs are the least accurate: compute some extra
    area = float(mass.sum())
    rng = np.random.default_rng(_SEED)
    P = _coarse_basis(V, adj, edges, area, max(n_basis, 10 * k), rng)
    M = sp.diags(mass)
    Lr = (P.T @ L @ P).tocsc()
    Mr = (P.T @ M @ P).tocsc()
    Lr, Mr = 0.5 * (Lr + Lr.T), 0.5 * (Mr + Mr.T)
    if Lr.shape[0] <= _DENSE_MAX or k >= Lr.shape[0] - 1:
        _, Y = sla.eigh(Lr.toarray(), Mr.toarray(), subset_by_index=(0, min(k, Lr.shape[0]) - 1))
    else:
        lu_r = spla.splu(sp.csc_matrix(Lr - sigma * Mr))
        op = spla.LinearOperator(Lr.shape, matvec=lu_r.solve, dtype=np.float64)
        _, Y = spla.eigsh(Lr, k=k, M=Mr, sigma=sigma, OPinv=op, maxiter=_MAX_RESTARTS,
                          v0=np.random.default_rng(_SEED).standard_normal(Lr.shape[0]))
    U = P @ Y  # M-orthonormal: Y^T (P^T M P) Y = I
    # one shift-invert step on the full mesh removes the basis' coarse-scale error
    lu = spla.splu(sp.csc_matrix(L - sigma * M))
    X = lu.solve(mass[:, None] * U)
    for _ in range(2):
        X -= U @ (U.T @ (mass[:, None] * X))
    g, W = np.linalg.eigh(X.T @ (mass[:, None] * X))
    keep = g > 1e-12 * g.max()
    Q = np.hstack([U, X @ (W[:, keep] / np.sqrt(g[keep]))])
    T = Q.T @ (L @ Q)
    w, Z = sla.eigh(0.5 * (T + T.T), subset_by_index=(0, want - 1))
    return w, Q @ Z


def _component_eigenpairs(mesh, c, L, mass, k, n_basis, exact_max):
    """Eigenpairs of one connected component (vertex ids ``c``; ``L``, ``mass`` restricted to it)."""
    n = len(mass)
    sigma = -_SHIFT / float(mass.sum())
    if n <= _DENSE_MAX or k >= n - 1:
        w, U = _dense(L, mass, min(k, n))
        return w, U, "dense"
    if n <= exact_max:
        w, U = _lanczos(L, mass, k, sigma)
        return w, U, "exact"
    local = np.full(mesh.n_vertices, -1, dtype=np.int64)
    local[c] = np.arange(n)
    edges = mesh.edges
    edges = local[edges[local[edges[:, 0]] >= 0]]
    w, U = _reduced(mesh.vertices[c], L, mass, mesh.adjacency[c][:, c], edges, k, sigma, n_basis)
    return w, U, "reduced"


def _shares(k, areas):
    """``k`` eigenpairs shared among parts in proportion to their areas (largest remainders)."""
    if len(areas) == 1:
        return [k]
    quota = k * areas / areas.sum()
    out = np.floor(quota).astype(int)
    extra = np.argsort(-(quota - out), kind="stable")[:k - out.sum()]
    out[extra] += 1
    return [int(x) for x in out]


def eigenpairs(mesh: Mesh, k: int = DEFAULT_EIGENPAIRS, L=None, M=None, exact_max: int = EXACT_MAX_VERTICES,
               n_basis: int = COARSE_BASIS) -> Eigenpairs:
    """The ``k`` lowest eigenpairs of ``L phi = lambda M phi`` on ``mesh`` (see the module docstring).

    ``L``, ``M``: the cotangent Laplacian and lumped mass matrix when the caller has them.
    ``exact_max``: components with more vertices use the reduced solver (``0`` forces it, a huge
    value forces the exact one).
    """
    k = int(k)
    if k < 2:
        raise ValueError(f"need at least 2 eigenpairs, got {k}")
    if mesh.n_faces == 0:
        raise MeshError(f"{mesh.name}: eigenpairs need faces")
    n = mesh.n_vertices
    L = cotangent_laplacian(mesh.vertices, mesh.faces) if L is None else sp.csr_matrix(L)
    mass = (mass_matrix(mesh.vertices, mesh.faces) if M is None else M).diagonal().astype(np.float64)
    used = np.zeros(n, dtype=bool)
    used[mesh.faces.ravel()] = True
    n_comp, label = connected_components(mesh.adjacency, directed=False)
    label = np.where(used, label, -1)
    order = np.argsort(label, kind="stable")
    starts = np.searchsorted(label[order], np.arange(n_comp + 1))
    comps = [order[starts[c]:starts[c + 1]] for c in range(n_comp)]
    comps = [c for c in comps if len(c) and mass[c].sum() > 0]
    if not comps:
        raise MeshError(f"{mesh.name}: the mesh has no area")
    shares = _shares(k, np.array([float(mass[c].sum()) for c in comps]))
    tiny = (float(mass.max()) or 1.0) * 1e-12  # relative to the mesh's own areas: any scale
    values, columns, zero, methods = [], [], [], set()
    with single_thread_blas():
        for c, share in zip(comps, shares):
            share = min(share, len(c))
            if share == 0:  # a part too small for even one of the k eigenpairs
                continue
            mc = mass[c].copy()
            mc[mc <= 0] = tiny
            if share == 1:  # only the constant mode
                w, U, how = np.zeros(1), np.full((len(c), 1), 1.0 / np.sqrt(mc.sum())), "dense"
            else:
                try:
                    w, U, how = _component_eigenpairs(mesh, c, L[c][:, c], mc, share, n_basis, exact_max)
                except spla.ArpackError as exc:  # no convergence within the restarts, or a breakdown
                    raise MeshError(f"{mesh.name}: the eigen solver did not converge on a part of {len(c)} "
                                    f"vertices ({exc})") from exc
            order = np.argsort(w)
            w, U = w[order], U[:, order]
            w[0] = 0.0  # the constant mode, exact up to round-off
            U[:, 0] = np.abs(U[:, 0])  # the constant mode, positive
            full = np.zeros((n, len(w)))
            full[c] = U
            values.append(w)
            columns.append(full)
            # the constant mode, and any other at zero relative to the part's spectrum: a vertex joined to
            # the rest only by zero-area faces has no stiffness, so it adds a mode of eigenvalue 0 up to
            # round-off (its sign and size are noise, and it would swamp HKS and the symmetry search)
            z = w <= 1e-10 * max(float(w.max()), 0.0)
            z[0] = True
            zero.append(z)
            methods.add(how)
    values = np.concatenate(values)
    vectors = np.hstack(columns)
    zero = np.concatenate(zero)
    order = np.lexsort((values, ~zero))  # zero modes first, then ascending
    values, vectors, zero = values[order], vectors[:, order], zero[order]
    vectors[:, ~zero] = _normalise_signs(vectors[:, ~zero])
    used_mass = np.where(label >= 0, np.maximum(mass, 0.0), 0.0)
    return Eigenpairs(values=values, vectors=vectors, zero=zero, mass=used_mass, components=label,
                      method="+".join(sorted(methods)))


def shared_eigenpairs(ctx, k: int | None = None) -> Eigenpairs:
    """The eigenpairs of ``ctx.mesh``, computed once per :class:`~.properties.PropertyContext` and shared
    by the HKS and symmetry providers (``ctx.shared("eigen", ...)``).  ``ctx.options["eigenpairs"]``
    overrides the count."""
    k = int(k or ctx.options.get("eigenpairs", DEFAULT_EIGENPAIRS))

    def factory():
        L, M = ctx.laplacian
        return eigenpairs(ctx.mesh, k=k, L=L, M=M)

    return ctx.shared("eigen", factory)
