"""The pair-loop preamble of the SPH sweeps: rows as scalars, x_ij and 1/h_ij.

Every pair sum over a CSR neighbour list (sph/neighbours.py) starts the same way:

    xi0, xi1, xi2 = read_row(x, i)                  # once per row, like 1/h_i
    for k in range(nbr_start[i], nbr_start[i + 1]):
        j = np.uint32(nbr_index[k])                 # numba wraps signed indices, at a cost
        x0, x1, x2 = subtract_row(xi0, xi1, xi2, x, j)          # x_ij = x_i - x_j [m]
        r2 = x0 * x0 + x1 * x1 + x2 * x2
        fac = kernel_gradient_factor(kernel, dim, r2, pair_h_inverse(h_i, h_i_inv, h[j]))
        if fac == 0.0:
            continue                                # beyond the support (Verlet skin)

with h_ij = (h_i + h_j)/2 and grad_i W_ij = fac x_ij (sph.kernels.kernel_gradient_factor;
fac is finite at r = 0, so a coincident pair adds nothing). Vectors are three scalars, zero
beyond dim, so that one pair term serves 1-, 2- and 3-D without small arrays (an allocation
per pair costs more than the pair).

These are plain @njit functions, as sph/kernels.py's: LLVM inlines them into the sweeps,
numba's IR inlining (inline="always") only lengthens the first compile. Measured on
benchmarks/sph_throughput.py's block, a helper for r^2 and the kernel call as well (one call
instead of the three lines above) made both rates sweeps 15-20% slower, and one that also
took x and h as arrays 37% slower on one thread and no faster on two; so the sweeps keep
those lines.
"""
import numpy as np
from numba import njit

#: |det B| below which a particle's shape matrix B is not inverted (fewer than dim
#: independent neighbour directions): the kernel-gradient and momentum corrections skip it.
SINGULAR_SHAPE_DETERMINANT = 1e-3


@njit(cache=True)
def read_row(a, i):
    """Row i of a (n, dim) as three scalars [units of a], 0 beyond dim.

    Read once per row: the sweeps' stores may alias a, so the compiler does not hoist these
    loads out of the neighbour loop itself."""
    dim = a.shape[1]
    return a[i, 0], a[i, 1] if dim > 1 else 0.0, a[i, 2] if dim > 2 else 0.0


@njit(cache=True)
def subtract_row(a0, a1, a2, a, j):
    """(a0, a1, a2) - row j of a (n, dim) [units of a], 0 beyond dim: with (a0, a1, a2) =
    read_row(a, i), the pair difference a_ij = a_i - a_j."""
    dim = a.shape[1]
    d1 = d2 = 0.0
    if dim > 1:
        d1 = a1 - a[j, 1]
    if dim > 2:
        d2 = a2 - a[j, 2]
    return a0 - a[j, 0], d1, d2


@njit(cache=True)
def pair_h_inverse(h_i, h_i_inverse, h_j):
    """1 / h_ij [1/m], h_ij = (h_i + h_j)/2, from h_i, 1/h_i (computed once per row) and h_j
    [m]: no division when the pair has one smoothing length."""
    return h_i_inverse if h_j == h_i else 2.0 / (h_i + h_j)


@njit(cache=True)
def metric_times(mp, d0, d1, d2):
    """(M d)_0, (M d)_1, (M d)_2: a (3, 3) metric M (a point's B^-T, or I) applied to the
    pair vector d."""
    return (mp[0, 0] * d0 + mp[0, 1] * d1 + mp[0, 2] * d2,
            mp[1, 0] * d0 + mp[1, 1] * d1 + mp[1, 2] * d2,
            mp[2, 0] * d0 + mp[2, 1] * d1 + mp[2, 2] * d2)


@njit(cache=True)
def point_shape_matrix(dim, n_real, i, shape_matrix, ghost_source, ghost_reflection):
    """The kernel-gradient correction's shape matrix B (dim, dim) of point i: its own for a
    real particle (i < n_real), R B_source R^T for a ghost (R its reflection), by explicit
    loops (BLAS calls on 2 x 2 and 3 x 3 blocks cost more than the products)."""
    if i < n_real:
        return shape_matrix[i, :dim, :dim].copy()
    g = i - n_real
    r = ghost_reflection[g]
    b = shape_matrix[ghost_source[g]]
    out = np.zeros((dim, dim))
    for a in range(dim):
        for c in range(dim):
            acc = 0.0
            for k in range(dim):
                for m in range(dim):
                    acc += r[a, k] * b[k, m] * r[c, m]
            out[a, c] = acc
    return out


@njit(cache=True)
def small_determinant(b, dim):
    """det of the leading dim x dim block of b (dim <= 3), by cofactors."""
    if dim == 1:
        return b[0, 0]
    if dim == 2:
        return b[0, 0] * b[1, 1] - b[0, 1] * b[1, 0]
    return (b[0, 0] * (b[1, 1] * b[2, 2] - b[1, 2] * b[2, 1])
            - b[0, 1] * (b[1, 0] * b[2, 2] - b[1, 2] * b[2, 0])
            + b[0, 2] * (b[1, 0] * b[2, 1] - b[1, 1] * b[2, 0]))


@njit(cache=True)
def small_inverse(b, dim, det):
    """The inverse (dim, dim) of the leading dim x dim block of b (dim <= 3), whose
    determinant is det (small_determinant, not zero): the adjugate over det. For the 2 x 2
    and 3 x 3 shape matrices this is several times faster than a LAPACK call, and as
    accurate for the well-conditioned ones the corrections invert (|det| >=
    SINGULAR_SHAPE_DETERMINANT)."""
    out = np.empty((dim, dim))
    f = 1.0 / det
    if dim == 1:
        out[0, 0] = f
    elif dim == 2:
        out[0, 0] = b[1, 1] * f
        out[0, 1] = -b[0, 1] * f
        out[1, 0] = -b[1, 0] * f
        out[1, 1] = b[0, 0] * f
    else:
        out[0, 0] = (b[1, 1] * b[2, 2] - b[1, 2] * b[2, 1]) * f
        out[0, 1] = (b[0, 2] * b[2, 1] - b[0, 1] * b[2, 2]) * f
        out[0, 2] = (b[0, 1] * b[1, 2] - b[0, 2] * b[1, 1]) * f
        out[1, 0] = (b[1, 2] * b[2, 0] - b[1, 0] * b[2, 2]) * f
        out[1, 1] = (b[0, 0] * b[2, 2] - b[0, 2] * b[2, 0]) * f
        out[1, 2] = (b[0, 2] * b[1, 0] - b[0, 0] * b[1, 2]) * f
        out[2, 0] = (b[1, 0] * b[2, 1] - b[1, 1] * b[2, 0]) * f
        out[2, 1] = (b[0, 1] * b[2, 0] - b[0, 0] * b[2, 1]) * f
        out[2, 2] = (b[0, 0] * b[1, 1] - b[0, 1] * b[1, 0]) * f
    return out
