"""The stress that makes particles at rest an equilibrium of the discrete momentum equation.

At rest (v = 0, so Pi_ij = 0) the momentum equation, the paper's eq. (18), gives each real
particle the force

    F_i = m_i dv_i/dt = sum_j m_i m_j (T_i + T_j) . grad_i W_ij,   T = w sigma M / rho^2,

with M = I, or M = B^-T with the momentum correction (sph/corrected_momentum.py), and a ghost
j carrying S sigma_source S^T plus its hydrostatic lift (sph/boundaries.py). F is affine in
the real particles' stresses: F = A sigma + (the lift's part). An analytic stress that
balances the body forces in the continuum (the geostatic state, coupling/geostatic.py) does
not balance them in these sums: the lattice carries b sigma (b = tr B / dim = 0.9908 for the
cubic spline at h = 1.2 dx in 2-D, sph/stress_weights.py), and a free surface truncates the
support (measured on scenes/soil_column.toml: docs/sph.md, section 3).

`build_stress_force_operator` applies A (`compute_stress_forces`, the pair sum above) and its
transpose (`compute_stress_forces_adjoint`) without forming it, and `solve_stress_correction`
finds by LSQR the deviatoric change ds of least sum_k V_k |ds_k|^2 (the discrete L2 norm)
with A ds = -r, r the force residual of the analytic state: the statically admissible stress
of the discrete equations nearest to the analytic one. The pressure, hence the density and
the mass (tied to the pressure by the equation of state), stays as it was.
"""
import numpy as np
from numba import njit, prange
from scipy.sparse.linalg import LinearOperator, lsqr

from .kernels import kernel_gradient_factor
from .pairs import (SINGULAR_SHAPE_DETERMINANT, metric_times, pair_h_inverse, point_shape_matrix,
                    read_row, small_determinant, small_inverse, subtract_row)


def _deviatoric_basis():
    """(5, 3, 3): an orthonormal (Frobenius) basis of the symmetric traceless tensors."""
    e = np.zeros((5, 3, 3))
    e[0, 0, 0], e[0, 1, 1] = 1.0, -1.0
    e[1, 0, 0], e[1, 1, 1], e[1, 2, 2] = 1.0, 1.0, -2.0
    for u, (a, b) in zip((2, 3, 4), ((0, 1), (0, 2), (1, 2))):
        e[u, a, b] = e[u, b, a] = 1.0
    return e / np.linalg.norm(e, axis=(1, 2))[:, None, None]


DEVIATORIC_BASIS_TENSORS = _deviatoric_basis()


@njit(cache=True, parallel=True)
def compute_stress_metric(dim, n_real, n_total, shape_matrix, ghost_source, ghost_reflection,
                          corrected, out_metric):
    """M (n_total, 3, 3) overwritten: B^-T of each point's shape matrix if corrected (a ghost
    takes R B_source R^T, a nearly singular B gives I, as sph/corrected_momentum.py does),
    else I. shape_matrix (n_real, 3, 3) is read only if corrected."""
    for i in prange(n_total):
        out_metric[i] = 0.0
        for a in range(3):
            out_metric[i, a, a] = 1.0
        if not corrected:
            continue
        b = point_shape_matrix(dim, n_real, i, shape_matrix, ghost_source, ghost_reflection)
        det = small_determinant(b, dim)
        if abs(det) < SINGULAR_SHAPE_DETERMINANT:
            continue
        out_metric[i, :dim, :dim] = small_inverse(b, dim, det).T


@njit(cache=True)
def _pair_side(side, i, j, ci, cj, m, fac, metric, d0, d1, d2):
    """One side of pair (i, j) in eq. (18)'s sum: the point p (i for side 0, j for side 1),
    its coefficient m_j w_i / rho_i^2 fac (or m_i w_j / rho_j^2 fac) and the pair vector
    through its metric, M_p d; shared by the operator and its transpose."""
    p = np.int64(i) if side == 0 else np.int64(j)
    coef = (ci * m[j] if side == 0 else cj * m[i]) * fac
    g0, g1, g2 = metric_times(metric[p], d0, d1, d2)
    return p, coef, g0, g1, g2


@njit(cache=True, parallel=True)
def compute_stress_forces(kernel, x, m, rho, h, w, metric, nbr_start, nbr_index, n_real,
                          stress, out_force):
    """F = A sigma (module docstring) [N], out_force (n_real, dim) overwritten.

    kernel: sph.kernels id; x (n, dim) [m]; m, rho, h, w (n,) [kg, kg/m^3, m, -] of the real
    particles and the ghosts after them; metric (n, 3, 3) M from compute_stress_metric;
    nbr_start, nbr_index: CSR neighbours of the rows 0..n_real-1 (full rows); stress (n, 3, 3)
    [Pa] of every point, a ghost's S sigma_source S^T (mirror_stress_to_ghosts). The ghosts'
    own part of their stress (the hydrostatic lift) is not in A: F_sweep = A sigma + const.
    """
    dim = x.shape[1]
    for i in prange(n_real):
        f0 = f1 = f2 = 0.0
        xi0, xi1, xi2 = read_row(x, i)
        hi = h[i]
        hi_inv = 1.0 / hi
        ci = m[i] * w[i] / (rho[i] * rho[i])
        for k in range(nbr_start[i], nbr_start[i + 1]):
            j = np.uint32(nbr_index[k])
            d0, d1, d2 = subtract_row(xi0, xi1, xi2, x, j)
            fac = kernel_gradient_factor(kernel, dim, d0 * d0 + d1 * d1 + d2 * d2,
                                         pair_h_inverse(hi, hi_inv, h[j]))
            if fac == 0.0:
                continue   # beyond the support; a coincident pair adds nothing
            cj = m[j] * w[j] / (rho[j] * rho[j])
            for side in range(2):
                p, coef, g0, g1, g2 = _pair_side(side, i, j, ci, cj, m, fac, metric, d0, d1, d2)
                sp = stress[p]
                f0 += coef * (sp[0, 0] * g0 + sp[0, 1] * g1 + sp[0, 2] * g2)
                f1 += coef * (sp[1, 0] * g0 + sp[1, 1] * g1 + sp[1, 2] * g2)
                f2 += coef * (sp[2, 0] * g0 + sp[2, 1] * g1 + sp[2, 2] * g2)
        out_force[i, 0] = f0
        if dim > 1:
            out_force[i, 1] = f1
        if dim > 2:
            out_force[i, 2] = f2


@njit(cache=True, parallel=True)
def mirror_stress_to_ghosts(n_real, n_ghost, ghost_source, ghost_stress_map, inout_stress):
    """inout_stress[ghost] = S sigma_source S^T (n_total, 3, 3) [Pa]."""
    for g in prange(n_ghost):
        inout_stress[n_real + g] = (ghost_stress_map[g] @ inout_stress[ghost_source[g]]
                                    @ ghost_stress_map[g].T)


@njit(cache=True)
def fold_ghost_gradient(n_real, n_ghost, ghost_source, ghost_stress_map, inout_g):
    """The transpose of mirror_stress_to_ghosts: G_source += S^T G_ghost S, inout_g
    (n_total, 3, 3). Serial: ghosts of one source add into it (a ghost's source is always
    real, S the composed map of a corner ghost)."""
    for g in range(n_ghost):
        q = ghost_source[g]
        inout_g[q] += ghost_stress_map[g].T @ inout_g[n_real + g] @ ghost_stress_map[g]


@njit(cache=True)
def compute_stress_forces_adjoint(kernel, x, m, rho, h, w, metric, nbr_start, nbr_index,
                                  n_real, y, out_g):
    """G = A^T y over every point: out_g (n_total, 3, 3) overwritten with d(sum_i y_i . F_i)
    / d sigma_p, the entries of each sigma_p taken as independent (a symmetric change E
    changes y . F by G : E); a ghost's is to be folded into its source
    (fold_ghost_gradient). y (n_real, dim) [-]; the other arguments as
    compute_stress_forces. Serial: each pair scatters into both points."""
    dim = x.shape[1]
    out_g[:] = 0.0
    for i in range(n_real):
        xi0, xi1, xi2 = read_row(x, i)
        hi = h[i]
        hi_inv = 1.0 / hi
        y0, y1, y2 = read_row(y, i)
        ci = m[i] * w[i] / (rho[i] * rho[i])
        for k in range(nbr_start[i], nbr_start[i + 1]):
            j = np.uint32(nbr_index[k])
            d0, d1, d2 = subtract_row(xi0, xi1, xi2, x, j)
            fac = kernel_gradient_factor(kernel, dim, d0 * d0 + d1 * d1 + d2 * d2,
                                         pair_h_inverse(hi, hi_inv, h[j]))
            if fac == 0.0:
                continue
            cj = m[j] * w[j] / (rho[j] * rho[j])
            for side in range(2):
                p, coef, g0, g1, g2 = _pair_side(side, i, j, ci, cj, m, fac, metric, d0, d1, d2)
                gp = out_g[p]
                gp[0, 0] += coef * y0 * g0
                gp[0, 1] += coef * y0 * g1
                gp[0, 2] += coef * y0 * g2
                gp[1, 0] += coef * y1 * g0
                gp[1, 1] += coef * y1 * g1
                gp[1, 2] += coef * y1 * g2
                gp[2, 0] += coef * y2 * g0
                gp[2, 1] += coef * y2 * g1
                gp[2, 2] += coef * y2 * g2


@njit(cache=True, parallel=True)
def compute_kernel_gradient_sum(kernel, x, m, rho, h, nbr_start, nbr_index, n_real, out):
    """s_i = sum_j V_j grad_i W_ij [1/m], V = m / rho, out (n_real, dim) overwritten: zero
    (to round-off on a lattice) where the support is full, ghosts included; at a free
    surface it points into the body (grad_i W_ij points from i towards j)."""
    dim = x.shape[1]
    for i in prange(n_real):
        s0 = s1 = s2 = 0.0
        xi0, xi1, xi2 = read_row(x, i)
        hi = h[i]
        hi_inv = 1.0 / hi
        for k in range(nbr_start[i], nbr_start[i + 1]):
            j = np.uint32(nbr_index[k])
            d0, d1, d2 = subtract_row(xi0, xi1, xi2, x, j)
            fac = kernel_gradient_factor(kernel, dim, d0 * d0 + d1 * d1 + d2 * d2,
                                         pair_h_inverse(hi, hi_inv, h[j]))
            vj = m[j] / rho[j] * fac
            s0 += vj * d0
            s1 += vj * d1
            s2 += vj * d2
        out[i, 0] = s0
        if dim > 1:
            out[i, 1] = s1
        if dim > 2:
            out[i, 2] = s2


def build_stress_force_operator(kernel, ps, metric):
    """(forward, adjoint) of A for sph.Particles ps (neighbour lists and ghosts built):
    forward(sigma (n_real, 3, 3)) -> F (n_real, dim) [N], adjoint(y (n_real, dim)) ->
    G (n_real, 3, 3), with the current positions, masses, densities and stress weights."""
    n, nt, dim = ps.n_real, ps.n_total, ps.dim
    args = (kernel, ps.x[:nt], ps.m[:nt], ps.rho[:nt], ps.h[:nt], ps.stress_weight[:nt], metric,
            ps.nbr_start, ps.nbr_index, n)
    ghosts = (n, ps.n_ghost, ps.ghost_source, ps.ghost_stress_map)
    work = np.zeros((nt, 3, 3))

    def forward(sigma):
        work[:n] = sigma
        mirror_stress_to_ghosts(*ghosts, work)
        out = np.zeros((n, dim))
        compute_stress_forces(*args, work, out)
        return out

    def adjoint(y):
        compute_stress_forces_adjoint(*args, np.ascontiguousarray(y), work)
        fold_ghost_gradient(*ghosts, work)
        return work[:n].copy()
    return forward, adjoint


def solve_stress_correction(forward, adjoint, target, volume, unknown, equation, tol=1e-14,
                            iter_lim=None):
    """The deviatoric stress change ds (n, 3, 3) [Pa] of least sum_k V_k |ds_k|^2 that changes
    the forces by A ds = target on the equations kept, by matrix-free LSQR (the least-norm
    solution of a consistent system, the least-squares one otherwise).

    forward, adjoint: from build_stress_force_operator; target (n, dim) [N], minus the
    residual; volume (n,) [m^dim]; unknown (n,) bool: the particles whose stress may change;
    equation (n,) bool: the particles whose balance is imposed. Returns (ds, LSQR's
    iteration count).
    """
    n, dim = target.shape
    basis = DEVIATORIC_BASIS_TENSORS
    scale = np.where(unknown, 1.0 / np.sqrt(volume), 0.0)      # (n,)
    rows = np.repeat(equation, dim)

    def to_stress(c):
        return np.einsum("ku,uab->kab", c.reshape(n, 5) * scale[:, None], basis)

    def matvec(c):
        return np.where(rows, forward(to_stress(np.ravel(c))).reshape(-1), 0.0)

    def rmatvec(y):
        g = adjoint(np.where(rows, np.ravel(y), 0.0).reshape(n, dim))
        return (np.einsum("kab,uab->ku", g, basis) * scale[:, None]).reshape(-1)

    op = LinearOperator((n * dim, n * 5), matvec=matvec, rmatvec=rmatvec, dtype=float)
    sol = lsqr(op, np.where(rows, target.reshape(-1), 0.0), atol=tol, btol=tol, conlim=1e12,
               iter_lim=iter_lim or 20 * n * dim)
    return to_stress(sol[0]), int(sol[2])
