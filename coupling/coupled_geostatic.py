"""The coupled geostatic start: particles and far field at rest as one discrete equilibrium.

The explicit step leaves the coupled model at rest (docs/coupling.md, section 3, "The
coupled geostatic start") if, with v = 0,
- every free particle's force of eq. (18), the mirror ghosts and gravity vanishes;
- every far-field node component that moves (a free component with inertia) has
      f_c,a + sum_p N_a(X_p) m_p (dv_p/dt - alpha_p g) = 0,
  f_c the constant force of the far field's prestress (fem.initial_state.set_initial_stress)
  and the sum the band particles' forces (BandForcesToFarField); the dashpots hold nothing
  at rest beyond f_c.
The analytic geostatic state meets neither: the band's calibration makes a *uniform* stress
an equilibrium, while the geostatic one varies with depth, and the calibrated weights vary
from particle to particle, so the band's nodes start at up to 0.56 g (dr_crater, 250 mm);
the ground surface truncates the particles' supports.

The start (start_coupled_geostatic):
1. The far field's prestress is the geostatic one of rho0 plus the particles' extra weight
   above (coupling.geostatic.geostatic_far_field_stress with the band's share).
2. One least-change problem for both sides: the deviator change ds of the free and the
   band particles and a stress change dsigma constant per far-field cell of positive
   stiffness weight (DG0, in f_c's volume term and the absorbing traction alike), of least
       sum_p V_p |ds_p|^2 / sigma_ref(p)^2 + sum_c |c| |dsigma_c|^2 / sigma_ref(c)^2,
   sigma_ref = rho g depth (at least half a spacing deep), that balances the free particles
   and the moving nodes. Measured relative to the local stress, the change goes where the
   stress and the room under the MAT_005 yield surface are large, not to the ground
   surface (with |ds|^2 alone it took particles there to 1.25 times their yield limit).
   It keeps off the cells of small stiffness weight (a force there costs 1/w_K^2 as much)
   and off the nodes' own balance where particles can take it. Conjugate gradients on the
   normal equations of the explicit sparse system (compute_stress_force_jacobian,
   fe_cell_stress_matrix), preconditioned by exact blocks of the equations in overlapping
   boxes (additive Schwarz, BOX_SPACINGS), to TOLERANCE g.
3. MAT_005 particles that the change takes beyond their yield surface are held at their
   analytic deviator, and the answer corrected without them (YIELD_ROUNDS).
The particles' pressure, density and mass, the band's weights (its uniform-stress
calibration) and the far field's P1 prestress stay. The band particles' own forces need not
vanish, only their sum on the nodes (holding them as well over-determines the system).
What is left is reported (CoupledGeostaticEquilibrium) and measured in docs/coupling.md.

Everything is in the numbering of the far field's MeshRecord: every rank holds all the
particles and the whole mesh and evaluates the same residuals; the first rank alone builds
the solve's matrices and preconditioner and solves, and the others take its answer.
"""
import math
import time
from dataclasses import dataclass

import numpy as np
from numba import njit

from sph.kernels import kernel_gradient_factor
from sph.pairs import metric_times, pair_h_inverse, read_row, subtract_row

from .geostatic import (_free_faces_other_than_the_ground, _outside_yield, _reset_rates,
                        _solid_free, _static_forces, _static_model, _stress_metric,
                        geostatic_far_field_stress)
from .least_squares import block_preconditioner, least_change_cg, overlapping_boxes
from .materials import Elastic, SoilAndFoam

#: the solve stops when the largest acceleration of its equations is below this fraction
#: of g, or after MAX_ITERATIONS conjugate-gradient iterations
TOLERANCE = 1e-8
MAX_ITERATIONS = 400
#: the preconditioner: exact blocks of the equations in boxes of BOX_SPACINGS spacings,
#: each widened by OVERLAP_SPACINGS on every side (additive Schwarz). Measured on dr_crater
#: at 250 mm, iterations to 1e-9 g: 104 with 4 and 1 (the fastest), 81 with 5 and 1 and
#: 190 with 3 and 1 (both slower), 293 with 4 and 0.5; plain LSQR took 12,500, and 3 x 3
#: blocks of each particle and node (with exact ones for the nodes only particles carry)
#: left 8e-5 g after 1,000
BOX_SPACINGS = 4.0
OVERLAP_SPACINGS = 1.0
#: rounds of the solve that hold back the particles it takes beyond their yield surface
YIELD_ROUNDS = 3


@njit(cache=True)
def compute_stress_force_jacobian(kernel, x, m, rho, h, w, metric, nbr_start, nbr_index, n_real,
                                  ghost_source, ghost_stress_map, basis):
    """dF_i,a / dc_qu as a CSR matrix (indptr, indices, data) of n_real dim rows and n_real k
    columns (k = basis.shape[0]); F is the pair sum of
    sph.static_equilibrium.compute_stress_forces (eq. 18 at rest, the stress weights w and
    the metric M in it), c_qu the coefficient of basis[u] in the stress of real particle q
    (a ghost j carries S basis[u] S^T of its source q, S its ghost_stress_map).

    x (n, dim) [m]; m, rho, h, w (n,) of the real particles and the ghosts after them;
    metric (n, 3, 3); nbr_start, nbr_index: CSR neighbours of the rows 0..n_real-1;
    basis (k, 3, 3). Row i dim + a holds the k entries of particle i itself, then k for each
    neighbour within the support (a ghost's under its source: a column may repeat, and the
    repeats add, as scipy.sparse's products do) [m^(dim-1)]."""
    dim = x.shape[1]
    nb = basis.shape[0]
    count = np.zeros(n_real, dtype=np.int64)
    for i in range(n_real):
        hi = h[i]
        hi_inv = 1.0 / hi
        xi0, xi1, xi2 = read_row(x, i)
        for k in range(nbr_start[i], nbr_start[i + 1]):
            j = np.uint32(nbr_index[k])
            d0, d1, d2 = subtract_row(xi0, xi1, xi2, x, j)
            if kernel_gradient_factor(kernel, dim, d0 * d0 + d1 * d1 + d2 * d2,
                                      pair_h_inverse(hi, hi_inv, h[j])) != 0.0:
                count[i] += 1
    indptr = np.zeros(n_real * dim + 1, dtype=np.int64)
    for i in range(n_real):
        for a in range(dim):
            indptr[i * dim + a + 1] = indptr[i * dim + a] + nb * (1 + count[i])
    indices = np.zeros(indptr[-1], dtype=np.int64)
    data = np.zeros(indptr[-1])
    own = np.zeros((3, nb))
    mapped = np.zeros((3, 3))
    for i in range(n_real):
        xi0, xi1, xi2 = read_row(x, i)
        hi = h[i]
        hi_inv = 1.0 / hi
        ci = m[i] * w[i] / (rho[i] * rho[i])
        own[:, :] = 0.0
        slot = nb   # offset within each of i's rows: its own k entries come first
        for k in range(nbr_start[i], nbr_start[i + 1]):
            j = np.uint32(nbr_index[k])
            d0, d1, d2 = subtract_row(xi0, xi1, xi2, x, j)
            fac = kernel_gradient_factor(kernel, dim, d0 * d0 + d1 * d1 + d2 * d2,
                                         pair_h_inverse(hi, hi_inv, h[j]))
            if fac == 0.0:
                continue   # beyond the support; a coincident pair adds nothing
            cj = m[j] * w[j] / (rho[j] * rho[j])
            gi0, gi1, gi2 = metric_times(metric[i], d0, d1, d2)
            gj0, gj1, gj2 = metric_times(metric[j], d0, d1, d2)
            q = np.int64(j) if j < n_real else np.int64(ghost_source[j - n_real])
            for u in range(nb):
                e = basis[u]
                for a in range(dim):
                    own[a, u] += ci * m[j] * fac * (e[a, 0] * gi0 + e[a, 1] * gi1 + e[a, 2] * gi2)
                if j < n_real:
                    mapped[:, :] = e
                else:
                    smap = ghost_stress_map[j - n_real]
                    mapped[:, :] = smap @ e @ smap.T
                for a in range(dim):
                    at = indptr[i * dim + a] + slot + u
                    indices[at] = q * nb + u
                    data[at] = cj * m[i] * fac * (mapped[a, 0] * gj0 + mapped[a, 1] * gj1
                                                  + mapped[a, 2] * gj2)
            slot += nb
        for a in range(dim):
            for u in range(nb):
                at = indptr[i * dim + a] + u
                indices[at] = i * nb + u
                data[at] = own[a, u]
    return indptr, indices, data


def symmetric_basis(dim):
    """(dim (dim + 1) / 2, dim, dim): an orthonormal (Frobenius) basis of the symmetric
    dim x dim tensors, the normal components first."""
    out = []
    for a in range(dim):
        e = np.zeros((dim, dim))
        e[a, a] = 1.0
        out.append(e)
    for a in range(dim):
        for b in range(a + 1, dim):
            e = np.zeros((dim, dim))
            e[a, b] = e[b, a] = math.sqrt(0.5)
            out.append(e)
    return np.array(out)


def fe_cell_stress_matrix(points, cells, stiffness_weight, traction_facets=()):
    """A (n dim, c k) sparse, k = dim (dim + 1) / 2: the far field's nodal forces per unit of
    each symmetric_basis component of a stress tau_c constant on cell c [m^(dim-1)],

        f_a = -w_K,c |c| tau_c grad N_a  +  sum_f |f| / dim tau_c n_f,

    the sum over the facets f of c in traction_facets ((m, dim) node indices on the boundary:
    the absorbing groups, whose prestress traction set_initial_stress adds, unweighted), n_f
    their outward normal: set_initial_stress's f_c for a DG0 stress, its gravity term
    apart."""
    from scipy import sparse

    from meshes.simplex import simplex_gradients
    n, dim = points.shape
    basis = symmetric_basis(dim)
    k = basis.shape[0]
    measure, grad = simplex_gradients(points, cells)
    vals = -(stiffness_weight * measure)[:, None, None, None] * np.einsum("uij,caj->caiu", basis, grad)
    nc = cells.shape[0]
    rows = np.broadcast_to((cells[:, :, None] * dim + np.arange(dim))[..., None], vals.shape)
    cols = np.broadcast_to(np.arange(nc)[:, None, None, None] * k + np.arange(k), vals.shape)
    r, c, v = [rows.ravel()], [cols.ravel()], [vals.ravel()]
    facets = np.asarray(traction_facets, dtype=np.int64).reshape(-1, dim)
    for f, ci, area_normal in zip(facets, *boundary_facet_normals(points, cells, facets)):
        tr = np.einsum("uij,j->iu", basis, area_normal) / dim   # |f| / dim (E_u n)_i
        for a in f:
            r.append(np.repeat(a * dim + np.arange(dim), k))
            c.append(np.tile(ci * k + np.arange(k), dim))
            v.append(tr.ravel())
    return sparse.csr_matrix((np.concatenate(v), (np.concatenate(r), np.concatenate(c))),
                             shape=(n * dim, nc * k))


def boundary_facet_normals(points, cells, facets):
    """(cell (m,), |f| n (m, dim)): the cell behind each boundary facet ((m, dim) node
    indices) and the facet's measure times its outward unit normal."""
    dim = points.shape[1]
    wanted = {tuple(sorted(f)) for f in facets}
    owner = {}
    for ci, cell in enumerate(cells):
        for drop in range(dim + 1):
            key = tuple(sorted(np.delete(cell, drop)))
            if key in wanted:
                owner[key] = (ci, cell[drop])
    out_cell = np.zeros(len(facets), dtype=np.int64)
    out_normal = np.zeros((len(facets), dim))
    for k, f in enumerate(facets):
        ci, opposite = owner[tuple(sorted(f))]   # a boundary facet has one cell
        x = points[f]
        if dim == 2:
            t = x[1] - x[0]
            normal = np.array([t[1], -t[0]])
        else:
            normal = 0.5 * np.cross(x[1] - x[0], x[2] - x[0])
        out_cell[k] = ci
        out_normal[k] = -normal if np.dot(normal, x[0] - points[opposite]) < 0.0 else normal
    return out_cell, out_normal


def prestress_force(points, cells, stiffness_weight, mass_weight, density, gravity, stress,
                    traction_facets=()):
    """(n, dim) [N]: set_initial_stress's constant force of the P1 prestress with node
    values stress (n, dim, dim) [Pa], computed on the MeshRecord (the same on every rank),

        f_a = -sum_c w_K |c| sigma_c grad N_a + sum_c w_M rho |c| / (dim + 1) g
              + sum_f sum_b |f| (1 + delta_ab) / (dim (dim + 1)) sigma_b n_f,

    sigma_c the mean of the cell's node values (exact for a P1 stress), the last sum over
    the traction facets f ((m, dim) node indices, the absorbing groups)."""
    from meshes.simplex import simplex_gradients
    n, dim = points.shape
    measure, grad = simplex_gradients(points, cells)
    mean = stress[cells].mean(axis=1)                                  # (c, dim, dim)
    out = np.zeros((n, dim))
    np.add.at(out, cells, -(stiffness_weight * measure)[:, None, None]
              * np.einsum("cij,caj->cai", mean, grad))
    share = np.repeat((mass_weight * density * measure / (dim + 1))[:, None], dim + 1, axis=1)
    np.add.at(out, cells, share[:, :, None] * np.asarray(gravity, dtype=float)[None, None, :dim])
    facets = np.asarray(traction_facets, dtype=np.int64).reshape(-1, dim)
    if facets.size:
        _, area_normal = boundary_facet_normals(points, cells, facets)
        lumped = (np.ones((dim, dim)) + np.eye(dim)) / (dim * (dim + 1))
        t = np.einsum("fbij,fj->fbi", stress[facets], area_normal)     # (m, dim nodes, dim)
        np.add.at(out, facets, np.einsum("ab,fbi->fai", lumped, t))
    return out


def gather_on_mesh(ff, owned, n_nodes):
    """(n_nodes, ...): the owned nodal values of every rank in the MeshRecord's numbering
    (the far field's global ids), the same on every rank. Collective."""
    owned = np.asarray(owned, dtype=float)
    out = np.zeros((n_nodes,) + owned.shape[1:])
    for gid, val in ff.comm.allgather((np.asarray(ff.global_ids), owned)):
        out[gid] = val
    return out


@dataclass(frozen=True)
class CoupledGeostaticEquilibrium:
    """What the coupled geostatic start did: the largest |dv/dt| / g at rest of the free
    particles and of the far field's moving nodes before and after, the
    conjugate-gradient iterations (over the rounds), the MAT_005 particles held back at
    their yield surface, those left outside it and the largest J2 over its limit, why the
    analytic state was kept (None: it was changed), and the wall time [s]."""
    particles_before: float
    particles_after: float
    nodes_before: float
    nodes_after: float
    iterations: int = 0
    held: int = 0
    outside_yield: int = 0
    yield_ratio: float = 0.0
    kept_because: str = None
    seconds: float = 0.0

    @property
    def before(self):
        return max(self.particles_before, self.nodes_before)

    @property
    def after(self):
        return max(self.particles_after, self.nodes_after)


def yield_ratios(ps, materials, index):
    """(n_real,) J2 / (a0 + a1 p + a2 p^2) of the MAT_005 particles with a positive limit
    (0 for the others)."""
    out = np.zeros(ps.n_real)
    for name, idx in index.items():
        mat = materials[name]
        if isinstance(mat, SoilAndFoam):
            p = ps.p[idx]
            limit = mat.a0 + mat.a1 * p + mat.a2 * p * p
            j2 = 0.5 * np.einsum("kab,kab->k", ps.s[idx], ps.s[idx])
            out[idx] = np.where(limit > 0.0, j2 / np.where(limit > 0.0, limit, 1.0), 0.0)
    return out


class CoupledStatics:
    """The coupled model's balance at rest (module docstring), linear in the particles'
    deviators and the far field's cell stresses.

    Rows [m/s^2]: m_p^-1 F_p of each free particle (n dim), then m_a^-1 (f_c,a + sum_p
    N_a(X_p) (F_p - alpha_p m_p g)) of each node component (nn dim); a row that does not
    move is held at zero. Unknowns: the particles' deviator change ds_p = sum_u x_pu E_u
    sigma_ref / sqrt(V_p) (E_u: sph.static_equilibrium.DEVIATORIC_BASIS_TENSORS) and the
    cells' stress change dsigma_c = sum_u x_cu S_u sigma_ref / sqrt(|c|) (S_u:
    symmetric_basis), so that |x|^2 is the module docstring's measure of the change."""

    def __init__(self, scene, ps, materials, index, band, mesh, stress, gravity):
        from scipy import sparse
        from scipy.spatial import cKDTree

        from meshes.simplex import simplex_gradients
        self.scene, self.ps, self.band = scene, ps, band
        self.stress, self.gravity = stress, gravity
        self.ff, on = band.far_field, band.on_mesh
        n, dim = ps.n_real, ps.dim
        self.n, self.dim = n, dim
        pts, cells = mesh.points, mesh.cells
        self.points, self.cells = pts, cells
        nn, nc = pts.shape[0], cells.shape[0]
        self.nn, self.nc = nn, nc
        self.free = _solid_free(scene, ps, materials, index)
        solid = np.zeros(n, dtype=bool)
        for name, idx in index.items():
            solid[idx] = isinstance(materials[name], (Elastic, SoilAndFoam))
        slaved = np.zeros(n, dtype=bool)
        slaved[band.index] = True
        self.unknown = (self.free | slaved) & solid
        self.saved_v = ps.v[:n].copy(), ps.v_pred[:n].copy()
        self.ctx, self.stages, self.momentum, self.corrected, self.gnorm = _static_model(
            scene, ps, materials, index)
        g = np.asarray(gravity, dtype=float)[:dim]
        # the band particles' forces onto the nodes: P (F_p - alpha_p m_p g)
        k = band.index.size
        prow = (cells[on.cells][:, :, None] * dim + np.arange(dim)).ravel()
        pcol = np.broadcast_to(band.index[:, None, None] * dim + np.arange(dim),
                               (k, dim + 1, dim)).ravel()
        pval = np.repeat(on.shape_functions[:, :, None], dim, axis=2).ravel()
        self.P = sparse.csr_matrix((pval, (prow, pcol)), shape=(nn * dim, n * dim))
        share = np.zeros(n)
        share[band.index] = band.alpha
        self.weight_on_fe = (share * ps.m[:n])[:, None] * g
        # the far field's lumped masses and constant force, computed on the MeshRecord: the
        # system is then the same, bit for bit, on every rank and serially (the far field's
        # own assembly differs between partitions by round-off)
        measure, _ = simplex_gradients(pts, cells)
        rho0 = self.ff.material.density
        self.m_node = np.zeros(nn)
        np.add.at(self.m_node, cells, np.repeat(
            (on.mass_weight * rho0 * measure / (dim + 1))[:, None], dim + 1, axis=1))
        np.add.at(self.m_node, cells[on.cells],
                  ((1.0 - band.alpha) * ps.m[band.index])[:, None] * on.shape_functions)
        # the node components that move: a free component and inertia (FE or the band's)
        moving = ((gather_on_mesh(self.ff, self.ff._free, nn) > 0.0)
                  & (self.m_node > 0.0)[:, None]).ravel()
        self.inv_m_node = np.where(moving, 1.0 / np.repeat(
            np.where(self.m_node > 0.0, self.m_node, 1.0), dim), 0.0)
        traction = [mesh.facet_groups[gname] for gname in (self.ff.options.absorbing or ())]
        traction = np.concatenate(traction) if traction else np.zeros((0, dim), np.int64)
        self.A = fe_cell_stress_matrix(pts, cells, on.stiffness_weight, traction)
        self.kc = dim * (dim + 1) // 2
        self.f_prestress = (prestress_force(pts, cells, on.stiffness_weight, on.mass_weight,
                                            rho0, g, stress(pts), traction).ravel()
                            if stress is not None else np.zeros(nn * dim))
        self.cell_coefficients = np.zeros(nc * self.kc)
        stiff_cells = on.stiffness_weight > 0.0
        self.surface = scene.initial_stress.surface
        self.g_rho = float(np.linalg.norm(g)) * float(np.median(ps.rho[:n]))
        self.floor = 0.5 * scene.sph.spacing
        centre_depth = self.surface - pts[cells].mean(axis=1)[:, -1]
        self.cell_scale = np.repeat(np.where(stiff_cells, self.reference(centre_depth)
                                             / np.sqrt(measure), 0.0), self.kc)
        self.node_rows = np.flatnonzero(moving)
        self.particle_rows = np.repeat(self.free, dim)
        self.inv_m = np.repeat(1.0 / ps.m[:n], dim)
        self.centres = cKDTree(pts[cells].mean(axis=1))
        self.dsigma = np.zeros((nc, dim, dim))

    def reference(self, depth):
        """sigma_ref [Pa]: rho g depth, at least half a spacing deep (the change is measured
        relative to it, so that it goes where the stress, and the yield surface's room, is
        large, not to the ground surface)."""
        return self.g_rho * np.maximum(depth, self.floor)

    def particle_scale(self):
        """(n,) sigma_ref / sqrt(V_p) of the particles that may change, 0 for the others."""
        ps, n = self.ps, self.n
        ref = self.reference(self.surface - ps.x[:n, -1])
        return np.where(self.unknown, ref / np.sqrt(ps.m[:n] / ps.rho[:n]), 0.0)

    def residual(self, assembled=True):
        """The rows' accelerations [m/s^2] (n dim + nn dim,) of the current state: with the
        far field's constant force as it assembled it (the run's), or as the MeshRecord
        gives it (prestress_force and the cells' changes: the solve's)."""
        force = _static_forces(self.ctx, self.stages)
        if assembled:
            fc = gather_on_mesh(self.ff, self.ff._f_const.reshape(-1, self.dim), self.nn).ravel()
        else:
            fc = self.f_prestress + self.A @ self.cell_coefficients
        nodal = fc + self.P @ (force - self.weight_on_fe).ravel()
        return np.concatenate([np.where(self.particle_rows, force.ravel() * self.inv_m, 0.0),
                               nodal * self.inv_m_node])

    def largest(self, r):
        """(free particles, nodes): the largest |acceleration| / g of the rows r."""
        k = self.n * self.dim
        return (float(np.abs(r[:k]).max(initial=0.0)) / self.gnorm,
                float(np.abs(r[k:]).max(initial=0.0)) / self.gnorm)

    def particle_jacobian(self):
        """J (n dim, n 5) sparse: the particles' forces F [N] per unknown x_pu (the column
        scale sigma_ref / sqrt(V_p) in it; zero columns for the particles that may not
        change)."""
        from scipy import sparse

        from sph.static_equilibrium import DEVIATORIC_BASIS_TENSORS
        ps, n, dim = self.ps, self.n, self.dim
        nt = ps.n_total
        indptr, indices, data = compute_stress_force_jacobian(
            self.momentum.kernel, ps.x[:nt], ps.m[:nt], ps.rho[:nt], ps.h[:nt],
            ps.stress_weight[:nt], _stress_metric(ps, self.corrected), ps.nbr_start,
            ps.nbr_index, n, ps.ghost_source, ps.ghost_stress_map, DEVIATORIC_BASIS_TENSORS)
        J = sparse.csr_matrix((data, indices, indptr), shape=(n * dim, n * 5))
        return (J @ sparse.diags(np.repeat(self.particle_scale(), 5))).tocsr()

    def apply_particles(self, x):
        """Add the deviator change of the unknowns x (n 5,) to the particles' stress."""
        from sph.static_equilibrium import DEVIATORIC_BASIS_TENSORS
        ps, n = self.ps, self.n
        ps.s[:n] += np.einsum("ku,uab->kab", x.reshape(n, 5) * self.particle_scale()[:, None],
                              DEVIATORIC_BASIS_TENSORS)

    def apply_cells(self, x):
        """Add the cell stress change of the unknowns x (nc k,) to the far field's prestress
        (its constant force assembled again)."""
        self.cell_coefficients += x * self.cell_scale
        self.dsigma += np.einsum("cu,uab->cab", (x * self.cell_scale).reshape(self.nc, self.kc),
                                 symmetric_basis(self.dim))
        dsigma, centres = self.dsigma, self.centres
        self.ff.set_initial_stress(self.stress, self.gravity,
                                   cell_stress=lambda q: dsigma[centres.query(q)[1]])

    def finish(self):
        """The particles' velocities back, the rates left by the static sweeps reset."""
        _reset_rates(self.ps, self.stages, self.saved_v)


def equilibrate_coupled_geostatic_stress(scene, ps, materials, index, band, mesh, stress, gravity):
    """Make the coupled model at rest an equilibrium of its discrete equations (module
    docstring). band: the TransitionBand, its FarField already given the prestress
    stress(x) with gravity (set_initial_stress); mesh: the far field's MeshRecord. Returns a
    CoupledGeostaticEquilibrium."""
    from scipy import sparse

    from sph.kernels import SUPPORT_RATIO
    started = time.perf_counter()
    st = CoupledStatics(scene, ps, materials, index, band, mesh, stress, gravity)
    n, dim = st.n, st.dim
    r = st.residual()
    before = st.largest(r)
    kept = _free_faces_other_than_the_ground(scene, ps, st.momentum.kernel,
                                             SUPPORT_RATIO[st.momentum.kernel], among=st.free)
    if kept is not None or max(before) <= TOLERANCE:
        st.finish()
        return CoupledGeostaticEquilibrium(before[0], before[0], before[1], before[1],
                                           kept_because=kept,
                                           seconds=time.perf_counter() - started)
    rows_p, rows_n = np.flatnonzero(st.particle_rows), st.node_rows
    r = st.residual(assembled=False)
    b = -np.concatenate([r[rows_p], r[n * dim + rows_n]])
    cells = (sparse.diags(st.inv_m_node[rows_n]) @ st.A[rows_n]
             @ sparse.diags(st.cell_scale)).tocsr()
    s0 = ps.s[:n].copy()
    iterations = held = 0
    x = np.zeros(n * 5 + cells.shape[1])
    # the solve's matrices and preconditioner, the start's largest memory, on the first
    # rank alone (every rank holds the whole model and would solve the same system); the
    # others take its answer
    comm = band.far_field.comm
    solver = comm.rank == 0
    if solver:
        dx = scene.sph.spacing
        groups = overlapping_boxes(np.concatenate([ps.x[rows_p // dim], st.points[rows_n // dim]]),
                                   BOX_SPACINGS * dx, OVERLAP_SPACINGS * dx)
        Jp = st.particle_jacobian()
        J_all = sparse.vstack([
            sparse.hstack([sparse.diags(st.inv_m[rows_p]) @ Jp[rows_p],
                           sparse.csr_matrix((rows_p.size, cells.shape[1]))]),
            sparse.hstack([sparse.diags(st.inv_m_node[rows_n]) @ (st.P[rows_n] @ Jp), cells]),
        ]).tocsr()
        del Jp
        precondition = block_preconditioner(J_all, groups)   # kept for the later rounds
    for round_ in range(YIELD_ROUNDS):
        # a later round corrects the last answer, the particles held back taken out of it
        x[:n * 5] *= np.repeat(st.unknown, 5)
        dx_, its = None, 0
        if solver:
            keep = np.concatenate([np.repeat(st.unknown, 5), np.ones(cells.shape[1])])
            J = (J_all @ sparse.diags(keep)).tocsr()
            # to half the tolerance: the far field's assembled force differs from the
            # linear model by round-off
            dx_, its = least_change_cg(J, b - J @ x, precondition, 0.5 * TOLERANCE * st.gnorm,
                                       MAX_ITERATIONS)
            del J
        if comm.size > 1:
            dx_, its = comm.bcast((dx_, its), root=0)
        x += dx_
        iterations += its
        ps.s[:n] = s0
        st.apply_particles(x[:n * 5])
        beyond = (yield_ratios(ps, materials, index) > 1.0) & st.unknown
        if not beyond.any() or round_ == YIELD_ROUNDS - 1:
            break   # (the last round's few beyond it are returned by their first update)
        # held at their analytic deviator, the others solve again
        held += int(beyond.sum())
        st.unknown &= ~beyond
    st.apply_cells(x[n * 5:])
    after = st.largest(st.residual())
    st.finish()
    return CoupledGeostaticEquilibrium(before[0], after[0], before[1], after[1], iterations, held,
                                       _outside_yield(ps, materials, index),
                                       float(yield_ratios(ps, materials, index).max(initial=0.0)),
                                       seconds=time.perf_counter() - started)


def start_coupled_geostatic(scene, ps, materials, index, band, mesh, material, gravity):
    """The far field's prestress (geostatic, with the particles' extra weight above), and,
    with [initial_stress], the coupled model at rest made an equilibrium
    (equilibrate_coupled_geostatic_stress; its report is kept as band.geostatic and
    returned, else None). material: the far field's fem ElasticMaterial; gravity (dim,)."""
    stress = geostatic_far_field_stress(scene, materials, index, material,
                                        share=band.far_field_share)
    band.far_field.set_initial_stress(stress, gravity)
    if scene.initial_stress is None or ps is None:
        return None
    band.geostatic = equilibrate_coupled_geostatic_stress(scene, ps, materials, index, band, mesh,
                                                          stress, gravity)
    return band.geostatic
