"""Scene loading: validation with one-line messages, unit conversion, --set overrides."""
import copy

import pytest

from coupling.scene import SceneError, apply_overrides, parse_override, validate_scene

BASE = {
    "dimension": 2,
    "run": {"end_time": 0.1},
    "sph": {"spacing": 0.01},
    "materials": {"soil": {"model": "elastic", "density": 2000.0, "youngs_modulus": 1e7,
                           "poisson_ratio": 0.3}},
    "bodies": [{"material": "soil", "shape": "box", "min": [0.0, 0.0], "max": [0.1, 0.1]}],
}


def scene_with(**changes):
    raw = copy.deepcopy(BASE)
    for path, value in changes.items():
        apply_overrides(raw, [f"{path.replace('__', '.')}={value}"])
    return raw


def test_defaults_and_values_are_si():
    s = validate_scene(copy.deepcopy(BASE))
    assert s.sph.kernel == "cubic_spline" and s.run.cfl == 0.3
    assert s.sph.artificial_viscosity.alpha == 1.0
    assert s.sph.artificial_stress is None       # an absent effect is absent
    assert s.materials["soil"].density == 2000.0


def test_mm_s_tonne_converts_by_the_unit_of_each_key():
    """Table 1 of the paper (mm-s-tonne) -> SI: density x 1e12, stress x 1e6, length x 1e-3."""
    raw = {
        "units": "mm-s-tonne", "dimension": 2,
        "run": {"end_time": 0.42, "gravity": [0.0, -9810.0]},
        "sph": {"spacing": 50.0},
        "materials": {"soil": {"model": "soil_and_foam", "density": 2.35e-9,
                               "shear_modulus": 34.474, "unloading_bulk_modulus": 15.024,
                               "a2": 0.602}},
        "bodies": [{"material": "soil", "shape": "box", "min": [0, 0], "max": [500, 500],
                    "velocity": [0, -7000.0]}],
    }
    s = validate_scene(raw)
    soil = s.materials["soil"]
    assert soil.density == pytest.approx(2350.0, rel=1e-12)
    assert soil.shear_modulus == pytest.approx(34.474e6, rel=1e-12)
    assert soil.unloading_bulk_modulus == pytest.approx(15.024e6, rel=1e-12)
    assert soil.a2 == 0.602
    assert s.sph.spacing == pytest.approx(0.05)
    assert s.run.gravity[1] == pytest.approx(-9.81)
    assert s.bodies[0].velocity[1] == pytest.approx(-7.0)
    assert s.run.end_time == 0.42


@pytest.mark.parametrize("change, words", [
    ({"sph__spacng": 0.01}, ["sph.spacng", "did you mean 'spacing'"]),
    ({"materials__soil__density": -5.0}, ["materials.soil.density", "positive"]),
    ({"materials__soil__poisson_ratio": 0.5}, ["materials.soil.poisson_ratio", "(-1, 0.5)"]),
    ({"sph__kernel": '"cubic"'}, ["sph.kernel", "cubic_spline"]),
    ({"run__end_time": '"soon"'}, ["run.end_time", "number"]),
    ({"bodies__0__material": '"clay"'}, ["bodies.0.material", "clay"]),
    ({"dimension": 4}, ["dimension"]),
])
def test_bad_keys_give_one_line_naming_the_key(change, words):
    with pytest.raises(SceneError) as err:
        validate_scene(scene_with(**change))
    msg = str(err.value)
    assert "\n" not in msg
    for w in words:
        assert w in msg


def test_missing_required_key():
    raw = copy.deepcopy(BASE)
    del raw["run"]["end_time"]
    with pytest.raises(SceneError, match=r"run.end_time: required"):
        validate_scene(raw)


def test_non_monotonic_curve_is_refused():
    raw = copy.deepcopy(BASE)
    raw["materials"]["soil"] = {"model": "soil_and_foam", "density": 2000.0,
                                "shear_modulus": 1e6, "unloading_bulk_modulus": 2e6,
                                "volumetric_strain": [0.0, 0.02, 0.01], "pressure": [0, 1e4, 2e4]}
    with pytest.raises(SceneError, match="materials.soil"):
        validate_scene(raw)


def test_overrides_parse_toml_values_and_index_lists():
    assert parse_override("sph.spacing=0.02") == (["sph", "spacing"], 0.02)
    assert parse_override("sph.kernel=gaussian") == (["sph", "kernel"], "gaussian")
    raw = apply_overrides(copy.deepcopy(BASE), ["bodies.0.velocity=[0, -1]", "run.cfl=0.2"])
    assert raw["bodies"][0]["velocity"] == [0, -1] and raw["run"]["cfl"] == 0.2
    with pytest.raises(SceneError, match="bodies.5"):
        apply_overrides(copy.deepcopy(BASE), ["bodies.5.velocity=[0, 1]"])
    with pytest.raises(SceneError, match="key.path=value"):
        parse_override("sph.spacing")


WALL = {"kind": "symmetry", "point": [0.0, 0.0], "normal": [1.0, 0.0]}


@pytest.mark.parametrize("change, words", [
    ({"supports": [{"min": [0.5, 0.5], "max": [0.6, 0.6]}]}, ["supports.0", "holds no particle"]),
    ({"supports": [{"min": [0.0], "max": [0.1, 0.1]}]}, ["supports.0", "2 coordinates"]),
    ({"boundaries": [{**WALL, "point": [0.05, 0.0]}]}, ["boundaries.0", "overlaps the symmetry"]),
    ({"boundaries": [{**WALL, "normal": [0.0, 0.0]}]}, ["boundaries.0.normal", "zero"]),
    ({"boundaries": [{**WALL, "normal": [1.0, 0.0, 0.0]}]}, ["boundaries.0", "2 components"]),
    ({"run": {"end_time": 0.1, "gravity": [0.0, -9.81, 0.0]}}, ["run.gravity", "2 components"]),
    ({"run": {"end_time": 0.1, "gravity": [9.81, 0.0]},
      "initial_stress": {"surface": 0.1}}, ["initial_stress", "pointing along -y"]),
    ({"run": {"end_time": 0.1, "gravity": [0.0, -9.81]},
      "initial_stress": {"surface": 0.05}}, ["initial_stress.surface", "above the ground"]),
    ({"impactor": {}}, ["impactor", "run.gravity"]),
    ({"sph": {"spacing": 0.01, "momentum_correction": True}},
     ["sph.momentum_correction", "kernel_correction"]),
    ({"bodies": [{"material": "soil", "shape": "disc", "center": [0.0, 0.0]}]},
     ["bodies.0.radius", "required for shape disc"]),
    ({"bodies": [{"material": "soil", "shape": "cylinder", "center": [0, 0, 0], "radius": 0.1,
                  "length": 0.1}]}, ["bodies.0.shape", "3-D only"]),
    ({"bodies": [{"material": "soil", "shape": "box", "min": [0.0, 0.0], "max": [0.001, 0.1]}]},
     ["bodies.0", "holds no particle"]),
    ({"bodies": [{"material": "soil", "shape": "box", "min": [0.0, 0.0], "max": [0.1, 0.1],
                  "velocity_profile": "cantilever_first_mode"}]}, ["bodies.0.length", "cantilever"]),
])
def test_cross_key_problems_are_refused_before_anything_is_built(change, words):
    """coupling/validate.py: validate_scene alone (no particles, stages or far field are
    built) refuses each, in one line naming the key."""
    raw = copy.deepcopy(BASE)
    raw.update(copy.deepcopy(change))
    with pytest.raises(SceneError) as err:
        validate_scene(raw)
    msg = str(err.value)
    assert "\n" not in msg
    for w in words:
        assert w in msg, msg


def test_scene_records_are_typed_and_frozen():
    """A misspelt attribute or an assignment is an error; an absent option is None."""
    import dataclasses
    s = validate_scene(copy.deepcopy(BASE))
    with pytest.raises(AttributeError):
        s.sph.spacng
    with pytest.raises(dataclasses.FrozenInstanceError):
        s.sph.spacing = 1.0
    with pytest.raises(TypeError):
        s.materials["clay"] = s.materials["soil"]
    assert s.impactor is None and s.bodies[0].velocity is None
    assert type(s.sph).__name__ == "Sph" and type(s.bodies[0]).__name__ == "Body"
    assert s.to_dict()["sph"]["spacing"] == 0.01 and "impactor" not in s.to_dict()


@pytest.mark.parametrize("scene, overrides, words", [
    ("dr_crater", ["far_field.near_field_radius=10000"], ["far_field.near_field_radius", "no far field"]),
    ("dr_crater", ["far_field.cfl_safety=3"], ["far_field.cfl_safety", "(0, 1]"]),
    ("lamb", ["far_field.gravity_preload=true", "run.gravity=[0, 9.81]"],
     ["far_field.gravity_preload", "pointing along -y"]),
    ("lamb", ["sph.spacing=0.1", "impactor.velocity=1.0"], ["impactor", "SPH bodies"]),
    ("lamb", ["far_field.mesh=\"bar\"", "far_field.length=2.0", "far_field.width=1.0",
              "far_field.load.group=\"sides\"", "far_field.gravity_preload=true",
              "run.gravity=[0, -9.81]"], ["far_field.gravity_preload", "no outer boundary"]),
])
def test_far_field_cross_key_problems_are_refused_before_meshing(scene_path, scene, overrides,
                                                                 words):
    """The mesh generator's parameter relations, the solver's CFL range and the preload's
    needs are checked by validate_scene, naming the scene key, before any mesh is made."""
    from coupling.scene import load_scene
    with pytest.raises(SceneError) as err:
        load_scene(scene_path(scene), overrides)
    for w in words:
        assert w in str(err.value), str(err.value)


@pytest.mark.parametrize("spacing", [250.0, 150.0, 100.0, 75.0, 60.0, 48.0, 36.0])
def test_the_crater_scene_follows_its_spacing(scene_path, spacing, monkeypatch):
    """sph.spacing alone gives a valid dr_crater: the far-field elements take the spacing,
    the SPH cylinder reaches the near field plus the band margin (12 spacings) in whole
    spacings (36 mm used to be refused: a hand-computed radius put a particle on the
    symmetry plane). The geometry only: the memory guard (30 GB at 36 mm) is lifted."""
    from coupling.scene import load_scene
    monkeypatch.setattr("coupling.capacity.available_memory", lambda: float("inf"))
    s = load_scene(scene_path("dr_crater"), [f"sph.spacing={spacing}"])
    dx = s.sph.spacing
    body, ffs = s.bodies[0], s.far_field
    assert ffs.element_size == dx
    for size, near in ((body.radius, ffs.near_field_radius), (body.length, ffs.near_field_depth)):
        assert size / dx == pytest.approx(round(size / dx), abs=1e-9)
        assert near + 12 * dx - 1e-9 <= size < near + 13 * dx
    assert body.center == (0.0, 0.0, -body.length) and body.min == (0.0, 0.0, -body.length)
    s = load_scene(scene_path("dr_crater"), [f"sph.spacing={spacing}",
                                             f"far_field.element_size={1.5 * spacing}"])
    assert s.far_field.element_size == pytest.approx(1.5e-3 * spacing)


def test_derived_keys_are_refused_where_they_cannot_be_derived(scene_path):
    from coupling.scene import load_scene
    with pytest.raises(SceneError, match="far_field.element_size: required without SPH"):
        validate_scene({"dimension": 2, "run": {"end_time": 0.1},
                        "materials": copy.deepcopy(BASE["materials"]),
                        "far_field": {"mesh": "lamb", "material": "soil"}})
    with pytest.raises(SceneError, match="bodies.0.extent"):
        load_scene(scene_path("dr_crater"), ["bodies.0.shape=\"box\""])
    with pytest.raises(SceneError, match="bodies.0.extent"):
        load_scene(scene_path("dr_crater"), ["far_field.near_field=\"box\""])


@pytest.mark.parametrize("scene,overrides,ranks,says", [
    ("soil_column", ["sph.spacing=0.1"], 3, "particles, fewer than the 100 each of 3 ranks"),
    ("dr_crater", [], 40,
     "far field has about"),
])
def test_more_ranks_than_the_model_carries_is_refused(scene_path, monkeypatch, scene, overrides,
                                                      ranks, says):
    """Issue 14, bad input: a rank count whose ranks would own fewer than 100 particles or
    50 far-field nodes each is refused at validation (OMPI_COMM_WORLD_SIZE: no collective,
    so that rank 0 alone can validate); the same scene on one rank is valid."""
    from coupling.scene import load_scene
    load_scene(scene_path(scene), overrides)
    monkeypatch.setenv("OMPI_COMM_WORLD_SIZE", str(ranks))
    with pytest.raises(SceneError, match=says) as err:
        load_scene(scene_path(scene), overrides)
    assert str(err.value).startswith(f"mpirun -n {ranks}:") and "\n" not in str(err.value)
