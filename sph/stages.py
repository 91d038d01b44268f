"""The SPH stages: each does one physical thing to the particles, once per step.

The stage machinery (Stage, StepContext, the phases, the field registry) is core's
(core/stages.py, core/fields.py); the effects of coupling/effects.py choose which of
these stages a scene gets. See sph/integrate.py for the time-centring of each phase.
"""
from dataclasses import dataclass

import numba
import numpy as np

from core.elasticity import p_wave_modulus
from core.stages import Stage

from . import boundaries, integrate, neighbours, rates, stress


# ---------------------------------------------------------------- neighbours
@dataclass
class VerletSkin(Stage):
    """Keep the neighbour list (and the ghost set) while it is still complete.

    The list holds the pairs within kappa (h_i + h_j)/2 + skin; it stays complete while
    twice the largest displacement since it was built plus kappa times the largest change
    of h stays below the skin. Without this stage the list is rebuilt every step.
    """
    skin: float            # [m]
    support_ratio: float
    phase = "neighbours"
    own_rows_only = True
    reads = ("x", "h")
    writes = ("rebuild",)

    def describe(self):
        return f"VerletSkin: neighbour list kept while displacements stay within {self.skin:g} m"

    def __call__(self, ctx):
        ps = ctx.particles
        n = ps.n_real
        built = ps.extra.get("x_at_build")
        if built is not None:
            moved = integrate.max_displacement(ps.x[:n], built, ps.h[:n], ps.extra["h_at_build"],
                                               self.support_ratio)
            ctx.rebuild_neighbours = moved >= self.skin
        else:
            ctx.rebuild_neighbours = True
        if ctx.rebuild_neighbours:
            ps.extra["x_at_build"] = ps.x[:n].copy()
            ps.extra["h_at_build"] = ps.h[:n].copy()
            ctx.stats["neighbour_builds"] = ctx.stats.get("neighbour_builds", 0) + 1


@dataclass
class MirrorGhosts(Stage):
    """Ghost particles mirrored across symmetry planes and no-slip walls (section 3.3)."""
    plane_point: np.ndarray
    plane_normal: np.ndarray
    plane_kind: np.ndarray
    support_ratio: float
    skin: float = 0.0
    phase = "neighbours"
    reads = ("x", "h", "v", "rho", "p", "s", "c")
    writes = ("ghosts",)

    def describe(self):
        kinds = ["slip" if k == boundaries.SLIP else "no-slip" for k in self.plane_kind]
        return f"MirrorGhosts: {len(kinds)} planes ({', '.join(kinds)})"

    def __call__(self, ctx):
        ps = ctx.particles
        n_src = ps.n_sources   # the real particles and, under MPI, the halo
        if not ctx.rebuild_neighbours:
            boundaries.move_mirror_ghosts(n_src, ps.n_ghost, ps.ghost_source,
                                          ps.ghost_reflection, ps.ghost_offset, ps.x[: ps.n_total])
            refresh_ghosts(ps, ctx.gravity)
            return
        reach = self.support_ratio * ctx.ranks.max(float(ps.h[:n_src].max(initial=0.0))) + self.skin
        while True:
            cap_g = ps.capacity - n_src
            if ps.ghost_source.shape[0] < cap_g:
                ps.ghost_source = np.zeros(cap_g, dtype=np.int64)
                ps.ghost_reflection = np.zeros((cap_g, 3, 3))
                ps.ghost_offset = np.zeros((cap_g, 3))
                ps.ghost_velocity_map = np.zeros((cap_g, 3, 3))
                ps.ghost_stress_map = np.zeros((cap_g, 3, 3))
            count = boundaries.build_mirror_ghosts(
                n_src, reach, self.plane_point, self.plane_normal, self.plane_kind,
                ps.x, ps.ghost_source, ps.ghost_reflection, ps.ghost_offset, ps.ghost_velocity_map,
                ps.ghost_stress_map)
            if count >= 0:
                break
            ps.ensure_capacity(n_src + int(1.2 * -count) + 16)
        ps.n_ghost = count
        refresh_ghosts(ps, ctx.gravity)


def refresh_ghosts(ps, gravity=None):
    """Copy the current fields of the sources into their ghosts; gravity (3,) [m/s^2], None
    for none, gives their pressure its hydrostatic lift (sph/boundaries.py)."""
    if ps.n_ghost == 0:
        return
    n = ps.n_total
    g = np.zeros(3) if gravity is None else gravity
    boundaries.refresh_mirror_ghosts(
        ps.n_sources, ps.n_ghost, ps.ghost_source, ps.ghost_stress_map, ps.ghost_velocity_map,
        ps.x[:n], g, ps.v[:n], ps.m[:n], ps.rho[:n], ps.h[:n], ps.p[:n], ps.s[:n], ps.c[:n],
        ps.stress_weight[:n])


@dataclass
class NeighbourSearch(Stage):
    """Cell-linked-list neighbour search (sph/neighbours.py), every step or, with a
    VerletSkin, when the list would no longer be complete."""
    support_ratio: float
    skin: float = 0.0
    phase = "neighbours"
    reads = ("x", "h")
    writes = ("neighbours",)

    def __call__(self, ctx):
        if not ctx.rebuild_neighbours:
            return
        ps = ctx.particles
        n = ps.n_total
        ps.nbr_start, ps.nbr_index = neighbours.build_neighbour_list(
            ps.x[:n], ps.h[:n] + self.skin / self.support_ratio, ps.n_real,
            self.support_ratio)
        ps.nbr_upper = neighbours.order_rows_upper_first(ps.nbr_start, ps.nbr_index, ps.n_real)


# ---------------------------------------------------------------- state
def sweep_buffer(ps):
    """The pair sweeps' work space (chunks - 1, n_real, 9), shared by both sweeps (see
    sph/rates.py); the number of chunks follows numba's thread count, at least 2."""
    chunks = rates.sweep_chunks(numba.get_num_threads())
    buf = ps.extra.get("sweep_chunks")
    if buf is None or buf.shape[0] != chunks - 1:
        buf = ps.extra["sweep_chunks"] = np.zeros((chunks - 1, ps.n_real, 9))
        ps.scratch_names.add("sweep_chunks")
    return buf


@dataclass
class VelocityGradient(Stage):
    """Velocity gradient and continuity rate, eq. (9)."""
    kernel: int
    phase = "state"
    reads = ("x", "v", "m", "rho", "h", "neighbours")
    writes = ("velocity_gradient", "drho_dt")

    def __call__(self, ctx):
        ps = ctx.particles
        n = ps.n_total
        # V = m / rho shares its work array with MomentumAndEnergy's w sigma / rho^2: each
        # is computed right before its own sweep
        volume = ps.scratch("sweep_factors", (6,)).reshape(-1)[: ps.capacity]
        rates.compute_particle_volume(n, ps.m, ps.rho, volume)
        rates.compute_velocity_gradient_and_density_rate(
            self.kernel, ps.x[:n], ps.v[:n], volume[:n], ps.rho[:n], ps.h[:n], ps.nbr_start,
            ps.nbr_index, ps.nbr_upper, ps.n_real, sweep_buffer(ps), ps.velocity_gradient,
            ps.drho_dt)


@dataclass
class KernelGradientCorrection(Stage):
    """L <- L B^-1 (Bonet & Lok 1999): linear velocity fields differentiated exactly."""
    kernel: int
    phase = "state"
    reads = ("x", "m", "rho", "h", "neighbours", "velocity_gradient")
    writes = ("velocity_gradient", "shape_matrix")

    def __call__(self, ctx):
        ps = ctx.particles
        n = ps.n_total
        # every step's B (rows of the real particles; the halo's come with a HaloRefresh
        # where the corrected momentum reads them)
        shape = ps.scratch("shape_matrix", (3, 3))
        rates.compute_shape_matrix(self.kernel, ps.x[:n], ps.m[:n], ps.rho[:n], ps.h[:n],
                                   ps.nbr_start, ps.nbr_index, ps.n_real, shape)
        rates.apply_kernel_gradient_correction(ps.dim, shape, ps.velocity_gradient)


@dataclass
class DensityUpdate(Stage):
    """rho_n = rho_{n-1} + dt_{n-1} drho/dt, continuity eq. (9)."""
    phase = "state"
    own_rows_only = True
    reads = ("drho_dt", "rho")
    writes = ("rho",)

    def __call__(self, ctx):
        ps = ctx.particles
        integrate.update_density(ps.n_real, ctx.dt_prev, ps.drho_dt, ps.rho)


@dataclass
class VariableSmoothingLength(Stage):
    """h = h0 (rho0/rho)^(1/d) within [h_min, h_max] h0."""
    h_min: float
    h_max: float
    phase = "state"
    own_rows_only = True
    reads = ("rho",)
    writes = ("h",)

    def describe(self):
        return f"VariableSmoothingLength: h0 (rho0/rho)^(1/d) in [{self.h_min}, {self.h_max}] h0"

    def __call__(self, ctx):
        ps = ctx.particles
        integrate.update_smoothing_length(ps.n_real, ps.dim, ps.rho, ps.rho0, ps.h0,
                                          self.h_min, self.h_max, ps.h)


@dataclass
class ElasticStress(Stage):
    """Hypoelastic solid with the Jaumann rate, p = K ln(rho/rho0) (sph/stress.py)."""
    material: str
    index: np.ndarray
    reference_density: float
    shear_modulus: float
    bulk_modulus: float
    phase = "state"
    own_rows_only = True
    reads = ("velocity_gradient", "rho")
    writes = ("p", "s", "c")

    def describe(self):
        return f"ElasticStress[{self.material}]: {self.index.size} particles"

    def __call__(self, ctx):
        ps = ctx.particles
        stress.update_stress_elastic(self.index, ctx.dt_prev, ps.velocity_gradient, ps.rho,
                                     self.reference_density, self.shear_modulus,
                                     self.bulk_modulus, ps.s, ps.p)
        integrate.compute_sound_speed(self.index, p_wave_modulus(self.bulk_modulus,
                                                                 self.shear_modulus), ps.rho, ps.c)


@dataclass
class RefreshGhosts(Stage):
    """Ghosts take their sources' new density, stress and sound speed."""
    phase = "state"
    reads = ("ghosts", "rho", "p", "s", "c", "h")
    writes = ("ghost_fields",)

    def __call__(self, ctx):
        refresh_ghosts(ctx.particles, ctx.gravity)


# ---------------------------------------------------------------- timestep
@dataclass
class CflTimeStep(Stage):
    """dt <= C_cfl h / (c + s), paper eq. (19)."""
    cfl: float
    phase = "timestep"
    own_rows_only = True
    reads = ("h", "c", "v")
    writes = ("dt",)

    def __call__(self, ctx):
        ps = ctx.particles
        # the largest speed is every rank's (the loop takes the smallest step of them all)
        smax = ctx.ranks.max(integrate.largest_speed(ps.n_real, ps.v))
        ctx.dt_limits["sph_cfl"] = integrate.cfl_time_step(ps.n_real, ps.h, ps.c, smax, self.cfl)


# ---------------------------------------------------------------- rates
@dataclass
class PredictVelocity(Stage):
    """v_n ~ v_{n-1/2} + dt_k/2 a_{n-1}: the velocity at t_n that the rates use."""
    phase = "rates"
    own_rows_only = True
    reads = ("v", "dv_dt@previous", "dt")
    writes = ("v_pred",)

    def __call__(self, ctx):
        ps = ctx.particles
        integrate.predict_velocity(ps.n_real, 0.5 * ctx.dt_kick, ps.v, ps.dv_dt, ps.v_pred)
        if ps.n_ghost:
            boundaries.mirror_vector_to_ghosts(ps.n_sources, ps.n_ghost, ps.ghost_source,
                                               ps.ghost_velocity_map, ps.v_pred[: ps.n_total])


@dataclass
class MomentumAndEnergy(Stage):
    """Momentum with artificial viscosity, eq. (18), and energy, eq. (11); overwrites."""
    kernel: int
    alpha: float
    beta: float
    eps0: float
    phase = "rates"
    reads = ("x", "v_pred", "m", "rho", "p", "s", "h", "c", "neighbours")
    writes = ("dv_dt", "dv_dt_external", "dv_dt_mirror", "mirror_power", "de_dt")

    def describe(self):
        return (f"MomentumAndEnergy: eq. (18) + (11), artificial viscosity alpha={self.alpha}, "
                f"beta={self.beta}, eps0={self.eps0}")

    def __call__(self, ctx):
        ps = ctx.particles
        n = ps.n_total
        stress_over_rho2 = ps.scratch("sweep_factors", (6,))
        rates.compute_stress_over_density_squared(n, ps.p, ps.s, ps.rho, ps.stress_weight,
                                                  stress_over_rho2)
        rates.compute_momentum_and_energy_rates(
            self.kernel, ps.x[:n], ps.v_pred[:n], ps.m[:n], ps.rho[:n], stress_over_rho2[:n],
            ps.h[:n], ps.c[:n], ps.stress_weight[:n], ps.nbr_start, ps.nbr_index, ps.nbr_upper,
            ps.n_real, self.alpha, self.beta, self.eps0, sweep_buffer(ps), ps.dv_dt,
            ps.dv_dt_mirror, ps.mirror_power, ps.de_dt, ps.n_sources)
        ps.dv_dt_external[:] = 0.0


@dataclass
class Gravity(Stage):
    """Body force g [m/s^2] (its work is the change of potential energy)."""
    g: np.ndarray
    phase = "rates"
    own_rows_only = True
    reads = ("dv_dt",)
    writes = ("dv_dt",)

    def describe(self):
        return f"Gravity: g = {list(self.g)} m/s^2"

    def __call__(self, ctx):
        ps = ctx.particles
        integrate.add_body_acceleration(ps.n_real, self.g, ps.dv_dt)


@dataclass
class LennardJonesWalls(Stage):
    """Repulsive walls, a = D [(r0/r)^p1 - (r0/r)^p2]/r (Monaghan 1994)."""
    plane_point: np.ndarray
    plane_normal: np.ndarray
    r0: float
    strength: float
    p1: float = 12.0
    p2: float = 4.0
    phase = "rates"
    own_rows_only = True
    reads = ("x", "dv_dt")
    writes = ("dv_dt", "dv_dt_external")

    def describe(self):
        return (f"LennardJonesWalls: {len(self.plane_point)} walls, r0={self.r0:g} m, "
                f"D={self.strength:g} m^2/s^2")

    def __call__(self, ctx):
        ps = ctx.particles
        boundaries.add_lennard_jones_wall_acceleration(
            ps.x, ps.n_real, self.plane_point, self.plane_normal, self.r0, self.strength,
            self.p1, self.p2, ps.dv_dt, ps.dv_dt_external)


# ---------------------------------------------------------------- integrate
@dataclass
class LeapFrog(Stage):
    """Kick and drift, sph/integrate.py; the external impulse and work are recorded."""
    phase = "integrate"
    own_rows_only = True
    reads = ("dv_dt", "dv_dt_external", "dv_dt_mirror", "mirror_power", "de_dt", "dt")
    writes = ("v", "x", "e")

    def __call__(self, ctx):
        ps = ctx.particles
        impulse, work = integrate.kick_drift(ps.n_real, ctx.dt_kick, ctx.dt, ps.dv_dt,
                                             ps.dv_dt_external, ps.dv_dt_mirror, ps.mirror_power,
                                             ps.m, ps.de_dt, ps.v, ps.x, ps.e)
        # under MPI the impulse and work of every rank's particles (core.stages.OneRank)
        both = ctx.ranks.sum(np.append(impulse, work))
        ctx.impulse_external += both[:3]
        ctx.work_external += both[3]


@dataclass
class PrescribedVelocity(Stage):
    """A support: the particles `index` move at `velocity` (a clamp when zero); runs last
    in the rates phase, replacing their acceleration by the support's."""
    index: np.ndarray
    velocity: np.ndarray
    phase = "rates"
    own_rows_only = True
    reads = ("v", "dv_dt", "dt")
    writes = ("dv_dt", "dv_dt_external")

    def describe(self):
        return f"PrescribedVelocity: {self.index.size} particles at {list(self.velocity)} m/s"

    def __call__(self, ctx):
        ps = ctx.particles
        integrate.apply_prescribed_velocity(self.index, self.velocity, ctx.dt_kick, ps.v,
                                            ps.dv_dt, ps.dv_dt_external)


@dataclass
class TaitPressure(Stage):
    """Weakly compressible fluid, p = B ((rho/rho0)^gamma - 1) (sph/stress.py)."""
    material: str
    index: np.ndarray
    reference_density: float
    sound_speed: float
    exponent: float
    phase = "state"
    own_rows_only = True
    reads = ("rho",)
    writes = ("p", "s", "c")

    def describe(self):
        return f"TaitPressure[{self.material}]: {self.index.size} particles"

    def __call__(self, ctx):
        ps = ctx.particles
        stress.update_pressure_tait(self.index, ps.rho, self.reference_density,
                                    self.sound_speed, self.exponent, ps.s, ps.p, ps.c)


@dataclass
class SoilAndFoamStress(Stage):
    """LS-DYNA MAT_005 soil and foam (sph/soil_and_foam.py), paper eq. (19)-(20).

    material: a record with name, density (rho0), shear_modulus, unloading_bulk_modulus,
    p_wave_modulus, a0, a1, a2, tensile_cutoff, curve_volumetric_strain, curve_pressure
    (SI)."""
    material: object
    index: np.ndarray
    phase = "state"
    own_rows_only = True
    reads = ("velocity_gradient", "rho")
    writes = ("p", "s", "c")

    def describe(self):
        m = self.material
        return (f"SoilAndFoamStress[{m.name}]: {self.index.size} particles, "
                f"J2 <= {m.a0:g} + {m.a1:g} p + {m.a2:g} p^2")

    def __call__(self, ctx):
        from .soil_and_foam import update_stress_soil_and_foam
        ps, m = ctx.particles, self.material
        eps_max = ps.require("max_volumetric_strain")
        update_stress_soil_and_foam(self.index, ctx.dt_prev, ps.velocity_gradient, ps.rho,
                                    m.density, m.shear_modulus, m.unloading_bulk_modulus,
                                    m.a0, m.a1, m.a2, m.tensile_cutoff,
                                    m.curve_volumetric_strain, m.curve_pressure, ps.s, ps.p,
                                    eps_max)
        integrate.compute_sound_speed(self.index, m.p_wave_modulus, ps.rho, ps.c)
