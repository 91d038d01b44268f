"""The far field's P1 discretisation on a distributed mesh (dolfinx 0.5): spaces, node
numbering, weak forms, and the operators assembled once.

    K = int w_K sigma(u) : eps(w) dx,   sigma = lambda tr(eps) I + 2 mu eps,
    M_ii = int w_M rho phi_i dx   (row-sum lumped mass),

w_K and w_M optional weights per cell (FarFieldOptions.stiffness_weight, cell_weight: the far
field's share of a transition band that it overlaps with another discretisation). K is a
block-CSR PETSc matrix; the internal force is a mat-vec each step.

Node numbering: local nodes 0 .. n_owned - 1 are owned by this rank, n_owned .. n_local - 1
are ghosts; the vector and scalar P1 dofmaps coincide, so node i carries the dofs
i * dim .. i * dim + dim - 1. Global ids are the original input indices of the MeshRecord.
"""

from __future__ import annotations

from typing import Sequence

import numpy as np
import ufl
from dolfinx import fem
from dolfinx import la
from dolfinx import mesh as dmesh
from mpi4py import MPI
from petsc4py import PETSc

from core.errors import FarFieldError
from fem.distribute import DistributedMesh
from fem.material import ElasticMaterial
from fem.options import FarFieldOptions
from meshes.quality import compute_min_altitudes, compute_signed_measures


def assemble_vector(form) -> np.ndarray:
    """Assemble a vector form; return the owned part after the ghost accumulation."""
    b = fem.petsc.assemble_vector(form)
    b.ghostUpdate(addv=PETSc.InsertMode.ADD, mode=PETSc.ScatterMode.REVERSE)
    out = b.array.copy()
    b.destroy()
    return out


class Discretisation:
    """P1 spaces, node numbering, the elastic forms, K and the lumped mass (module docstring).

    Attributes:
        dmesh, mesh, dim: the distributed mesh, its dolfinx Mesh, 2 or 3.
        V, Q: vector and scalar P1 spaces.
        n_owned, n_local, n_owned_dofs: owned nodes, owned + ghost nodes, owned dofs.
        global_ids: (n_local,) original input node indices.
        x_ref: (n_local, dim) undeformed node coordinates [m].
        lam, mu, rho: the material's Lame constants [Pa] and density [kg/m^3] (UFL constants).
        mass_weight, stiffness_weight: w_M, w_K (DG0 functions, or 1.0).
        K: the stiffness matrix (PETSc BAIJ).
        m_node, m_dof: owned lumped masses per node (n_owned,) and per dof [kg].
        m_node_local: lumped masses of owned and ghost nodes (n_local,) [kg].
    """

    def __init__(self, distributed: DistributedMesh, material: ElasticMaterial,
                 options: FarFieldOptions):
        self.dmesh = distributed
        self.mesh = distributed.mesh
        self.dim = distributed.dim
        self._build_spaces()
        self._build_forms(material, options)
        # block CSR (dim x dim blocks): the mat-vec is ~15% faster than with AIJ (measured)
        self.K = fem.petsc.create_matrix(self._a, "baij")
        fem.petsc.assemble_matrix(self.K, self._a)
        self.K.assemble()
        self.m_dof = assemble_vector(self._mass_form)
        self._set_node_masses(np.ascontiguousarray(self.m_dof[::self.dim]))

    def _build_spaces(self):
        msh, d = self.mesh, self.dim
        self.V = fem.VectorFunctionSpace(msh, ("Lagrange", 1))
        self.Q = fem.FunctionSpace(msh, ("Lagrange", 1))
        imap = self.V.dofmap.index_map
        if not np.array_equal(self.V.dofmap.list.array, self.Q.dofmap.list.array):
            raise FarFieldError("internal: vector and scalar P1 dofmaps differ")
        self.n_owned = imap.size_local
        self.n_local = imap.size_local + imap.num_ghosts
        self.n_owned_dofs = self.n_owned * d
        gdofs = msh.geometry.dofmap.array.reshape(-1, d + 1)
        vdofs = self.V.dofmap.list.array.reshape(-1, d + 1)
        dof_to_geom = np.empty(self.n_local, dtype=np.int64)
        dof_to_geom[vdofs.ravel()] = gdofs.ravel()
        self.global_ids = np.asarray(msh.geometry.input_global_indices,
                                     dtype=np.int64)[dof_to_geom]
        self.x_ref = np.ascontiguousarray(msh.geometry.x[dof_to_geom, :d])

    def _build_forms(self, mat: ElasticMaterial, options: FarFieldOptions):
        d, msh = self.dim, self.mesh
        self.lam = fem.Constant(msh, PETSc.ScalarType(mat.lame_lambda))
        self.mu = fem.Constant(msh, PETSc.ScalarType(mat.shear_modulus))
        self.rho = fem.Constant(msh, PETSc.ScalarType(mat.density))
        u, w = ufl.TrialFunction(self.V), ufl.TestFunction(self.V)
        self.mass_weight = self._dg0_weight(options.cell_weight, "cell_weight")
        self.stiffness_weight = self.mass_weight
        if options.stiffness_weight is not None:
            self.stiffness_weight = self._dg0_weight(options.stiffness_weight,
                                                     "stiffness_weight")
        self._a = fem.form(self.stiffness_weight
                           * ufl.inner(self.sigma(u), ufl.sym(ufl.grad(w))) * ufl.dx)
        one = ufl.as_vector([1.0] * d)
        self._mass_form = fem.form(self.mass_weight * self.rho * ufl.inner(one, w) * ufl.dx)

    def _dg0_weight(self, fn, name):
        """A DG0 coefficient from fn(points (k, dim)) -> (k,) at cell midpoints, or 1.0."""
        if fn is None:
            return 1.0
        W = fem.FunctionSpace(self.mesh, ("DG", 0))
        f = fem.Function(W, name=name)
        d = self.dim
        f.interpolate(lambda x: np.asarray(fn(x[:d].T), dtype=np.float64))
        return f

    def sigma(self, u):
        """UFL C : eps(u) = 2 mu eps + lambda tr(eps) I."""
        eps = ufl.sym(ufl.grad(u))
        return 2.0 * self.mu * eps + self.lam * ufl.tr(eps) * ufl.Identity(self.dim)

    def _set_node_masses(self, m_node: np.ndarray):
        self.m_node = m_node
        m = fem.Function(self.Q)
        m.x.array[:self.n_owned] = self.m_node
        m.x.scatter_forward()
        self.m_node_local = m.x.array.copy()  # owned + ghost nodes

    def add_lumped_mass(self, idx: np.ndarray, masses) -> None:
        """Add point masses [kg] at local nodes ``idx`` (owned or ghost; ghost parts are
        summed into the owners). Collective."""
        extra = fem.Function(self.Q)
        np.add.at(extra.x.array, idx, np.asarray(masses, dtype=np.float64).reshape(idx.size))
        extra.x.scatter_reverse(la.ScatterMode.add)
        m_node = self.m_node + extra.x.array[:self.n_owned]
        self.m_dof = np.repeat(m_node, self.dim)
        self._set_node_masses(m_node)

    def min_altitude(self, comm) -> float:
        """Smallest cell altitude d V_e / (largest facet measure) over all ranks [m]
        (collective)."""
        d = self.dim
        nc = self.mesh.topology.index_map(d).size_local
        x = self.mesh.geometry.x[:, :d]
        cells = self.mesh.geometry.dofmap.array.reshape(-1, d + 1)[:nc]
        loc = np.inf
        if nc:
            loc = float(compute_min_altitudes(x, cells, compute_signed_measures(x, cells)).min())
        return comm.allreduce(loc, op=MPI.MIN)

    # ------------------------------------------------------------------ groups
    def ds(self, names: Sequence[str]):
        """ds measure on the union of facet groups ``names``."""
        idx = [self.dmesh.facet_tags[n].indices for n in names]
        idx = np.unique(np.concatenate(idx)).astype(np.int32) if idx else np.empty(0, np.int32)
        mt = dmesh.meshtags(self.mesh, self.dim - 1, idx, np.ones(idx.size, dtype=np.int32))
        return ufl.Measure("ds", domain=self.mesh, subdomain_data=mt)(1)

    def has_group(self, name: str) -> bool:
        """True for a facet, node or cell group of the mesh."""
        return (name in self.dmesh.facet_tags or name in self.dmesh.node_groups
                or name in self.dmesh.cell_groups)

    def group_marker(self, name: str) -> np.ndarray:
        """Owned nodes of a facet, node or cell group, as a bool array (n_owned,)."""
        if name in self.dmesh.facet_tags:
            q = ufl.TestFunction(self.Q)
            area = assemble_vector(fem.form(q * self.ds([name])))
            return area > 0.0
        if name in self.dmesh.node_groups:
            return np.isin(self.global_ids[:self.n_owned], self.dmesh.node_groups[name])
        if name in self.dmesh.cell_groups:
            return np.ones(self.n_owned, dtype=bool)
        raise FarFieldError(f"far field has no group named '{name}'")
