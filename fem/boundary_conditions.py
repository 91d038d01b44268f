"""Boundary conditions of the far field: rollers, clamps and Lysmer-Kuhlemeyer dashpots.

- rollers: zero normal displacement and velocity on axis-aligned planes (``symmetry_x0``:
  u_x = 0, ``symmetry_y0``: u_y = 0 by default);
- free surface: nothing (``ground_surface``, ``interface``);
- absorbing (Lysmer & Kuhlemeyer 1969): traction t = -rho c_p (v.n) n - rho c_s (v - (v.n) n),
  lumped on the nodes: C_i = rho c_s A_i I + rho (c_p - c_s) int_Gamma phi_i n n^T ds;
- clamped groups: u = v = 0.

Constrained components get zero inverse mass in the step (``fem.kernels``); a dashpot node's
velocity is solved with its block C_i. The gravity preload also holds the bottom vertically:
the outer-boundary facets at the lowest vertical coordinate, the facet group SUPPORT_GROUP.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
import ufl
from dolfinx import fem

from core.errors import FarFieldError
from fem.assembly import Discretisation, assemble_vector
from fem.material import ElasticMaterial
from fem.options import FarFieldOptions
from meshes.quality import check_mesh
from meshes.record import ROLLER_AXIS, Group, MeshRecord

#: The facet group that the gravity preload holds vertically (not a mesh group).
SUPPORT_GROUP = "__support_bottom"

#: The rollers of FarFieldOptions(rollers=None): symmetry planes and their normal axes.
DEFAULT_ROLLERS = tuple((g, ROLLER_AXIS[g]) for g in (Group.SYMMETRY_X0, Group.SYMMETRY_Y0))


def resolve(rec: MeshRecord, opts: FarFieldOptions):
    """The boundary groups of ``opts`` checked against the mesh ``rec``, defaults filled in.

    Returns:
        (rollers, absorbing, support): the (group, axis) pairs, the dashpot groups, and the
        (k, dim) node indices of the outer-boundary facets at the bottom (the held support
        of the gravity preload; empty without an ``outer_boundary``).

    Raises:
        MeshError: a group is missing or the mesh is unusable; FarFieldError: a group is not
            a facet group, or a roller group is not planes normal to its axis.
    """
    names = set(rec.group_names)
    # the defaults as plain names: the resolved options are printed (crater check)
    rollers = opts.rollers
    if rollers is None:
        rollers = tuple((g.value, a) for g, a in DEFAULT_ROLLERS if g in names)
    absorbing = opts.absorbing
    if absorbing is None:
        absorbing = (Group.OUTER_BOUNDARY.value,) if Group.OUTER_BOUNDARY in names else ()
    used = [g for g, _ in rollers] + list(absorbing) + list(opts.fixed)
    check_mesh(rec, [Group.FAR_FIELD] + used)
    for g in used:
        if g not in rec.facet_groups:
            raise FarFieldError(f"boundary group '{g}' must be a facet group")
    scale = float(np.ptp(rec.points, axis=0).max())
    for g, axis in rollers:
        if axis not in range(rec.dim):
            raise FarFieldError(f"roller axis for '{g}' must be 0..{rec.dim - 1}")
        spread = np.ptp(rec.points[rec.facet_groups[g]][:, :, axis], axis=1).max()
        if spread > 1e-8 * scale:
            raise FarFieldError(f"roller group '{g}' is not made of planes normal to "
                                f"axis {axis}")
    v = rec.points[:, rec.dim - 1]
    support = np.empty((0, rec.dim), np.int64)
    if Group.OUTER_BOUNDARY in rec.facet_groups:
        f = rec.facet_groups[Group.OUTER_BOUNDARY]
        support = f[np.all(np.abs(v[f] - v.min()) <= 1e-8 * scale, axis=1)]
    return rollers, absorbing, support


def free_components(disc: Discretisation, rollers, fixed) -> np.ndarray:
    """(n_owned, dim) 1.0 for a free component of an owned node, 0.0 for one held by a
    roller or a clamp."""
    free = np.ones((disc.n_owned, disc.dim))
    for g, axis in rollers:
        free[disc.group_marker(g), axis] = 0.0
    for g in fixed:
        free[disc.group_marker(g), :] = 0.0
    return free


@dataclass(frozen=True)
class Dashpots:
    """Lumped Lysmer-Kuhlemeyer dashpots on owned nodes (not on fully clamped ones).

    Attributes:
        nodes: (k,) int64 local node indices.
        c: (k, dim, dim) dashpot blocks C_i [N s/m].
        free: (k, dim) the nodes' free components (1.0) and held ones (0.0).
        mass: (k,) the nodes' lumped masses [kg].
    """

    nodes: np.ndarray
    c: np.ndarray
    free: np.ndarray
    mass: np.ndarray


def build_dashpots(disc: Discretisation, material: ElasticMaterial, groups,
                   free: np.ndarray) -> Dashpots:
    """The dashpots on the facet groups ``groups`` (module docstring); none for ()."""
    d = disc.dim
    groups = list(groups)
    if not groups:
        return Dashpots(np.empty(0, dtype=np.int64), np.empty((0, d, d)), np.empty((0, d)),
                        np.empty(0))
    q = ufl.TestFunction(disc.Q)
    ds = disc.ds(groups)
    n = ufl.FacetNormal(disc.mesh)
    area = assemble_vector(fem.form(q * ds))
    nn = np.zeros((disc.n_owned, d, d))
    for a in range(d):
        for b in range(a, d):
            nn[:, a, b] = assemble_vector(fem.form(n[a] * n[b] * q * ds))
            nn[:, b, a] = nn[:, a, b]
    fixed_node = np.all(free == 0.0, axis=1)
    nodes = np.flatnonzero((area > 0.0) & ~fixed_node)
    rc_s = material.density * material.s_wave_speed
    rc_p = material.density * material.p_wave_speed
    c = rc_s * area[nodes, None, None] * np.eye(d)[None] + (rc_p - rc_s) * nn[nodes]
    return Dashpots(nodes=nodes.astype(np.int64), c=np.ascontiguousarray(c),
                    free=np.ascontiguousarray(free[nodes]),
                    mass=np.ascontiguousarray(disc.m_node[nodes]))
