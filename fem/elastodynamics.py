"""Explicit linear elastodynamics of the far field (dolfinx 0.5, P1 Lagrange, 2-D plane strain
and 3-D), with rollers, Lysmer-Kuhlemeyer dashpots and a gravity preload.

Equation of motion (small strain, tension-positive stress):

    M a = f_c + f_ext - K u - C v,   K = int sigma(u) : eps(w) dx,
    sigma = lambda tr(eps) I + 2 mu eps,  M_ii = int rho phi_i dx (row-sum lumped mass),

integrated by central differences (``fem.kernels``). K is assembled once into a PETSc
matrix; the internal force is a mat-vec each step. Boundaries:

- rollers: zero normal displacement and velocity on axis-aligned planes (``symmetry_x0``:
  u_x = 0, ``symmetry_y0``: u_y = 0 by default);
- free surface: nothing (``ground_surface``, ``interface``);
- absorbing (Lysmer & Kuhlemeyer 1969): traction t = -rho c_p (v.n) n - rho c_s (v - (v.n) n),
  lumped on the nodes: C_i = rho c_s A_i I + rho (c_p - c_s) int_Gamma phi_i n n^T ds;
- clamped groups: u = v = 0.

Gravity preload (``apply_gravity_preload``): K u0 = f_g + f_t is solved once with the
symmetry rollers, the clamps, and the *bottom held vertically* (outer-boundary facets at the
lowest vertical coordinate: u_v = 0), where f_g = int rho b . w dx, b = -g e_v, and f_t is
the geostatic traction sigma_geo n on the outer boundary (and optionally the interface),

    sigma_geo = rho g x_v (K0 (I - e_v e_v^T) + e_v e_v^T),   x_v <= 0,  K0 = nu / (1 - nu),

the uniaxial-strain state of a laterally confined layer, of which u_v(x_v) =
rho g (x_v^2 - D^2) / (2 (lambda + 2 mu)) (bottom at x_v = -D) is then the exact solution.
The explicit run starts from (u0, v = 0) with f_c = f_g + f_t + R constant, R the reaction
of the held bottom; the dashpots act on the velocity only, so they leave this state alone.

Energies are of the motion about the reference state u_ref (u0 after a preload, else 0):
strain 1/2 (u - u_ref) K (u - u_ref); gravity and the constant boundary loads are then
balanced exactly by K u_ref and drop out of the energy budget.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from pathlib import Path
from typing import Callable, Sequence

import numpy as np
import ufl
from dolfinx import fem
from dolfinx import geometry as dgeom
from dolfinx import la
from mpi4py import MPI
from petsc4py import PETSc

from fem import kernels
from fem.distribute import build_distributed_mesh
from fem.errors import FarFieldError, MaterialError
from fem.material import ElasticMaterial
from meshes.errors import MeshError
from meshes.quality import compute_min_altitudes, compute_signed_measures
from meshes.record import MeshRecord

#: Safety factor on the element CFL step min_e(h_e) / c_p (h_e: smallest altitude).
#: Element eigenvalue bound (omega_max <= max_e omega_e, Hughes 1987 sec. 9.1): for P1 with
#: lumped mass, 2 / omega_e >= 0.505 h_e / c_p over 56 000 random triangles and tetrahedra
#: with -0.9 <= nu <= 0.49 (so 0.5 was stable for every shape tried); the measured global limit
#: 2 / omega_max is 1.03-1.95 times min_e(h_e) / c_p on gmsh meshes (docs/far_field.md).
DEFAULT_CFL_SAFETY = 0.5

_SUPPORT = "__support_bottom"


@dataclass(frozen=True)
class FarFieldOptions:
    """Boundary conditions and numerics of the far field.

    Attributes:
        rollers: (group, axis) pairs with u_axis = 0 on that group (planes normal to the axis);
            None: ("symmetry_x0", 0) and ("symmetry_y0", 1) for those present in the mesh.
        absorbing: groups carrying Lysmer-Kuhlemeyer dashpots; None: ("outer_boundary",)
            if present; () for none (free boundary).
        fixed: clamped groups (u = v = 0).
        cfl_safety: factor on min_e(h_e) / c_p in ``critical_time_step``.
        static_solver: for the preload: "direct" (MUMPS LU), "cg" (CG + GAMG, rtol 1e-12) or
            "auto" (direct below 20 000 dofs, else cg; MUMPS took 109 s against 5.6 s for CG
            on 90k dofs, 3-D).
        cell_weight: fn(points (k, dim)) -> (k,), a weight per cell (taken at its midpoint)
            on mass and stiffness: the far field's share alpha of a transition band.
        stiffness_weight: the same for the stiffness alone (default: cell_weight); the
            coupling calibrates it so that a uniform stress is an equilibrium.
    """

    rollers: tuple[tuple[str, int], ...] | None = None
    absorbing: tuple[str, ...] | None = None
    fixed: tuple[str, ...] = ()
    cfl_safety: float = DEFAULT_CFL_SAFETY
    static_solver: str = "auto"
    cell_weight: Callable | None = None
    stiffness_weight: Callable | None = None


@dataclass(frozen=True)
class NodeSet:
    """Owned nodes of a group on this rank.

    Attributes:
        name: group name.
        local: (k,) int32 local node indices (pass these to the FarField accessors).
        global_ids: (k,) int64 original input node indices (partition-independent).
        reference_positions: (k, dim) node coordinates of the undeformed mesh [m].
    """

    name: str
    local: np.ndarray
    global_ids: np.ndarray
    reference_positions: np.ndarray


@dataclass(frozen=True)
class FarFieldEnergies:
    """Energy budget of the far field, summed over ranks [J].

    After a step to t^{n+1}: kinetic = 1/2 v^{n+1/2} M v^{n+1/2}; strain =
    1/2 w^{n+1} K w^n (w = u - u_ref), both at t^{n+1/2}; absorbed: accumulated dashpot
    dissipation; external_work: accumulated work of ``add_nodal_forces``.
    kinetic + strain + absorbed - external_work is constant for constant dt (round-off).
    """

    kinetic: float
    strain: float
    absorbed: float
    external_work: float

    @property
    def mechanical(self) -> float:
        """kinetic + strain [J]."""
        return self.kinetic + self.strain


@dataclass(frozen=True)
class PreloadReport:
    """Result of ``apply_gravity_preload``.

    Attributes:
        gravity: g [m/s^2].
        k0: lateral earth-pressure coefficient used in the geostatic traction [-].
        weight: total weight of the far field, rho g V [N].
        bottom_reaction: vertical reaction of the held bottom [N] (upward positive).
        max_settlement: largest downward displacement [m].
        residual: ||f - K u0|| / ||f|| over the unconstrained dofs, f = f_g + f_t [-].
        solver_iterations: KSP iterations.
    """

    gravity: float
    k0: float
    weight: float
    bottom_reaction: float
    max_settlement: float
    residual: float
    solver_iterations: int


@dataclass(frozen=True)
class Probe:
    """Receiver points located in the far-field mesh (``FarField.create_probe``).

    Attributes:
        points: (k, dim) receiver coordinates [m].
        inside: (k,) bool, True where a rank holds the point (same on all ranks).
    """

    points: np.ndarray
    inside: np.ndarray
    _rows: np.ndarray
    _nodes: np.ndarray
    _weights: np.ndarray


@dataclass(frozen=True)
class ProbeValues:
    """Displacement and velocity at the probe points (NaN outside the mesh), on all ranks.

    Attributes:
        displacement: (k, dim) [m] at t^{n+1}.
        velocity: (k, dim) [m/s] at t^{n+1/2}.
    """

    displacement: np.ndarray
    velocity: np.ndarray


def estimate_critical_time_step(quality, material: ElasticMaterial,
                                safety: float = DEFAULT_CFL_SAFETY) -> float:
    """The step ``FarField.critical_time_step`` will give, from a mesh quality report alone
    (for ``crater check``, without building the far field): safety * min altitude / c_p [s].

    Args:
        quality: ``meshes.MeshQuality`` (``MeshRecord.quality``).
        material: the far-field material.
        safety: factor (default DEFAULT_CFL_SAFETY).
    """
    return safety * quality.min_altitude / material.p_wave_speed


def _root_check(comm, fn):
    """Run fn() on rank 0; raise its error on every rank (no rank is left waiting)."""
    err, out, exc0 = None, None, None
    if comm.rank == 0:
        try:
            out = fn()
        except Exception as exc:  # noqa: BLE001 - re-raised below, on all ranks
            exc0 = exc
            ours = isinstance(exc, (MeshError, FarFieldError, MaterialError))
            err = (type(exc) if ours else RuntimeError, str(exc))
    err = comm.bcast(err, root=0)
    if exc0 is not None:
        raise exc0
    if err is not None:
        raise err[0](err[1])
    return out


class FarField:
    """Linear-elastic far field, explicit in time (see the module docstring).

    State after ``step``: displacement u at ``time`` (t^{n+1}), velocity v at
    ``time - dt/2`` (t^{n+1/2}). Local node indices: 0 .. num_owned_nodes - 1 are owned by
    this rank, num_owned_nodes .. num_local_nodes - 1 are ghosts (owned elsewhere). NodeSets
    hold owned nodes; the state accessors and add_nodal_forces also accept ghosts,
    ``stresses`` owned nodes only.
    """

    def __init__(self, mesh: MeshRecord | str | Path | None, material: ElasticMaterial,
                 options: FarFieldOptions | None = None, comm=None):
        """Distribute the mesh, assemble K (once), the lumped mass and the dashpots.

        Args:
            mesh: MeshRecord or a .msh/.xdmf path, used on rank 0 (others may pass None).
            material: elastic constants.
            options: boundary conditions and numerics (defaults: see FarFieldOptions).
            comm: MPI communicator (default COMM_WORLD).

        Raises:
            MeshError: unusable mesh or missing group; FarFieldError: bad options.
        """
        if not isinstance(material, ElasticMaterial):
            raise FarFieldError("material must be an ElasticMaterial")
        self.comm = comm if comm is not None else MPI.COMM_WORLD
        self.material = material
        opts = options if options is not None else FarFieldOptions()
        if not (isinstance(opts.cfl_safety, (int, float)) and 0 < opts.cfl_safety <= 1):
            raise FarFieldError(f"option 'cfl_safety' must be in (0, 1], got {opts.cfl_safety!r}")
        if opts.static_solver not in ("auto", "direct", "cg"):
            raise FarFieldError(f"option 'static_solver' must be 'auto', 'direct' or 'cg', "
                                f"got {opts.static_solver!r}")

        def prepare():
            rec = mesh
            if not isinstance(rec, MeshRecord):
                if rec is None:
                    raise FarFieldError("rank 0 needs a MeshRecord or a mesh file path")
                from meshes.io import read_mesh
                rec = read_mesh(rec)
            from meshes.quality import check_mesh
            names = set(rec.group_names)
            rollers = opts.rollers
            if rollers is None:
                rollers = tuple((g, a) for g, a in (("symmetry_x0", 0), ("symmetry_y0", 1))
                                if g in names)
            absorbing = opts.absorbing
            if absorbing is None:
                absorbing = ("outer_boundary",) if "outer_boundary" in names else ()
            used = [g for g, _ in rollers] + list(absorbing) + list(opts.fixed)
            check_mesh(rec, ["far_field"] + used)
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
            if "outer_boundary" in rec.facet_groups:
                f = rec.facet_groups["outer_boundary"]
                support = f[np.all(np.abs(v[f] - v.min()) <= 1e-8 * scale, axis=1)]
            return rec, rollers, absorbing, support

        prepared = _root_check(self.comm, prepare)
        rec, rollers, absorbing, support = prepared if prepared is not None else (None,) * 4
        rollers, absorbing = self.comm.bcast((rollers, absorbing), root=0)
        self.options = FarFieldOptions(rollers=tuple(rollers), absorbing=tuple(absorbing),
                                       fixed=tuple(opts.fixed), cfl_safety=opts.cfl_safety,
                                       static_solver=opts.static_solver,
                                       cell_weight=opts.cell_weight,
                                       stiffness_weight=opts.stiffness_weight)
        extra = {_SUPPORT: support} if (rec is not None and len(support)) else {}
        has_support = self.comm.bcast(bool(extra), root=0)
        dm = build_distributed_mesh(rec, self.comm, extra_facet_groups=extra)
        del rec
        self.dmesh = dm
        self.mesh = dm.mesh
        self.dim = d = dm.dim
        self._has_support = has_support
        self._build_spaces()
        self._build_forms()
        self._assemble_operators()
        self._build_constraints()
        self._build_dashpots()
        self._nodesets: dict[str, NodeSet] = {}
        self._time = 0.0
        self._steps = 0
        self._dt_prev = 0.0
        self._sums = np.zeros(4)
        self._glob = np.zeros(4)
        self._h_min = None
        self._absorbed = 0.0
        self._work = 0.0
        self._dirty = False
        self._ws_a = np.zeros((d, d))
        self._ws_b = np.zeros(d)
        self._update_energies_at_rest()
        self.critical_time_step()  # collective: computes the smallest altitude once

    # ------------------------------------------------------------------ setup
    def _build_spaces(self):
        msh, d = self.mesh, self.dim
        self.V = fem.VectorFunctionSpace(msh, ("Lagrange", 1))
        self.Q = fem.FunctionSpace(msh, ("Lagrange", 1))
        imap = self.V.dofmap.index_map
        if not np.array_equal(self.V.dofmap.list.array, self.Q.dofmap.list.array):
            raise FarFieldError("internal: vector and scalar P1 dofmaps differ")
        self._n_owned = imap.size_local
        self._n_local = imap.size_local + imap.num_ghosts
        self._n_owned_dofs = self._n_owned * d
        gdofs = msh.geometry.dofmap.array.reshape(-1, d + 1)
        vdofs = self.V.dofmap.list.array.reshape(-1, d + 1)
        dof_to_geom = np.empty(self._n_local, dtype=np.int64)
        dof_to_geom[vdofs.ravel()] = gdofs.ravel()
        self._orig = np.asarray(msh.geometry.input_global_indices, dtype=np.int64)[dof_to_geom]
        self._x_ref = np.ascontiguousarray(msh.geometry.x[dof_to_geom, :d])
        self.u = fem.Function(self.V, name="displacement")
        self.v = fem.Function(self.V, name="velocity")
        self._ku = self.u.vector.duplicate()  # ghosted layout; mult writes the owned part
        nd = self._n_owned_dofs
        self._f_const = np.zeros(nd)
        # external forces on owned and ghost nodes; ghost parts are sent to the owners
        self._f_ext_fn = fem.Function(self.V)
        self._f_ext_all = self._f_ext_fn.x.array
        self._f_ext = self._f_ext_all[:nd]
        self._f_held = np.zeros(nd)   # the forces advance() holds over its substeps
        self._u_ref = np.zeros(nd)
        self._ku_ref = np.zeros(nd)

    def _build_forms(self):
        mat, d, msh = self.material, self.dim, self.mesh
        self._lam = fem.Constant(msh, PETSc.ScalarType(mat.lame_lambda))
        self._mu = fem.Constant(msh, PETSc.ScalarType(mat.shear_modulus))
        self._rho = fem.Constant(msh, PETSc.ScalarType(mat.density))
        u, w = ufl.TrialFunction(self.V), ufl.TestFunction(self.V)
        # an optional weight per cell (cell midpoint) on stiffness and mass: the far field's
        # share alpha of a transition band that it overlaps with another discretisation
        self._mass_weight = self._dg0_weight(self.options.cell_weight, "cell_weight")
        self._stiffness_weight = self._mass_weight
        if self.options.stiffness_weight is not None:
            self._stiffness_weight = self._dg0_weight(self.options.stiffness_weight,
                                                      "stiffness_weight")
        self._a = fem.form(self._stiffness_weight
                           * ufl.inner(self._sigma(u), ufl.sym(ufl.grad(w))) * ufl.dx)
        one = ufl.as_vector([1.0] * d)
        self._mass_form = fem.form(self._mass_weight * self._rho * ufl.inner(one, w) * ufl.dx)

    def _dg0_weight(self, fn, name):
        """A DG0 coefficient from fn(points (k, dim)) -> (k,) at cell midpoints, or 1.0."""
        if fn is None:
            return 1.0
        W = fem.FunctionSpace(self.mesh, ("DG", 0))
        f = fem.Function(W, name=name)
        d = self.dim
        f.interpolate(lambda x: np.asarray(fn(x[:d].T), dtype=np.float64))
        return f

    def _sigma(self, u):
        eps = ufl.sym(ufl.grad(u))
        return 2.0 * self._mu * eps + self._lam * ufl.tr(eps) * ufl.Identity(self.dim)

    def _assemble_vector(self, form) -> np.ndarray:
        """Assemble a vector form; return the owned part after the ghost accumulation."""
        b = fem.petsc.assemble_vector(form)
        b.ghostUpdate(addv=PETSc.InsertMode.ADD, mode=PETSc.ScatterMode.REVERSE)
        out = b.array.copy()
        b.destroy()
        return out

    def _assemble_operators(self):
        # block CSR (dim x dim blocks): the mat-vec is ~15% faster than with AIJ (measured)
        self.K = fem.petsc.create_matrix(self._a, "baij")
        fem.petsc.assemble_matrix(self.K, self._a)
        self.K.assemble()
        self._m_dof = self._assemble_vector(self._mass_form)
        self._m_node = np.ascontiguousarray(self._m_dof[::self.dim])
        m = fem.Function(self.Q)
        m.x.array[:self._n_owned] = self._m_node
        m.x.scatter_forward()
        self._m_node_local = m.x.array.copy()  # owned + ghost nodes

    def _ds(self, names: Sequence[str]):
        """ds measure on the union of facet groups ``names``."""
        from dolfinx import mesh as dmesh
        fdim = self.dim - 1
        idx = [self.dmesh.facet_tags[n].indices for n in names]
        idx = np.unique(np.concatenate(idx)).astype(np.int32) if idx else np.empty(0, np.int32)
        mt = dmesh.meshtags(self.mesh, fdim, idx, np.ones(idx.size, dtype=np.int32))
        return ufl.Measure("ds", domain=self.mesh, subdomain_data=mt)(1)

    def _group_marker(self, name: str) -> np.ndarray:
        """Owned nodes of a facet or node group, as a bool array (n_owned,)."""
        if name in self.dmesh.facet_tags:
            q = ufl.TestFunction(self.Q)
            area = self._assemble_vector(fem.form(q * self._ds([name])))
            return area > 0.0
        if name in self.dmesh.node_groups:
            return np.isin(self._orig[:self._n_owned], self.dmesh.node_groups[name])
        if name in self.dmesh.cell_groups:
            return np.ones(self._n_owned, dtype=bool)
        raise FarFieldError(f"far field has no group named '{name}'")

    def _check_group(self, name):
        if not (name in self.dmesh.facet_tags or name in self.dmesh.node_groups
                or name in self.dmesh.cell_groups) or name == _SUPPORT:
            raise FarFieldError(f"far field has no group named '{name}'")

    def _build_constraints(self):
        d = self.dim
        free = np.ones((self._n_owned, d))
        for g, axis in self.options.rollers:
            free[self._group_marker(g), axis] = 0.0
        for g in self.options.fixed:
            free[self._group_marker(g), :] = 0.0
        self._free = free
        m = np.repeat(self._m_node, d)
        # a node without mass yet (a transition band adds it with add_lumped_mass) gets none
        self._inv_m = np.divide(1.0, m, out=np.zeros_like(m), where=(free.ravel() > 0) & (m > 0))

    def _build_dashpots(self):
        d, mat = self.dim, self.material
        groups = list(self.options.absorbing)
        self._dash_nodes = np.empty(0, dtype=np.int64)
        self._dash_c = np.empty((0, d, d))
        self._dash_free = np.empty((0, d))
        self._dash_m = np.empty(0)
        if not groups:
            return
        q = ufl.TestFunction(self.Q)
        ds = self._ds(groups)
        n = ufl.FacetNormal(self.mesh)
        area = self._assemble_vector(fem.form(q * ds))
        nn = np.zeros((self._n_owned, d, d))
        for a in range(d):
            for b in range(a, d):
                nn[:, a, b] = self._assemble_vector(fem.form(n[a] * n[b] * q * ds))
                nn[:, b, a] = nn[:, a, b]
        fixed_node = np.all(self._free == 0.0, axis=1)
        nodes = np.flatnonzero((area > 0.0) & ~fixed_node)
        rc_s = mat.density * mat.s_wave_speed
        rc_p = mat.density * mat.p_wave_speed
        c = rc_s * area[nodes, None, None] * np.eye(d)[None] + (rc_p - rc_s) * nn[nodes]
        self._dash_nodes = nodes.astype(np.int64)
        self._dash_c = np.ascontiguousarray(c)
        self._dash_free = np.ascontiguousarray(self._free[nodes])
        self._dash_m = np.ascontiguousarray(self._m_node[nodes])
        self._inv_m.reshape(-1, d)[nodes, :] = 0.0

    # ------------------------------------------------------------------ state
    @property
    def num_owned_nodes(self) -> int:
        """Nodes owned by this rank."""
        return self._n_owned

    @property
    def global_ids(self) -> np.ndarray:
        """(num_owned_nodes,) original input node indices of the owned nodes."""
        return self._orig[:self._n_owned]

    @property
    def reference_positions(self) -> np.ndarray:
        """(num_owned_nodes, dim) undeformed coordinates of the owned nodes [m]."""
        return self._x_ref[:self._n_owned]

    @property
    def time(self) -> float:
        """t^{n+1}, the time of the displacement [s]."""
        return self._time

    @property
    def last_time_step(self) -> float:
        """dt of the last step (0 before the first, or after set_state) [s]."""
        return self._dt_prev

    @property
    def step_count(self) -> int:
        """Steps taken."""
        return self._steps

    @property
    def num_local_nodes(self) -> int:
        """Owned plus ghost nodes on this rank (ghosts: num_owned_nodes .. num_local_nodes-1)."""
        return self._n_local

    @property
    def local_global_ids(self) -> np.ndarray:
        """(num_local_nodes,) original input node indices of owned and ghost nodes."""
        return self._orig

    @property
    def local_reference_positions(self) -> np.ndarray:
        """(num_local_nodes, dim) undeformed coordinates of owned and ghost nodes [m]."""
        return self._x_ref

    @property
    def num_global_nodes(self) -> int:
        """Nodes over all ranks."""
        return self.V.dofmap.index_map.size_global

    @property
    def energies(self) -> FarFieldEnergies:
        """Energies after the last step (see FarFieldEnergies), same on all ranks."""
        return self._energies

    def nodes(self, name: str) -> NodeSet:
        """Owned nodes of group ``name`` (facet, node or cell group), cached."""
        if name not in self._nodesets:
            self._check_group(name)
            loc = np.flatnonzero(self._group_marker(name)).astype(np.int32)
            self._nodesets[name] = NodeSet(name, loc, self._orig[loc].copy(),
                                           self._x_ref[loc].copy())
        return self._nodesets[name]

    @property
    def interface(self) -> NodeSet:
        """Owned nodes of the ``interface`` group (the transition nodes of the coupling)."""
        return self.nodes("interface")

    def _idx(self, nodes, ghosts: bool = False) -> np.ndarray:
        idx = nodes.local if isinstance(nodes, NodeSet) else np.asarray(nodes)
        idx = idx.astype(np.int64, copy=False)
        top = self._n_local if ghosts else self._n_owned
        if idx.size and (idx.min() < 0 or idx.max() >= top):
            raise FarFieldError("node indices must be local nodes (0..num_owned_nodes-1, or "
                                "0..num_local_nodes-1 where ghosts are allowed)")
        return idx

    def _gather(self, arr, nodes, out):
        idx = self._idx(nodes, ghosts=True)
        if idx.size and idx.max() >= self._n_owned:
            self.sync_ghosts()
        if out is None:
            out = np.empty((idx.size, self.dim))
        kernels.gather_nodal(arr, idx, self.dim, out)
        return out

    def displacements(self, nodes, out=None) -> np.ndarray:
        """(k, dim) displacement u^{n+1} at local ``nodes`` (owned or ghost) [m]."""
        return self._gather(self.u.x.array, nodes, out)

    def velocities(self, nodes, out=None) -> np.ndarray:
        """(k, dim) velocity v^{n+1/2} at local ``nodes`` (owned or ghost) [m/s]."""
        return self._gather(self.v.x.array, nodes, out)

    def positions(self, nodes, out=None) -> np.ndarray:
        """(k, dim) current positions x_ref + u^{n+1} [m]."""
        out = self.displacements(nodes, out)
        out += self._x_ref[self._idx(nodes, ghosts=True)]
        return out

    def masses(self, nodes) -> np.ndarray:
        """(k,) lumped nodal masses int rho phi_i dx at local nodes (owned or ghost) [kg]."""
        return self._m_node_local[self._idx(nodes, ghosts=True)]

    def add_lumped_mass(self, nodes, masses) -> None:
        """Add point masses [kg] to the lumped mass of local ``nodes`` (owned or ghost; ghost
        parts are summed into the owners), before the run: the inertia of what another
        discretisation ties to these nodes. Collective."""
        idx = self._idx(nodes, ghosts=True)
        extra = fem.Function(self.Q)
        np.add.at(extra.x.array, idx, np.asarray(masses, dtype=np.float64).reshape(idx.size))
        extra.x.scatter_reverse(la.ScatterMode.add)
        self._m_node = self._m_node + extra.x.array[:self._n_owned]
        self._m_dof = np.repeat(self._m_node, self.dim)
        m = fem.Function(self.Q)
        m.x.array[:self._n_owned] = self._m_node
        m.x.scatter_forward()
        self._m_node_local = m.x.array.copy()
        self._build_constraints()
        self._build_dashpots()
        self._update_energies_at_rest()

    def locate(self, points) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """The P1 interpolation at ``points`` (k, dim) [m] of the reference mesh, for the points
        this rank holds: (rows into points, local nodes (r, dim+1), weights (r, dim+1)).
        Collective."""
        probe = self.create_probe(np.asarray(points, dtype=np.float64))
        return probe._rows, probe._nodes, probe._weights

    @property
    def reference_strain_energy(self) -> float:
        """1/2 u_ref . K u_ref [J], the elastic energy stored in the reference (preloaded)
        state, over all ranks: the scale of an at-rest run's energy budget."""
        nd = self._n_owned_dofs
        loc = 0.5 * float(np.dot(self._u_ref[:nd], self._ku_ref[:nd]))
        return self.comm.allreduce(loc, op=MPI.SUM)

    def momentum(self) -> np.ndarray:
        """Total linear momentum sum_i M_i v_i (v at the half step) over all ranks [N s]."""
        d = self.dim
        v = self.v.x.array[:self._n_owned_dofs].reshape(-1, d)
        loc = (self._m_node[:, None] * v).sum(axis=0)
        out = np.empty(d)
        self.comm.Allreduce(loc, out, op=MPI.SUM)
        return out

    def add_nodal_forces(self, nodes, forces) -> None:
        """Add external forces (k, dim) [N] on local ``nodes`` for the next step only.

        Ghost nodes are allowed: their forces are summed into the owning rank in ``step``.
        Forces on constrained components are ignored (they are reactions); the work done by
        these forces is accumulated in ``energies.external_work``.
        """
        idx = self._idx(nodes, ghosts=True)
        f = np.ascontiguousarray(forces, dtype=np.float64).reshape(idx.size, self.dim)
        kernels.add_nodal_forces(idx, f, self.dim, self._f_ext_all)

    def set_state(self, displacement: Callable | None = None,
                  velocity: Callable | None = None) -> None:
        """Set u and v from callables f(x) -> (n, dim), x of shape (n, dim) [m].

        The run (re)starts from here with a half step (dt_prev = 0); u_ref is kept; the
        accumulated absorbed energy and external work are reset. Constrained components are
        set to zero.
        """
        d = self.dim
        for fn, func in ((displacement, self.u), (velocity, self.v)):
            if fn is None:
                continue
            val = np.asarray(fn(self._x_ref.copy()), dtype=np.float64).reshape(self._n_local, d)
            arr = func.x.array.reshape(-1, d)
            arr[:] = val
            own = arr[:self._n_owned]
            own *= self._free
            if func is self.u:
                own += (1.0 - self._free) * self._u_ref.reshape(-1, d)
            func.x.scatter_forward()
        self._dt_prev = 0.0
        self._absorbed = 0.0
        self._work = 0.0
        self._f_ext_all[:] = 0.0
        self._update_energies_at_rest()

    def _update_energies_at_rest(self):
        nd = self._n_owned_dofs
        self.K.mult(self.u.vector, self._ku)
        ku = self._ku.array_r[:nd]
        w = self.u.x.array[:nd] - self._u_ref
        v = self.v.x.array[:nd]
        loc = np.array([0.5 * np.dot(self._m_dof * v, v), 0.5 * np.dot(w, ku - self._ku_ref)])
        glob = np.empty(2)
        self.comm.Allreduce(loc, glob, op=MPI.SUM)
        self._energies = FarFieldEnergies(glob[0], glob[1], self._absorbed, self._work)

    # ------------------------------------------------------------------ time stepping
    def critical_time_step(self, safety: float | None = None) -> float:
        """Explicit step limit: safety * min_e(h_e) / c_p over all cells of all ranks [s].

        h_e is the smallest altitude of cell e, d V_e / (largest facet measure), the length
        a P wave crosses; ``safety`` defaults to options.cfl_safety (DEFAULT_CFL_SAFETY).
        """
        s = self.options.cfl_safety if safety is None else safety
        if self._h_min is None:  # collective, once
            d = self.dim
            nc = self.mesh.topology.index_map(d).size_local
            x = self.mesh.geometry.x[:, :d]
            cells = self.mesh.geometry.dofmap.array.reshape(-1, d + 1)[:nc]
            loc = np.inf
            if nc:
                loc = float(compute_min_altitudes(x, cells,
                                                  compute_signed_measures(x, cells)).min())
            self._h_min = self.comm.allreduce(loc, op=MPI.MIN)
        return s * self._h_min / self.material.p_wave_speed

    def step(self, dt: float) -> FarFieldEnergies:
        """Advance one explicit step of size dt [s] (module docstring of fem.kernels).

        Uses and then clears the forces added by ``add_nodal_forces`` since the last step.

        Returns:
            The energies after the step (global over ranks).
        """
        if not (dt > 0.0 and math.isfinite(dt)):
            raise FarFieldError(f"time step must be positive and finite, got {dt!r}")
        h = 0.5 * (self._dt_prev + dt)
        nd = self._n_owned_dofs
        if self.comm.size > 1:  # collective: forces put on ghost nodes go to their owners
            self._f_ext_fn.x.scatter_reverse(la.ScatterMode.add)
            self._f_ext_all[nd:] = 0.0
        self.K.mult(self.u.vector, self._ku)
        ku = self._ku.array_r[:nd]
        u = self.u.x.array[:nd]
        v = self.v.x.array[:nd]
        sums = self._sums
        sums[:] = 0.0
        if self._dash_nodes.size:
            kernels.advance_dashpot_nodes(h, self._dash_nodes, self._dash_c, self._dash_free,
                                          self._dash_m, v, ku, self._f_const, self._f_ext,
                                          self._ws_a, self._ws_b, sums)
        kernels.advance_free_dofs(h, dt, self._inv_m, self._m_dof, u, v, ku, self._ku_ref,
                                  self._u_ref, self._f_const, self._f_ext, sums)
        glob = self._glob
        self.comm.Allreduce(sums, glob, op=MPI.SUM)
        self._absorbed += glob[2]
        self._work += glob[3]
        self._energies = FarFieldEnergies(glob[0], glob[1], self._absorbed, self._work)
        self._dt_prev = dt
        self._time += dt
        self._steps += 1
        self._dirty = True
        return self._energies

    def advance(self, dt: float, substeps: int) -> FarFieldEnergies:
        """``substeps`` steps of dt [s], the external forces added since the last step
        held on every one of them (each kick h takes h F): a partner with a longer step
        hands its forces over once, and a force that balances the far field's internal
        force stays balanced on every substep.

        Returns:
            The energies after the last substep (global over ranks).
        """
        if not (isinstance(substeps, int) and substeps >= 1):
            raise FarFieldError(f"substeps must be a positive integer, got {substeps!r}")
        if substeps == 1:
            return self.step(dt)
        if self.comm.size > 1:  # collective: forces put on ghost nodes go to their owners
            self._f_ext_fn.x.scatter_reverse(la.ScatterMode.add)
            self._f_ext_all[self._n_owned_dofs:] = 0.0
        self._f_held[:] = self._f_ext
        for _ in range(substeps):
            self._f_ext[:] = self._f_held
            self.step(dt)
        return self._energies

    def sync_ghosts(self) -> None:
        """Update ghost values of u and v (done lazily by the calls that need them)."""
        if self._dirty:
            self.u.x.scatter_forward()
            self.v.x.scatter_forward()
            self._dirty = False

    # ------------------------------------------------------------------ gravity
    def apply_gravity_preload(self, gravity: float = 9.81, k0: float | None = None,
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
        if not self._has_support:
            raise FarFieldError("gravity preload needs 'outer_boundary' facets at the bottom "
                                "of the mesh to hold")
        if not (gravity >= 0.0 and math.isfinite(gravity)):
            raise FarFieldError(f"gravity must be a non-negative number, got {gravity!r}")
        d, mat = self.dim, self.material
        kk = mat.at_rest_coefficient if k0 is None else float(k0)
        w = ufl.TestFunction(self.V)
        x = ufl.SpatialCoordinate(self.mesh)
        e = ufl.as_vector([0.0] * (d - 1) + [1.0])
        g = fem.Constant(self.mesh, PETSc.ScalarType(gravity))
        sig_geo = self._rho * g * x[d - 1] * (kk * (ufl.Identity(d) - ufl.outer(e, e))
                                              + ufl.outer(e, e))
        n = ufl.FacetNormal(self.mesh)
        f_body = self._assemble_vector(fem.form(-self._rho * g * ufl.inner(e, w) * ufl.dx))
        outer = [gname for gname in ("outer_boundary",) if gname in self.dmesh.facet_tags]
        f_out = (self._assemble_vector(fem.form(ufl.inner(sig_geo * n, w) * self._ds(outer)))
                 if outer else 0.0)
        f_int = 0.0
        if interface_traction and "interface" in self.dmesh.facet_tags:
            f_int = self._assemble_vector(
                fem.form(ufl.inner(sig_geo * n, w) * self._ds(["interface"])))
        f_static = f_body + f_out + f_int

        support = self._group_marker(_SUPPORT)
        held = (self._free.ravel() == 0.0)
        bottom = np.zeros((self._n_owned, d), dtype=bool)
        bottom[support, d - 1] = True
        bottom = bottom.ravel() & ~held
        rows_local = np.flatnonzero(held | bottom).astype(np.int32)
        offset = self.V.dofmap.index_map.local_range[0] * d
        Ks = self.K.copy().convert("aij")  # convert(out=None) works in place
        Ks.zeroRowsColumns((rows_local + offset).astype(PETSc.IntType), diag=1.0)
        b = Ks.createVecLeft()
        b.array[:] = f_static
        b.array[rows_local] = 0.0
        sol = Ks.createVecRight()
        ksp = PETSc.KSP().create(self.comm)
        ksp.setOperators(Ks)
        solver = self.options.static_solver
        if solver == "auto":
            solver = "direct" if self.V.dofmap.index_map.size_global * d < 20_000 else "cg"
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
        nd = self._n_owned_dofs
        u0 = sol.array_r[:nd].copy()
        ksp.destroy()
        Ks.destroy()
        b.destroy()
        sol.destroy()

        self.u.x.array[:nd] = u0
        self.u.x.scatter_forward()
        self.v.x.array[:] = 0.0
        self.K.mult(self.u.vector, self._ku)
        ku0 = self._ku.array_r[:nd].copy()
        reaction = np.where(bottom, ku0 - f_static, 0.0)
        f_const = f_static + reaction
        if interface_traction and not keep_interface_traction:
            f_const = f_const - f_int
        self._f_const[:] = f_const
        self._u_ref[:] = u0
        self._ku_ref[:] = ku0
        free = ~(held | bottom)
        loc = np.array([np.sum((f_static - ku0)[free] ** 2), np.sum(f_static[free] ** 2),
                        np.sum(reaction), np.sum(self._m_node) * gravity])
        glob = np.empty(4)
        self.comm.Allreduce(loc, glob, op=MPI.SUM)
        settle = self.comm.allreduce(-np.min(u0.reshape(-1, d)[:, d - 1], initial=0.0),
                                     op=MPI.MAX)
        self._dt_prev = 0.0
        self._absorbed = 0.0
        self._work = 0.0
        self._dirty = True
        self.sync_ghosts()
        self._update_energies_at_rest()
        return PreloadReport(gravity=float(gravity), k0=kk, weight=float(glob[3]),
                             bottom_reaction=float(glob[2]), max_settlement=float(settle),
                             residual=float(math.sqrt(glob[0] / max(glob[1], 1e-300))),
                             solver_iterations=int(its))

    def set_initial_stress(self, stress: Callable, gravity: Sequence[float] | None = None,
                           absorbing_traction: bool = True) -> None:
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
        """
        d = self.dim
        T = fem.TensorFunctionSpace(self.mesh, ("Lagrange", 1))
        sig0 = fem.Function(T)
        sig0.interpolate(lambda x: np.asarray(stress(x[:d].T), dtype=np.float64)
                         .reshape(-1, d * d).T)
        w = ufl.TestFunction(self.V)
        form = -self._stiffness_weight * ufl.inner(sig0, ufl.grad(w)) * ufl.dx
        if gravity is not None:
            gv = fem.Constant(self.mesh, PETSc.ScalarType(tuple(float(g) for g in gravity)))
            form = form + self._mass_weight * self._rho * ufl.inner(gv, w) * ufl.dx
        if absorbing_traction and self.options.absorbing:
            n = ufl.FacetNormal(self.mesh)
            form = form + ufl.inner(sig0 * n, w) * self._ds(list(self.options.absorbing))
        f_c = self._assemble_vector(fem.form(form))
        if hasattr(self, "_stress_form"):
            raise FarFieldError("set_initial_stress must come before stresses are evaluated")
        self._sigma0 = sig0
        self._f_const[:] = f_c
        self._u_ref[:] = 0.0
        self._ku_ref[:] = 2.0 * f_c   # strain sum 1/2 u.(K u - 2 f_c) = 1/2 u.K u - f_c.u
        self.u.x.array[:] = 0.0
        self.v.x.array[:] = 0.0
        self._dt_prev = 0.0
        self._absorbed = 0.0
        self._work = 0.0
        self._f_ext_all[:] = 0.0
        self._dirty = True
        self.sync_ghosts()
        self._update_energies_at_rest()

    # ------------------------------------------------------------------ stress
    def stresses(self, nodes) -> np.ndarray:
        """(k, dim, dim) node-averaged Cauchy stress at owned local ``nodes`` [Pa].

        sigma_i = int sigma phi_i dx / int phi_i dx, i.e. the cell stresses averaged with
        the weights |e| / (d + 1) (lumped L2 projection), sigma = sigma0 + C : eps(u) with
        the initial stress sigma0 of ``set_initial_stress`` (if any); in-plane components in
        2-D (sigma_zz = lambda tr(eps) under plane strain). Tension positive.
        """
        if not hasattr(self, "_stress_form"):
            T = fem.TensorFunctionSpace(self.mesh, ("Lagrange", 1))
            tau = ufl.TestFunction(T)
            self._stress_form = fem.form(ufl.inner(self._total_stress(), tau) * ufl.dx)
            self._stress_vec = fem.petsc.create_vector(self._stress_form)
            self._node_volume = self._assemble_vector(
                fem.form(ufl.TestFunction(self.Q) * ufl.dx))
        self.sync_ghosts()
        b = self._stress_vec
        with b.localForm() as loc:
            loc.set(0.0)
        fem.petsc.assemble_vector(b, self._stress_form)
        b.ghostUpdate(addv=PETSc.InsertMode.ADD, mode=PETSc.ScatterMode.REVERSE)
        d = self.dim
        idx = self._idx(nodes)
        s = b.array_r.reshape(-1, d, d)[idx]
        return s / self._node_volume[idx][:, None, None]

    def _total_stress(self):
        """UFL sigma0 + C : eps(u) (sigma0 = 0 unless set_initial_stress set it)."""
        sig = self._sigma(self.u)
        return sig + self._sigma0 if getattr(self, "_sigma0", None) is not None else sig

    def von_mises_expression(self):
        """UFL von Mises stress sqrt(3/2 s:s) [Pa] of sigma0 + C : eps(u) (plane strain:
        with sigma_zz = lambda tr(eps), the initial stress's sigma_zz left out)."""
        d = self.dim
        eps = ufl.sym(ufl.grad(self.u))
        sig = self._total_stress()
        if d == 3:
            s = ufl.dev(sig)
            return ufl.sqrt(1.5 * ufl.inner(s, s))
        szz = self._lam * ufl.tr(eps)
        p = (ufl.tr(sig) + szz) / 3.0
        s2 = sig - p * ufl.Identity(2)
        return ufl.sqrt(1.5 * (ufl.inner(s2, s2) + (szz - p) ** 2))

    # ------------------------------------------------------------------ receivers
    def create_probe(self, points) -> Probe:
        """Locate receiver points (k, dim) [m] in the mesh (collective).

        Each point is evaluated by one rank: the lowest rank with an owned cell holding it.
        """
        d = self.dim
        pts = np.atleast_2d(np.asarray(points, dtype=np.float64))
        if pts.shape[1] != d:
            raise FarFieldError(f"receiver points must have {d} coordinates, got {pts.shape[1]}")
        k = pts.shape[0]
        tdim = d
        nc = self.mesh.topology.index_map(tdim).size_local
        tree = dgeom.BoundingBoxTree(self.mesh, tdim, entities=np.arange(nc, dtype=np.int32),
                                     padding=1e-10)
        p3 = np.zeros((k, 3))
        p3[:, :d] = pts
        cand = dgeom.compute_collisions(tree, p3)
        gdofs = self.mesh.geometry.dofmap.array.reshape(-1, d + 1)
        vdofs = self.V.dofmap.list.array.reshape(-1, d + 1)
        x = self.mesh.geometry.x[:, :d]
        found = np.zeros(k, dtype=bool)
        nodes = np.zeros((k, d + 1), dtype=np.int64)
        weights = np.zeros((k, d + 1))
        scale = float(np.ptp(x, axis=0).max()) if x.size else 1.0
        # every (point, candidate cell) pair at once: barycentric coordinates from one
        # batched solve (a Python loop of small solves took 4.4 s for the 48 mm band)
        point = np.repeat(np.arange(k), np.diff(cand.offsets))
        cells = cand.array
        if cells.size:
            xc = x[gdofs[cells]]                                   # (m, d + 1, d)
            jac = np.transpose(xc[:, 1:] - xc[:, :1], (0, 2, 1))   # columns: the edges
            lam = np.linalg.solve(jac, (pts[point] - xc[:, 0])[..., None])[..., 0]
            bary = np.concatenate([1.0 - lam.sum(axis=1, keepdims=True), lam], axis=1)
            inside = np.flatnonzero(bary.min(axis=1) >= -1e-9 * max(1.0, scale))
            # the first candidate holding each point
            hit_points, first = np.unique(point[inside], return_index=True)
            hit = inside[first]
            found[hit_points] = True
            nodes[hit_points] = vdofs[cells[hit]]
            w = np.clip(bary[hit], 0.0, None)
            weights[hit_points] = w / w.sum(axis=1, keepdims=True)
        owner = np.where(found, self.comm.rank, self.comm.size)
        gowner = np.empty_like(owner)
        self.comm.Allreduce(owner, gowner, op=MPI.MIN)
        mine = np.flatnonzero(gowner == self.comm.rank)
        return Probe(points=pts, inside=gowner < self.comm.size, _rows=mine,
                     _nodes=np.ascontiguousarray(nodes[mine]),
                     _weights=np.ascontiguousarray(weights[mine]))

    def evaluate(self, probe: Probe) -> ProbeValues:
        """Displacement (t^{n+1}) and velocity (t^{n+1/2}) at the probe points (collective)."""
        self.sync_ghosts()
        d, k = self.dim, probe.points.shape[0]
        loc = np.zeros((2, k, d))
        tmp = np.empty((probe._rows.size, d))
        kernels.interpolate_points(self.u.x.array, d, probe._nodes, probe._weights, tmp)
        loc[0, probe._rows] = tmp
        kernels.interpolate_points(self.v.x.array, d, probe._nodes, probe._weights, tmp)
        loc[1, probe._rows] = tmp
        glob = np.empty_like(loc)
        self.comm.Allreduce(loc, glob, op=MPI.SUM)
        glob[:, ~probe.inside] = np.nan
        return ProbeValues(displacement=glob[0], velocity=glob[1])

    # ------------------------------------------------------------------ output
    def open_xdmf(self, path: str | Path) -> "FarFieldWriter":
        """Open an XDMF time series of u, v and von Mises stress at ``path`` (collective)."""
        return FarFieldWriter(self, path)


class FarFieldWriter:
    """XDMF (+ HDF5) time series of displacement, velocity (P1) and von Mises stress (DG0),
    for ParaView. Use as a context manager or call close()."""

    def __init__(self, far_field: FarField, path: str | Path):
        from dolfinx.io import XDMFFile

        self.ff = far_field
        self.path = Path(path)
        self.path.parent.mkdir(parents=True, exist_ok=True)
        self._file = XDMFFile(far_field.comm, str(self.path), "w")
        self._file.write_mesh(far_field.mesh)
        W = fem.FunctionSpace(far_field.mesh, ("DG", 0))
        self._vm = fem.Function(W, name="von_mises")
        self._vm_expr = fem.Expression(far_field.von_mises_expression(),
                                       W.element.interpolation_points())

    def write(self, t: float | None = None) -> None:
        """Append the current u, v and von Mises stress at time t (default far_field.time)."""
        ff = self.ff
        t = ff.time if t is None else float(t)
        ff.sync_ghosts()
        self._vm.interpolate(self._vm_expr)
        self._file.write_function(ff.u, t)
        self._file.write_function(ff.v, t)
        self._file.write_function(self._vm, t)

    def close(self) -> None:
        """Close the file."""
        if self._file is not None:
            self._file.close()
            self._file = None

    def __enter__(self):
        return self

    def __exit__(self, *exc):
        self.close()


def gather_by_global_id(comm, global_ids: np.ndarray, values: np.ndarray, root: int = 0):
    """Gather per-node values from all ranks to ``root``, sorted by global id.

    Args:
        comm: MPI communicator.
        global_ids: (k,) ids of this rank's rows (e.g. NodeSet.global_ids).
        values: (k, ...) values.

    Returns:
        (ids, values) sorted by id on ``root``; (None, None) elsewhere.
    """
    ids = comm.gather(np.asarray(global_ids), root=root)
    vals = comm.gather(np.asarray(values), root=root)
    if comm.rank != root:
        return None, None
    ids = np.concatenate(ids)
    vals = np.concatenate(vals)
    order = np.argsort(ids, kind="stable")
    return ids[order], vals[order]

