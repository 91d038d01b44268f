"""SPH rates: the pair sums of the conservation equations (paper section 3.1-3.2).

Two gather sweeps over one CSR neighbour list (see sph/neighbours.py):

- `compute_momentum_and_energy_rates`: momentum with artificial viscosity, eq. (18), and
  energy, eq. (11), at x_n with the stress sigma_n (tension-positive, sigma = -p I + s):

      dv_i/dt = sum_j m_j (sigma_i/rho_i^2 + sigma_j/rho_j^2 - Pi_ij I) . grad_i W_ij
      de_i/dt = -1/2 sum_j m_j (sigma_i/rho_i^2 + sigma_j/rho_j^2 - Pi_ij I) : (v_ij (x) grad_i W_ij)

  (the paper writes eq. (10) with a compression-positive sign). Pi_ij is eq. (12)-(17):
  Pi_ij = (-alpha c_ij mu_ij + beta mu_ij^2) / rho_ij when v_ij . x_ij < 0, else 0;
  mu_ij = h_ij v_ij . x_ij / (x_ij^2 + eps0 h_ij^2). Each pair term is antisymmetric in
  (i, j), so the sum of m_i dv_i/dt over all particles is zero to round-off (momentum) and
  sum m_i (v_i . dv_i/dt + de_i/dt) is zero (energy).

- `compute_velocity_gradient_and_density_rate`: at x_{n+1} with v_{n+1/2}
      L_i = sum_j V_j (v_j - v_i) (x) grad_i W_ij          (velocity gradient, 1/s)
      drho_i/dt = rho_i sum_j V_j (v_i - v_j) . grad_i W_ij  (continuity, eq. 9)
  with V_j = m_j / rho_j. The kernel-gradient correction has its own sweep for the
  shape matrix B_i = sum_j V_j (x_j - x_i) (x) grad_i W_ij.

Rows are the real particles 0..n_real-1; columns may be ghosts. Pairs use h_ij = (h_i+h_j)/2.
"""
import math

import numpy as np
from numba import njit, prange

from .kernels import kernel_derivative, kernel_support, kernel_value


@njit(cache=True, parallel=True)
def compute_momentum_and_energy_rates(kernel, x, v, m, rho, p, s, h, c, w, nbr_start,
                                      nbr_index, n_real, alpha, beta, eps0,
                                      out_dv_dt, out_dv_dt_mirror, out_mirror_power, out_de_dt):
    """Momentum (18) and energy (11) rates; see the module docstring.

    x, v (n, dim) [m, m/s]; m, rho, p, h, c (n,) [kg, kg/m^3, Pa, m, m/s]; s (n, 3, 3) [Pa];
    w (n,) [-] the share of each particle's stress (1; 1 - alpha in a transition band: the
    pair term uses w_i sigma_i and w_j sigma_j, the viscosity (w_i + w_j)/2 Pi_ij);
    alpha, beta, eps0: artificial viscosity parameters [-].
    out_dv_dt (n_real, dim) [m/s^2] overwritten: all pair forces; out_dv_dt_mirror
    (n_real, dim) overwritten: the part of out_dv_dt due to ghost neighbours (j >= n_real),
    i.e. the boundary's reaction; out_mirror_power (n_real,) [W/kg] overwritten: the energy
    the ghost pairs bring into the real particles, sum_g 1/2 f_ig . (v_i + v_g) (the other
    half of each pair's work, -1/2 f_ig . v_ig, is in de_dt); it vanishes in sum for
    symmetry planes (the mirrored system conserves energy and is twice the real one);
    out_de_dt (n_real,) [J/kg/s] overwritten.
    """
    dim = x.shape[1]
    kappa = kernel_support(kernel)
    for i in prange(n_real):
        # scalars, not small arrays: an allocation per pair costs more than the pair
        a0 = a1 = a2 = 0.0
        b0 = b1 = b2 = 0.0
        dei = 0.0
        power = 0.0
        wi = w[i]
        ri2 = wi / (rho[i] * rho[i])
        si00 = s[i, 0, 0] * ri2 - p[i] * ri2
        si11 = s[i, 1, 1] * ri2 - p[i] * ri2
        si22 = s[i, 2, 2] * ri2 - p[i] * ri2
        si01 = s[i, 0, 1] * ri2
        si02 = s[i, 0, 2] * ri2
        si12 = s[i, 1, 2] * ri2
        ci = c[i]
        rhoi = rho[i]
        hi = h[i]
        for k in range(nbr_start[i], nbr_start[i + 1]):
            j = nbr_index[k]
            x0 = x[i, 0] - x[j, 0]
            v0 = v[i, 0] - v[j, 0]
            x1 = x2 = v1 = v2 = 0.0
            if dim > 1:
                x1 = x[i, 1] - x[j, 1]
                v1 = v[i, 1] - v[j, 1]
            if dim > 2:
                x2 = x[i, 2] - x[j, 2]
                v2 = v[i, 2] - v[j, 2]
            r2 = x0 * x0 + x1 * x1 + x2 * x2
            hij = 0.5 * (hi + h[j])
            if r2 >= (kappa * hij) ** 2 or r2 == 0.0:
                continue   # beyond the support (a Verlet skin lists such pairs) or coincident
            vx = v0 * x0 + v1 * x1 + v2 * x2
            r = math.sqrt(r2)
            fac = m[j] * kernel_derivative(kernel, dim, r, hij) / r
            rj2 = w[j] / (rho[j] * rho[j])
            pi_ij = 0.0
            if vx < 0.0:
                mu = hij * vx / (r2 + eps0 * hij * hij)
                pi_ij = (0.5 * (wi + w[j]) * (-alpha * 0.5 * (ci + c[j]) * mu + beta * mu * mu)
                         / (0.5 * (rhoi + rho[j])))
            iso = -p[j] * rj2 - pi_ij
            g0 = x0 * fac
            g1 = x1 * fac
            g2 = x2 * fac
            # t = (sigma_i/rho_i^2 + sigma_j/rho_j^2 - Pi I) . m_j grad W (g2 = 0 in 2-D)
            t00 = si00 + s[j, 0, 0] * rj2 + iso
            t11 = si11 + s[j, 1, 1] * rj2 + iso
            t22 = si22 + s[j, 2, 2] * rj2 + iso
            t01 = si01 + s[j, 0, 1] * rj2
            t02 = si02 + s[j, 0, 2] * rj2
            t12 = si12 + s[j, 1, 2] * rj2
            f0 = t00 * g0 + t01 * g1 + t02 * g2
            f1 = t01 * g0 + t11 * g1 + t12 * g2
            f2 = t02 * g0 + t12 * g1 + t22 * g2
            if dim < 3:
                f2 = 0.0
            if dim < 2:
                f1 = 0.0
            a0 += f0
            a1 += f1
            a2 += f2
            dei -= 0.5 * (f0 * v0 + f1 * v1 + f2 * v2)
            if j >= n_real:
                b0 += f0
                b1 += f1
                b2 += f2
                work = f0 * (v[i, 0] + v[j, 0])
                if dim > 1:
                    work += f1 * (v[i, 1] + v[j, 1])
                if dim > 2:
                    work += f2 * (v[i, 2] + v[j, 2])
                power += 0.5 * work
        out_dv_dt[i, 0] = a0
        out_dv_dt_mirror[i, 0] = b0
        if dim > 1:
            out_dv_dt[i, 1] = a1
            out_dv_dt_mirror[i, 1] = b1
        if dim > 2:
            out_dv_dt[i, 2] = a2
            out_dv_dt_mirror[i, 2] = b2
        out_mirror_power[i] = power
        out_de_dt[i] = dei


@njit(cache=True, parallel=True)
def compute_velocity_gradient_and_density_rate(kernel, x, v, m, rho, h, nbr_start, nbr_index,
                                               n_real, out_velocity_gradient, out_drho_dt):
    """Velocity gradient L and continuity rate, eq. (9).

    Inputs as in compute_momentum_and_energy_rates. out_velocity_gradient (n_real, 3, 3)
    [1/s] and out_drho_dt (n_real,) [kg/m^3/s] overwritten. In 2-D the third row and
    column of L are zero.
    """
    dim = x.shape[1]
    kappa = kernel_support(kernel)
    for i in prange(n_real):
        # scalar accumulators (a (3,3) array per particle cost 40% of this sweep)
        l00 = l01 = l02 = l10 = l11 = l12 = l20 = l21 = l22 = 0.0
        xi0 = x[i, 0]
        vi0 = v[i, 0]
        xi1 = x[i, 1] if dim > 1 else 0.0
        vi1 = v[i, 1] if dim > 1 else 0.0
        xi2 = x[i, 2] if dim > 2 else 0.0
        vi2 = v[i, 2] if dim > 2 else 0.0
        hi = h[i]
        for k in range(nbr_start[i], nbr_start[i + 1]):
            j = nbr_index[k]
            d0 = xi0 - x[j, 0]
            u0 = v[j, 0] - vi0
            d1 = d2 = u1 = u2 = 0.0
            if dim > 1:
                d1 = xi1 - x[j, 1]
                u1 = v[j, 1] - vi1
            if dim > 2:
                d2 = xi2 - x[j, 2]
                u2 = v[j, 2] - vi2
            r2 = d0 * d0 + d1 * d1 + d2 * d2
            hij = 0.5 * (hi + h[j])
            if r2 >= (kappa * hij) ** 2 or r2 == 0.0:
                continue
            r = math.sqrt(r2)
            fac = m[j] / rho[j] * kernel_derivative(kernel, dim, r, hij) / r
            g0 = d0 * fac
            g1 = d1 * fac
            g2 = d2 * fac
            l00 += u0 * g0
            l01 += u0 * g1
            l02 += u0 * g2
            l10 += u1 * g0
            l11 += u1 * g1
            l12 += u1 * g2
            l20 += u2 * g0
            l21 += u2 * g1
            l22 += u2 * g2
        out_velocity_gradient[i, 0, 0] = l00
        out_velocity_gradient[i, 0, 1] = l01
        out_velocity_gradient[i, 0, 2] = l02
        out_velocity_gradient[i, 1, 0] = l10
        out_velocity_gradient[i, 1, 1] = l11
        out_velocity_gradient[i, 1, 2] = l12
        out_velocity_gradient[i, 2, 0] = l20
        out_velocity_gradient[i, 2, 1] = l21
        out_velocity_gradient[i, 2, 2] = l22
        out_drho_dt[i] = -rho[i] * (l00 + l11 + l22)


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
        Bi = shape_matrix[i, :dim, :dim].copy()
        if abs(np.linalg.det(Bi)) < 1e-3:
            continue
        inv = np.linalg.inv(Bi)
        Li = inout_velocity_gradient[i, :dim, :dim].copy()
        inout_velocity_gradient[i, :dim, :dim] = Li @ inv
