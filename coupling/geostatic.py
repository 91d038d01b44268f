"""The geostatic start ([initial_stress]): the soil at rest under its own weight.

sigma_v = -rho g (surface - z), sigma_h = K0 sigma_v (tension-positive), with the vertical
along the last axis and g along it downwards (coupling/validate.py checks both).

That state balances gravity in the continuum, not in the SPH sums of eq. (18): the lattice
carries b sigma (b = 0.9908 for the cubic spline at h = 1.2 dx in 2-D, 0.9817 in 3-D) and the
ground surface truncates the kernel support. Without a far field the start is therefore made
an equilibrium of the discrete equations (`equilibrate_geostatic_stress`): the deviatoric
stress nearest to the analytic one that the scene's own momentum sums balance at rest
(sph/static_equilibrium.py). Measured on scenes/soil_column.toml: docs/sph.md, section 3.
"""
import math
from dataclasses import dataclass
from types import SimpleNamespace

import numpy as np

from core.stages import StepContext

from .materials import Elastic, SoilAndFoam, Tait

#: the effects whose stages give the forces at rest (coupling/effects.py): ghosts,
#: neighbours, the shape matrix, eq. (18) and its corrections, the body and wall forces
STATIC_FORCE_EFFECTS = ("mirror_ghosts", "neighbour_search", "kernel_correction",
                        "momentum_and_energy", "momentum_correction", "artificial_stress",
                        "gravity", "lennard_jones_walls")
#: the discrete equilibrium is solved until the largest |dv/dt| is below this fraction of g
EQUILIBRIUM_TOLERANCE = 1e-9
#: |sum_j V_j grad W_ij| h below which a particle's kernel support counts as complete (a
#: lattice with its ghosts gives 1e-15, a free surface row 0.1 and more)
FULL_SUPPORT = 1e-6


@dataclass(frozen=True)
class GeostaticEquilibrium:
    """What equilibrate_geostatic_stress did: the largest |dv/dt| / g of the free particles
    at rest before and after, the solver passes, the MAT_005 particles left outside their
    yield surface (their first stress update returns them, leaving that much imbalance), and
    why the analytic state was kept (None: it was changed)."""
    before: float
    after: float
    passes: int
    outside_yield: int
    kept_because: str = None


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


def geostatic_profile(mat, k0, g, depth):
    """(rho, p, sigma_v, sigma_h) of material mat at rest at depth [m] below the surface
    (g [m/s^2] down): sigma_v = -rho_bar g depth, sigma_h = K0 sigma_v, p = -(sigma_v + 2
    sigma_h) / 3 and rho = mat.density_at_pressure(p), the overburden's density rho_bar the
    mean of rho0 and rho (the weight above depends on the density it compresses; three
    passes) [kg/m^3, Pa, Pa, Pa]."""
    rho = np.full(np.shape(depth), mat.density)
    for _ in range(3):
        sv = -rho * g * depth
        sh = k0 * sv
        p = -(sv + 2.0 * sh) / 3.0
        rho = 0.5 * (mat.density + mat.density_at_pressure(p))
    return mat.density_at_pressure(p), p, sv, sh


def apply_geostatic_stress(scene, ps, materials, index):
    """Set the particles' stress to the geostatic state; the density and mass follow the
    pressure (so each particle keeps its lattice volume), MAT_005 starts on its loading
    curve. Without a far field the state is then made an equilibrium of the discrete
    equations (equilibrate_geostatic_stress, whose GeostaticEquilibrium is returned; None
    with a far field, whose start, start_coupled_geostatic, comes once the band is built)."""
    ist = scene.initial_stress
    gz = -scene.run.gravity[-1]
    dim = scene.dimension
    depth = ist.surface - ps.x[:, -1]
    for name, idx in index.items():
        mat = materials[name]
        k0 = ist.k0 if ist.k0 is not None else default_k0(mat)
        rho_here, p, sv, sh = geostatic_profile(mat, k0, gz, depth[idx])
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
    if scene.far_field is None:
        return equilibrate_geostatic_stress(scene, ps, materials, index)
    return None


def _static_forces(ctx, stages):
    """m dv/dt [N] (n_real, dim) of the particles at rest under the rates stages of stages,
    after the ghosts' fields are refreshed from the current stress."""
    from sph.stages import refresh_ghosts
    ps = ctx.particles
    refresh_ghosts(ps, ctx.gravity)
    for st in stages:
        if st.phase in ("state", "rates"):
            st(ctx)
    return ps.m[: ps.n_real, None] * ps.dv_dt[: ps.n_real]


def _free_faces_other_than_the_ground(scene, ps, kernel, support_ratio, among=None):
    """None if the only free boundary of the particles (of those among, (n_real,) bool; all by
    default) is the ground surface at the [initial_stress] surface (then the analytic state
    balances gravity in the continuum), else what else there is (then its imbalance is
    mechanics, not discretisation: a released face, a missing surcharge, an unsupported
    underside)."""
    from sph.static_equilibrium import compute_kernel_gradient_sum
    n, nt, dim = ps.n_real, ps.n_total, ps.dim
    s = np.zeros((n, dim))
    compute_kernel_gradient_sum(kernel, ps.x[:nt], ps.m[:nt], ps.rho[:nt], ps.h[:nt], ps.nbr_start,
                                ps.nbr_index, n, s)
    s *= ps.h[:n, None]
    among = np.ones(n, dtype=bool) if among is None else np.asarray(among, dtype=bool)
    s = np.where(among[:, None], s, 0.0)
    dx = scene.sph.spacing
    if dim > 1 and np.abs(s[:, :-1]).max(initial=0.0) > FULL_SUPPORT:
        return "a free face that is not horizontal"
    depth = scene.initial_stress.surface - ps.x[:n, -1]
    surface_rows = np.abs(s[:, -1]) > FULL_SUPPORT
    if np.any(surface_rows & (depth > support_ratio * ps.h[:n].max() + 0.5 * dx)):
        return "a free face below the ground surface"
    ground = float(ps.x[:n, -1].max()) + 0.5 * dx
    if abs(ground - scene.initial_stress.surface) > 0.01 * dx:
        return (f"the surface {scene.initial_stress.surface:g} m is not the particles' ground "
                f"level {ground:g} m")
    return None


def _static_model(scene, ps, materials, index):
    """(StepContext, stages, the MomentumAndEnergy stage, corrected, |g|): the stages of
    STATIC_FORCE_EFFECTS built for ps, the particles at rest and their neighbour lists and
    ghosts built. The caller restores the velocities (saved first) and resets the rates."""
    from sph.corrected_momentum import CorrectedMomentum
    from sph.stages import MomentumAndEnergy

    from .effects import wanted_effects
    g3 = np.zeros(3)
    g3[:ps.dim] = scene.run.gravity
    model = SimpleNamespace(scene=scene, materials=materials, particles=ps, index=index)
    stages = [st for e in wanted_effects(scene, STATIC_FORCE_EFFECTS) for st in e.stages(model)]
    ctx = StepContext(particles=ps, gravity=g3)
    ps.v[:ps.n_real] = 0.0
    ps.v_pred[:] = 0.0
    for st in stages:
        if st.phase == "neighbours":
            st(ctx)
    momentum = next(st for st in stages if isinstance(st, MomentumAndEnergy))
    corrected = any(isinstance(st, CorrectedMomentum) for st in stages)
    return ctx, stages, momentum, corrected, float(np.linalg.norm(g3))


def _reset_rates(ps, stages, saved_v):
    """The velocities saved before _static_model back, the rates it left reset to zero."""
    from sph.stages import KernelGradientCorrection
    n = ps.n_real
    ps.v[:n], ps.v_pred[:n] = saved_v
    for name in ("dv_dt", "dv_dt_external", "dv_dt_mirror", "mirror_power", "de_dt"):
        getattr(ps, name)[:] = 0.0
    if any(isinstance(st, KernelGradientCorrection) for st in stages):
        ps.velocity_gradient[:] = 0.0


def _solid_free(scene, ps, materials, index):
    """(n_real,) bool: the particles the leap-frog moves (Particles.free), outside the
    supports, of an elastic or MAT_005 material (a fluid keeps its pressure alone)."""
    n = ps.n_real
    supported = np.zeros(n, dtype=bool)
    for sup in scene.supports:   # a support sets its particles' acceleration
        supported |= np.all((ps.x[:n] >= np.array(sup.min)) & (ps.x[:n] <= np.array(sup.max)), axis=1)
    free = ps.free[:n] & ~supported
    for name, idx in index.items():
        if not isinstance(materials[name], (Elastic, SoilAndFoam)):
            free[idx] = False
    return free


def _stress_metric(ps, corrected):
    """M (n_total, 3, 3) of sph/static_equilibrium.py for the current shape matrices."""
    from sph.static_equilibrium import compute_stress_metric
    n, nt = ps.n_real, ps.n_total
    metric = np.zeros((nt, 3, 3))
    shape = ps.extra.get("shape_matrix", np.zeros((n, 3, 3)))
    compute_stress_metric(ps.dim, n, nt, shape, ps.ghost_source, ps.ghost_reflection, corrected,
                          metric)
    return metric


def _outside_yield(ps, materials, index):
    """The MAT_005 particles whose J2 exceeds a0 + a1 p + a2 p^2 (to 1e-12 of it)."""
    outside = 0
    for name, idx in index.items():
        mat = materials[name]
        if isinstance(mat, SoilAndFoam):
            p = ps.p[idx]
            j2 = 0.5 * np.einsum("kab,kab->k", ps.s[idx], ps.s[idx])
            outside += int(np.sum(j2 > np.maximum(mat.a0 + mat.a1 * p + mat.a2 * p * p, 0.0)
                                  * (1.0 + 1e-12)))
    return outside


def equilibrate_geostatic_stress(scene, ps, materials, index, free=None, max_iterations=4):
    """Make the particles at rest an equilibrium of the discrete momentum equation, eq. (18)
    (with the momentum correction if the scene has it), with the mirror ghosts, gravity and
    the walls: change the deviator of the free solid particles to the statically admissible
    stress of the discrete equations nearest, in sum V |ds|^2, to the analytic geostatic one
    (sph/static_equilibrium.py). The pressure, density and mass stay.

    Only where the analytic state balances gravity in the continuum, i.e. the particles' only
    free boundary is the ground surface (mirror planes or walls elsewhere): a released face
    or a missing surcharge is mechanics, and the analytic state is kept.

    free (n_real,) bool: the particles whose balance is imposed and whose deviator may change
    (default: those the leap-frog moves, Particles.free, outside the supports, of an elastic
    or MAT_005 material; a fluid keeps its pressure alone). The forces on the others change
    where they pair with free particles: holding them as well over-determines the system
    (measured on the coupled crater scene: the least-squares change then broke the yield
    surface; a coupled scene holds the far field's nodes instead,
    equilibrate_coupled_geostatic_stress). The stress weights must be final.

    The forces are linear in the stress, so one solve leaves round-off; further passes take
    up what the artificial stress (zero in compression) or round-off leave, until the largest
    |dv/dt| of the free particles is under EQUILIBRIUM_TOLERANCE g. The neighbour lists and
    ghosts built here are rebuilt by the run's first step; the rates are reset to zero.
    Returns a GeostaticEquilibrium.
    """
    from sph.kernels import SUPPORT_RATIO
    from sph.static_equilibrium import build_stress_force_operator, solve_stress_correction
    n = ps.n_real
    if free is None:
        free = _solid_free(scene, ps, materials, index)
    free = np.asarray(free, dtype=bool)
    saved_v = ps.v[:n].copy(), ps.v_pred[:n].copy()
    ctx, stages, momentum, corrected, gnorm = _static_model(scene, ps, materials, index)
    force = _static_forces(ctx, stages)

    def largest(f):
        return float(np.abs(f[free] / ps.m[:n, None][free]).max(initial=0.0)) / gnorm
    before = after = largest(force)
    passes = 0
    kept = _free_faces_other_than_the_ground(scene, ps, momentum.kernel,
                                             SUPPORT_RATIO[momentum.kernel])
    while kept is None and passes < max_iterations and after > EQUILIBRIUM_TOLERANCE:
        forward, adjoint = build_stress_force_operator(momentum.kernel, ps,
                                                       _stress_metric(ps, corrected))
        ds, _ = solve_stress_correction(forward, adjoint, -force, ps.m[:n] / ps.rho[:n], free, free)
        ps.s[:n] += ds
        force = _static_forces(ctx, stages)
        after = largest(force)
        passes += 1
    _reset_rates(ps, stages, saved_v)
    return GeostaticEquilibrium(before, after, passes, _outside_yield(ps, materials, index), kept)


def geostatic_far_field_stress(scene, materials, index, material, share=None):
    """fn(points) -> (k, dim, dim): the far field's prestress, the geostatic state of the
    soil it continues (vertical -rho0 g depth, lateral K0 times it; zero without
    [initial_stress]) [Pa].

    share: the far field's share alpha of a transition band (fn(points (k, dim)) -> (k,)),
    or None. With it the vertical stress also carries the particles' weight beyond rho0:
    their density follows their geostatic pressure (geostatic_profile), so a column through
    the near field weighs more, by

        Delta(x) = g int_z^surface (1 - alpha(x, z')) (rho(depth(z')) - rho0) dz'

    ((1 - alpha) their share of the soil, zero beyond the band), and sigma_zz -= Delta.
    A zz stress whose depth derivative is that extra weight is an equilibrium of it
    (div sigma + rho g = 0 holds with the combined density (1 - alpha) rho + alpha rho0),
    and the far field's bottom then carries the whole weight: without it the
    far field's absorbing bottom holds rho0 g H, and the coupled scene's
    nodes start out of balance by 3e-3 of its weight (dr_crater, 250 mm)."""
    dim, ist = scene.dimension, scene.initial_stress
    g = -scene.run.gravity[-1]
    k0 = soil = None
    if ist is not None:
        soil = materials[next(iter(index))]
        k0 = ist.k0 if ist.k0 is not None else default_k0(soil)

    def extra_overburden(x):
        # each point's own midpoint rule (steps of at most an eighth of a spacing) and a
        # density table on a fixed grid: the value at a point does not depend on the others
        # asked with it (a far field's ranks ask for different points)
        dx = scene.sph.spacing
        depth = np.maximum(ist.surface - x[:, -1], 0.0)
        steps = np.maximum(np.ceil(8.0 * depth / dx), 1.0)
        k = np.arange(int(steps.max(initial=1.0)))
        frac = (k[None, :] + 0.5) / steps[:, None]                 # (points, samples)
        used = k[None, :] < steps[:, None]
        d = depth[:, None] * np.where(used, frac, 0.0)
        q = np.repeat(x, k.size, axis=0)
        q[:, -1] = ist.surface - d.ravel()
        table = np.arange(0.0, float(depth.max(initial=0.0)) + dx, dx / 64.0)
        rho = np.interp(d, table, geostatic_profile(soil, k0, g, table)[0])
        excess = np.where(used, (1.0 - share(q).reshape(d.shape)) * (rho - material.density), 0.0)
        return g * depth * excess.sum(axis=1) / steps

    def stress(x):
        out = np.zeros((x.shape[0], dim, dim))
        if ist is None:
            return out
        sv = -material.density * g * (ist.surface - x[:, -1])
        for a in range(dim - 1):
            out[:, a, a] = k0 * sv
        out[:, -1, -1] = sv
        if share is not None:   # on each distinct point once (dolfinx asks per cell)
            points, back = np.unique(x, axis=0, return_inverse=True)
            out[:, -1, -1] -= extra_overburden(points)[np.ravel(back)]
        return out
    return stress
