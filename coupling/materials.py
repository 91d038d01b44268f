"""Material records resolved from a scene's [materials.NAME] tables (SI units)."""
from dataclasses import dataclass

import numpy as np

from core.elasticity import p_wave_modulus, poisson_ratio


@dataclass(frozen=True)
class Elastic:
    name: str
    density: float
    shear_modulus: float
    bulk_modulus: float

    @property
    def p_wave_modulus(self):
        return p_wave_modulus(self.bulk_modulus, self.shear_modulus)

    @property
    def poisson_ratio(self):
        return poisson_ratio(self.bulk_modulus, self.shear_modulus)

    def density_at_pressure(self, p):
        """rho with p = K ln(rho/rho0) [kg/m^3]."""
        return self.density * np.exp(np.asarray(p) / self.bulk_modulus)


@dataclass(frozen=True)
class SoilAndFoam:
    """LS-DYNA MAT_005; curve in compression-positive ln(rho/rho0) and pressure [Pa]."""
    name: str
    density: float
    shear_modulus: float
    unloading_bulk_modulus: float
    a0: float
    a1: float
    a2: float
    tensile_cutoff: float
    curve_volumetric_strain: np.ndarray
    curve_pressure: np.ndarray

    @property
    def bulk_modulus(self):
        return self.unloading_bulk_modulus

    @property
    def p_wave_modulus(self):
        return p_wave_modulus(self.unloading_bulk_modulus, self.shear_modulus)

    @property
    def poisson_ratio(self):
        return poisson_ratio(self.unloading_bulk_modulus, self.shear_modulus)

    def strain_on_curve(self, p):
        """Inverse of the loading curve (linear extrapolation past its end)."""
        eps, pr = self.curve_volumetric_strain, self.curve_pressure
        p = np.asarray(p, dtype=float)
        out = np.interp(p, pr, eps)
        slope = (pr[-1] - pr[-2]) / (eps[-1] - eps[-2])
        beyond = p > pr[-1]
        return np.where(beyond, eps[-1] + (p - pr[-1]) / slope, out)

    def density_at_pressure(self, p):
        return self.density * np.exp(self.strain_on_curve(np.maximum(p, 0.0)))


@dataclass(frozen=True)
class Tait:
    """Weakly compressible fluid p = B ((rho/rho0)^gamma - 1), B = rho0 c0^2 / gamma."""
    name: str
    density: float
    sound_speed: float
    exponent: float

    shear_modulus = 0.0

    @property
    def bulk_modulus(self):
        return self.density * self.sound_speed ** 2

    @property
    def p_wave_modulus(self):
        return self.bulk_modulus

    def density_at_pressure(self, p):
        b = self.bulk_modulus / self.exponent
        return self.density * (1.0 + np.asarray(p) / b) ** (1.0 / self.exponent)


def resolve_material(name, t):
    """The material record of a validated table t ([materials.name])."""
    if t.model == "elastic":
        if t.shear_modulus is not None and t.bulk_modulus is not None:
            g, k = t.shear_modulus, t.bulk_modulus
        else:
            e, nu = t.youngs_modulus, t.poisson_ratio
            g, k = e / (2 * (1 + nu)), e / (3 * (1 - 2 * nu))
        return Elastic(name, t.density, g, k)
    if t.model == "tait":
        return Tait(name, t.density, t.sound_speed, t.exponent)
    from sph.soil_and_foam import drucker_prager_a0_a1, drucker_prager_a2
    a0, a1, a2 = t.a0, t.a1, t.a2
    if t.friction_angle is not None:
        a2 = drucker_prager_a2(t.friction_angle)
        a0, a1 = drucker_prager_a0_a1(t.cohesion or 0.0, t.friction_angle)
    ku = t.unloading_bulk_modulus
    if t.volumetric_strain is not None:
        eps = np.array(t.volumetric_strain, dtype=float)
        pr = np.array(t.pressure, dtype=float)
    else:   # no curve given: loading along the unloading bulk modulus (no hysteresis)
        eps = np.array([0.0, 1.0])
        pr = np.array([0.0, ku])
    return SoilAndFoam(name, t.density, t.shear_modulus, ku, a0, a1, a2, t.tensile_cutoff, eps, pr)


def resolve_materials(scene):
    """{name: material record} of the scene's [materials] (validated)."""
    return {name: resolve_material(name, t) for name, t in scene.materials.items()}
