"""Kernel-corrected momentum: the force that belongs to the corrected velocity gradient
(Bonet & Lok 1999, "Variational and momentum preservation aspects of SPH formulations",
Comput. Methods Appl. Mech. Engrg. 180:97-115).

With the kernel-gradient correction the velocity gradient is L_i = sum_j V_j (v_j - v_i) (x)
g_ij, g_ij = B_i^-T grad_i W_ij (sph.stages.KernelGradientCorrection). The stress power
sum_i V_i sigma_i : L_i is then linear in the velocities, and the force that makes
sum_i F_i . v_i equal to it (so that the work of the forces is the work the stress update
books) is

    dv_i/dt = sum_j m_j (w_i sigma_i B_i^-T / rho_i^2 + w_j sigma_j B_j^-T / rho_j^2) . grad_i W_ij,

eq. (18) with each particle's sigma / rho^2 multiplied by its B^-T. This stage adds the
difference to eq. (18)'s sum, sum_j m_j (C_i + C_j) . grad_i W_ij with
C = w sigma (B^-T - I) / rho^2, and its work -1/2 m_j (C_i + C_j) . grad_i W_ij . v_ij to the
energy rate (eq. 11 form), after MomentumAndEnergy. The pair term is antisymmetric in
(i, j), so linear momentum and total energy stay exact. On a full support B = I and C = 0;
on a free surface the corrected force carries the stress of the surface rows in full
(the uncorrected sum sees only the part of the support inside the body).

A ghost's B is its source's reflected, R B R^T (its neighbourhood is the mirror image), and its
pairs are booked as the boundary's reaction like eq. (18)'s; a particle whose B is nearly
singular (as in the gradient correction) keeps C = 0.
"""
from dataclasses import dataclass

import numpy as np
from numba import njit, prange

from .kernels import kernel_gradient_factor
from .pairs import (SINGULAR_SHAPE_DETERMINANT, pair_h_inverse, point_shape_matrix, read_row,
                    small_determinant, small_inverse, subtract_row)
from core.stages import Stage


@njit(cache=True, parallel=True)
def compute_stress_correction(dim, n_sources, n_total, p, s, rho, w, shape_matrix, ghost_source,
                              ghost_reflection, out_c):
    """C = w sigma (B^-T - I) / rho^2 [Pa m^6/kg^2] (n_total, 3, 3) overwritten, sigma = -p I + s;
    shape_matrix (n_sources, 3, 3) B of the real particles and of the halo (other ranks'
    particles, after them), ghosts (from n_sources) take R B_source R^T."""
    for i in prange(n_total):
        out_c[i] = 0.0
        b = point_shape_matrix(dim, n_sources, i, shape_matrix, ghost_source, ghost_reflection)
        det = small_determinant(b, dim)
        if abs(det) < SINGULAR_SHAPE_DETERMINANT:
            continue
        corr = small_inverse(b, dim, det).T.copy()
        for a in range(dim):
            corr[a, a] -= 1.0
        f = w[i] / (rho[i] * rho[i])
        for a in range(dim):
            for c in range(dim):
                acc = 0.0
                for k in range(dim):
                    sig = s[i, a, k] - (p[i] if a == k else 0.0)
                    acc += sig * corr[k, c]
                out_c[i, a, c] = acc * f


@njit(cache=True, parallel=True)
def add_stress_correction_rates(kernel, x, v, m, h, c_tensor, nbr_start, nbr_index, n_real,
                                mirror_start, inout_dv_dt, inout_dv_dt_mirror, inout_mirror_power,
                                inout_de_dt):
    """Add sum_j m_j (C_i + C_j) . grad_i W_ij to dv_dt [m/s^2] and its work to de_dt [J/kg/s];
    the ghost pairs' part also to dv_dt_mirror and their 1/2 f . (v_i + v_g) to mirror_power
    [W/kg], as sph.rates.compute_momentum_and_energy_rates books them: the ghosts are the
    columns from mirror_start (n_real serially; after the halo, other ranks' particles,
    whose pairs are internal, under MPI). c_tensor is zero beyond
    dim, so the 3-component pair term serves 2-D too."""
    dim = x.shape[1]
    for i in prange(n_real):
        a0 = a1 = a2 = 0.0
        b0 = b1 = b2 = 0.0
        power = 0.0
        de = 0.0
        xi0, xi1, xi2 = read_row(x, i)
        vi0, vi1, vi2 = read_row(v, i)
        hi = h[i]
        hi_inv = 1.0 / hi
        ci = c_tensor[i]
        for k in range(nbr_start[i], nbr_start[i + 1]):
            j = np.uint32(nbr_index[k])
            d0, d1, d2 = subtract_row(xi0, xi1, xi2, x, j)
            fac = kernel_gradient_factor(kernel, dim, d0 * d0 + d1 * d1 + d2 * d2,
                                         pair_h_inverse(hi, hi_inv, h[j]))
            if fac == 0.0:
                continue
            fac *= m[j]
            cj = c_tensor[j]
            t0 = ((ci[0, 0] + cj[0, 0]) * d0 + (ci[0, 1] + cj[0, 1]) * d1
                  + (ci[0, 2] + cj[0, 2]) * d2) * fac
            t1 = ((ci[1, 0] + cj[1, 0]) * d0 + (ci[1, 1] + cj[1, 1]) * d1
                  + (ci[1, 2] + cj[1, 2]) * d2) * fac
            t2 = ((ci[2, 0] + cj[2, 0]) * d0 + (ci[2, 1] + cj[2, 1]) * d1
                  + (ci[2, 2] + cj[2, 2]) * d2) * fac
            u0, u1, u2 = subtract_row(vi0, vi1, vi2, v, j)
            a0 += t0
            a1 += t1
            a2 += t2
            de -= 0.5 * (t0 * u0 + t1 * u1 + t2 * u2)
            if j >= mirror_start:
                b0 += t0
                b1 += t1
                b2 += t2
                w0, w1, w2 = read_row(v, j)
                power += 0.5 * (t0 * (vi0 + w0) + t1 * (vi1 + w1) + t2 * (vi2 + w2))
        inout_dv_dt[i, 0] += a0
        inout_dv_dt_mirror[i, 0] += b0
        if dim > 1:
            inout_dv_dt[i, 1] += a1
            inout_dv_dt_mirror[i, 1] += b1
        if dim > 2:
            inout_dv_dt[i, 2] += a2
            inout_dv_dt_mirror[i, 2] += b2
        inout_mirror_power[i] += power
        inout_de_dt[i] += de


@dataclass
class CorrectedMomentum(Stage):
    """The momentum equation's stress term with each particle's B^-T (module docstring)."""
    kernel: int
    phase = "rates"
    reads = ("x", "v_pred", "m", "rho", "p", "s", "h", "neighbours", "shape_matrix", "dv_dt",
             "dv_dt_mirror", "mirror_power", "de_dt")
    writes = ("dv_dt", "dv_dt_mirror", "mirror_power", "de_dt")

    def describe(self):
        return "CorrectedMomentum: sigma/rho^2 -> sigma B^-T/rho^2 in eq. (18) (Bonet & Lok 1999)"

    def __call__(self, ctx):
        ps = ctx.particles
        n = ps.n_total
        c_tensor = ps.scratch("stress_correction", (3, 3))
        compute_stress_correction(ps.dim, ps.n_sources, n, ps.p, ps.s, ps.rho, ps.stress_weight,
                                  ps.extra["shape_matrix"], ps.ghost_source, ps.ghost_reflection,
                                  c_tensor)
        add_stress_correction_rates(self.kernel, ps.x[:n], ps.v_pred[:n], ps.m[:n], ps.h[:n],
                                    c_tensor, ps.nbr_start, ps.nbr_index, ps.n_real, ps.n_sources,
                                    ps.dv_dt, ps.dv_dt_mirror, ps.mirror_power, ps.de_dt)
