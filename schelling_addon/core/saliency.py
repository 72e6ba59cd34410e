"""Mesh saliency after Lee, Varshney and Jacobs 2005, "Mesh Saliency" (paper section 5F, ``Saliency0.1``,
``Saliency0.3``, ``Saliency0.5``, ``Saliency0.7``).

Lee's definition, followed literally:

* ``G(C, v, σ)``: the Gaussian-weighted mean of the mean curvature ``C`` over the mesh *vertices* ``x`` with
  Euclidean ``|x - v| < 2σ``, weights ``exp(-|x - v|² / (2σ²))`` (not area-weighted; every vertex counts once).
* The centre-surround saliency of one level: ``S_i(v) = |G(C, v, σ_i) - G(C, v, 2σ_i)|``.
* Levels ``σ_i = k ε`` for ``k = 2, 3, 4, 5, 6`` with ``ε`` a fraction of the bounding-box diagonal.
* Lee's non-linear normalisation of each level: normalise ``S_i`` to [0, 1], find its global maximum ``M``
  (= 1) and the mean ``m̄`` of its other local maxima, multiply by ``(M - m̄)²`` — a level with one
  dominant peak is promoted, one with many similar peaks suppressed.
* Mesh saliency: the sum of the five normalised levels (values in [0, 5]).

**Local maxima.** Lee (after Itti et al. 1998) does not say over which neighbourhood; Itti takes them on
the map at the level's own resolution.  We take a vertex as a local maximum of level i when it exceeds
its mesh neighbours and no vertex closer than ``σ_i`` (Euclidean) is higher.  Plain 1-ring maxima would
count the vertex-scale ripples that the hard cut of the neighbourhood at 2σ leaves in every level, so
``m̄`` — and each level's weight — would depend on the mesh resolution rather than on the shape.

**The paper's scales.** Lee uses ``ε = 0.3 %`` of the bounding-box diagonal; Chen et al. report "mesh
saliency at scales 0.1, 0.3, 0.5 and 0.7" computed with Lee's code.  We read the scale as that
percentage: ``Saliency<s>`` is Lee's full five-level saliency with ``ε = s %`` of the diagonal, so
``Saliency0.3`` is exactly Lee's published setting and the others shift all five levels together
(``Saliency0.1``: σ from 0.2 % to 0.6 % of the diagonal, neighbourhoods up to 2.4 %; ``Saliency0.7``: σ
from 1.4 % to 4.2 %, surround neighbourhoods up to 16.8 %).  On a 10k-vertex SHREC'07 mesh the edges are
about 1 % of the diagonal, so ``Saliency0.1``'s centre Gaussians hold the vertex alone: it is the finest,
noisiest map, as the paper's scale implies.  ``C`` is the signed Rusinkiewicz mean curvature (``MeanCurv``;
only differences are used, so the sign convention does not matter).

**Speed.** The exact sums need every vertex pair closer than 2σ: at 100k vertices and the largest
surround that is ~10⁹ pairs.  :class:`EuclideanGaussian` evaluates the 27 distinct σ of the four scales
(σ = m ε, equal products shared) with two methods and lets a cost model split them:

* ``exact``, for the small σ: every pair within the largest of them from one KD-tree query, grouped by
  distance into one sparse matrix per σ band; σ_k sums the bands up to its own (the definition itself);
* ``grid``, for the large σ: values and counts splatted trilinearly onto a regular grid of spacing
  ``h = σ / 4``, convolved by FFT with the same truncated kernel (``exp(-r²/2σ_k²)`` for ``r < 2σ``,
  ``σ_k² = σ² - h²/3`` cancelling the variance the two trilinear steps add), interpolated back at the
  vertices.  Its cost depends on the bounding box and σ, not on the neighbourhood size.

Agreement with the exact definition (``benchmarks/bench_local_properties.py --accuracy``; the tables are
in ``docs/properties.md``).  On SHREC'07 mesh 152 (10,543 vertices; 9 of the 27 Gaussians on the grid)
the fast saliency against the exact one: correlation >= 0.9998 for every scale, largest difference 2.5 %
of the range, rms difference 3.5 % of the standard deviation (Saliency0.1 is all exact there, 0 %).
That is within the definition's own sensitivity: moving every vertex by 0.001 of the mean edge length
changes the *exact* saliency by 1.7 % (Saliency0.7) to 41 % (Saliency0.1) of its standard deviation — a
level's normalisation hangs on its single highest vertex and on the mean of its maxima.  On mesh 81
subdivided to 101,890 vertices (20 grid Gaussians) every grid Gaussian, checked against the definition
at 2,000 vertices, is within 3.7 % of its range (rms 0.6-1.5 % of its standard deviation).
"""

from __future__ import annotations

import numpy as np
import scipy.fft as sfft
import scipy.sparse as sp
from scipy.spatial import cKDTree

from .mesh import Mesh

__all__ = ["SCALES", "LEVELS", "SALIENCY_NAMES", "saliency_name", "level_sigmas", "EuclideanGaussian",
           "lee_normalise", "local_maxima", "mesh_saliency", "saliency_provider", "bbox_diagonal"]

#: bump when the properties this module provides change (invalidates cached values, ``core.cache``)
PROVIDER_VERSION = 2

#: The paper's saliency scales: ``ε`` in percent of the bounding-box diagonal (Lee's default is 0.3).
SCALES = (0.1, 0.3, 0.5, 0.7)
#: Lee's five levels, ``σ_i = k ε``.
LEVELS = (2, 3, 4, 5, 6)
SALIENCY_NAMES = tuple(f"Saliency{s}" for s in SCALES)


def saliency_name(scale: float) -> str:
    return f"Saliency{scale}"


def bbox_diagonal(points) -> float:
    """Length of the diagonal of the axis-aligned bounding box (Lee's unit for ε)."""
    p = np.asarray(points, dtype=np.float64)
    return float(np.linalg.norm(p.max(axis=0) - p.min(axis=0))) if len(p) else 0.0


def level_sigmas(diagonal: float, scale: float) -> list[float]:
    """Lee's five σ of the saliency at ``scale`` (ε = ``scale`` % of ``diagonal``)."""
    eps = scale / 100.0 * diagonal
    return [k * eps for k in LEVELS]


_CORNERS = np.array([[a, b, c] for a in (0, 1) for b in (0, 1) for c in (0, 1)])


class EuclideanGaussian:
    """Lee's Gaussian-weighted sums over Euclidean neighbourhoods on one point set, for many σ.

    :meth:`sums` returns, per σ, ``Σ_{|x_j - x_i| < 2σ} w_j exp(-|x_i - x_j|² / 2σ²)`` for each column of
    ``values`` (n, k), the vertex itself included; :meth:`means` divides by the same sum of ones (Lee's ``G``).

    Parameters
    ----------
    points : (n, 3) array
    method : ``"auto"`` (the split between the two methods that :meth:`plan`'s cost model finds
        cheapest), ``"exact"`` or ``"grid"``.
    c : float
        Grid spacing ``h = σ / c`` of the grid method (finer is closer to exact and costs ``c³``).
    max_pairs : int
        Most vertex pairs the exact method may hold at once (16 bytes each); bounds its memory.
    max_cells : int
        Most cells of one FFT grid; a σ whose grid would be larger gets a coarser one (smaller ``c``).
    """

    #: the cost model of :meth:`plan`: seconds per unordered pair found by the KD-tree query, per
    #: pair and σ summed, per grid cell and σ (three FFTs), per vertex and σ (splat and interpolation)
    T_QUERY, T_PAIR, T_CELL, T_VERTEX = 40e-9, 15e-9, 80e-9, 0.3e-6

    def __init__(self, points, method: str = "auto", c: float = 4.0, max_pairs: int = 16_000_000,
                 max_cells: int = 12_000_000):
        if method not in ("auto", "exact", "grid"):
            raise ValueError(f"unknown method {method!r} (auto, exact or grid)")
        if not c >= 2:
            raise ValueError(f"grid resolution c must be at least 2, got {c}")
        self.points = np.asarray(points, dtype=np.float64)
        self.n = len(self.points)
        self.method = method
        self.c = float(c)
        self.max_pairs = int(max_pairs)
        self.max_cells = int(max_cells)
        self.tree = cKDTree(self.points) if self.n else None
        self._lo = self.points.min(axis=0) if self.n else np.zeros(3)
        self._hi = self.points.max(axis=0) if self.n else np.zeros(3)
        self.chosen: dict = {}  # sigma -> "exact" or "grid h=sigma/c", as computed

    # --- cost model -------------------------------------------------------------------------------
    def estimated_pairs(self, radius: float) -> float:
        """Unordered vertex pairs closer than ``radius``, estimated from up to 256 sample vertices."""
        if self.n == 0:
            return 0.0
        idx = np.linspace(0, self.n - 1, min(self.n, 256)).astype(np.int64)
        counts = self.tree.query_ball_point(self.points[idx], radius, return_length=True)
        return float(np.mean(counts) - 1.0) * self.n / 2.0

    def _grid_shape(self, sigma: float):
        """``(h, r, dims, fft_shape)`` of the grid for ``sigma``: spacing σ/c, kernel radius in cells,
        the data grid and the FFT grid (``dims + r``: enough that the circular convolution never wraps
        onto data); c is lowered (to 2 at least) until ``max_cells`` holds."""
        c = self.c
        while True:
            h = sigma / c
            r = int(np.ceil(2.0 * sigma / h))
            dims = np.floor((self._hi - self._lo) / h).astype(np.int64) + 3
            shape = [sfft.next_fast_len(int(d) + r, real=True) for d in dims]
            if int(np.prod(shape)) <= self.max_cells or c <= 2.0:
                return h, r, dims, shape
            c = max(2.0, c * 0.9)

    def plan(self, sigmas) -> dict:
        """``{sigma: "exact" | "grid"}``: what :meth:`sums` will use for each σ.

        The exact σ are always the smallest ones (their cost grows with σ², the grid's falls with σ³);
        ``auto`` picks the split with the least estimated time within ``max_pairs``.
        """
        sig = sorted(set(float(s) for s in sigmas))
        if self.method != "auto" or not sig:
            return {s: self.method for s in sig}
        grid = [int(np.prod(self._grid_shape(s)[3])) * self.T_CELL + self.n * self.T_VERTEX for s in sig]
        best, best_cost = 0, sum(grid)
        pairs = []
        for m in range(1, len(sig) + 1):
            pairs.append(self.estimated_pairs(2.0 * sig[m - 1]))
            if pairs[-1] > self.max_pairs:
                break  # the larger σ have more pairs still
            cost = pairs[-1] * self.T_QUERY + sum(pairs) * self.T_PAIR + sum(grid[m:])
            if cost < best_cost:
                best, best_cost = m, cost
        return {s: ("exact" if i < best else "grid") for i, s in enumerate(sig)}

    # --- sums -----------------------------------------------------------------------------------
    def sums(self, values, sigmas) -> dict:
        """``{sigma: (n, k) sums}`` for ``values`` of shape (n,) or (n, k)."""
        w = np.asarray(values, dtype=np.float64).reshape(self.n, -1)
        plan = self.plan(sigmas)
        out = {}
        exact = [s for s, m in plan.items() if m == "exact"]
        if exact:
            out.update(self._exact(w, exact))
        for s, m in plan.items():
            if m == "grid":
                out[s] = self._grid(w, s)
        return out

    def means(self, values, sigmas) -> dict:
        """``{sigma: G}``: Lee's Gaussian-weighted means of ``values`` ((n,) or (n, k))."""
        v = np.asarray(values, dtype=np.float64)
        w = np.concatenate([v.reshape(self.n, -1), np.ones((self.n, 1))], axis=1)
        out = {}
        for s, tot in self.sums(w, sigmas).items():
            den = tot[:, -1:]
            g = np.divide(tot[:, :-1], den, out=np.zeros_like(tot[:, :-1]), where=den > 0)
            out[s] = g.reshape(v.shape)
        return out

    def _exact(self, w, sigmas) -> dict:
        """The definition itself: every pair within 2 max(σ) from one KD-tree query, grouped by distance
        into one sparse upper-triangular matrix per σ band; σ_k sums the bands up to its own."""
        sig = sorted(sigmas)
        # in the KD-tree's leaf order, neighbours are near in memory: every gather below runs faster
        order = self.tree.indices
        pts = self.points[order]
        w = w[order]
        pairs = cKDTree(pts).query_pairs(2.0 * sig[-1], output_type="ndarray")
        a = pairs[:, 0].astype(np.int32)
        b = pairs[:, 1].astype(np.int32)
        del pairs
        d2 = np.zeros(len(a))
        for ax in range(3):
            x = np.ascontiguousarray(pts[:, ax])
            d2 += np.square(x[a] - x[b])
        # Lee's neighbourhood is open, |x - v| < 2σ: band j holds 2σ_{j-1} <= d < 2σ_j
        band = np.searchsorted(4.0 * np.square(sig), d2, side="right")
        bands = []
        for j in range(len(sig)):
            sel = band == j
            m = sp.csr_matrix((d2[sel], (a[sel], b[sel])), shape=(self.n, self.n))
            bands.append(m)
        del a, b, d2, band
        out = {}
        for k, s in enumerate(sig):
            tot = w.copy()  # the vertex itself, weight exp(0) = 1
            for m in bands[:k + 1]:
                kern = sp.csr_matrix((np.exp(m.data * (-0.5 / (s * s))), m.indices, m.indptr),
                                     shape=m.shape)
                tot += kern @ w + kern.T @ w
            back = np.empty_like(tot)
            back[order] = tot
            out[s] = back
            self.chosen[s] = "exact"
        return out

    def _grid(self, w, sigma: float) -> np.ndarray:
        """Trilinear splat, FFT convolution with the truncated kernel, trilinear interpolation."""
        h, r, dims, shape = self._grid_shape(sigma)
        q = (self.points - (self._lo - h)) / h  # one cell of margin below
        cell = np.floor(q).astype(np.int64)
        f = q - cell
        tw = np.ones((self.n, 8))
        idx = np.empty((self.n, 8), dtype=np.int64)
        for k, off in enumerate(_CORNERS):
            for ax in range(3):
                tw[:, k] *= f[:, ax] if off[ax] else 1.0 - f[:, ax]
            idx[:, k] = np.ravel_multi_index((cell + off).T, dims)
        # the kernel centred on cell 0 with negative offsets wrapped round (circular convolution)
        off = np.arange(-r, r + 1)
        d2 = (off * h)[:, None, None] ** 2 + (off * h)[None, :, None] ** 2 + (off * h)[None, None, :] ** 2
        # the two trilinear steps each add variance h²/6 per axis: take it off the kernel's own
        sk2 = sigma * sigma - h * h / 3.0
        kernel = np.zeros(shape, dtype=np.float32)
        kernel[np.ix_(off % shape[0], off % shape[1], off % shape[2])] = \
            np.exp(-d2 / (2.0 * sk2)) * (d2 < 4.0 * sigma * sigma)
        kf = sfft.rfftn(kernel)
        del kernel
        size = int(np.prod(dims))
        out = np.empty_like(w)
        for col in range(w.shape[1]):
            grid = np.bincount(idx.ravel(), (tw * w[:, col:col + 1]).ravel(), minlength=size)
            conv = sfft.irfftn(sfft.rfftn(grid.astype(np.float32).reshape(dims), shape) * kf, shape)
            conv = conv[:dims[0], :dims[1], :dims[2]].ravel()
            out[:, col] = (conv[idx] * tw).sum(axis=1)
        self.chosen[sigma] = f"grid h=sigma/{sigma / h:.2g}"
        return out


def local_maxima(mesh: Mesh, values, radius: float = 0.0, tree: cKDTree | None = None,
                 tie: float = 1e-9) -> np.ndarray:
    """Boolean mask of the local maxima of ``values``: vertices greater than every mesh neighbour and, if
    ``radius > 0``, than every other vertex closer than ``radius`` (Euclidean).

    "Greater" means by more than ``tie`` times the range of ``values``: two neighbours equal up to
    round-off are both not maxima, so the answer cannot flip with the round-off of another scale or
    placement of the same mesh (a flipped maximum moves Lee's normalisation of a whole saliency level).
    """
    a = mesh.adjacency
    v = np.asarray(values, dtype=np.float64)
    finite = v[np.isfinite(v)]
    eps = tie * float(finite.max() - finite.min()) if len(finite) else 0.0
    deg = np.diff(a.indptr)
    nb_max = np.full(len(v), -np.inf)
    has = deg > 0
    if has.any():
        nb_max[has] = np.maximum.reduceat(v[a.indices], a.indptr[:-1][has])
    peak = (v > nb_max + eps) & has
    if radius > 0 and peak.any():
        tree = tree or cKDTree(mesh.vertices)
        cand = np.flatnonzero(peak)
        near = cKDTree(mesh.vertices[cand]).sparse_distance_matrix(tree, radius, output_type="ndarray")
        i, j = near["i"], near["j"]
        beaten = i[(v[j] >= v[cand[i]] - eps) & (j != cand[i]) & (near["v"] < radius)]
        peak[cand[beaten]] = False
    return peak


def lee_normalise(mesh: Mesh, level, radius: float = 0.0, tree: cKDTree | None = None) -> np.ndarray:
    """Lee's non-linear normalisation: to [0, 1], then times ``(M - m̄)²`` with ``M`` = 1 the global maximum
    and ``m̄`` the mean of the other local maxima (:func:`local_maxima` within ``radius``)."""
    s = np.asarray(level, dtype=np.float64)
    lo, hi = s.min(), s.max()
    if not hi > lo:
        return np.zeros_like(s)
    s = (s - lo) / (hi - lo)
    peaks = local_maxima(mesh, s, radius, tree)
    peaks[np.argmax(s)] = False
    m_bar = float(s[peaks].mean()) if peaks.any() else 0.0
    return s * (1.0 - m_bar) ** 2


def mesh_saliency(mesh: Mesh, mean_curvature=None, scales=SCALES, method: str = "auto",
                  gaussian: EuclideanGaussian | None = None) -> dict:
    """``{"Saliency<s>": (n,) array}`` for each scale ``s`` (ε = s % of the bounding-box diagonal).

    All Gaussians of all scales are computed together (one KD-tree, one pair query for the small σ).
    """
    if mean_curvature is None:
        from .curvature import principal_curvatures

        c = principal_curvatures(mesh)
        mean_curvature = 0.5 * (c.k_min + c.k_max)
    C = np.asarray(mean_curvature, dtype=np.float64)
    diag = bbox_diagonal(mesh.vertices)
    if mesh.n_vertices == 0 or not diag > 0:
        return {saliency_name(s): np.zeros(mesh.n_vertices) for s in scales}
    if gaussian is None:
        # computed in units of the bounding-box diagonal, with the curvature in the same units: every
        # number below is then the same at any scale (1e-6 or 1e6 units), up to the round-off of this step
        lo = mesh.vertices.min(axis=0)
        mesh = Mesh((mesh.vertices - lo) / diag, mesh.faces, mesh.name)
        C, diag = C * diag, 1.0
    gauss = gaussian or EuclideanGaussian(mesh.vertices, method=method)
    # σ = m ε for m in LEVELS (centre) and 2 LEVELS (surround); equal products of two scales share one σ
    sigma_of = {round(m * s, 9): m * s / 100.0 * diag for s in scales for k in LEVELS for m in (k, 2 * k)}
    G = gauss.means(C, list(sigma_of.values()))
    out = {}
    for s in scales:
        total = np.zeros(mesh.n_vertices)
        for k in LEVELS:
            centre, surround = G[sigma_of[round(k * s, 9)]], G[sigma_of[round(2 * k * s, 9)]]
            total += lee_normalise(mesh, np.abs(centre - surround), k * s / 100.0 * diag, gauss.tree)
        out[saliency_name(s)] = total
    return out


def saliency_provider(ctx) -> dict:
    """Registry provider (``properties.PROVIDERS``): Saliency0.1/0.3/0.5/0.7 from the shared curvatures."""
    c = ctx.curvatures
    method = ctx.options.get("saliency_method", "auto")
    return mesh_saliency(ctx.mesh, 0.5 * (c.k_min + c.k_max), method=method)
