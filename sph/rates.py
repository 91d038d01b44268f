"""SPH rates: the pair sums of the conservation equations (paper section 3.1-3.2).

Two sweeps over one CSR neighbour list (see sph/neighbours.py); each pair of real particles
is evaluated once and applied to both (see compute_momentum_and_energy_rates):

- `compute_momentum_and_energy_rates`: momentum with artificial viscosity, eq. (18), and
  energy, eq. (11), at x_n with the stress sigma_n (tension-positive, sigma = -p I + s):

      dv_i/dt = sum_j m_j (sigma_i/rho_i^2 + sigma_j/rho_j^2 - Pi_ij I) . grad_i W_ij
      de_i/dt = -1/2 sum_j m_j (sigma_i/rho_i^2 + sigma_j/rho_j^2 - Pi_ij I) : (v_ij (x) grad_i W_ij)

  (the paper writes eq. (10) with a compression-positive sign). The per-particle factor
  w sigma / rho^2 comes from `compute_stress_over_density_squared`. Pi_ij is eq. (12)-(17):
  Pi_ij = (-alpha c_ij mu_ij + beta mu_ij^2) / rho_ij when v_ij . x_ij < 0, else 0;
  mu_ij = h_ij v_ij . x_ij / (x_ij^2 + eps0 h_ij^2). Each pair term is antisymmetric in
  (i, j), so the sum of m_i dv_i/dt over all particles is zero to round-off (momentum) and
  sum m_i (v_i . dv_i/dt + de_i/dt) is zero (energy); evaluated once per pair, it is
  applied as an equal and opposite force.

- `compute_velocity_gradient_and_density_rate`: at x_{n+1} with v_{n+1/2}
      L_i = sum_j V_j (v_j - v_i) (x) grad_i W_ij          (velocity gradient, 1/s)
      drho_i/dt = rho_i sum_j V_j (v_i - v_j) . grad_i W_ij  (continuity, eq. 9)
  with V_j = m_j / rho_j (`compute_particle_volume`). The kernel-gradient correction has
  its own (gather) sweep for the shape matrix B_i = sum_j V_j (x_j - x_i) (x) grad_i W_ij.

Rows are the real particles 0..n_real-1; columns may be ghosts. Pairs use h_ij = (h_i+h_j)/2;
the pair preamble (x_ij, r^2, grad W) is sph/pairs.py's.
"""
import math

import numpy as np
from numba import njit, prange

from .kernels import kernel_derivative, kernel_gradient_factor, kernel_support, kernel_value
from .pairs import (SINGULAR_SHAPE_DETERMINANT, pair_h_inverse, read_row, small_determinant,
                    small_inverse, subtract_row)


@njit(cache=True, parallel=True)
def compute_particle_volume(n, m, rho, out_volume):
    """V = m / rho [m^3] for the first n points (real and ghost); out_volume overwritten."""
    for i in prange(n):
        out_volume[i] = m[i] / rho[i]


@njit(cache=True, parallel=True)
def compute_stress_over_density_squared(n, p, s, rho, w, out):
    """w sigma / rho^2 [Pa m^6/kg^2] with sigma = -p I + s, in the order xx, yy, zz, xy, xz,
    yz, for the first n points; out (n, 6) overwritten. The per-particle factor of eq. (18),
    computed once per particle instead of per pair."""
    for i in prange(n):
        f = w[i] / (rho[i] * rho[i])
        out[i, 0] = (s[i, 0, 0] - p[i]) * f
        out[i, 1] = (s[i, 1, 1] - p[i]) * f
        out[i, 2] = (s[i, 2, 2] - p[i]) * f
        out[i, 3] = s[i, 0, 1] * f
        out[i, 4] = s[i, 0, 2] * f
        out[i, 5] = s[i, 1, 2] * f


#: The sweeps run over chunks of rows in parallel; at least 2, so that 1 and 2 threads give
#: the same sums (see sweep_chunks).
MIN_SWEEP_CHUNKS = 2


def sweep_chunks(threads):
    """Number of row chunks of the pair sweeps on `threads` threads: max(2, threads)."""
    return max(MIN_SWEEP_CHUNKS, int(threads))


@njit(cache=True, parallel=True)
def compute_momentum_and_energy_rates(kernel, x, v, m, rho, stress_over_rho2, h, c, w, nbr_start,
                                      nbr_index, nbr_upper, n_real, alpha, beta, eps0, chunk_buffer,
                                      out_dv_dt, out_dv_dt_mirror, out_mirror_power, out_de_dt,
                                      mirror_start=-1):
    """Momentum (18) and energy (11) rates; see the module docstring.

    x, v (n, dim) [m, m/s]; m, rho, h, c (n,) [kg, kg/m^3, m, m/s];
    stress_over_rho2 (n, 6) w sigma / rho^2 from compute_stress_over_density_squared;
    w (n,) [-] the share of each particle's stress (1; 1 - alpha in a transition band: the
    pair term uses w_i sigma_i and w_j sigma_j, the viscosity (w_i + w_j)/2 Pi_ij);
    alpha, beta, eps0: artificial viscosity parameters [-]; chunk_buffer
    (chunks - 1, n_real, >= 4) work space (see below).
    out_dv_dt (n_real, dim) [m/s^2] overwritten: all pair forces; out_dv_dt_mirror
    (n_real, dim) overwritten: the part of out_dv_dt due to ghost neighbours (j >=
    mirror_start, -1 for n_real; under MPI the halo, other ranks' particles, lies
    between n_real and mirror_start: its pairs belong to the real row alone, as a
    ghost's do, but they are internal forces), i.e. the boundary's reaction;
    out_mirror_power (n_real,) [W/kg] overwritten: the energy the ghost pairs bring
    into the real particles, sum_g 1/2 f_ig . (v_i + v_g) (the other half of each pair's
    work, -1/2 f_ig . v_ig, is in de_dt); it vanishes in sum for symmetry planes (the
    mirrored system conserves energy and is twice the real one);
    out_de_dt (n_real,) [J/kg/s] overwritten.

    Each pair of real particles is evaluated once, in the row of its lower index (the
    row's first nbr_upper[i] columns, sph.neighbours.order_rows_upper_first), and
    applied to both: f = (sigma_i/rho_i^2 + sigma_j/rho_j^2 - Pi I) . grad_i W_ij is
    symmetric in the stress and antisymmetric in grad W, so dv_i += m_j f, dv_j -= m_i f,
    and de_i, de_j both take -1/2 m f . v_ij (momentum is conserved pair by pair). The rows
    are split into chunk_buffer.shape[0] + 1 contiguous chunks run in parallel; chunk 0
    writes into the outputs, chunk b > 0 into chunk_buffer[b - 1] (dv, de), summed at the
    end. A pair with a ghost belongs to its real row alone.

    Pi_ij is evaluated without a branch, with mu_ij taken from min(v_ij . x_ij, 0): an
    unpredictable branch per pair cost more than the division it saved.

    A pair of two particles of stress weight 0 (the outer part of a transition band, slaved
    to the far field) is skipped: its stress terms are w sigma = 0 and its viscosity
    (w_i + w_j)/2 Pi_ij = 0, so it would add signed zeros to sums that start at +0.0, which
    leaves every sum bitwise as it is.
    """
    dim = x.shape[1]
    sr = stress_over_rho2
    first_mirror = n_real if mirror_start < 0 else mirror_start
    n_chunks = chunk_buffer.shape[0] + 1
    rows = (n_real + n_chunks - 1) // n_chunks
    out_dv_dt[:n_real] = 0.0
    out_de_dt[:n_real] = 0.0
    chunk_buffer[:, :, :4] = 0.0
    for chunk in prange(n_chunks):
        for i in range(chunk * rows, min((chunk + 1) * rows, n_real)):
            # scalars, not small arrays: an allocation per pair costs more than the pair
            a0 = a1 = a2 = 0.0
            b0 = b1 = b2 = 0.0
            dei = 0.0
            power = 0.0
            wi = w[i]
            slaved = wi == 0.0   # a pair of two such particles adds exactly nothing
            mi = m[i]
            si00 = sr[i, 0]
            si11 = sr[i, 1]
            si22 = sr[i, 2]
            si01 = sr[i, 3]
            si02 = sr[i, 4]
            si12 = sr[i, 5]
            ci = c[i]
            rhoi = rho[i]
            hi = h[i]
            hi_inv = 1.0 / hi
            xi0, xi1, xi2 = read_row(x, i)
            vi0, vi1, vi2 = read_row(v, i)
            # the columns j > i (order_rows_upper_first); j < i were done in row j
            for k in range(nbr_start[i], nbr_start[i] + nbr_upper[i]):
                # unsigned: numba wraps negative indices, at a cost per array access
                j = np.uint32(nbr_index[k])
                if slaved and w[j] == 0.0:
                    continue   # w_i = w_j = 0: no stress, no viscosity (see the docstring)
                x0, x1, x2 = subtract_row(xi0, xi1, xi2, x, j)
                r2 = x0 * x0 + x1 * x1 + x2 * x2
                hj = h[j]
                hij = 0.5 * (hi + hj)
                fac = kernel_gradient_factor(kernel, dim, r2, pair_h_inverse(hi, hi_inv, hj))
                if fac == 0.0:
                    continue   # beyond the support (a Verlet skin lists such pairs)
                v0, v1, v2 = subtract_row(vi0, vi1, vi2, v, j)
                # eq. (12)-(17) with mu = h_ij vxn / d, d = r^2 + eps0 h_ij^2, vxn = min(v.x, 0):
                # Pi = (w_i+w_j)/2 (-alpha c_ij mu + beta mu^2) / rho_ij, one division
                vxn = min(v0 * x0 + v1 * x1 + v2 * x2, 0.0)
                d = r2 + eps0 * hij * hij
                pi_ij = ((wi + w[j]) * hij * vxn
                         * (-alpha * 0.5 * (ci + c[j]) * d + beta * hij * vxn)
                         / (d * d * (rhoi + rho[j])))
                g0 = x0 * fac
                g1 = x1 * fac
                g2 = x2 * fac
                # f = (sigma_i/rho_i^2 + sigma_j/rho_j^2 - Pi I) . grad W (g2 = 0 in 2-D)
                t00 = si00 + sr[j, 0] - pi_ij
                t11 = si11 + sr[j, 1] - pi_ij
                t22 = si22 + sr[j, 2] - pi_ij
                t01 = si01 + sr[j, 3]
                t02 = si02 + sr[j, 4]
                t12 = si12 + sr[j, 5]
                f0 = t00 * g0 + t01 * g1 + t02 * g2
                f1 = t01 * g0 + t11 * g1 + t12 * g2
                f2 = t02 * g0 + t12 * g1 + t22 * g2
                if dim < 3:
                    f2 = 0.0
                if dim < 2:
                    f1 = 0.0
                fv = -0.5 * (f0 * v0 + f1 * v1 + f2 * v2)
                mj = m[j]
                a0 += mj * f0
                a1 += mj * f1
                a2 += mj * f2
                dei += mj * fv
                if j >= n_real:
                    if j >= first_mirror:
                        b0 += mj * f0
                        b1 += mj * f1
                        b2 += mj * f2
                        work = f0 * (vi0 + v[j, 0])
                        if dim > 1:
                            work += f1 * (vi1 + v[j, 1])
                        if dim > 2:
                            work += f2 * (vi2 + v[j, 2])
                        power += 0.5 * mj * work
                elif chunk == 0:
                    out_dv_dt[j, 0] -= mi * f0
                    if dim > 1:
                        out_dv_dt[j, 1] -= mi * f1
                    if dim > 2:
                        out_dv_dt[j, 2] -= mi * f2
                    out_de_dt[j] += mi * fv
                else:
                    buf = chunk_buffer[chunk - 1]
                    buf[j, 0] -= mi * f0
                    buf[j, 1] -= mi * f1
                    buf[j, 2] -= mi * f2
                    buf[j, 3] += mi * fv
            if chunk == 0:
                out_dv_dt[i, 0] += a0
                if dim > 1:
                    out_dv_dt[i, 1] += a1
                if dim > 2:
                    out_dv_dt[i, 2] += a2
                out_de_dt[i] += dei
            else:
                buf = chunk_buffer[chunk - 1]
                buf[i, 0] += a0
                buf[i, 1] += a1
                buf[i, 2] += a2
                buf[i, 3] += dei
            out_dv_dt_mirror[i, 0] = b0
            if dim > 1:
                out_dv_dt_mirror[i, 1] = b1
            if dim > 2:
                out_dv_dt_mirror[i, 2] = b2
            out_mirror_power[i] = power
    for i in prange(n_real):
        for chunk in range(n_chunks - 1):
            for a in range(dim):
                out_dv_dt[i, a] += chunk_buffer[chunk, i, a]
            out_de_dt[i] += chunk_buffer[chunk, i, 3]


@njit(cache=True, parallel=True)
def compute_velocity_gradient_and_density_rate(kernel, x, v, volume, rho, h, nbr_start, nbr_index,
                                               nbr_upper, n_real, chunk_buffer,
                                               out_velocity_gradient, out_drho_dt):
    """Velocity gradient L and continuity rate, eq. (9).

    x, v, rho, h, nbr_upper as in compute_momentum_and_energy_rates; volume (n,) [m^3] V = m / rho
    from compute_particle_volume; chunk_buffer (chunks - 1, n_real, 9) work space.
    out_velocity_gradient (n_real, 3, 3) [1/s] and out_drho_dt (n_real,) [kg/m^3/s]
    overwritten. In 2-D the third row and column of L are zero.

    Pairs of real particles are evaluated once, as in compute_momentum_and_energy_rates:
    with T = (v_j - v_i) (x) grad_i W_ij, L_i += V_j T and L_j += V_i T.
    """
    dim = x.shape[1]
    n_chunks = chunk_buffer.shape[0] + 1
    rows = (n_real + n_chunks - 1) // n_chunks
    out9 = out_velocity_gradient.reshape(out_velocity_gradient.shape[0], 9)
    out9[:n_real] = 0.0
    chunk_buffer[:] = 0.0
    for chunk in prange(n_chunks):
        acc = out9 if chunk == 0 else chunk_buffer[chunk - 1]
        for i in range(chunk * rows, min((chunk + 1) * rows, n_real)):
            # scalar accumulators (a (3,3) array per particle cost 40% of this sweep)
            l00 = l01 = l02 = l10 = l11 = l12 = l20 = l21 = l22 = 0.0
            xi0, xi1, xi2 = read_row(x, i)
            vi0, vi1, vi2 = read_row(v, i)
            hi = h[i]
            hi_inv = 1.0 / hi
            vol_i = volume[i]
            for k in range(nbr_start[i], nbr_start[i] + nbr_upper[i]):
                j = np.uint32(nbr_index[k])
                d0, d1, d2 = subtract_row(xi0, xi1, xi2, x, j)
                r2 = d0 * d0 + d1 * d1 + d2 * d2
                fac = kernel_gradient_factor(kernel, dim, r2, pair_h_inverse(hi, hi_inv, h[j]))
                if fac == 0.0:
                    continue   # (a coincident pair adds nothing: x_ij = 0, fac finite)
                # v_j - v_i, exactly -(v_i - v_j)
                u0, u1, u2 = subtract_row(vi0, vi1, vi2, v, j)
                u0, u1, u2 = -u0, -u1, -u2
                g0 = d0 * fac
                g1 = d1 * fac
                g2 = d2 * fac
                t00 = u0 * g0
                t01 = u0 * g1
                t02 = u0 * g2
                t10 = u1 * g0
                t11 = u1 * g1
                t12 = u1 * g2
                t20 = u2 * g0
                t21 = u2 * g1
                t22 = u2 * g2
                vj = volume[j]
                l00 += vj * t00
                l01 += vj * t01
                l02 += vj * t02
                l10 += vj * t10
                l11 += vj * t11
                l12 += vj * t12
                l20 += vj * t20
                l21 += vj * t21
                l22 += vj * t22
                if j < n_real:
                    acc[j, 0] += vol_i * t00
                    acc[j, 1] += vol_i * t01
                    acc[j, 2] += vol_i * t02
                    acc[j, 3] += vol_i * t10
                    acc[j, 4] += vol_i * t11
                    acc[j, 5] += vol_i * t12
                    acc[j, 6] += vol_i * t20
                    acc[j, 7] += vol_i * t21
                    acc[j, 8] += vol_i * t22
            acc[i, 0] += l00
            acc[i, 1] += l01
            acc[i, 2] += l02
            acc[i, 3] += l10
            acc[i, 4] += l11
            acc[i, 5] += l12
            acc[i, 6] += l20
            acc[i, 7] += l21
            acc[i, 8] += l22
    for i in prange(n_real):
        for chunk in range(n_chunks - 1):
            for a in range(9):
                out9[i, a] += chunk_buffer[chunk, i, a]
        out_drho_dt[i] = -rho[i] * (out9[i, 0] + out9[i, 4] + out9[i, 8])


@njit(cache=True, parallel=True)
def compute_shepard_sum(kernel, x, m, rho, h, nbr_start, nbr_index, n_real, out):
    """S_i = V_i W(0, h_i) + sum_j V_j W_ij, V = m / rho: 1 for a full kernel support,
    about 1/2 on a free surface (eq. 2 discretised); out (n_real,) [-] overwritten."""
    dim = x.shape[1]
    kappa = kernel_support(kernel)
    for i in prange(n_real):
        acc = m[i] / rho[i] * kernel_value(kernel, dim, 0.0, h[i])
        for k in range(nbr_start[i], nbr_start[i + 1]):
            j = nbr_index[k]
            r2 = 0.0
            for d in range(dim):
                r2 += (x[i, d] - x[j, d]) ** 2
            hij = 0.5 * (h[i] + h[j])
            if r2 >= (kappa * hij) ** 2:
                continue
            acc += m[j] / rho[j] * kernel_value(kernel, dim, math.sqrt(r2), hij)
        out[i] = acc


@njit(cache=True, parallel=True)
def compute_shape_matrix(kernel, x, m, rho, h, nbr_start, nbr_index, n_real, out_shape_matrix):
    """B_i = sum_j V_j (x_j - x_i) (x) grad_i W_ij (= I for a full support), the matrix the
    kernel-gradient correction inverts; out_shape_matrix (n_real, 3, 3) overwritten."""
    dim = x.shape[1]
    kappa = kernel_support(kernel)
    for i in prange(n_real):
        B = np.zeros((3, 3))
        for k in range(nbr_start[i], nbr_start[i + 1]):
            j = nbr_index[k]
            r2 = 0.0
            for d in range(dim):
                r2 += (x[i, d] - x[j, d]) ** 2
            hij = 0.5 * (h[i] + h[j])
            if r2 >= (kappa * hij) ** 2 or r2 == 0.0:
                continue
            r = math.sqrt(r2)
            fac = m[j] / rho[j] * kernel_derivative(kernel, dim, r, hij) / r
            for a in range(dim):
                for b in range(dim):
                    B[a, b] -= (x[i, a] - x[j, a]) * (x[i, b] - x[j, b]) * fac
        out_shape_matrix[i] = B


@njit(cache=True, parallel=True)
def apply_kernel_gradient_correction(dim, shape_matrix, inout_velocity_gradient):
    """L <- L B^-1 (Bonet & Lok 1999): exact velocity gradients of linear fields.

    shape_matrix (n, 3, 3) from compute_velocity_gradient_and_density_rate; only its
    dim x dim block is inverted. A nearly singular B (fewer than dim independent
    neighbour directions: |det B| < 1e-3) leaves that particle's L uncorrected.
    """
    for i in prange(inout_velocity_gradient.shape[0]):
        Bi = shape_matrix[i]
        det = small_determinant(Bi, dim)
        if abs(det) < SINGULAR_SHAPE_DETERMINANT:
            continue
        inv = small_inverse(Bi, dim, det)
        Li = inout_velocity_gradient[i, :dim, :dim].copy()
        for a in range(dim):
            for b in range(dim):
                acc = 0.0
                for k in range(dim):
                    acc += Li[a, k] * inv[k, b]
                inout_velocity_gradient[i, a, b] = acc
