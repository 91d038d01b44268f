"""The coupled geostatic start is an equilibrium of the discrete equations (issue 12, part 4;
coupling/coupled_geostatic.py, docs/coupling.md section 3, "The coupled geostatic start").

Reference: equilibrium at rest, zero acceleration. The start solves for the particles'
deviators and the far field's cell stresses until the largest acceleration of the free
particles and of the far field's moving nodes is below coupled_geostatic.TOLERANCE (1e-8 g).
A residual acceleration a moves a point by at most a t in a time t (more only if something
else drives it), so in a window t at rest no speed may exceed TOLERANCE g t; the analytic
state moved the particles at up to 8.8 mm/s (250 mm) and 7.3 mm/s (150 mm) before the
pounder's contact. The band's uniform-stress calibration is unchanged and checked as before.
"""
import copy

import numpy as np
import pytest

from coupling import coupled_geostatic
from coupling.band import BandKinematics
from coupling.build import build_simulation
from coupling.coupled_geostatic import fe_cell_stress_matrix, symmetric_basis
from coupling.scene import load_scene
from tests.helpers import run_until, simulation

G = 9.81
#: the pounder starts 2 m above the ground (at 7 m/s on contact: 0.4 s later)
AT_REST = ["impactor.gap=2000", "run.field_output=false"]


def _peak_speeds_at_rest(sim, t_end):
    """(particles, far-field nodes with at least half a particle's mass): the largest speed
    [m/s] over the run to t_end. Nodes lighter than that carry next to no soil (a particle
    lends them a few per cent of its mass) and are left out."""
    ps, ff = sim.particles, sim.far_field
    n = ps.n_real
    heavy = ff.ops.m_node > 0.5 * float(np.median(ps.m[:n]))
    peak = np.zeros(2)

    def probe(s):
        v = np.linalg.norm(ff.v.x.array[:ff.ops.n_owned_dofs].reshape(-1, ff.dim), axis=1)
        peak[:] = np.maximum(peak, (np.linalg.norm(ps.v[:n], axis=1).max(), v[heavy].max()))
    run_until(sim, t_end, probe)
    return peak


def _check_crater_scene_at_rest(spacing, t_end):
    sim = build_simulation(load_scene("scenes/dr_crater.toml",
                                      [f"sph.spacing={spacing}", f"run.end_time={t_end}"] + AT_REST))
    report = sim.plan.first(BandKinematics).band.geostatic
    # the start: from the analytic state's imbalance to the solver's tolerance
    assert report.particles_before > 0.01 and report.nodes_before > 0.1, report
    assert report.after < coupled_geostatic.TOLERANCE, report
    assert report.outside_yield == 0, report
    assert sim.band_report.imbalance_after < 1e-7   # the uniform-stress calibration, as before
    particles, nodes = _peak_speeds_at_rest(sim, t_end)
    bound = coupled_geostatic.TOLERANCE * G * t_end
    assert particles < bound, (particles, bound)
    assert nodes < bound, (nodes, bound)
    return particles, nodes


def test_crater_scene_starts_at_rest_250mm(scene_path):
    """dr_crater at 250 mm, 0.05 s before the pounder's contact: every particle and every
    node that carries soil below TOLERANCE g x 0.05 s = 4.9e-9 m/s (measured: 1e-10 m/s;
    the analytic start reached 8.8 mm/s)."""
    _check_crater_scene_at_rest(250, 0.05)


@pytest.mark.long
def test_crater_scene_starts_at_rest_150mm(scene_path):
    """The shipped 150 mm, 0.1 s: below TOLERANCE g x 0.1 s = 9.8e-9 m/s (measured: 6e-11
    m/s; the analytic start reached 7.3 mm/s)."""
    _check_crater_scene_at_rest(150, 0.1)


def test_section_starts_at_rest():
    """The 2-D section of tests/coupled/test_coupled_section.py (plane strain, its band
    calibrated by bounded least squares): the start reaches the tolerance there too, with
    no MAT_005 particle beyond its yield surface."""
    from tests.coupled.test_coupled_section import SECTION
    sim = simulation(copy.deepcopy(SECTION))
    report = sim.plan.first(BandKinematics).band.geostatic
    assert report.before > 1.0 and report.after < coupled_geostatic.TOLERANCE, report
    assert report.outside_yield == 0, report
    particles, nodes = _peak_speeds_at_rest(sim, 0.05)
    assert max(particles, nodes) < coupled_geostatic.TOLERANCE * G * 0.05


def test_jacobian_reproduces_the_pair_sums():
    """The explicit system's particle part against its definition: J x equals the forces of
    eq. (18) (sph.static_equilibrium.compute_stress_forces, ghosts included) for the stress
    change x, to round-off."""
    from coupling.far_field import far_field_mesh
    from sph.static_equilibrium import DEVIATORIC_BASIS_TENSORS, build_stress_force_operator
    from tests.coupled.test_coupled_section import SECTION
    sim = simulation(copy.deepcopy(SECTION))
    band = sim.plan.first(BandKinematics).band
    st = coupled_geostatic.CoupledStatics(sim.scene, sim.particles, sim.materials, sim.index,
                                          band, far_field_mesh(sim.scene), None,
                                          np.array(sim.scene.run.gravity))
    ps = sim.particles
    J = st.particle_jacobian()
    x = np.random.default_rng(3).standard_normal(J.shape[1])
    forward, _ = build_stress_force_operator(st.momentum.kernel, ps,
                                             coupled_geostatic._stress_metric(ps, st.corrected))
    scale = st.particle_scale()
    ds = np.einsum("ku,uab->kab", x.reshape(st.n, 5) * scale[:, None], DEVIATORIC_BASIS_TENSORS)
    expected = forward(ds).ravel()
    assert np.abs(J @ x - expected).max() < 1e-12 * np.abs(expected).max()
    st.finish()


def test_cell_stress_matrix_is_the_prestress_force():
    """fe_cell_stress_matrix against fem.initial_state.set_initial_stress: the constant force
    of a DG0 prestress (no gravity, the absorbing traction included) is A tau, to round-off,
    on a 2-D mesh with an absorbing boundary."""
    from scipy.spatial import cKDTree

    from coupling.far_field import far_field_material, far_field_mesh, far_field_options
    from coupling.materials import resolve_materials
    from coupling.scene import validate_scene
    from fem import FarField
    from tests.coupled.test_coupled_section import SECTION
    scene = validate_scene(copy.deepcopy(SECTION))
    mesh = far_field_mesh(scene)
    ff = FarField(mesh, far_field_material(scene, resolve_materials(scene)), far_field_options(scene))
    assert ff.options.absorbing
    k = symmetric_basis(2).shape[0]
    coef = np.random.default_rng(5).standard_normal(mesh.cells.shape[0] * k)
    tau = np.einsum("cu,uab->cab", coef.reshape(-1, k), symmetric_basis(2))
    centres = cKDTree(mesh.points[mesh.cells].mean(axis=1))
    ff.set_initial_stress(lambda x: np.zeros((x.shape[0], 2, 2)), None,
                          cell_stress=lambda q: tau[centres.query(q)[1]])
    traction = np.concatenate([mesh.facet_groups[g] for g in ff.options.absorbing])
    A = fe_cell_stress_matrix(mesh.points, mesh.cells, np.ones(mesh.cells.shape[0]), traction)
    expected = (A @ coef).reshape(-1, 2)
    got = np.zeros_like(expected)
    got[ff.global_ids] = ff._f_const.reshape(-1, 2)
    assert np.abs(got - expected).max() < 1e-9 * np.abs(expected).max()
