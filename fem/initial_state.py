"""How a far-field run starts: a gravity preload, an initial (pre)stress, or a prescribed
displacement and velocity. Each restarts the run with a half step (dt_prev = 0), the absorbed
energy and the external work reset.

Gravity preload (``apply_gravity_preload``): K u0 = f_g + f_t is solved once with the
symmetry rollers, the clamps, and the *bottom held vertically* (outer-boundary facets at the
lowest vertical coordinate: u_v = 0), where f_g = int rho b . w dx, b = -g e_v, and f_t is
the geostatic traction sigma_geo n on the outer boundary (and optionally the interface),

    sigma_geo = rho g x_v (K0 (I - e_v e_v^T) + e_v e_v^T),   x_v <= 0,  K0 = nu / (1 - nu),

the uniaxial-strain state of a laterally confined layer, of which u_v(x_v) =
rho g (x_v^2 - D^2) / (2 (lambda + 2 mu)) (bottom at x_v = -D) is then the exact solution.
The explicit run starts from (u0, v = 0) with f_c = f_g + f_t + R constant, R the reaction
of the held bottom; the dashpots act on the velocity only, so they leave this state alone.
Energies are then of the motion about u_ref = u0: gravity and the constant boundary loads
are balanced exactly by K u_ref and drop out of the energy budget.

Initial stress (``set_initial_stress``): u = 0 and a stress sigma0 in P1 (plus, optionally, a
part constant per cell) that the constant force f_c balances, in place of a preload.
Prescribed state (``set_state``): u and v from functions of the position, the reference state
kept.

All three are methods of ``fem.FarField``.
"""

from __future__ import annotations

import math
from typing import TYPE_CHECKING, Callable, Sequence

import numpy as np
import ufl
from dolfinx import fem
from mpi4py import MPI
from petsc4py import PETSc

from core.errors import FarFieldError
from fem.assembly import assemble_vector
from fem.boundary_conditions import SUPPORT_GROUP
from fem.options import PreloadReport
from meshes.record import Group

if TYPE_CHECKING:
    from fem.far_field import FarField

#: Largest system solved directly by static_solver = "auto" [dofs].
DIRECT_SOLVER_DOFS = 20_000


def apply_gravity_preload(ff: FarField, gravity: float = 9.81, k0: float | None = None,
                          interface_traction: bool = True,
                          keep_interface_traction: bool = True) -> PreloadReport:
    """Put the far field in static equilibrium under its own weight (module docstring).

    Args:
        gravity: g [m/s^2], acting along -e_v (the last axis).
        k0: lateral coefficient of the geostatic traction (default nu / (1 - nu)).
        interface_traction: apply sigma_geo n on ``interface`` (the weight and lateral
            push of the near-field soil) in the static solve.
        keep_interface_traction: keep that traction as a constant force in the run
            (True for a stand-alone far field; False when the coupling supplies the
            SPH stresses on the interface instead).

    Returns:
        PreloadReport; afterwards u = u_ref = u0, v = 0, time unchanged.

    Raises:
        FarFieldError: no bottom to hold (no ``outer_boundary`` facets at the lowest
            level), or the static solve failed.
    """
    if not ff._has_support:
        raise FarFieldError("gravity preload needs 'outer_boundary' facets at the bottom "
                            "of the mesh to hold")
    if not (gravity >= 0.0 and math.isfinite(gravity)):
        raise FarFieldError(f"gravity must be a non-negative number, got {gravity!r}")
    disc, d = ff.ops, ff.dim
    kk = ff.material.at_rest_coefficient if k0 is None else float(k0)
    w = ufl.TestFunction(disc.V)
    x = ufl.SpatialCoordinate(disc.mesh)
    e = ufl.as_vector([0.0] * (d - 1) + [1.0])
    g = fem.Constant(disc.mesh, PETSc.ScalarType(gravity))
    sig_geo = disc.rho * g * x[d - 1] * (kk * (ufl.Identity(d) - ufl.outer(e, e))
                                         + ufl.outer(e, e))
    n = ufl.FacetNormal(disc.mesh)
    f_body = assemble_vector(fem.form(-disc.rho * g * ufl.inner(e, w) * ufl.dx))
    f_out = 0.0
    if Group.OUTER_BOUNDARY in disc.dmesh.facet_tags:
        f_out = assemble_vector(
            fem.form(ufl.inner(sig_geo * n, w) * disc.ds([Group.OUTER_BOUNDARY])))
    f_int = 0.0
    if interface_traction and Group.INTERFACE in disc.dmesh.facet_tags:
        f_int = assemble_vector(
            fem.form(ufl.inner(sig_geo * n, w) * disc.ds([Group.INTERFACE])))
    f_static = f_body + f_out + f_int

    support = disc.group_marker(SUPPORT_GROUP)
    held = (ff._free.ravel() == 0.0)
    bottom = np.zeros((disc.n_owned, d), dtype=bool)
    bottom[support, d - 1] = True
    bottom = bottom.ravel() & ~held
    u0, its = _solve_static(ff, f_static, held | bottom)

    nd = disc.n_owned_dofs
    ff.u.x.array[:nd] = u0
    ff.u.x.scatter_forward()
    ku0 = ff._stiffness_force().copy()
    reaction = np.where(bottom, ku0 - f_static, 0.0)
    f_const = f_static + reaction
    if interface_traction and not keep_interface_traction:
        f_const = f_const - f_int
    free = ~(held | bottom)
    loc = np.array([np.sum((f_static - ku0)[free] ** 2), np.sum(f_static[free] ** 2),
                    np.sum(reaction), np.sum(disc.m_node) * gravity])
    glob = np.empty(4)
    ff.comm.Allreduce(loc, glob, op=MPI.SUM)
    settle = ff.comm.allreduce(-np.min(u0.reshape(-1, d)[:, d - 1], initial=0.0), op=MPI.MAX)
    ff._set_reference(f_const, u_ref=u0, ku_ref=ku0)
    ff.v.x.array[:] = 0.0
    ff._restart(clear_forces=False)
    return PreloadReport(gravity=float(gravity), k0=kk, weight=float(glob[3]),
                         bottom_reaction=float(glob[2]), max_settlement=float(settle),
                         residual=float(math.sqrt(glob[0] / max(glob[1], 1e-300))),
                         solver_iterations=int(its))


def _solve_static(ff: FarField, f_static: np.ndarray, held: np.ndarray):
    """u0 (owned dofs) with K u0 = f_static on the dofs not ``held`` (mask of owned dofs),
    u0 = 0 on those; and the KSP iterations. Solver: FarFieldOptions.static_solver."""
    disc, d = ff.ops, ff.dim
    rows_local = np.flatnonzero(held).astype(np.int32)
    offset = disc.V.dofmap.index_map.local_range[0] * d
    Ks = disc.K.copy().convert("aij")  # convert(out=None) works in place
    Ks.zeroRowsColumns((rows_local + offset).astype(PETSc.IntType), diag=1.0)
    b = Ks.createVecLeft()
    b.array[:] = f_static
    b.array[rows_local] = 0.0
    sol = Ks.createVecRight()
    ksp = PETSc.KSP().create(ff.comm)
    ksp.setOperators(Ks)
    solver = ff.options.static_solver
    if solver == "auto":
        solver = ("direct" if disc.V.dofmap.index_map.size_global * d < DIRECT_SOLVER_DOFS
                  else "cg")
    if solver == "direct":
        ksp.setType("preonly")
        ksp.getPC().setType("lu")
        ksp.getPC().setFactorSolverType("mumps")
    else:
        ksp.setType("cg")
        # plain GAMG: 23 its, 3.8 s on 90k dofs; with the rigid-body near null space
        # 17 its but 11 s (heavier setup), so it is not set
        ksp.getPC().setType("gamg")
        ksp.setTolerances(rtol=1e-12, atol=0.0, max_it=5000)
    ksp.solve(b, sol)
    if ksp.getConvergedReason() < 0:
        raise FarFieldError(f"gravity preload: static solve failed "
                            f"(PETSc reason {ksp.getConvergedReason()})")
    its = ksp.getIterationNumber()
    u0 = sol.array_r[:disc.n_owned_dofs].copy()
    ksp.destroy()
    Ks.destroy()
    b.destroy()
    sol.destroy()
    return u0, its


def set_initial_stress(ff: FarField, stress: Callable, gravity: Sequence[float] | None = None,
                       absorbing_traction: bool = True,
                       cell_stress: Callable | None = None) -> None:
    """Start from u = 0, v = 0 with an initial (pre)stress sigma0 in place of a preload.

    The constant force becomes f_c = -int w_K sigma0 : grad(phi) dx + int w_M rho g .
    phi dx (+ int sigma0 n . phi ds on the absorbing groups, so that the dashpot boundary
    holds the static state), w_K and w_M the stiffness and mass weights; the internal
    force is sigma0 + C : eps(u). The strain energy reported is 1/2 u.K u - f_c.u (the
    potential of the constant forces included), zero at the start.

    Args:
        stress: fn(points (k, dim)) -> (k, dim, dim) [Pa]; represented in P1 (exact for
            a stress linear in x, such as a geostatic one).
        gravity: (dim,) [m/s^2] or None.
        absorbing_traction: add the traction sigma0 n on the absorbing groups.
        cell_stress: fn(cell midpoints (k, dim)) -> (k, dim, dim) [Pa] or None: a stress
            constant per cell (DG0) added to the P1 one, in the volume integral and the
            absorbing traction alike (the coupled geostatic start, coupling/geostatic.py,
            chooses it so that the far field and the band are at rest together).

    Raises:
        FarFieldError: stresses were evaluated already (their form holds the old sigma0).
    """
    if ff._stress is not None:
        raise FarFieldError("set_initial_stress must come before stresses are evaluated")
    disc, d = ff.ops, ff.dim
    T = fem.TensorFunctionSpace(disc.mesh, ("Lagrange", 1))
    sig0 = fem.Function(T)
    sig0.interpolate(lambda x: np.asarray(stress(x[:d].T), dtype=np.float64)
                     .reshape(-1, d * d).T)
    if cell_stress is not None:
        T0 = fem.TensorFunctionSpace(disc.mesh, ("DG", 0))
        dsig = fem.Function(T0)
        dsig.interpolate(lambda x: np.asarray(cell_stress(x[:d].T), dtype=np.float64)
                         .reshape(-1, d * d).T)
        sig0 = sig0 + dsig
    w = ufl.TestFunction(disc.V)
    form = -disc.stiffness_weight * ufl.inner(sig0, ufl.grad(w)) * ufl.dx
    if gravity is not None:
        gv = fem.Constant(disc.mesh, PETSc.ScalarType(tuple(float(g) for g in gravity)))
        form = form + disc.mass_weight * disc.rho * ufl.inner(gv, w) * ufl.dx
    if absorbing_traction and ff.options.absorbing:
        n = ufl.FacetNormal(disc.mesh)
        form = form + ufl.inner(sig0 * n, w) * disc.ds(list(ff.options.absorbing))
    f_c = assemble_vector(fem.form(form))
    ff._sigma0 = sig0
    # strain sum 1/2 u.(K u - 2 f_c) = 1/2 u.K u - f_c.u
    ff._set_reference(f_c, u_ref=0.0, ku_ref=2.0 * f_c)
    ff.u.x.array[:] = 0.0
    ff.v.x.array[:] = 0.0
    ff._restart()


def set_state(ff: FarField, displacement: Callable | None = None,
              velocity: Callable | None = None) -> None:
    """Set u and v from callables f(x) -> (n, dim), x of shape (n, dim) [m].

    The run (re)starts from here with a half step (dt_prev = 0); u_ref is kept; the
    accumulated absorbed energy and external work are reset. Constrained components are
    set to zero (u to u_ref).
    """
    d, disc = ff.dim, ff.ops
    for fn, func in ((displacement, ff.u), (velocity, ff.v)):
        if fn is None:
            continue
        val = np.asarray(fn(disc.x_ref.copy()), dtype=np.float64)
        arr = func.x.array.reshape(-1, d)
        arr[:] = val.reshape(disc.n_local, d)
        own = arr[:disc.n_owned]
        own *= ff._free
        if func is ff.u:
            own += (1.0 - ff._free) * ff._u_ref.reshape(-1, d)
        func.x.scatter_forward()
    ff._restart()
