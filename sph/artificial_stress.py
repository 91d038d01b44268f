"""Tensile-instability remedy: Monaghan's artificial stress (Monaghan 2000; Gray, Monaghan &
Swift 2001, eq. 24-27).

Each particle gets R = Q R' Q^T from its principal stresses sigma'_a (Q the principal
axes): R'_aa = -epsilon sigma'_aa / rho^2 where sigma'_aa > 0 (tension), else 0. The pair
term m_j f_ij^n (R_i + R_j) . grad_i W_ij, f_ij = W(r_ij) / W(dp) with dp the initial
spacing, is added to the momentum rate (and its work to the energy rate, eq. 11 form), so it
acts only where particles pull apart and keeps momentum and energy exact.
"""
import math
from dataclasses import dataclass

import numpy as np
from numba import njit, prange

from .kernels import kernel_gradient_factor, kernel_value
from .pairs import pair_h_inverse, read_row, subtract_row
from core.stages import Stage


@njit(cache=True)
def _tension_part(w, epsilon, rho):
    return -epsilon * w / (rho * rho) if w > 0.0 else 0.0


@njit(cache=True, parallel=True)
def compute_artificial_stress(n, dim, epsilon, rho, p, s, out_r):
    """R (n, 3, 3) [Pa/(kg/m^3)^2] overwritten for points 0..n-1.

    In 2-D (plane strain) z is a principal direction and the in-plane pair has a closed
    form; in 3-D the principal axes come from eigh (about 10x the cost of the 2-D form).
    """
    for i in prange(n):
        if dim == 2:
            sxx = s[i, 0, 0] - p[i]
            syy = s[i, 1, 1] - p[i]
            sxy = s[i, 0, 1]
            mean = 0.5 * (sxx + syy)
            rad = np.sqrt(0.25 * (sxx - syy) ** 2 + sxy * sxy)
            theta = 0.5 * np.arctan2(2.0 * sxy, sxx - syy)
            c, sn = np.cos(theta), np.sin(theta)
            r1 = _tension_part(mean + rad, epsilon, rho[i])
            r2 = _tension_part(mean - rad, epsilon, rho[i])
            out_r[i, 0, 0] = r1 * c * c + r2 * sn * sn
            out_r[i, 1, 1] = r1 * sn * sn + r2 * c * c
            out_r[i, 0, 1] = (r1 - r2) * c * sn
            out_r[i, 1, 0] = out_r[i, 0, 1]
            out_r[i, 2, 2] = _tension_part(s[i, 2, 2] - p[i], epsilon, rho[i])
            out_r[i, 0, 2] = out_r[i, 2, 0] = out_r[i, 1, 2] = out_r[i, 2, 1] = 0.0
            continue
        sig = s[i].copy()
        for a in range(3):
            sig[a, a] -= p[i]
        w, q = np.linalg.eigh(sig)
        for a in range(3):
            for b in range(3):
                acc = 0.0
                for k in range(3):
                    acc += q[a, k] * _tension_part(w[k], epsilon, rho[i]) * q[b, k]
                out_r[i, a, b] = acc


@njit(cache=True, parallel=True)
def add_artificial_stress_rates(kernel, exponent, spacing, x, v, m, h, r_tensor, nbr_start,
                                nbr_index, n_real, inout_dv_dt, inout_de_dt):
    """Add sum_j m_j f_ij^n (R_i + R_j) . grad_i W_ij to dv_dt [m/s^2] and its work
    -1/2 m_j f_ij^n (R_i + R_j) . grad_i W_ij . v_ij to de_dt [J/kg/s] (both incremented),
    f_ij = W(r_ij, h_ij) / W(spacing, h_ij).

    kernel: sph.kernels id; exponent n [-]; spacing dp [m]; x, v (n, dim) [m, m/s];
    m, h (n,) [kg, m]; r_tensor (n, 3, 3) [Pa m^6/kg^2] from compute_artificial_stress;
    nbr_start, nbr_index: CSR neighbours of the rows 0..n_real-1. In 2-D x_ij has no z
    component, so R's zz entry (plane strain) adds nothing and the 3-component pair term
    serves both. With sph/pairs.py's preamble and the gradient as kernel_gradient_factor
    (instead of an r^2 loop and kernel_derivative / r) it runs 1.55x faster (224 -> 145 ms,
    one thread, benchmarks/sph_throughput.py's block at n_side 40), the same to 1e-15."""
    dim = x.shape[1]
    for i in prange(n_real):
        a0 = a1 = a2 = 0.0
        de = 0.0
        xi0, xi1, xi2 = read_row(x, i)
        vi0, vi1, vi2 = read_row(v, i)
        hi = h[i]
        hi_inv = 1.0 / hi
        ri = r_tensor[i]
        for k in range(nbr_start[i], nbr_start[i + 1]):
            j = np.uint32(nbr_index[k])
            d0, d1, d2 = subtract_row(xi0, xi1, xi2, x, j)
            r2 = d0 * d0 + d1 * d1 + d2 * d2
            hj = h[j]
            fac = kernel_gradient_factor(kernel, dim, r2, pair_h_inverse(hi, hi_inv, hj))
            if fac == 0.0:
                continue   # (a coincident pair adds nothing: x_ij = 0, fac finite)
            hij = 0.5 * (hi + hj)
            w_dp = kernel_value(kernel, dim, spacing, hij)
            f = kernel_value(kernel, dim, math.sqrt(r2), hij) / w_dp
            fac *= m[j] * f ** exponent
            rj = r_tensor[j]
            t0 = ((ri[0, 0] + rj[0, 0]) * d0 + (ri[0, 1] + rj[0, 1]) * d1
                  + (ri[0, 2] + rj[0, 2]) * d2) * fac
            t1 = ((ri[1, 0] + rj[1, 0]) * d0 + (ri[1, 1] + rj[1, 1]) * d1
                  + (ri[1, 2] + rj[1, 2]) * d2) * fac
            t2 = ((ri[2, 0] + rj[2, 0]) * d0 + (ri[2, 1] + rj[2, 1]) * d1
                  + (ri[2, 2] + rj[2, 2]) * d2) * fac
            u0, u1, u2 = subtract_row(vi0, vi1, vi2, v, j)
            a0 += t0
            a1 += t1
            a2 += t2
            de -= 0.5 * (t0 * u0 + t1 * u1 + t2 * u2)
        inout_dv_dt[i, 0] += a0
        if dim > 1:
            inout_dv_dt[i, 1] += a1
        if dim > 2:
            inout_dv_dt[i, 2] += a2
        inout_de_dt[i] += de


@dataclass
class ArtificialStress(Stage):
    """Monaghan's artificial stress against the tensile instability (module docstring)."""
    kernel: int
    epsilon: float
    exponent: float
    spacing: float
    phase = "rates"
    reads = ("x", "v_pred", "m", "rho", "p", "s", "h", "neighbours", "dv_dt")
    writes = ("dv_dt", "de_dt")

    def describe(self):
        return f"ArtificialStress: epsilon={self.epsilon}, n={self.exponent}"

    def __call__(self, ctx):
        ps = ctx.particles
        n = ps.n_total
        r_tensor = ps.extra.get("artificial_stress")
        if r_tensor is None or r_tensor.shape[0] < n:
            r_tensor = ps.extra["artificial_stress"] = np.zeros((ps.capacity, 3, 3))
            ps.scratch_names.add("artificial_stress")
        compute_artificial_stress(n, ps.dim, self.epsilon, ps.rho, ps.p, ps.s, r_tensor)
        add_artificial_stress_rates(self.kernel, self.exponent, self.spacing, ps.x[:n],
                                    ps.v_pred[:n], ps.m[:n], ps.h[:n], r_tensor, ps.nbr_start,
                                    ps.nbr_index, ps.n_real, ps.dv_dt, ps.de_dt)
