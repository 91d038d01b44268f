"""The geostatic start ([initial_stress]): the soil at rest under its own weight.

sigma_v = -rho g (surface - z), sigma_h = K0 sigma_v (tension-positive), with the vertical
along the last axis and g along it downwards (coupling/validate.py checks both).
"""
import math

import numpy as np

from .materials import SoilAndFoam, Tait


def default_k0(mat):
    """Lateral earth pressure coefficient at rest when the scene gives none.

    Elastic: nu/(1 - nu) (uniaxial strain). MAT_005: Jaky's 1 - sin(phi), phi from the
    triaxial-compression match of the yield surface, sqrt(3 a2) = 6 sin(phi)/(3 - sin(phi))
    (Table 1's a2 = 0.602 gives phi = 33.3 deg, K0 = 0.45, inside the surface, whereas its
    nu = -0.15 would give a K0 < 0 that yields at once). A fluid: 1.
    """
    if isinstance(mat, SoilAndFoam):
        m = math.sqrt(3.0 * mat.a2)
        return 1.0 - 3.0 * m / (6.0 + m)
    if isinstance(mat, Tait):
        return 1.0
    nu = mat.poisson_ratio
    return nu / (1.0 - nu)


def apply_geostatic_stress(scene, ps, materials, index):
    """Set the particles' stress to the geostatic state; the density and mass follow the
    pressure (so each particle keeps its lattice volume), MAT_005 starts on its loading
    curve."""
    ist = scene.initial_stress
    gz = -scene.run.gravity[-1]
    dim = scene.dimension
    depth = ist.surface - ps.x[:, -1]
    for name, idx in index.items():
        mat = materials[name]
        k0 = ist.k0 if ist.k0 is not None else default_k0(mat)
        rho = np.full(idx.size, mat.density)
        for _ in range(3):   # the weight above depends on the density it compresses
            sv = -rho * gz * depth[idx]
            sh = k0 * sv
            p = -(sv + 2.0 * sh) / 3.0
            rho = 0.5 * (mat.density + mat.density_at_pressure(p))
        rho_here = mat.density_at_pressure(p)
        vol = ps.m[idx] / ps.rho[idx]
        ps.rho[idx] = rho_here
        ps.m[idx] = rho_here * vol
        ps.p[idx] = p
        s = np.zeros((idx.size, 3, 3))
        for a in range(3):
            s[:, a, a] = sh + p
        s[:, dim - 1, dim - 1] = sv + p
        ps.s[idx] = s
        if isinstance(mat, SoilAndFoam):
            ps.require("max_volumetric_strain")[idx] = np.log(rho_here / mat.density)


def geostatic_far_field_stress(scene, materials, index, material):
    """fn(points) -> (k, dim, dim): the far field's prestress, the geostatic state of the
    soil it continues (vertical -rho0 g depth, lateral K0 times it; zero without
    [initial_stress]) [Pa]."""
    dim, ist = scene.dimension, scene.initial_stress
    g = -scene.run.gravity[-1]
    k0 = None
    if ist is not None:
        k0 = ist.k0 if ist.k0 is not None else default_k0(materials[next(iter(index))])

    def stress(x):
        out = np.zeros((x.shape[0], dim, dim))
        if ist is None:
            return out
        sv = -material.density * g * (ist.surface - x[:, -1])
        for a in range(dim - 1):
            out[:, a, a] = k0 * sv
        out[:, -1, -1] = sv
        return out
    return stress
