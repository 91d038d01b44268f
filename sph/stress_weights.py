"""The SPH force of a unit uniform stress, its sensitivity to the stress weights, and the
traction the particle lattice carries.

A particle's stress weight w (Particles.stress_weight; 1 - alpha in a transition band)
scales its stress in eq. (18). For the unit stress sigma = I (p = -1, s = 0) at rest the
momentum sum gives each real particle the force

    G_i = m_i dv_i/dt = sum_j m_i m_j (w_i / rho_i^2 + w_j / rho_j^2) grad_i W_ij,

linear in the weights, a ghost j taking the weight of its source (its stress is the mirror
image R I R^T = I). `compute_stress_weight_sensitivity` gives the matrix dG/dw of that sum,
pair by pair, so that dG @ w = G (what sph.rates.compute_momentum_and_energy_rates returns
for sigma = I, v = 0, times m, to round-off). `lattice_traction_factor` is the fraction of a
uniform stress that the initial lattice carries across a plane.
"""
import numpy as np
from numba import njit

from .kernels import kernel_gradient_factor
from .pairs import pair_h_inverse, read_row, subtract_row
from .rates import compute_shape_matrix


@njit(cache=True)
def compute_stress_weight_sensitivity(kernel, x, m, rho, h, nbr_start, nbr_index, n_real,
                                      ghost_source, out_rows, out_cols, out_vals):
    """dG_i/dw_q of the unit-stress forces G (module docstring) as sparse triplets; returns
    their count.

    kernel: sph.kernels id; x (n, dim) [m]; m, rho, h (n,) [kg, kg/m^3, m] of the real
    particles and the ghosts after them; nbr_start, nbr_index: CSR neighbours of the rows
    0..n_real-1; ghost_source (n - n_real,) the real particle each ghost mirrors.
    out_rows, out_cols (int64), out_vals (float) [m^(dim-1)]: overwritten from the start,
    2 dim entries per pair within the support (row i dim + a, columns i and q, q = j or the
    ghost j's source), at most 2 dim nbr_start[n_real]; entries of one (row, column) are
    to be summed (scipy.sparse's coo/csr constructors do).
    """
    dim = x.shape[1]
    cnt = 0
    for i in range(n_real):
        xi0, xi1, xi2 = read_row(x, i)
        hi = h[i]
        hi_inv = 1.0 / hi
        for k in range(nbr_start[i], nbr_start[i + 1]):
            j = np.uint32(nbr_index[k])
            d0, d1, d2 = subtract_row(xi0, xi1, xi2, x, j)
            r2 = d0 * d0 + d1 * d1 + d2 * d2
            fac = kernel_gradient_factor(kernel, dim, r2, pair_h_inverse(hi, hi_inv, h[j]))
            if fac == 0.0:
                continue   # beyond the support; a coincident pair adds zeros
            fac *= m[i] * m[j]
            q = np.int64(j) if j < n_real else ghost_source[j - n_real]
            rho2_i = rho[i] * rho[i]
            rho2_j = rho[j] * rho[j]
            for a in range(dim):
                g = fac * (d0 if a == 0 else (d1 if a == 1 else d2))   # m_i m_j grad_i W_ij
                out_rows[cnt] = i * dim + a
                out_cols[cnt] = i
                out_vals[cnt] = g / rho2_i
                out_rows[cnt + 1] = i * dim + a
                out_cols[cnt + 1] = q
                out_vals[cnt + 1] = g / rho2_j
                cnt += 2
    return cnt


def lattice_traction_factor(kernel, ps):
    """b = tr(B) / dim [-], the median over the real particles of sph.Particles ps (those
    with a full support are the majority): B_i = sum_j V_j (x_j - x_i) (x) grad_i W_ij
    (sph.rates.compute_shape_matrix) with ps's current neighbour lists and ghosts.

    A uniform stress sigma is carried across any plane of the lattice as b sigma, not sigma
    (b = 0.9908 for the cubic spline at h = 1.2 dx in 2-D; tests/unit/sph/test_stress_weights.py):
    a coupled model whose other side carries sigma divides the SPH stress weights by b."""
    n = ps.n_total
    shape = np.zeros((ps.n_real, 3, 3))
    compute_shape_matrix(kernel, ps.x[:n], ps.m[:n], ps.rho[:n], ps.h[:n], ps.nbr_start,
                         ps.nbr_index, ps.n_real, shape)
    return float(np.median(np.trace(shape, axis1=1, axis2=2)) / ps.dim)
