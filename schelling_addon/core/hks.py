"""The heat kernel signature (Sun, Ovsjanikov, Guibas 2009) at the paper's five times (section 5F):
``HKS1``, ``HKS26``, ``HKS51``, ``HKS76``, ``HKS101``.

The heat kernel's diagonal ``k_t(x, x) = sum_i exp(-lambda_i t) phi_i(x)^2`` is "the amount of heat
diffused from V to itself within time t" (the paper), summed over the low eigenpairs of
:mod:`.spectral`.

**Times.**  As in Sun et al. and their code, 101 times spaced logarithmically (100 steps) from
``t_min = 4 ln 10 / lambda_max`` to ``t_max = 4 ln 10 / lambda_1``, with ``lambda_max`` the largest
eigenvalue computed and ``lambda_1`` the smallest non-zero one: at ``t_min`` the highest mode computed
still has weight ``exp(-4 ln 10) = 1e-4`` (the ones left out less), at ``t_max`` even the slowest non-zero
mode has decayed to 1e-4.  ``HKSj``
is the j-th of those 101 times, so the paper's five names are five equally spaced (in log t) times from
very small (HKS1) to very large (HKS101).  The times follow the spectrum, so they scale with the mesh's
area and the signature does not depend on its size.  With the default 100 eigenpairs (Sun et al.'s code
is often run with 300) ``t_min`` is about 3 times longer than with 300: the heat kernel's
width ``sqrt(2 t_min)`` at HKS1 is 0.12 R rather than 0.07 R (SHREC'07 175: ``lambda_99 A = 1236``,
``lambda_299 A = 3637``).  300 eigenpairs cost about 6 times the time of 100 (5.7 s against 1.0 s CPU
for that mesh, ``benchmarks/bench_global_spectral.py count``); ``ctx.options["eigenpairs"]`` sets the
count.

**Normalisation.**  Like Sun et al.'s code we leave out the constant modes (one per component; they add
``1 / area`` everywhere and carry no information) and scale each time by the heat trace of the other
modes, and we multiply by the surface area::

    HKS_t(x) = A * sum_{i>0} exp(-lambda_i t) phi_i(x)^2 / sum_{i>0} exp(-lambda_i t)

so the area-weighted mean of every HKS is exactly 1 and the values are free of units and scale, which a
model learned across meshes needs.  This is an affine map of ``k_t(x, x)`` per mesh and time, so the
percentiles ``%(HKS...)`` are those of the raw diagonal.  :func:`heat_kernel_diagonal` gives the raw one.
"""

from __future__ import annotations

import numpy as np

from .mesh import Mesh
from .spectral import Eigenpairs, shared_eigenpairs

#: bump when the definition changes (the property cache then recomputes these values)
PROVIDER_VERSION = 2

__all__ = ["HKS_NAMES", "HKS_STEPS", "HKS_INDICES", "hks_times", "heat_kernel_diagonal",
           "heat_kernel_signature", "hks_properties", "hks_provider"]

HKS_NAMES = ("HKS1", "HKS26", "HKS51", "HKS76", "HKS101")
#: log-spaced steps between t_min and t_max (101 times), as in Sun et al.'s code
HKS_STEPS = 100
#: 1-based positions of the paper's five times among the 101
HKS_INDICES = (1, 26, 51, 76, 101)


def hks_times(eig: Eigenpairs, steps: int = HKS_STEPS) -> np.ndarray:
    """The ``steps + 1`` log-spaced times from ``4 ln 10 / lambda_max`` to ``4 ln 10 / lambda_1``."""
    nonzero = eig.values[~eig.zero]
    if len(nonzero) == 0 or not nonzero.min() > 0:
        raise ValueError("the heat kernel signature needs at least one non-zero eigenvalue")
    t_min = 4.0 * np.log(10.0) / nonzero.max()
    t_max = 4.0 * np.log(10.0) / nonzero.min()
    return np.exp(np.linspace(np.log(t_min), np.log(t_max), steps + 1))


def heat_kernel_diagonal(eig: Eigenpairs, times, constant: bool = True) -> np.ndarray:
    """(n, len(times)) raw ``k_t(x, x) = sum_i exp(-lambda_i t) phi_i(x)^2`` over the computed modes
    (``constant=False`` leaves out the constant modes)."""
    t = np.atleast_1d(np.asarray(times, dtype=np.float64))
    keep = np.ones(eig.k, dtype=bool) if constant else ~eig.zero
    lam = eig.values[keep]
    return (eig.vectors[:, keep] ** 2) @ np.exp(-np.outer(lam, t))


def heat_kernel_signature(eig: Eigenpairs, times) -> np.ndarray:
    """(n, len(times)) the normalised signature of the module docstring (area-weighted mean 1)."""
    t = np.atleast_1d(np.asarray(times, dtype=np.float64))
    keep = ~eig.zero
    lam = eig.values[keep]
    # shifted by the smallest eigenvalue so exp() cannot underflow to 0/0 at long times
    w = np.exp(-np.outer(lam - lam.min(), t))
    return eig.area * ((eig.vectors[:, keep] ** 2) @ w) / w.sum(axis=0)


def hks_properties(mesh: Mesh, eig: Eigenpairs) -> dict:
    """The paper's five HKS properties of ``mesh`` from its eigenpairs."""
    if eig.vectors.shape[0] != mesh.n_vertices:
        raise ValueError(f"{mesh.name}: eigenpairs are for {eig.vectors.shape[0]} vertices, "
                         f"the mesh has {mesh.n_vertices}")
    times = hks_times(eig)[np.asarray(HKS_INDICES) - 1]
    h = heat_kernel_signature(eig, times)
    return {name: h[:, j] for j, name in enumerate(HKS_NAMES)}


def hks_provider(ctx) -> dict:
    """Registry provider (``properties.PROVIDERS``): HKS1 ... HKS101 from the shared eigenpairs."""
    eig = shared_eigenpairs(ctx)
    if eig.zero.all():  # e.g. a mesh of many equal tiny parts: k eigenpairs are only constant modes
        ctx.warn(f"{ctx.mesh.name}: no non-constant eigenpair (too many parts for the eigenpair count); "
                 "HKS set to 0")
        return {name: np.zeros(ctx.mesh.n_vertices) for name in HKS_NAMES}
    return hks_properties(ctx.mesh, eig)
