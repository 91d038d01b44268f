"""Building the transition band and calibrating its weights (docs/coupling.md).

A uniform stress must be an equilibrium of the coupled model at every node. The SPH lattice
carries a stress as b sigma (b = tr B / dim, about 0.99: sph.stress_weights), so the
particles' stress weights are divided by b; and the SPH pair sums and the FE cell
integrals spread grad(alpha) . sigma differently, so the FE stiffness weights and the
band particles' stress weights are calibrated once at the start until the two agree at
every node (couple_far_field, calibrate_band_weights): a uniform stress is then an
equilibrium to round-off in 2-D and to a few 1e-8 of the band force in 3-D (3.0e-8 in the
crater scene at 150 mm).
"""
from dataclasses import dataclass, replace

import numpy as np
from mpi4py import MPI
from scipy import sparse
from scipy.spatial import cKDTree

from core.errors import FarFieldError, PlanError
from meshes.record import Group
from meshes.simplex import locate_in_mesh, simplex_gradients
from sph.kernels import kernel_support
from sph.stages import MomentumAndEnergy, refresh_ghosts
from sph.stress_weights import compute_stress_weight_sensitivity, lattice_traction_factor

from .band import BandOnMesh, TransitionBand
from .least_squares import bounded_least_change


def fe_unit_stress_matrix(mesh_points, cells):
    """A (n * d, c): column c holds |c| grad N_a|_c at the rows of its nodes, so that A alpha
    is the FE internal force per unit uniform stress, int alpha grad N_a dV [m^(d-1)]."""
    n, d = mesh_points.shape
    measure, grad = simplex_gradients(mesh_points, cells)
    rows = (cells[:, :, None] * d + np.arange(d)[None, None, :]).ravel()
    cols = np.repeat(np.arange(cells.shape[0]), (d + 1) * d)
    vals = (measure[:, None, None] * grad).ravel()
    return sparse.csr_matrix((vals, (rows, cols)), shape=(n * d, cells.shape[0]))


def calibrate_band_weights(fe_matrix, sph_matrix, alpha, weight, keep, vary_cells,
                           vary_particles, w_max=1.0):
    """A change of the FE cell weights alpha and the SPH stress weights w that makes a
    uniform stress an equilibrium at every node.

    For a uniform stress sigma the FE internal force on node a is sigma . (A alpha)_a, the
    band particles' SPH forces on it sigma . (B w)_a, B = sum_p N_a(X_p) dG_p/dw (G_p the
    pair sums of eq. 18 for sigma = I). Equilibrium needs A alpha = B w on the node
    components ``keep`` (interior nodes and the free components of roller nodes), solved
    for the cells ``vary_cells`` and the particles ``vary_particles`` within bounds
    (coupling.least_squares.bounded_least_change).

    Returns:
        (alpha, w, imbalance before, after): the imbalance is max |A alpha - B w| over the
        kept components divided by max |B w|.
    """
    kept = np.flatnonzero(keep.ravel())
    target = sph_matrix @ weight
    scale = max(float(np.abs(target).max()), 1e-300)
    r0 = (target - fe_matrix @ alpha)[kept]
    cv, pv = np.flatnonzero(vary_cells), np.flatnonzero(vary_particles)
    alpha_out, w_out = alpha.astype(float).copy(), weight.astype(float).copy()
    if kept.size and (cv.size or pv.size):
        system = sparse.hstack([fe_matrix[kept][:, cv], -sph_matrix[kept][:, pv]]).tocsc()
        # weights stay in [0, 1.5] (cells) and [0, 1.5 w_max] (particles): a negative weight
        # would be a negative stiffness, a large one would shorten the stable step (the
        # masses keep their nominal shares); [0, 1] was infeasible on some meshes
        lo = np.concatenate([-alpha_out[cv], -w_out[pv]])
        hi = np.concatenate([1.5 - alpha_out[cv], 1.5 * w_max - w_out[pv]])
        nominal = np.concatenate([alpha_out[cv] / 1.5, w_out[pv] / (1.5 * w_max)])
        sol = bounded_least_change(system, r0, lo, hi, nominal, 1e-14 * scale)
        alpha_out[cv] += sol[:cv.size]
        w_out[pv] += sol[cv.size:]
    r1 = (sph_matrix @ w_out - fe_matrix @ alpha_out)[kept]
    return (alpha_out, w_out, float(np.abs(r0).max(initial=0.0)) / scale,
            float(np.abs(r1).max(initial=0.0)) / scale)


def build_neighbours(ctx, stages):
    """Run the plan's neighbour stages (search, ghosts) and refresh the ghosts' fields."""
    for st in stages:
        if st.phase == "neighbours":
            st(ctx)
    refresh_ghosts(ctx.particles)


def unit_stress_forces(ctx, stages):
    """G_p = m_p dv_p/dt from eq. (18) for sigma = I (p = -1, s = 0) on every particle at
    rest, with the current stress weights: the SPH force per unit uniform stress (k, dim)
    [m^d]. The particles' fields are restored; the neighbour lists stay built."""
    ps = ctx.particles
    n, dim = ps.n_real, ps.dim
    saved = {k: getattr(ps, k)[:n].copy()
             for k in ("p", "s", "v", "v_pred", "dv_dt", "de_dt", "dv_dt_mirror", "mirror_power")}
    ps.p[:n] = -1.0
    ps.s[:n] = 0.0
    ps.v[:n] = 0.0
    build_neighbours(ctx, stages)
    ps.v_pred[:] = 0.0
    momentum = [st for st in stages if isinstance(st, MomentumAndEnergy)]
    if len(momentum) != 1:
        raise PlanError("the band calibration needs one MomentumAndEnergy stage")
    momentum[0](ctx)
    out = ps.m[:n, None] * ps.dv_dt[:n, :dim]
    for k, val in saved.items():
        getattr(ps, k)[:n] = val
    refresh_ghosts(ps)
    return out


def boundary_equations(mesh_points, cells, roller_facets, interface_facets=(), margin=0.0):
    """(n, d) bool: the node components where a uniform stress must be an equilibrium of
    the FE nodal forces: interior nodes, nodes of the interface (a boundary of the mesh
    inside the SPH region, interface_facets (k, d)), and the tangential components of nodes
    whose every other boundary facet is a roller (roller_facets: list of (facets, axis)).
    Nodes within ``margin`` [m] of a free or absorbing boundary are left out as well: the
    SPH free-surface forces reach a kernel support deep, the FE's sit on the surface nodes,
    so a uniform stress is no equilibrium there on either side."""
    n, d = mesh_points.shape
    faces = np.sort(np.concatenate([np.delete(cells, k, axis=1) for k in range(d + 1)]), axis=1)
    uniq, count = np.unique(faces, axis=0, return_counts=True)
    boundary = uniq[count == 1]
    keep = np.ones((n, d), dtype=bool)
    roller_keys = {}
    for facets, axis in roller_facets:
        for f in np.sort(np.asarray(facets), axis=1):
            roller_keys.setdefault(tuple(f), set()).add(axis)
    inner = {tuple(f) for f in np.sort(np.asarray(interface_facets).reshape(-1, d), axis=1)}
    other = np.zeros(n, dtype=bool)
    for f in boundary:
        if tuple(f) in inner:
            continue
        axes = roller_keys.get(tuple(f))
        if axes is None:
            other[f] = True
        else:
            for a in axes:
                keep[f, a] = False
    if margin > 0.0 and other.any():
        near = cKDTree(mesh_points[other]).query(mesh_points, distance_upper_bound=margin)[0]
        other |= np.isfinite(near)
    keep[other] = False
    return keep


@dataclass
class CalibrationReport:
    """How far a uniform stress was from an equilibrium before and after the calibration
    (max nodal imbalance over max band force per unit stress), and the weights' range."""
    imbalance_before: float
    imbalance_after: float
    stiffness_weight_min: float
    stiffness_weight_max: float
    stress_weight_min: float
    stress_weight_max: float
    band_particles: int
    cells_varied: int
    particles_varied: int

    def lines(self):
        return [f"transition band: {self.band_particles} particles slaved; calibrated "
                f"{self.cells_varied} cell and {self.particles_varied} particle weights: "
                f"uniform-stress imbalance {self.imbalance_before:.2e} -> "
                f"{self.imbalance_after:.2e}; FE weights in [{self.stiffness_weight_min:.3f}, "
                f"{self.stiffness_weight_max:.3f}], SPH in [{self.stress_weight_min:.3f}, "
                f"{self.stress_weight_max:.3f}]"]


def mesh_node_mass(far_field, nodes):
    """Lumped masses [kg] of the far field at input-mesh node indices ``nodes`` held by this
    rank (the others are left out)."""
    gid = far_field.local_global_ids
    local = np.full(int(max(gid.max(initial=-1), np.max(nodes, initial=-1))) + 1, -1)
    local[gid] = np.arange(gid.size)
    loc = local[nodes]
    loc = loc[loc >= 0]
    return far_field.masses(loc)


def couple_far_field(ctx, stages, mesh, material, options, alpha, inside, gravity,
                     interface_groups=(Group.INTERFACE,), calibrate=True):
    """Build the far field overlapping the SPH particles of ctx in a transition band.

    Args:
        ctx: StepContext of the SPH side (particles at their initial state);
        stages: the SPH stages (neighbour search and MomentumAndEnergy are used);
        mesh: meshes.MeshRecord of the far field (the same on every rank);
        material: fem ElasticMaterial; options: FarFieldOptions (weights are set here);
        alpha: fn (k, dim) -> (k,), the far field's share, 0 at the mesh's inner edge;
        inside: fn (k, dim) -> bool, the particles slaved to the far field;
        gravity: (dim,) [m/s^2];
        interface_groups: facet groups of the mesh's boundary inside the SPH region;
        calibrate: calibrate the weights (False: the nominal ones, alpha and (1 - alpha)/b).

    Returns:
        (FarField, TransitionBand, CalibrationReport).
    """
    from fem import FarField

    ps = ctx.particles
    n = ps.n_real
    pts, cells = mesh.points, mesh.cells
    dim = ps.dim
    slaved = np.asarray(inside(ps.x[:n]), dtype=bool)
    a_p = np.clip(np.asarray(alpha(ps.x[:n]), dtype=float), 0.0, 1.0)
    cell, bary = locate_in_mesh(ps.x[:n][slaved], pts, cells)
    # a faceted hole boundary leaves some particles just inside the true one outside the
    # mesh: where alpha = 0 they may stay free (their neighbours' weights are all 1 / b)
    lost = cell < 0
    if np.any(lost & (a_p[slaved] > 0.0)):
        raise FarFieldError(f"{int(np.sum(lost & (a_p[slaved] > 0.0)))} band particles lie "
                            "outside the far-field mesh: the mesh must cover the band")
    slaved[np.flatnonzero(slaved)[lost]] = False
    cell, bary = cell[~lost], bary[~lost]
    ps.stress_weight[:n] = 1.0
    build_neighbours(ctx, stages)
    momentum = next(st for st in stages if isinstance(st, MomentumAndEnergy))
    lattice = lattice_traction_factor(momentum.kernel, ps)
    ps.stress_weight[:n] = np.where(slaved, 1.0 - a_p, 1.0) / lattice
    G = unit_stress_forces(ctx, stages)
    idx = np.flatnonzero(slaved)
    # B = P dG/dw: P projects the slaved particles' forces onto the nodes (N_a(X_p))
    nt = ps.n_total
    cap = 2 * dim * int(ps.nbr_start[n])
    rr, cc, vv = np.zeros(cap, np.int64), np.zeros(cap, np.int64), np.zeros(cap)
    cnt = compute_stress_weight_sensitivity(momentum.kernel, ps.x[:nt], ps.m[:nt], ps.rho[:nt],
                                            ps.h[:nt], ps.nbr_start, ps.nbr_index, n,
                                            ps.ghost_source, rr, cc, vv)
    dG = sparse.csr_matrix((vv[:cnt], (rr[:cnt], cc[:cnt])), shape=(n * dim, n))
    w0 = ps.stress_weight[:n].copy()
    if not np.allclose(dG @ w0, G.ravel(), rtol=1e-9, atol=1e-12 * np.abs(G).max()):
        raise AssertionError("internal: the weight sensitivity does not reproduce eq. (18)")
    prow = (cells[cell][:, :, None] * dim + np.arange(dim)).ravel()
    pcol = np.broadcast_to((idx[:, None, None] * dim + np.arange(dim)[None, None, :]),
                           (idx.size, dim + 1, dim)).ravel()
    pval = np.repeat(bary[:, :, None], dim, axis=2).ravel()
    P = sparse.csr_matrix((pval, (prow, pcol)), shape=(pts.shape[0] * dim, n * dim))
    B = (P @ dG).tocsr()
    A = fe_unit_stress_matrix(pts, cells)
    alpha_c = np.clip(np.asarray(alpha(pts[cells].mean(axis=1)), dtype=float), 0.0, 1.0)
    g = (B @ w0).reshape(-1, dim)
    # the SPH side spreads grad(alpha) over a kernel support. Vary every slaved particle
    # the band's forces reach whose neighbours are all slaved (a free particle's balance
    # must not change), and every cell touching a node that the band forces reach now or
    # would reach through the varied particles
    src = np.concatenate([np.arange(n), ps.ghost_source[:ps.n_ghost]])
    free_nbr = np.zeros(n, dtype=bool)
    owner = np.repeat(np.arange(n), np.diff(ps.nbr_start[:n + 1]))
    free_nbr[owner[~slaved[src[ps.nbr_index[:ps.nbr_start[n]]]]]] = True
    in_band = np.abs(G).max(axis=1) > 1e-12 * max(float(np.abs(G).max()), 1e-300)
    vary_p = slaved & ~free_nbr & (in_band | ((w0 > 0.0) & (w0 < 1.0 / lattice)))
    reach = np.abs(g).max(axis=1) > 1e-12 * max(float(np.abs(g).max()), 1e-300)
    reach |= (abs(B[:, np.flatnonzero(vary_p)]).sum(axis=1).A1 > 0).reshape(-1, dim).any(axis=1)
    vary_c = ((alpha_c > 0.0) & (alpha_c < 1.0)) | reach[cells].any(axis=1)
    # a cell may only gain stiffness where all its nodes have inertia: FE mass (a cell of
    # nominal weight > 0) or a slaved particle's share
    has_mass = np.zeros(pts.shape[0], dtype=bool)
    has_mass[cells[alpha_c > 0.0].ravel()] = True
    has_mass[cells[cell].ravel()[bary.ravel() > 0.0]] = True
    vary_c &= has_mass[cells].all(axis=1)
    if not calibrate:
        vary_c[:], vary_p[:] = False, False
    rollers = options.rollers if options.rollers is not None else ()
    inner = [mesh.facet_groups[gname] for gname in interface_groups
             if gname in mesh.facet_groups]
    margin = float((kernel_support(momentum.kernel) + 1.0) * ps.h[:n].max())
    keep = boundary_equations(pts, cells, [(mesh.facet_groups[gname], axis)
                                           for gname, axis in rollers],
                              np.concatenate(inner) if inner else (), margin)
    # the solve on the first rank alone, the others take its answer (or its error): every
    # rank holds the same system, and its sparse Cholesky factors, whose fill grows faster
    # than the band in 3-D, are the build's largest memory at fine spacings
    world = MPI.COMM_WORLD   # the far field's ranks (fem.FarField's default)
    calibrated = None
    if world.rank == 0:
        try:
            calibrated = calibrate_band_weights(A, B, alpha_c, w0, keep, vary_c, vary_p,
                                                w_max=1.0 / lattice)
        except Exception as err:   # raised on every rank below
            calibrated = err
    if world.size > 1:
        calibrated = world.bcast(calibrated, root=0)
    if isinstance(calibrated, Exception):
        raise calibrated
    alpha_k, w, before, after = calibrated
    ps.stress_weight[:n] = w
    centres = cKDTree(pts[cells].mean(axis=1))

    def stiffness_weight(x):
        return alpha_k[centres.query(x)[1]]

    def cell_weight(x):
        return alpha_c[centres.query(x)[1]]

    ff = FarField(mesh, material, replace(options, cell_weight=cell_weight,
                                          stiffness_weight=stiffness_weight))
    band = TransitionBand(ps, ff, alpha, gravity, idx)
    band.on_mesh = BandOnMesh(cell, bary, alpha_k, alpha_c)
    # a node that has stiffness but neither FE mass nor a particle tied to it would have no
    # inertia (particles at cell centres of a lattice-aligned structured mesh leave some)
    stiff_nodes = np.unique(cells[alpha_k > 0.0])
    if ff.comm.allreduce(bool(np.any(mesh_node_mass(ff, stiff_nodes) <= 0.0)), op=MPI.LOR):
        raise FarFieldError("some far-field nodes of the band have stiffness but no mass: use "
                            "an unstructured mesh or one not aligned with the particle lattice")
    report = CalibrationReport(before, after, float(alpha_k.min()), float(alpha_k.max()),
                               float(w.min()), float(w.max()), int(slaved.sum()),
                               int(vary_c.sum()), int(vary_p.sum()))
    return ff, band, report
