"""Issue 13, section 2: abused scenes. Each case was a traceback, an internal error, a
misleading message, a silent success or a write into the output folder; each is now exit
2 with one line on stderr that names the key (`crater: invalid scene: KEY: ...`), and the
output folder is never made. Measured on scenes/dr_crater.toml (mm-s-tonne) and the
others as each test says."""
import pytest

from core.errors import MeshError
from tests.helpers import crater, set_args

TOO_LARGE = "is too large (beyond 1e+30 in SI units"


def refused(tmp_path, scene, overrides, *words):
    """`crater run SCENE -o OUT --set ...`: exit 2, one line holding each of words, no
    traceback, OUT not made; the line."""
    out = tmp_path / "never"
    r = crater("run", scene, "-o", str(out), "--quiet", *set_args(overrides), cwd=tmp_path)
    lines = r.stderr.strip().splitlines()
    assert r.returncode == 2, (r.returncode, r.stderr[-2000:])
    assert len(lines) == 1 and "Traceback" not in r.stderr, r.stderr[-2000:]
    assert lines[0].startswith("crater: invalid scene: "), lines[0]
    for w in words:
        assert w in lines[0], (w, lines[0])
    assert not out.exists()
    return lines[0]


@pytest.fixture
def dr_crater(scene_path):
    return scene_path("dr_crater")


# ------------------------------------------------------------------ vectors
@pytest.mark.parametrize("override, words", [
    # [0, 0] was completed with the body's bottom by extent = "near_field" and ran
    ("bodies.0.min=[0,0]", "bodies.0.min: needs 3 coordinates (the scene's dimension), got 2"),
    ("bodies.0.min=[]", "bodies.0.min: needs 3 coordinates (the scene's dimension), got 0"),
    ("bodies.0.center=[0,0]", "bodies.0.center: needs 3 coordinates"),
    ("run.gravity=[0,-9810]", "run.gravity: needs 3 components"),
    ("boundaries.1.normal=[0,1]", "boundaries.1.normal: needs 3 components"),
    ("receivers.r2=[2000,0]", "receivers.r2: needs 3 coordinates"),
], ids=["min-2", "min-empty", "center-2", "gravity-2", "normal-2", "receiver-2"])
def test_a_vector_of_the_wrong_length_is_refused(tmp_path, dr_crater, override, words):
    refused(tmp_path, dr_crater, [override], words)


# ------------------------------------------------------------------ sections
def test_a_pounder_without_bodies_is_refused(tmp_path, dr_crater):
    """bodies = [] with the pounder: was 'far_field.element_size: required without SPH
    bodies'."""
    refused(tmp_path, dr_crater, ["bodies=[]"], "impactor: the pounder needs SPH bodies")


def test_sph_without_bodies_or_far_field_is_refused_before_anything_is_written(tmp_path):
    """[sph] and nothing to fill: was 'min() arg is an empty sequence' in the first step,
    after plan.txt, scene.json, history.csv and summary.json were written."""
    scene = tmp_path / "sph_only.toml"
    scene.write_text('dimension = 2\n[run]\nend_time = 0.01\n[sph]\nspacing = 0.1\n'
                     '[materials.soil]\nmodel = "elastic"\ndensity = 2000.0\n'
                     'youngs_modulus = 1e7\npoisson_ratio = 0.3\n')
    refused(tmp_path, str(scene), [], "bodies: the scene has no bodies to fill")


# ------------------------------------------------------------------ unit slips
def test_a_density_1000_times_too_high_names_the_key_and_the_unit(tmp_path, dr_crater):
    """materials.soil.density = 2.35e-6 (tonne/mm^3; 2.35e-9 meant): was an internal
    AssertionError, 'the weight sensitivity does not reproduce eq. (18)' (the geostatic
    start's density feedback overflowed to NaN)."""
    refused(tmp_path, dr_crater, ["materials.soil.density=2.35e-6"],
            "materials.soil.density: 2.35e-06 (2.35e+06 kg/m^3) is denser than any material",
            "unit slip", "tonne/mm^3")


def test_a_soil_its_own_weight_crushes_is_refused(tmp_path, dr_crater):
    """The loading curve 1000 times too soft (Pa read as MPa): the same AssertionError."""
    refused(tmp_path, dr_crater,
            ["materials.soil.pressure=[0.0, 0.05e-3, 0.12e-3, 0.30e-3, 0.52e-3, 0.78e-3, 1.08e-3]"],
            "materials.soil.density, materials.soil.pressure: its own weight", "(at most 25%)")


def test_moduli_1e6_times_too_high_are_refused(tmp_path, dr_crater):
    """shear_modulus in Pa in an MPa scene: a sound speed of 1.4e5 m/s."""
    refused(tmp_path, dr_crater, ["materials.soil.shear_modulus=34.474e6"],
            "materials.soil.shear_modulus/unloading_bulk_modulus", "faster than in any solid")


# ------------------------------------------------------------------ overflow
@pytest.mark.parametrize("key", [
    "sph.spacing",                    # OverflowError in fill_body (dx ** 3)
    "far_field.element_size",         # "exceeds 'outer_size'"
    "far_field.radius",               # OpenCASCADE exception BRep_Builder::Infinite parameter
    "impactor.velocity",              # OverflowError in build_pounder
    "impactor.height",                # ran 135 steps to exit 3, then LinAlgError plotting
    "materials.soil.shear_modulus",   # ran at dt 1e-150 s until killed
    "materials.far_soil.shear_modulus",   # "material 'youngs_modulus' must be positive, got 0.0"
    "bodies.0.radius",
])
def test_a_value_of_1e300_is_refused_naming_the_key(tmp_path, dr_crater, key):
    refused(tmp_path, dr_crater, [f"{key}=1e300"], f"{key}: 1e+300 {TOO_LARGE}")


@pytest.mark.parametrize("value, words", [
    ("1" + "0" * 30, "run.max_steps: 1.000e30 (an integer) is too large"),
    ("1" + "0" * 400, "run.max_steps: 1.000e400 (an integer) is too large"),
])
def test_a_huge_integer_is_refused(tmp_path, dr_crater, value, words):
    refused(tmp_path, dr_crater, [f"run.max_steps={value}"], words)


def test_a_huge_integer_for_a_number_is_refused(tmp_path, dr_crater):
    """float(10**400) was an OverflowError."""
    refused(tmp_path, dr_crater, ["sph.spacing=1" + "0" * 400], "sph.spacing: 1.000e400")


@pytest.mark.parametrize("scene, override, words", [
    ("lamb", "far_field.element_size=1e-300", "far_field.element_size: 1e-300 is too small"),
    ("lamb", "far_field.size_growth=1e-300", "far_field.size_growth: 1e-300 is too small"),
    ("dr_crater", "sph.spacing=1e-300", "sph.spacing: 1e-300 is too small"),
], ids=["element-size", "size-growth", "spacing"])
def test_a_value_whose_inverse_overflows_is_refused(tmp_path, scene_path, scene, override, words):
    """1e-300 m elements: a ZeroDivisionError in the far field's size estimate (and a gmsh
    asked for 1e600 elements)."""
    refused(tmp_path, scene_path(scene), [override], words)


def test_a_lamb_mesh_gmsh_cannot_hold_is_refused(tmp_path, scene_path):
    """far_field.element_size = 1e-9 m: gmsh aborted (SIGABRT, exit 134) after 36 s."""
    refused(tmp_path, scene_path("lamb"), ["far_field.element_size=1e-9"],
            "far_field.half_width, far_field.depth, far_field.element_size:", "5.33e+10 nodes")


def test_a_smoothing_length_that_puts_every_particle_in_every_sum_is_refused(tmp_path, scene_path):
    refused(tmp_path, scene_path("pounder_sph"), ["sph.smoothing_ratio=1e29"],
            "sph.smoothing_ratio, sph.neighbour_skin: each particle would sum over about")


def test_a_pounder_wider_than_the_soil_is_refused(tmp_path, scene_path):
    """A 1000 km pounder on the 3 m box (finite, within the magnitude limit) ran."""
    refused(tmp_path, scene_path("pounder_sph"),
            ["impactor.bottom_radius=1e9", "impactor.top_radius=1e9"],
            "impactor.bottom_radius: the pounder (1e+06 m) is wider than the SPH soil under it")


def test_a_far_field_gmsh_cannot_hold_is_refused(tmp_path, dr_crater):
    """A 1000 km crater far field (finite, within the magnitude limit): 1e13 nodes."""
    refused(tmp_path, dr_crater, ["far_field.radius=1e9"],
            "far_field.radius, far_field.height, far_field.element_size:", "nodes",
            "of this machine's memory")


def test_an_opencascade_error_is_a_mesh_error():
    import meshes
    with pytest.raises(MeshError, match="gmsh could not build the crater mesh: OpenCASCADE"):
        meshes.build_crater_mesh(dim=3, radius=1e300, height=6.8, near_field_radius=2.0,
                                 near_field_depth=2.7, interface_size=0.25, outer_size=0.8)


# ------------------------------------------------------------------ memory
def test_a_spacing_that_would_allocate_terabytes_is_refused(tmp_path, dr_crater):
    """sph.spacing = 0.001 mm: 'broadcast dimensions too large' in the lattice."""
    refused(tmp_path, dr_crater, ["sph.spacing=0.001"],
            "sph.spacing: 1e-06 m would fill the bodies with about 1.22e+19 particles",
            "kB a particle (a coupled run)", "particles a run may have")


def test_a_spacing_beyond_this_machines_memory_is_refused(tmp_path, dr_crater):
    """10 mm: some 2e7 particles, several TB (coupling/capacity.py's bytes a particle)."""
    refused(tmp_path, dr_crater, ["sph.spacing=10"], "sph.spacing: 0.01 m would fill",
            "of this machine's memory")


# ------------------------------------------------------------------ messages
def test_a_zero_far_field_shear_modulus_names_the_material_key(tmp_path, dr_crater):
    """Was 'far_field.material: 'far_soil' needs a positive shear modulus'."""
    refused(tmp_path, dr_crater, ["materials.far_soil.shear_modulus=0"],
            "materials.far_soil.shear_modulus: must be positive for the far field's material")


def test_a_zero_boundary_normal_says_so(tmp_path, dr_crater, scene_path):
    refused(tmp_path, dr_crater, ["boundaries.0.normal=[0,0,0]"],
            "boundaries.0.normal: must not be zero")
    refused(tmp_path, scene_path("soil_column"), ["boundaries.2.normal=[0,0]"],
            "boundaries.2.normal: must not be zero")


def test_a_small_outer_size_names_it_and_the_size_it_must_exceed(tmp_path, dr_crater):
    """Was "far_field.element_size (0.15 m) exceeds 'outer_size' (0.1 m)"."""
    line = refused(tmp_path, dr_crater, ["far_field.outer_size=100"],
                   "far_field.outer_size: 0.1 m is smaller than", "give at least 0.15 m")
    assert "'outer_size'" not in line and "interface_size" not in line


@pytest.mark.parametrize("point, words", [
    ("[1e6,0,0]", "994 m outside the far field"),   # 1 km off (mm)
    ("[0,0,-100000]", "93.2 m outside the far field"),   # 100 m down, the model 6.8 m deep
    ("[0,0,5000]", "5 m outside the far field"),         # 5 m above the ground
], ids=["far-away", "deep", "above-ground"])
def test_a_receiver_outside_the_model_is_refused(tmp_path, dr_crater, point, words):
    """Each was read silently at the nearest particle."""
    refused(tmp_path, dr_crater, [f"receivers.r2={point}"], "receivers.r2: ", words,
            "it lies outside the model")


def test_a_receiver_outside_the_particles_of_an_sph_scene_is_refused(tmp_path, scene_path):
    refused(tmp_path, scene_path("pounder_sph"), ["receivers.x=[20000,0,0]"],
            "receivers.x: [20.0, 0.0, 0.0] m is 17.1 m from the nearest particle")


# ------------------------------------------------------------------ usage errors
@pytest.mark.parametrize("args, words", [
    (["run", "x.toml", "--bogus"], "crater: usage error: crater: unrecognized arguments: --bogus"),
    (["check"], "crater: usage error: crater check: the following arguments are required"),
    (["frob"], "crater: usage error: crater: argument command: invalid choice: 'frob'"),
    (["run", "x.toml", "--max-steps", "x"],
     "crater: usage error: crater run: argument --max-steps: expected a whole number"),
], ids=["unknown-option", "missing-scene", "unknown-command", "bad-max-steps"])
def test_a_usage_error_is_one_line_exit_2(tmp_path, args, words):
    """argparse printed its usage and the error on two lines and more."""
    r = crater(*args, cwd=tmp_path)
    assert r.returncode == 2 and r.stdout == ""
    lines = r.stderr.strip().splitlines()
    assert len(lines) == 1 and lines[0].startswith(words), r.stderr
    assert not list(tmp_path.iterdir())
