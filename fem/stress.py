"""Stresses of the far field: sigma = sigma0 + C : eps(u), tension positive, sigma0 the
initial stress of ``set_initial_stress`` (if any).

Nodal values are the lumped L2 projection sigma_i = int sigma phi_i dx / int phi_i dx, i.e.
the cell stresses averaged with the weights |e| / (d + 1). In 2-D (plane strain) the
in-plane components, sigma_zz = lambda tr(eps) entering the von Mises stress only.
"""

from __future__ import annotations

from typing import TYPE_CHECKING

import numpy as np
import ufl
from dolfinx import fem
from petsc4py import PETSc

from fem.assembly import Discretisation, assemble_vector

if TYPE_CHECKING:
    from fem.far_field import FarField


def stresses(ff: FarField, nodes) -> np.ndarray:
    """(k, dim, dim) node-averaged Cauchy stress at owned local ``nodes`` [Pa].

    sigma_i = int sigma phi_i dx / int phi_i dx, i.e. the cell stresses averaged with
    the weights |e| / (d + 1) (lumped L2 projection), sigma = sigma0 + C : eps(u) with
    the initial stress sigma0 of ``set_initial_stress`` (if any); in-plane components in
    2-D (sigma_zz = lambda tr(eps) under plane strain). Tension positive. Collective.
    """
    if ff._stress is None:
        ff._stress = NodalStress(ff.ops, total_stress(ff.ops, ff.u, ff._sigma0))
    ff.sync_ghosts()
    return ff._stress.at(ff._idx(nodes))


def von_mises_expression(ff: FarField):
    """UFL von Mises stress sqrt(3/2 s:s) [Pa] of sigma0 + C : eps(u) (plane strain:
    with sigma_zz = lambda tr(eps), the initial stress's sigma_zz left out)."""
    return von_mises(ff.ops, ff.u, total_stress(ff.ops, ff.u, ff._sigma0))


def total_stress(disc: Discretisation, u, sigma0=None):
    """UFL sigma0 + C : eps(u) (C : eps(u) without an initial stress)."""
    sig = disc.sigma(u)
    return sig + sigma0 if sigma0 is not None else sig


def von_mises(disc: Discretisation, u, sigma):
    """UFL von Mises stress sqrt(3/2 s:s) [Pa] of ``sigma`` (total_stress of u); plane
    strain: with sigma_zz = lambda tr(eps), an initial stress's sigma_zz left out."""
    if disc.dim == 3:
        s = ufl.dev(sigma)
        return ufl.sqrt(1.5 * ufl.inner(s, s))
    szz = disc.lam * ufl.tr(ufl.sym(ufl.grad(u)))
    p = (ufl.tr(sigma) + szz) / 3.0
    s2 = sigma - p * ufl.Identity(2)
    return ufl.sqrt(1.5 * (ufl.inner(s2, s2) + (szz - p) ** 2))


class NodalStress:
    """The nodal stresses of a UFL stress field (module docstring), its form compiled once."""

    def __init__(self, disc: Discretisation, sigma):
        T = fem.TensorFunctionSpace(disc.mesh, ("Lagrange", 1))
        tau = ufl.TestFunction(T)
        self._dim = disc.dim
        self._form = fem.form(ufl.inner(sigma, tau) * ufl.dx)
        self._vec = fem.petsc.create_vector(self._form)
        self._node_volume = assemble_vector(fem.form(ufl.TestFunction(disc.Q) * ufl.dx))

    def at(self, idx: np.ndarray) -> np.ndarray:
        """(k, dim, dim) stresses at owned local nodes ``idx`` [Pa] (collective; ghost
        values of the fields must be current)."""
        b = self._vec
        with b.localForm() as loc:
            loc.set(0.0)
        fem.petsc.assemble_vector(b, self._form)
        b.ghostUpdate(addv=PETSc.InsertMode.ADD, mode=PETSc.ScatterMode.REVERSE)
        d = self._dim
        s = b.array_r.reshape(-1, d, d)[idx]
        return s / self._node_volume[idx][:, None, None]
