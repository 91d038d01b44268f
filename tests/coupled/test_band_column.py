"""Transition band in a 2-D column (plane strain, rollers on the sides): an SPH column on top
of a FE column of the same material, overlapping in a band of 6 spacings (docs/coupling.md).

References: (1) patch test -- a uniform stress is an equilibrium of the coupled model,
nothing moves (consistency); (2) d'Alembert -- a one-way P pulse sent from the SPH side
crosses the interface with the analytic transmission coefficient 1 (same material on both
sides) and reflects less than 1% of its energy; (3) conservation of linear momentum and of
energy (no dissipation: artificial viscosity off, free ends), also over repeated crossings.
"""
import numpy as np
import pytest

from coupling.band import BandKinematics
from sph.stages import DensityUpdate, ElasticStress
from tests.helpers import band_column_scene, elastic_box, run_until, simulation

DX = 0.02
WIDTH = 4 * DX
L_FE = 3.0             # FE column x in [0, L_FE]
BAND = 6 * DX          # alpha falls from 1 to 0 over the band
ZONE = 3 * DX          # beyond the kernel support 2.4 dx: alpha = 0 inside, 1 outside
SPH_START = L_FE - 2 * ZONE - BAND   # SPH column x in [SPH_START, L]
L = 5.0
RHO, E, NU = 2000.0, 5.0e7, 0.25


def coupled_column(subcycle=False, fe_safety=0.5):
    """The coupled column, built from its scene as `crater run` builds one: a bar far field
    (rollers on its sides, no dashpots) under the SPH column; subcycle: the far field takes
    substeps of its own stable step (fe_safety times the CFL limit) within the SPH step.
    Returns (simulation, far field, band, far-field material, calibration report)."""
    sim = simulation(band_column_scene(WIDTH, SPH_START, L, L_FE, rollers=["sides"],
                                       subcycle=subcycle, fe_safety=fe_safety, spacing=DX,
                                       density=RHO, youngs=E, poisson=NU))
    band = sim.plan.first(BandKinematics).band
    return sim, sim.far_field, band, sim.far_field.material, sim.band_report


def set_uniaxial_strain(sim, mat, strain):
    """SPH stress, density and sound speed of a uniaxial strain field along x (plane strain;
    pressure from the density, p = -K ln(rho / rho0), as the elastic model has it)."""
    ps = sim.particles
    n = ps.n_real
    K = sim.materials["m"].bulk_modulus
    p = -K * strain
    ps.p[:n] = p
    ps.s[:n] = 0.0
    ps.s[:n, 0, 0] = mat.p_wave_modulus * strain + p
    ps.s[:n, 1, 1] = mat.lame_lambda * strain + p
    ps.s[:n, 2, 2] = mat.lame_lambda * strain + p
    ps.rho[:n] = RHO * np.exp(-strain)
    ps.c[:n] = np.sqrt(mat.p_wave_modulus / ps.rho[:n])


# the far field on the common step, and subcycled on 0.2 of its stable one
# (4 substeps per SPH step)
VARIANTS = pytest.mark.parametrize("subcycle, fe_safety", [(False, 0.5), (True, 0.2)],
                                   ids=["one step", "subcycled"])


@VARIANTS
def test_patch_uniform_stress_is_an_equilibrium(subcycle, fe_safety):
    """Consistency: a uniform compression along the column, the SPH stresses and the FE
    initial stress, is an equilibrium away from the unloaded free ends: band particles, SPH
    particles and FE nodes there stay at rest to round-off. (Without the calibration of the
    band weights the band moved at 4-5% of the wave's particle velocity in five steps.)"""
    sim, ff, band, mat, report = coupled_column(subcycle, fe_safety)
    assert report.imbalance_before > 0.1 and report.imbalance_after < 1e-12, report.lines()
    ps = sim.particles
    n = ps.n_real
    strain = -1e-4
    set_uniaxial_strain(sim, mat, np.full(n, strain))
    ps.rho[:n] = RHO   # the reference configuration with a prestress, as the FE has it
    sigma = np.diag([mat.p_wave_modulus * strain, mat.lame_lambda * strain])
    ff.set_initial_stress(lambda x: np.broadcast_to(sigma, (x.shape[0], 2, 2)))
    # stress update stays out: an equilibrium of the rates is the claim under test
    sim.pre = [st for st in sim.pre if not isinstance(st, (ElasticStress, DensityUpdate))]
    for _ in range(5):
        sim.step()
    # the free ends (x = 0 and x = L) are not loaded: their disturbance has travelled
    # c t ~ 0.02 m, and, in round-off, an explicit stencil's reach (a kernel support per
    # SPH step, an element per FE step); everything farther from them, band included,
    # must be at rest
    v_scale = abs(strain) * mat.p_wave_speed
    away = ps.x[:n, 0] < L - 0.1
    v_sph = np.abs(ps.v[:n][away]).max()
    nodes = np.arange(ff.num_owned_nodes)
    x_fe = ff.positions(nodes)[:, 0]
    v_fe = np.abs(ff.velocities(nodes)[x_fe > 0.1 + 2 * DX * ff.step_count]).max()
    assert v_sph < 1e-10 * v_scale and v_fe < 1e-10 * v_scale, (v_sph / v_scale, v_fe / v_scale)


def one_way_pulse(sim, mat, x0, width, eps0):
    """A compression pulse eps(x) = -eps0 exp(-((x - x0)/width)^2) moving towards -x:
    u = f(x + c t), so v = c eps (d'Alembert)."""
    ps = sim.particles
    n = ps.n_real
    eps = -eps0 * np.exp(-((ps.x[:n, 0] - x0) / width) ** 2)
    set_uniaxial_strain(sim, mat, eps)
    ps.v[:n, 0] = mat.p_wave_speed * eps


@VARIANTS
def test_p_pulse_crosses_with_analytic_transmission_and_little_reflection(subcycle, fe_safety):
    """d'Alembert: a one-way pulse of about 40 spacings from the SPH side into the FE side,
    same material: transmitted amplitude at an FE receiver within 5% of the incident one
    (transmission coefficient 1), reflected energy below 1% of the incident; linear momentum
    of particles plus nodes conserved to 1e-12 relative (no external force along x)."""
    sim, ff, band, mat, _ = coupled_column(subcycle, fe_safety)
    ps = sim.particles
    n = ps.n_real
    x0, width, eps0 = 4.0, 0.2, 1e-4
    one_way_pulse(sim, mat, x0, width, eps0)
    c = mat.p_wave_speed
    free = ps.free[:n].astype(bool)

    def free_kinetic():
        return 0.5 * np.sum(ps.m[:n][free] * np.sum(ps.v[:n][free] ** 2, axis=1))
    incident = free_kinetic()   # half of the incident energy (a one-way wave: KE = SE)
    nodes = np.arange(ff.num_owned_nodes)
    receiver = nodes[np.abs(ff.positions(nodes)[:, 0] - 1.6) < 1e-9]
    assert receiver.size >= 2
    p0 = sim.record()["momentum_x"]
    scale = np.sum(ps.m[:n][free] * np.abs(ps.v[:n][free, 0]))
    peak = 0.0
    while sim.ctx.time < (x0 - 1.0) / c:
        sim.step()
        peak = max(peak, -float(ff.velocities(receiver)[:, 0].mean()))
    transmitted = peak / (c * eps0)
    reflected = free_kinetic() / incident   # what is left on the SPH side moves back
    p1 = sim.record()["momentum_x"]
    assert abs(transmitted - 1.0) < 0.05, transmitted
    assert reflected < 0.01, reflected
    assert abs(p1 - p0) < 1e-12 * scale, (p1 - p0) / scale


def crossings_energy(n_crossings, subcycle=False, fe_safety=0.5):
    """Largest rise of the total energy over its initial value, relative to it, while a
    velocity pulse (two halves, both ends free, no dissipation) crosses the interface
    n_crossings times in all."""
    sim, ff, band, mat, _ = coupled_column(subcycle, fe_safety)
    ps = sim.particles
    n = ps.n_real
    x_start = 4.0
    ps.v[:n, 0] = -1e-2 * np.exp(-((ps.x[:n, 0] - x_start) / 0.2) ** 2)
    c = mat.p_wave_speed
    # the halves cross at x ~ 2.9 after travelling 1.1 m (the -x half) and 2 (5 - 4) + 1.1 m
    # (the +x half, reflected at the free end); then every 2 x 5 m each
    times = sorted([(1.1 + 10.0 * k) / c for k in range(n_crossings)]
                   + [(3.1 + 10.0 * k) / c for k in range(n_crossings)])[:n_crossings]
    e0 = sim.record()["total_energy"]
    rise = 0.0
    while sim.ctx.time < times[-1] + 0.5 / c:
        sim.step()
        if sim.ctx.step % 10 == 0:
            rise = max(rise, sim.record()["total_energy"] - e0)
    return rise / e0


@VARIANTS
def test_pulse_crossing_twice_creates_no_energy(subcycle, fe_safety):
    """Energy conservation (fast version of the ten crossings): total energy never above
    its initial value by more than 0.5%."""
    assert crossings_energy(2, subcycle, fe_safety) < 0.005


@pytest.mark.long
@VARIANTS
def test_pulse_crossing_ten_times_creates_no_energy(subcycle, fe_safety):
    """Energy conservation over ten crossings of the interface (the issue's test): total
    energy never above its initial value by more than 0.5%."""
    assert crossings_energy(10, subcycle, fe_safety) < 0.005


def receiver_history(sim, displacement, t_end):
    """(time, displacement along x) of a receiver after each step while sim runs to t_end."""
    return np.array(run_until(sim, t_end, probe=lambda s: (s.ctx.time, displacement())))


def test_coupled_column_matches_the_all_sph_column_at_a_far_receiver():
    """The same column all-SPH and coupled (SPH on top of the FE from x = 2.28 m up), the same
    one-way pulse (about 30 spacings at half height) sent down from x = 4 m: the displacement
    history at a receiver 1.6 m from the bottom, in the FE part of the coupled column, agrees
    with the all-SPH column's within 5% of its peak (the issue's comparison). Both are also
    held to d'Alembert's u(t) = -eps0 w sqrt(pi) (1 + erf((x + c t - x0) / w)) / 2: the
    all-SPH one within 5% (its lattice carries stress as 0.99 sigma, so its wave is slow),
    the coupled one within 2%."""
    from math import erf

    from fem.material import ElasticMaterial
    mat = ElasticMaterial.from_young(RHO, E, NU)
    c = mat.p_wave_speed
    x0, width, eps0, x_rec = 4.0, 0.4, 1e-4, 1.6
    t_end = (x0 - x_rec + 3 * width) / c

    def dalembert(t):
        s = (x_rec + c * t - x0) / width
        return -eps0 * width * np.sqrt(np.pi) * 0.5 * (1.0 + np.vectorize(erf)(s))

    sph = simulation(elastic_box([0.0, 0.0], [L, WIDTH], DX, RHO, E, NU,
                                 [{"kind": "symmetry", "point": [0.0, 0.0], "normal": [0.0, 1.0]},
                                  {"kind": "symmetry", "point": [0.0, WIDTH],
                                   "normal": [0.0, -1.0]}],
                                 neighbour_skin=0.0,
                                 artificial_viscosity={"alpha": 0.0, "beta": 0.0}))
    one_way_pulse(sph, mat, x0, width, eps0)
    ps = sph.particles
    n = ps.n_real
    near = np.flatnonzero(np.abs(ps.x[:n, 0] - x_rec) < 0.6 * DX)   # the two rows at x_rec
    x_ref = ps.x[near, 0].copy()
    u_sph = receiver_history(sph, lambda: float(np.mean(ps.x[near, 0] - x_ref)), t_end)

    sim, ff, band, _, _ = coupled_column()
    one_way_pulse(sim, mat, x0, width, eps0)
    nodes = np.arange(ff.num_owned_nodes)
    receiver = nodes[np.abs(ff.positions(nodes)[:, 0] - x_rec) < 1e-9]
    assert receiver.size >= 2
    u_cpl = receiver_history(sim, lambda: float(ff.displacements(receiver)[:, 0].mean()), t_end)

    peak = eps0 * width * np.sqrt(np.pi)
    t = np.linspace(0.0, min(u_sph[-1, 0], u_cpl[-1, 0]), 400)
    a, b = (np.interp(t, u[:, 0], u[:, 1]) for u in (u_sph, u_cpl))
    assert np.abs(a - dalembert(t)).max() < 0.05 * peak, np.abs(a - dalembert(t)).max() / peak
    assert np.abs(b - dalembert(t)).max() < 0.02 * peak, np.abs(b - dalembert(t)).max() / peak
    assert np.abs(a - b).max() < 0.05 * peak, np.abs(a - b).max() / peak
