"""Isotropic elastic constants, one formula each, for every part of the project (SI)."""


def p_wave_modulus(bulk_modulus, shear_modulus):
    """M = K + 4/3 G [Pa], the modulus of a uniaxial strain (c_p = sqrt(M / rho))."""
    return bulk_modulus + 4.0 / 3.0 * shear_modulus


def poisson_ratio(bulk_modulus, shear_modulus):
    """nu = (3K - 2G) / (2 (3K + G)) [-]."""
    k, g = bulk_modulus, shear_modulus
    return (3 * k - 2 * g) / (2 * (3 * k + g))
