"""The geostatic start is an equilibrium of the discrete equations (issue 12, part 4).

Reference: a conservation statement, not a fitted number. A soil column between mirror
planes, started in the geostatic state, is a static equilibrium of the continuum; the start
(coupling/geostatic.py, sph/static_equilibrium.py) makes it one of the discrete momentum
equation, eq. (18), as well, so the exact value of every particle's acceleration at rest is
zero and the particles must stay where they are. What is left is round-off: the stress
terms of a particle at 2 m depth are about 40 g each and cancel to ~1e-16 of that.
Tolerances are therefore round-off bounds with a margin of 100-1000x over what was measured
(docs/sph.md, section 3), far below what the issue asks (a PPV noise floor well under
0.01 mm/s, from 1.2 mm/s).

The default run takes a few seconds; the 20,000-step column is marked `long`.
"""
import numpy as np
import pytest

from coupling.build import build_simulation
from coupling.geostatic import EQUILIBRIUM_TOLERANCE, equilibrate_geostatic_stress
from coupling.scene import load_scene
from sph import kernels
from sph.stages import refresh_ghosts
from sph.static_equilibrium import build_stress_force_operator, compute_stress_metric
from sph.stress_weights import lattice_traction_factor

G = 9.81
#: round-off bound on the first-step |dv/dt| / g (measured 3.4e-13 in 2-D, 2e-13 in 3-D)
ROUND_OFF_ACCELERATION = 1e-10
#: round-off bound on any particle speed at rest [m/s] (measured 1.1e-15 over 20,000 steps)
ROUND_OFF_SPEED = 1e-12


def column(scene_path, *overrides):
    return build_simulation(load_scene(scene_path("soil_column"), overrides=list(overrides)))


def column_3d(spacing=0.05):
    """A 3-D MAT_005 column, 0.2 x 0.2 x 0.5 m, between four mirror walls on a mirror floor."""
    from coupling.scene import validate_scene
    soil = {"model": "soil_and_foam", "density": 2350.0, "shear_modulus": 34.474e6,
            "unloading_bulk_modulus": 15.024e6, "a0": 0.0, "a1": 0.0, "a2": 0.602,
            "tensile_cutoff": 0.0, "volumetric_strain": [0.0, 0.01, 0.02, 0.04, 0.06, 0.08, 0.10],
            "pressure": [0.0, 0.05e6, 0.12e6, 0.30e6, 0.52e6, 0.78e6, 1.08e6]}
    planes = [([0.0, 0.0, 0.0], [1.0, 0.0, 0.0]), ([0.2, 0.0, 0.0], [-1.0, 0.0, 0.0]),
              ([0.0, 0.0, 0.0], [0.0, 1.0, 0.0]), ([0.0, 0.2, 0.0], [0.0, -1.0, 0.0]),
              ([0.0, 0.0, 0.0], [0.0, 0.0, 1.0])]
    raw = {"dimension": 3, "run": {"end_time": 1.0, "cfl": 0.3, "gravity": [0.0, 0.0, -G]},
           "sph": {"spacing": spacing, "smoothing_ratio": 1.2}, "materials": {"soil": soil},
           "bodies": [{"material": "soil", "shape": "box", "min": [0.0, 0.0, 0.0],
                       "max": [0.2, 0.2, 0.5]}],
           "initial_stress": {"kind": "geostatic", "surface": 0.5},
           "boundaries": [{"kind": "symmetry", "point": p, "normal": q} for p, q in planes]}
    return build_simulation(validate_scene(raw))


def first_step_acceleration(sim):
    """|dv/dt| / g of every real particle in the first step (v = 0: the forces at rest)."""
    sim.step()
    ps = sim.particles
    return np.linalg.norm(ps.dv_dt[: ps.n_real], axis=1) / G


@pytest.mark.parametrize("overrides", [(), ("sph.kernel_correction=true",
                                            "sph.momentum_correction=true")],
                         ids=["eq18", "corrected"])
def test_column_starts_at_rest_in_every_row(scene_path, overrides):
    """scenes/soil_column.toml (2-D, 400 particles): before, the bottom row started at
    -0.53 g, the surface rows at -3.8% and +1.9% g, the interior at -0.92% g (the lattice
    carries b = 0.9908 of a stress); with the momentum correction the surface rows at +25%
    and -19% g. Now every particle's first-step acceleration is round-off, and over 300
    steps no particle moves faster than round-off."""
    sim = column(scene_path, *overrides)
    assert np.all(first_step_acceleration(sim) < ROUND_OFF_ACCELERATION)
    ps = sim.particles
    y0 = ps.x[: ps.n_real].copy()
    peak = 0.0
    for _ in range(300):
        sim.step()
        peak = max(peak, float(np.abs(ps.v[: ps.n_real]).max()))
    assert peak < ROUND_OFF_SPEED, peak
    assert np.abs(ps.x[: ps.n_real] - y0).max() < 1e-12


def test_3d_column_starts_at_rest():
    """The same in 3-D (160 particles; before: -1.8% g inside, b = 0.982, -3.9% g at the
    surface)."""
    sim = column_3d()
    assert np.all(first_step_acceleration(sim) < ROUND_OFF_ACCELERATION)


def test_floor_ghosts_carry_the_stress_of_their_depth(scene_path):
    """Without the equilibrium solve, the analytic start shows the operator alone: the ghosts
    below the floor carry their source's pressure plus rho g times the depth between them
    (sph/boundaries.py), so the bottom row sees the linear continuation of the geostatic
    stress and starts like the interior, at -(1 - b) g with b the lattice factor
    (sph.stress_weights.lattice_traction_factor), instead of -0.53 g with plain mirrors.
    Tolerance 2% of (1 - b): the density's variation with depth (1% over the column) moves
    the rows by up to 0.3% of it (measured)."""
    from coupling import geostatic
    saved = geostatic.equilibrate_geostatic_stress
    geostatic.equilibrate_geostatic_stress = lambda *a, **k: None
    try:
        sim = column(scene_path)
    finally:
        geostatic.equilibrate_geostatic_stress = saved
    sim.step()
    ps = sim.particles
    n = ps.n_real
    dx = sim.scene.sph.spacing
    b = lattice_traction_factor(kernels.CUBIC_SPLINE, ps)
    row = np.round(ps.x[:n, 1] / dx - 0.5).astype(int)
    ay = ps.dv_dt[:n, 1] / G
    for r in (0, 1, 10, 20, 30):
        assert ay[row == r] == pytest.approx(-(1.0 - b), rel=0.02), (r, ay[row == r][0], b)


def test_the_operator_is_the_sweep_and_its_transpose(scene_path):
    """The solve's matrix-free A (sph/static_equilibrium.py) against eq. (18)'s own sweep:
    for a random deviatoric change E of every particle's stress the sweep's forces change by
    A E (to 1e-9 of the change: round-off of a difference of forces 1e3 times larger), and
    the adjoint passes the dot-product test y . (A E) = (A^T y) : E to 1e-12."""
    sim = column(scene_path, "sph.kernel_correction=true", "sph.momentum_correction=true")
    ps = sim.particles
    n = ps.n_real
    from sph.corrected_momentum import CorrectedMomentum
    from sph.stages import KernelGradientCorrection, MomentumAndEnergy
    stages = [st for st in sim.plan.stages if st.phase == "neighbours"
              or isinstance(st, (KernelGradientCorrection, MomentumAndEnergy, CorrectedMomentum))]

    def forces():
        refresh_ghosts(ps, sim.ctx.gravity)
        for st in stages:
            st(sim.ctx)
        return ps.m[:n, None] * ps.dv_dt[:n]
    f0 = forces()
    rng = np.random.default_rng(1)
    e = rng.normal(size=(n, 3, 3)) * 100.0
    e = 0.5 * (e + e.transpose(0, 2, 1))
    e -= np.trace(e, axis1=1, axis2=2)[:, None, None] * np.eye(3) / 3.0
    ps.s[:n] += e
    change = forces() - f0
    nt = ps.n_total
    metric = np.zeros((nt, 3, 3))
    compute_stress_metric(ps.dim, n, nt, ps.extra["shape_matrix"], ps.ghost_source,
                          ps.ghost_reflection, True, metric)
    forward, adjoint = build_stress_force_operator(kernels.CUBIC_SPLINE, ps, metric)
    assert np.abs(forward(e) - change).max() < 1e-9 * np.abs(change).max()
    y = rng.normal(size=(n, ps.dim))
    lhs = float(np.sum(y * forward(e)))
    assert lhs == pytest.approx(float(np.sum(adjoint(y) * e)), rel=1e-12)


def test_a_released_face_keeps_the_analytic_state(scene_path):
    """scenes/column_collapse.toml: the column's right face is free, so the geostatic state
    is no equilibrium of the continuum (the face carries K0 sigma_v; its imbalance is the
    collapse itself, 13 g at the foot). The start leaves it as it is."""
    sim = build_simulation(load_scene(scene_path("column_collapse")))
    report = equilibrate_geostatic_stress(sim.scene, sim.particles, sim.materials, sim.index)
    assert report.kept_because is not None and report.passes == 0
    assert report.after == report.before > 1.0


def test_equilibrium_report(scene_path):
    """What the start reports for the soil column: the analytic state's largest |dv/dt|
    (3.8% g, the surface row, once the floor ghosts carry their depth's stress), one pass to
    below EQUILIBRIUM_TOLERANCE, no particle outside the MAT_005 yield surface."""
    from coupling.bodies import build_particles
    from coupling.geostatic import apply_geostatic_stress
    from coupling.materials import resolve_materials
    scene = load_scene(scene_path("soil_column"))
    materials = resolve_materials(scene)
    ps, index = build_particles(scene, materials)
    report = apply_geostatic_stress(scene, ps, materials, index)
    assert report.before == pytest.approx(0.0378, rel=0.01)
    assert report.after < EQUILIBRIUM_TOLERANCE and report.passes <= 1
    assert report.outside_yield == 0 and report.kept_because is None


@pytest.mark.long
def test_soil_column_at_rest_for_20000_steps(scene_path):
    """scenes/soil_column.toml for 20,000 steps (2.23 s): before, the column rang at up to
    1.25 mm/s from its first steps and settled 1.3e-5 m at the top. Bounds, each a round-off
    bound (measured: 1.1e-15 m/s, no settlement, 1.4e-13 J): the largest particle speed
    under 1e-12 m/s; no particle moves more than 1e-12 m; the energy budget,
    |E(t) - E(0) - W_ext(t)|, under 1e-9 J against the 1.2e3 J that the column's weight
    does over one spacing."""
    sim = column(scene_path, "run.end_time=10.0")
    ps = sim.particles
    n = ps.n_real
    x0 = ps.x[:n].copy()
    sim.record()
    peak = 0.0
    for step in range(1, 20001):
        sim.step()
        peak = max(peak, float(np.abs(ps.v[:n]).max()))
        if step % 1000 == 0:
            sim.record()
    assert sim.ctx.step == 20000
    assert peak < ROUND_OFF_SPEED, peak
    assert np.abs(ps.x[:n] - x0).max() < 1e-12
    weight_over_a_spacing = float(ps.m[:n].sum()) * G * sim.scene.sph.spacing
    assert sim.budget.energy_error_abs < 1e-9, (sim.budget.energy_error_abs, weight_over_a_spacing)
