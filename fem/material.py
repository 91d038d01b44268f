"""Isotropic linear-elastic material of the far field (small strain, SI units).

sigma = lambda tr(eps) I + 2 mu eps (tension positive), with
lambda = E nu / ((1 + nu)(1 - 2 nu)), mu = G = E / (2 (1 + nu)), K = E / (3 (1 - 2 nu)).
Wave speeds: c_p = sqrt((lambda + 2 mu) / rho), c_s = sqrt(mu / rho). In 2-D the same
lambda, mu give plane strain (eps_zz = 0, sigma_zz = lambda tr(eps)).
"""

from __future__ import annotations

import math
from dataclasses import dataclass

from core.errors import MaterialError


def _finite_positive(name: str, value) -> float:
    try:
        v = float(value)
    except (TypeError, ValueError):
        raise MaterialError(f"material '{name}' must be a number, got {value!r}") from None
    if not math.isfinite(v) or v <= 0.0:
        raise MaterialError(f"material '{name}' must be positive, got {value!r}")
    return v


@dataclass(frozen=True)
class ElasticMaterial:
    """Isotropic elastic constants; build with ``from_young`` or ``from_shear_bulk``.

    Attributes:
        density: rho [kg/m^3].
        youngs_modulus: E [Pa].
        poisson_ratio: nu [-], in (-1, 1/2).
    """

    density: float
    youngs_modulus: float
    poisson_ratio: float

    def __post_init__(self):
        _finite_positive("density", self.density)
        _finite_positive("youngs_modulus", self.youngs_modulus)
        nu = self.poisson_ratio
        if not (isinstance(nu, (int, float)) and math.isfinite(nu) and -1.0 < nu < 0.5):
            raise MaterialError(f"material 'poisson_ratio' must be in (-1, 0.5), got {nu!r}")

    @classmethod
    def from_young(cls, density: float, youngs_modulus: float,
                   poisson_ratio: float) -> "ElasticMaterial":
        """From rho [kg/m^3], E [Pa], nu [-]."""
        return cls(float(density), float(youngs_modulus), float(poisson_ratio))

    @classmethod
    def from_shear_bulk(cls, density: float, shear_modulus: float,
                        bulk_modulus: float) -> "ElasticMaterial":
        """From rho [kg/m^3], G [Pa], K [Pa]: nu = (3K - 2G) / (2 (3K + G)), E = 2G (1 + nu).

        The paper's MAT_005 soil (G = 34.474 MPa, K = 15.024 MPa) gives nu = -0.150.
        """
        g = _finite_positive("shear_modulus", shear_modulus)
        k = _finite_positive("bulk_modulus", bulk_modulus)
        nu = (3.0 * k - 2.0 * g) / (2.0 * (3.0 * k + g))
        return cls(float(density), 2.0 * g * (1.0 + nu), nu)

    @property
    def shear_modulus(self) -> float:
        """mu = G = E / (2 (1 + nu)) [Pa]."""
        return self.youngs_modulus / (2.0 * (1.0 + self.poisson_ratio))

    @property
    def lame_lambda(self) -> float:
        """lambda = E nu / ((1 + nu)(1 - 2 nu)) [Pa]."""
        e, nu = self.youngs_modulus, self.poisson_ratio
        return e * nu / ((1.0 + nu) * (1.0 - 2.0 * nu))

    @property
    def bulk_modulus(self) -> float:
        """K = E / (3 (1 - 2 nu)) [Pa]."""
        return self.youngs_modulus / (3.0 * (1.0 - 2.0 * self.poisson_ratio))

    @property
    def p_wave_modulus(self) -> float:
        """M = lambda + 2 mu [Pa] (constrained modulus)."""
        return self.lame_lambda + 2.0 * self.shear_modulus

    @property
    def p_wave_speed(self) -> float:
        """c_p = sqrt((lambda + 2 mu) / rho) [m/s]."""
        return math.sqrt(self.p_wave_modulus / self.density)

    @property
    def s_wave_speed(self) -> float:
        """c_s = sqrt(mu / rho) [m/s]."""
        return math.sqrt(self.shear_modulus / self.density)

    @property
    def at_rest_coefficient(self) -> float:
        """K0 = nu / (1 - nu) = lambda / (lambda + 2 mu): sigma_h / sigma_v in uniaxial strain."""
        return self.poisson_ratio / (1.0 - self.poisson_ratio)
