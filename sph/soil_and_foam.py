"""LS-DYNA *MAT_SOIL_AND_FOAM (MAT_005): tabulated crushing pressure, pressure-dependent J2 cap.

Paper section 4, eqs. (19)-(20); conventions of `sph.stress` (tension-positive stress,
compression-positive pressure p, sigma = -p I + s, eps_v = ln(rho/rho0) compression-positive).

Pressure (volumetric part), with eps_max the largest eps_v reached so far (history, starts at 0):

    eps_v >= eps_max:  p = P(eps_v), eps_max <- eps_v        (loading: tabulated curve)
    eps_v <  eps_max:  p = P(eps_max) - K_u (eps_max - eps_v) (unloading / reloading, slope K_u)
    p >= -p_c                                                 (tensile cutoff, p_c >= 0)

P is the piecewise-linear interpolation of (eps_i, P_i), both compression-positive, starting at
(0, 0), extrapolated beyond the last point with the last segment's slope.

Deviator (shear part), perfectly plastic with a sqrt-free parabolic yield surface (eq. 19):

    s* = s_n + dt (2 G D' + W s_n - s_n W)                    (Jaumann trial, sph.stress)
    J2 = s*:s*/2,  phi(p) = max(a0 + a1 p + a2 p^2, 0)
    J2 > phi:  s = s* sqrt(phi / J2)                          (radial return onto J2 = phi)

The radial return is the discrete form of the consistency correction in eq. (20).

What LS-DYNA documents for this model (read from the keyword description as reproduced by
Altair's LS-DYNA input reader for *MAT_005 and the LSTC single-element example; the LSTC
manual itself was not in the searchable store):
- Card: density, shear modulus G, unloading bulk modulus K, A0 [stress^2], A1 [stress], A2 [-],
  a minimum pressure (LS-DYNA's pressure cutoff for tensile fracture; the reader's default is
  -1e30, i.e. no cutoff), VCR, up to 10 (strain, pressure) pairs or a curve.
- The yield constants carry the units of J2 = A0 + A1 p + A2 p^2 (A0 in stress squared), so the
  surface is written on J2 itself, not on sqrt(J2): the form used here.
- Volumetric strain on the card is ln(V/V0), negative in compression, pressures positive in
  compression. Here the curve is compression-positive: pass curve_volumetric_strain = -EPS_i.
- VCR = 0: volumetric crushing on, unloading follows the unloading bulk modulus from the largest
  compression reached (what this kernel does). VCR = 1: loading and unloading follow the same
  curve (nonlinear elastic volume response; not implemented here).
- The cutoff is a floor on the pressure: a pressure below it is reset to it. Read with the yield
  limit at that pressure: with a0 = a1 = 0 and p_c = 0 (Table 1) the deviator vanishes at p = 0,
  the material carries no shear without confinement.
For a2 > 0 the parabola rises again below its vertex p = -a1/(2 a2); keep p_c at or above the
vertex pressure so that tension never gains strength (c cot(phi) for the Drucker-Prager match).
"""
from decimal import Decimal
import math
import warnings

import numpy as np
from numba import njit, prange

from .stress import jaumann_trial_deviator


@njit(cache=True)
def _loading_curve_pressure(eps, curve_volumetric_strain, curve_pressure):
    """P(eps) [Pa]: piecewise-linear in the table, linear extrapolation with the end segments."""
    last = curve_volumetric_strain.shape[0] - 1
    j = 0
    while j < last - 1 and eps >= curve_volumetric_strain[j + 1]:
        j += 1
    slope = ((curve_pressure[j + 1] - curve_pressure[j])
             / (curve_volumetric_strain[j + 1] - curve_volumetric_strain[j]))
    return curve_pressure[j] + slope * (eps - curve_volumetric_strain[j])


@njit(cache=True, parallel=True)
def update_stress_soil_and_foam(index, dt, velocity_gradient, rho, reference_density,
                                shear_modulus, unloading_bulk_modulus, a0, a1, a2,
                                tensile_cutoff_pressure, curve_volumetric_strain, curve_pressure,
                                out_s, out_p, inout_max_volumetric_strain):
    """MAT_005 soil and foam: tabulated crushing pressure, Jaumann deviator, J2 <= a0+a1 p+a2 p^2.

    p: P(eps) on loading past eps_max, else P(eps_max) - K_u (eps_max - eps), then p >= -p_c;
    s: Jaumann trial scaled by sqrt(phi/J2) when J2 > phi = max(a0 + a1 p + a2 p^2, 0)
    (eqs. 19-20; see the module docstring).

    index (k,) particles of this material; dt [s]; velocity_gradient (n, 3, 3) [1/s];
    rho (n,) [kg/m^3] already advanced; reference_density rho0 [kg/m^3];
    shear_modulus G [Pa]; unloading_bulk_modulus K_u [Pa]; a0 [Pa^2], a1 [Pa], a2 [-];
    tensile_cutoff_pressure p_c >= 0 [Pa] (magnitude of the allowed tension);
    curve_volumetric_strain (m,) [-] and curve_pressure (m,) [Pa]: the loading curve, both
    compression-positive, m >= 2, starting at (0, 0), strain strictly increasing (checked by
    `check_loading_curve`, not here);
    out_s (n, 3, 3) [Pa] (holds s_n on entry) and out_p (n,) [Pa] overwritten at index;
    inout_max_volumetric_strain (n,) [-] eps_max, read and raised at index (start it at 0).
    """
    for k in prange(index.shape[0]):
        i = index[k]
        eps = np.log(rho[i] / reference_density)
        eps_max = inout_max_volumetric_strain[i]
        if eps >= eps_max:
            p = _loading_curve_pressure(eps, curve_volumetric_strain, curve_pressure)
            inout_max_volumetric_strain[i] = eps
        else:
            p = (_loading_curve_pressure(eps_max, curve_volumetric_strain, curve_pressure)
                 - unloading_bulk_modulus * (eps_max - eps))
        if p < -tensile_cutoff_pressure:  # written so that a NaN pressure passes through
            p = -tensile_cutoff_pressure

        trial = out_s[i]   # updated in place: no allocation per particle
        jaumann_trial_deviator(trial, velocity_gradient[i], shear_modulus, dt, trial)
        j2 = 0.0
        for a in range(3):
            for b in range(3):
                j2 += 0.5 * trial[a, b] * trial[a, b]
        phi = a0 + a1 * p + a2 * p * p
        if phi < 0.0:
            phi = 0.0
        if j2 > phi:
            scale = math.sqrt(phi / j2)
            for a in range(3):
                for b in range(3):
                    trial[a, b] *= scale
        out_p[i] = p


def check_loading_curve(curve_volumetric_strain, curve_pressure, unloading_bulk_modulus):
    """Validate a MAT_005 loading curve; return (and warn) the energy-creating segments.

    Raises ValueError (one line naming the problem) unless: both arrays are 1-D, finite, of the
    same length >= 2; the curve starts at (0, 0); strain strictly increases; pressure does not
    decrease; K_u is positive and finite. A segment steeper than K_u makes the unloading line
    lie above the loading curve, so a load-unload cycle would give back more work than it took:
    each such segment yields one warning string (also issued with warnings.warn).
    Units: strain [-], pressure and K_u [Pa] (any consistent stress unit).
    """
    strain = np.asarray(curve_volumetric_strain, dtype=float)
    pressure = np.asarray(curve_pressure, dtype=float)
    k_u = float(unloading_bulk_modulus)
    if strain.ndim != 1 or pressure.ndim != 1:
        raise ValueError("loading curve: strain and pressure must be 1-D arrays")
    if strain.shape != pressure.shape:
        raise ValueError(f"loading curve: {strain.size} strains but {pressure.size} pressures")
    if strain.size < 2:
        raise ValueError(f"loading curve: needs at least 2 points, got {strain.size}")
    if not (np.all(np.isfinite(strain)) and np.all(np.isfinite(pressure))):
        raise ValueError("loading curve: strain and pressure must be finite")
    if not (math.isfinite(k_u) and k_u > 0.0):
        raise ValueError(f"loading curve: unloading bulk modulus must be positive, got {k_u}")
    if strain[0] != 0.0 or pressure[0] != 0.0:
        raise ValueError(f"loading curve: must start at (0, 0), starts at "
                         f"({strain[0]:g}, {pressure[0]:g})")
    d_strain = np.diff(strain)
    d_pressure = np.diff(pressure)
    bad = np.flatnonzero(d_strain <= 0.0)
    if bad.size:
        j = int(bad[0])
        raise ValueError(f"loading curve: strain must increase strictly, point {j + 1} "
                         f"({strain[j + 1]:g}) does not exceed point {j} ({strain[j]:g})")
    bad = np.flatnonzero(d_pressure < 0.0)
    if bad.size:
        j = int(bad[0])
        raise ValueError(f"loading curve: pressure must not decrease, point {j + 1} "
                         f"({pressure[j + 1]:g}) is below point {j} ({pressure[j]:g})")
    messages = []
    for j, slope in enumerate(d_pressure / d_strain):
        if slope > k_u:
            messages.append(
                f"loading curve segment {j + 1} (strain {strain[j]:g} to {strain[j + 1]:g}) has "
                f"slope {slope:.6g}, steeper than the unloading bulk modulus {k_u:.6g}: "
                f"unloading from it would create energy")
    for message in messages:
        warnings.warn(message, stacklevel=2)
    return messages


def soil_sound_speed(density, shear_modulus, unloading_bulk_modulus):
    """Wave speed sqrt((K_u + 4 G / 3) / rho) [m/s] for the CFL limit (the stiffest branch).

    density [kg/m^3], shear_modulus G [Pa], unloading_bulk_modulus K_u [Pa]; K_u bounds the
    loading-curve slopes of an admissible curve (see check_loading_curve).
    """
    return math.sqrt((unloading_bulk_modulus + 4.0 * shear_modulus / 3.0) / density)


def drucker_prager_a2(friction_angle_deg):
    """MAT_005 a2 [-] of the plane-strain Drucker-Prager match to Mohr-Coulomb (Bui et al. 2008).

    alpha = tan(phi) / sqrt(9 + 12 tan^2 phi); sqrt(J2) = k + 3 alpha p squared gives
    J2 = k^2 + 6 alpha k p + 9 alpha^2 p^2, so a2 = 9 alpha^2 (tends to 3/4 as phi -> 90 deg).
    friction_angle_deg phi [deg].
    """
    t = math.tan(math.radians(friction_angle_deg))
    alpha = t / math.sqrt(9.0 + 12.0 * t * t)
    return 9.0 * alpha * alpha


def drucker_prager_a0_a1(cohesion, friction_angle_deg):
    """MAT_005 (a0 [Pa^2], a1 [Pa]) of the plane-strain Drucker-Prager match (Bui et al. 2008).

    Bui et al. write f = alpha I1 + sqrt(J2) - k with I1 = tr(sigma) = -3 p, and match
    Mohr-Coulomb (cohesion c, friction angle phi) in plane strain by
        alpha = tan(phi) / sqrt(9 + 12 tan^2 phi),   k = 3 c / sqrt(9 + 12 tan^2 phi).
    Squaring sqrt(J2) = k + 3 alpha p gives a0 = k^2, a1 = 6 alpha k, a2 = 9 alpha^2
    (drucker_prager_a2). The square equals the cone only for p >= -k/(3 alpha) = -c cot(phi),
    the apex: use a tensile cutoff p_c <= c cot(phi). phi = 0 gives a0 = c^2 (Tresca, sqrt(J2) = c).
    cohesion c [Pa], friction_angle_deg phi [deg].
    """
    t = math.tan(math.radians(friction_angle_deg))
    root = math.sqrt(9.0 + 12.0 * t * t)
    alpha = t / root
    k = 3.0 * cohesion / root
    return k * k, 6.0 * alpha * k


# Paper Table 1 (from Bojanowski and Kulak), LS-DYNA mm-s-tonne units: stress MPa, density
# tonne/mm^3. The loading curve (Fig. 6) is given only as a plot. "Volumetric crushing option:
# off" in the table: see the module docstring on VCR.
TABLE1_MM_S_TONNE = {
    "density": 2.35e-9,                 # tonne/mm^3
    "shear_modulus": 34.474,            # MPa
    "unloading_bulk_modulus": 15.024,   # MPa
    "a0": 0.0,                          # MPa^2
    "a1": 0.0,                          # MPa
    "a2": 0.602,                        # -
    "tensile_cutoff_pressure": 0.0,     # MPa
}

# mm-s-tonne -> SI factors: tonne/mm^3 = 1e3 kg / 1e-9 m^3; MPa = 1e6 Pa; a0 is a stress squared,
# a1 a stress (J2 = a0 + a1 p + a2 p^2), a2 dimensionless.
TABLE1_TO_SI_FACTORS = {
    "density": 10**12,
    "shear_modulus": 10**6,
    "unloading_bulk_modulus": 10**6,
    "a0": 10**12,
    "a1": 10**6,
    "a2": 1,
    "tensile_cutoff_pressure": 10**6,
}


def table1_si():
    """Paper Table 1 in SI (kg/m^3, Pa, Pa^2, Pa, -, Pa), each value the float nearest the exact
    decimal product (2.35e-9 * 1e12 is 2350.0000000000005 in floats; here 2350.0)."""
    return {key: float(Decimal(repr(value)) * TABLE1_TO_SI_FACTORS[key])
            for key, value in TABLE1_MM_S_TONNE.items()}
