"""Rayleigh material damping, one formula for the far field and the particles (SI).

A damping matrix C = a0 M + a1 K gives a mode of angular frequency omega the damping ratio

    zeta(omega) = a0 / (2 omega) + a1 omega / 2

(Rayleigh damping, Chopra, Dynamics of Structures, sec. 11.4), so that a ratio zeta at the
two frequencies f1 < f2 [Hz] of a band needs

    a0 = 2 zeta w1 w2 / (w1 + w2) [1/s],   a1 = 2 zeta / (w1 + w2) [s],   w = 2 pi f,

and between f1 and f2 the ratio stays below zeta (its least, at sqrt(w1 w2), is
zeta 2 sqrt(w1 w2) / (w1 + w2)). With f1 = 0 the damping is stiffness-proportional alone
(a0 = 0, zeta = zeta f / f2 below f2). For a continuum the stiffness part is a viscous stress
a1 times the elastic stress rate, the mass part a body force -a0 rho v.
"""
import math


def rayleigh_coefficients(ratio, f1, f2):
    """(a0 [1/s], a1 [s]) that give the damping ratio ratio [-] at f1 and f2 [Hz], 0 <= f1 < f2."""
    if not (ratio >= 0.0 and 0.0 <= f1 < f2 and math.isfinite(f2)):
        raise ValueError(f"Rayleigh damping needs ratio >= 0 and 0 <= f1 < f2, got {ratio}, {f1}, {f2}")
    w1, w2 = 2.0 * math.pi * f1, 2.0 * math.pi * f2
    return 2.0 * ratio * w1 * w2 / (w1 + w2), 2.0 * ratio / (w1 + w2)


def rayleigh_ratio(a0, a1, omega):
    """zeta(omega) = a0 / (2 omega) + a1 omega / 2 [-] at angular frequency omega [rad/s] > 0."""
    return a0 / (2.0 * omega) + a1 * omega / 2.0
