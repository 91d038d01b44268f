"""Stress update of the solid: sigma = -p I + s, hypoelastic with the Jaumann rate.

Sign convention, once for the whole package: stress is tension-positive, pressure is
compression-positive, so sigma = -p I + s with s the deviator (trace zero).

The deviatoric rate is objective (Jaumann), from the SPH velocity gradient L = dv/dx:

    D = (L + L^T)/2,  W = (L - L^T)/2,  D' = D - tr(D)/3 I
    ds/dt = 2 G D' + W s - s W                                  (paper eq. 20, elastic part)

integrated with the exactly objective incremental rotation of Hughes & Winget (1980).

Pressure is a function of the volumetric strain eps_v = ln(rho/rho0) (compression-positive,
= -ln(V/V0)); the density comes from the continuity equation (9), so the pressure needs no
rate form. Tensors are (n, 3, 3) in 2-D too (plane strain: the third row and column of L are
zero, s_zz is not).

Each material has one kernel over the indices of its own particles; the plan runs one stage
per material, so no kernel switches on a material kind.
"""
import numpy as np
from numba import njit, prange


@njit(cache=True)
def jaumann_trial_deviator(s, L, shear_modulus, dt, out):
    """Write the Jaumann update of the deviator s over dt into out (3, 3) [Pa] (out may be s).

    s_trial = Q s Q^T + 2 G dt D' with the incremental rotation of Hughes & Winget (1980),
    Q = (I - dt W/2)^-1 (I + dt W/2) = I + 2/(1 + |a|^2) (A + A^2), A = dt W/2 and a its
    axial vector: a consistent integration of ds/dt = 2 G D' + W s - s W that is exactly
    objective (a rigid rotation turns s without changing its invariants).
    s, L (3, 3); G [Pa]; dt [s].
    """
    # A = dt/2 W, W = (L - L^T)/2, skew with entries a01, a02, a12. Scalars only: the small
    # arrays of a first version (A, Q, two products) cost 0.8 us a particle and got slower
    # on two threads (allocator contention).
    a01 = 0.25 * dt * (L[0, 1] - L[1, 0])
    a02 = 0.25 * dt * (L[0, 2] - L[2, 0])
    a12 = 0.25 * dt * (L[1, 2] - L[2, 1])
    f = 2.0 / (1.0 + a01 * a01 + a02 * a02 + a12 * a12)
    # Q = I + f (A + A^2); A^2 is symmetric
    s00 = -(a01 * a01 + a02 * a02)
    s11 = -(a01 * a01 + a12 * a12)
    s22 = -(a02 * a02 + a12 * a12)
    s01 = -a02 * a12
    s02 = a01 * a12
    s12 = -a01 * a02
    q00, q01, q02 = 1.0 + f * s00, f * (a01 + s01), f * (a02 + s02)
    q10, q11, q12 = f * (-a01 + s01), 1.0 + f * s11, f * (a12 + s12)
    q20, q21, q22 = f * (-a02 + s02), f * (-a12 + s12), 1.0 + f * s22
    # Q s first (reads s), then (Q s) Q^T + 2 G dt D' (writes out): out may be s itself
    m00 = q00 * s[0, 0] + q01 * s[1, 0] + q02 * s[2, 0]
    m01 = q00 * s[0, 1] + q01 * s[1, 1] + q02 * s[2, 1]
    m02 = q00 * s[0, 2] + q01 * s[1, 2] + q02 * s[2, 2]
    m10 = q10 * s[0, 0] + q11 * s[1, 0] + q12 * s[2, 0]
    m11 = q10 * s[0, 1] + q11 * s[1, 1] + q12 * s[2, 1]
    m12 = q10 * s[0, 2] + q11 * s[1, 2] + q12 * s[2, 2]
    m20 = q20 * s[0, 0] + q21 * s[1, 0] + q22 * s[2, 0]
    m21 = q20 * s[0, 1] + q21 * s[1, 1] + q22 * s[2, 1]
    m22 = q20 * s[0, 2] + q21 * s[1, 2] + q22 * s[2, 2]
    tr = (L[0, 0] + L[1, 1] + L[2, 2]) / 3.0
    g2 = 2.0 * shear_modulus * dt
    out[0, 0] = m00 * q00 + m01 * q01 + m02 * q02 + g2 * (L[0, 0] - tr)
    out[1, 1] = m10 * q10 + m11 * q11 + m12 * q12 + g2 * (L[1, 1] - tr)
    out[2, 2] = m20 * q20 + m21 * q21 + m22 * q22 + g2 * (L[2, 2] - tr)
    out[0, 1] = m00 * q10 + m01 * q11 + m02 * q12 + g2 * 0.5 * (L[0, 1] + L[1, 0])
    out[0, 2] = m00 * q20 + m01 * q21 + m02 * q22 + g2 * 0.5 * (L[0, 2] + L[2, 0])
    out[1, 2] = m10 * q20 + m11 * q21 + m12 * q22 + g2 * 0.5 * (L[1, 2] + L[2, 1])
    out[1, 0] = out[0, 1]
    out[2, 0] = out[0, 2]
    out[2, 1] = out[1, 2]
    # keep the deviator traceless against round-off
    mean = (out[0, 0] + out[1, 1] + out[2, 2]) / 3.0
    out[0, 0] -= mean
    out[1, 1] -= mean
    out[2, 2] -= mean


@njit(cache=True, parallel=True)
def update_stress_elastic(index, dt, velocity_gradient, rho, reference_density,
                          shear_modulus, bulk_modulus, out_s, out_p):
    """Hypoelastic linear solid: Jaumann deviator, p = K ln(rho/rho0).

    index (k,) particles of this material; dt [s]; velocity_gradient (n, 3, 3) [1/s];
    rho (n,) [kg/m^3] already advanced; reference_density rho0 [kg/m^3]; G, K [Pa];
    out_s (n, 3, 3) [Pa] and out_p (n,) [Pa] overwritten at index.
    """
    for k in prange(index.shape[0]):
        i = index[k]
        jaumann_trial_deviator(out_s[i], velocity_gradient[i], shear_modulus, dt, out_s[i])
        out_p[i] = bulk_modulus * np.log(rho[i] / reference_density)


@njit(cache=True, parallel=True)
def update_pressure_tait(index, rho, reference_density, sound_speed, exponent, out_s, out_p, out_c):
    """Weakly compressible fluid (Tait): p = B ((rho/rho0)^gamma - 1), B = rho0 c0^2/gamma,
    s = 0, c = c0 (rho/rho0)^((gamma-1)/2). rho [kg/m^3]; c0 [m/s]; out_* overwritten."""
    b = reference_density * sound_speed ** 2 / exponent
    for k in prange(index.shape[0]):
        i = index[k]
        ratio = rho[i] / reference_density
        out_p[i] = b * (ratio ** exponent - 1.0)
        out_c[i] = sound_speed * ratio ** (0.5 * (exponent - 1.0))
        for a in range(3):
            for c in range(3):
                out_s[i, a, c] = 0.0
