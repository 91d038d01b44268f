"""The coupled model built from a scene: a 2-D plane-strain section of the crater domain,
MAT_005 soil in the SPH near field, the elastic far field around it, tied by the transition
band that coupling.build makes from the [far_field] section.

References: static equilibrium (a geostatic soil at rest stays at rest: the issue's soil
column, now across the interface) and the energy budget (it closes); the distance to the
near-field hole against its geometric definition.
"""
import copy

import numpy as np
import pytest

from coupling.band import near_field_distance
from coupling.scene import validate_scene
from tests.helpers import crater, run_until, simulation

DX = 0.1
SECTION = {
    "dimension": 2,
    "run": {"end_time": 0.2, "cfl": 0.3, "gravity": [0.0, -9.81]},
    "sph": {"spacing": DX},
    "materials": {
        "soil": {"model": "soil_and_foam", "density": 2350.0, "shear_modulus": 34.474e6,
                 "unloading_bulk_modulus": 15.024e6, "a2": 0.602,
                 "volumetric_strain": [0.0, 0.01, 0.02, 0.04, 0.06, 0.08, 0.10],
                 "pressure": [0.0, 0.05e6, 0.12e6, 0.30e6, 0.52e6, 0.78e6, 1.08e6]},
        "far": {"model": "elastic", "density": 2350.0, "shear_modulus": 34.474e6,
                "bulk_modulus": 15.024e6}},
    "bodies": [{"material": "soil", "shape": "box", "min": [0.0, -3.2], "max": [2.7, 0.0]}],
    "initial_stress": {"surface": 0.0},
    "boundaries": [{"kind": "symmetry", "point": [0.0, 0.0], "normal": [1.0, 0.0]}],
    "far_field": {"material": "far", "element_size": DX, "outer_size": 0.4, "near_field": "box",
                  "near_field_radius": 1.5, "near_field_depth": 2.0},
}


def test_near_field_distance_of_box_and_cylinder():
    """Distance to the hole [0, r] x [-d, 0] (box) or r_xy <= r, z >= -d (cylinder):
    negative inside, the Euclidean distance outside."""
    scene = validate_scene(copy.deepcopy(SECTION))
    box = near_field_distance(scene.far_field, 2)
    pts = np.array([[1.0, -1.0], [2.0, -1.0], [1.0, -2.5], [1.8, -2.4], [1.4, -1.0]])
    assert np.allclose(box(pts), [-0.5, 0.5, 0.5, 0.5, -0.1])
    raw = copy.deepcopy(SECTION)
    raw["dimension"] = 3
    raw["far_field"]["near_field"] = "cylinder"
    cyl = near_field_distance(validate_scene(_three_d(raw)).far_field, 3)
    p3 = np.array([[0.6, 0.8, -1.0], [1.2, 1.6, -1.0], [0.0, 0.0, -3.0], [1.2, 1.6, -2.5]])
    assert np.allclose(cyl(p3), [-0.5, 0.5, 1.0, np.hypot(0.5, 0.5)])


def _three_d(raw):
    raw["run"]["gravity"] = [0.0, 0.0, -9.81]
    raw["bodies"][0].update(min=[0.0, 0.0, -3.2], max=[2.7, 2.7, 0.0])
    raw["boundaries"][0].update(point=[0.0, 0.0, 0.0], normal=[1.0, 0.0, 0.0])
    return raw


@pytest.mark.parametrize("subcycle", [True, False], ids=["subcycled", "one step"])
def test_geostatic_section_stays_at_rest_across_the_interface(subcycle):
    """Static equilibrium: under gravity from the geostatic state, particles (slaved and
    free) move less than 1% of a spacing in 0.2 s and the energy budget closes to 1e-3.
    The far field starts from the same geostatic prestress (FarField.set_initial_stress);
    the calibrated band balances a uniform stress to round-off away from the surfaces.
    Subcycled (the default), the far field takes its own steps inside the SPH step and the
    SPH step is not held to the far field's limit; on one step it is."""
    raw = copy.deepcopy(SECTION)
    raw["far_field"]["subcycle"] = subcycle
    sim = simulation(raw)
    assert ("FarFieldTimeStep" in sim.plan.names()) is not subcycle
    assert ("subcycled" in " ".join(sim.plan.describe())) is subcycle
    assert sim.band_report.imbalance_after < 1e-10
    # the far field's section stress at the start is the geostatic prestress (von Mises of
    # the in-plane part), to the lumped projection's error rho g h, where it carries some of
    # the soil (alpha > 0): in the zone where alpha = 0 its few cells of small stiffness
    # weight take part of the coupled start's discrete equilibrium
    # (coupling/coupled_geostatic.py; 20 kPa there, 1.5 kPa elsewhere)
    from coupling.band import BandKinematics
    from coupling.geostatic import default_k0
    from coupling.outputs import far_field_section, von_mises_plane
    x, vm = far_field_section(sim)
    carried = sim.plan.first(BandKinematics).band.far_field_share(x) > 0.0
    rho_g = 2350.0 * 9.81
    k0 = default_k0(sim.materials["soil"])
    sv = rho_g * x[:, 1]
    exact = von_mises_plane(np.stack([np.stack([k0 * sv, 0 * sv], 1),
                                      np.stack([0 * sv, sv], 1)], 1))
    assert np.abs(vm - exact)[carried].max() < rho_g * 0.4   # outer element size 0.4 m
    assert exact.max() > 10 * rho_g * 0.4 * (1 - k0)
    ps = sim.particles
    x0 = ps.x[:ps.n_real].copy()
    run_until(sim, 0.2)
    sim.record()
    moved = np.linalg.norm(ps.x[:ps.n_real] - x0, axis=1).max()
    assert moved < 0.01 * DX, moved / DX
    assert sim.budget.energy_error < 1e-3, sim.budget.energy_error


def test_sph_region_short_of_the_band_exits_2(tmp_path):
    """Bad input: SPH bodies that do not reach a band's width into the far field."""
    scene = tmp_path / "short.toml"
    scene.write_text("""
dimension = 2
[run]
end_time = 0.01
gravity = [0.0, -9.81]
[sph]
spacing = 0.1
[materials.far]
model = "elastic"
density = 2350.0
shear_modulus = 34.474e6
bulk_modulus = 15.024e6
[[bodies]]
material = "far"
shape = "box"
min = [0.0, -2.0]
max = [1.5, 0.0]
[far_field]
material = "far"
element_size = 0.1
near_field = "box"
near_field_radius = 1.5
near_field_depth = 2.0
""")
    r = crater("run", str(scene), cwd=tmp_path)
    assert r.returncode == 2, r.stderr
    assert "bodies" in r.stderr and "must reach" in r.stderr
    assert len(r.stderr.strip().splitlines()) == 1
    assert not (tmp_path / "runs").exists()
