"""The effects (coupling/effects.py) and the builder (coupling/build.py): a scene gets the
stages of exactly the effects it calls for, in their declared order within each phase."""
import copy

from coupling.band import BandForcesToFarField, BandKinematics
from coupling.build import build_simulation
from coupling.effects import EFFECTS, wanted_effects
from coupling.far_field import FarFieldStep, FarFieldTimeStep
from coupling.impactor import PounderContact, PounderMotion
from coupling.scene import validate_scene
from sph import stages
from tests.helpers import band_column_scene, elastic_box

WALLS = [{"kind": "symmetry", "point": [0.0, 0.0], "normal": [1.0, 0.0]},
         {"kind": "lennard_jones", "point": [0.0, 0.0], "normal": [0.0, 1.0]}]


def _names(raw):
    return [e.name for e in wanted_effects(validate_scene(copy.deepcopy(raw)))]


def test_effect_names_are_unique():
    names = [e.name for e in EFFECTS]
    assert len(names) == len(set(names))


def test_a_plain_body_gets_the_core_sph_effects_only():
    raw = elastic_box([0.0, 0.0], [0.1, 0.1], 0.02)
    assert _names(raw) == ["verlet_skin", "neighbour_search", "velocity_gradient", "density",
                           "material_stress", "cfl_time_step", "predict_velocity",
                           "momentum_and_energy", "leap_frog"]
    raw["sph"]["neighbour_skin"] = 0.0
    assert "verlet_skin" not in _names(raw)


def test_each_key_adds_its_effect():
    raw = elastic_box([0.02, 0.02], [0.1, 0.1], 0.02, boundaries=WALLS, kernel_correction=True,
                      momentum_correction=True, smoothing_length="variable",
                      artificial_stress={"epsilon": 0.2})
    raw["run"]["gravity"] = [0.0, -9.81]
    raw["supports"] = [{"min": [0.0, 0.0], "max": [0.1, 0.05]}]
    names = _names(raw)
    for effect in ("mirror_ghosts", "refresh_ghosts", "kernel_correction", "momentum_correction",
                   "variable_smoothing_length", "artificial_stress", "gravity",
                   "lennard_jones_walls", "supports"):
        assert effect in names, effect
    assert "far_field_step" not in names and "pounder_contact" not in names


def test_supports_act_after_every_other_force_and_the_pounder_moves_after_the_particles():
    """The declared order: within the rates phase the supports' prescribed velocity comes
    after gravity, walls and the pounder's contact; the pounder's leap-frog after the
    particles'."""
    raw = elastic_box([-0.3, -0.3], [0.3, 0.0], 0.05, boundaries=[
        {"kind": "symmetry", "point": [-0.4, 0.0], "normal": [1.0, 0.0]}])
    raw["run"]["gravity"] = [0.0, -9.81]
    raw["supports"] = [{"min": [-0.3, -0.3], "max": [0.3, -0.2]}]
    raw["impactor"] = {"height": 0.2, "bottom_radius": 0.05, "top_radius": 0.06, "velocity": 1.0}
    sim = build_simulation(validate_scene(raw))
    kinds = [type(st) for st in sim.plan.stages]
    rates = [k for k, st in zip(kinds, sim.plan.stages) if st.phase == "rates"]
    assert rates.index(stages.Gravity) < rates.index(PounderContact) < rates.index(
        stages.PrescribedVelocity) == len(rates) - 1
    assert kinds.index(stages.LeapFrog) < kinds.index(PounderMotion)
    assert sim.effects[-2:] == ["leap_frog", "pounder_motion"]
    assert sim.crater is not None and sim.crater in sim.recorders


def test_one_stage_per_material_in_the_order_of_the_materials():
    raw = elastic_box([0.0, 0.0], [0.1, 0.1], 0.02)
    raw["materials"]["w"] = {"model": "tait", "density": 1000.0, "sound_speed": 20.0}
    raw["bodies"].append({"material": "w", "shape": "box", "min": [0.2, 0.0], "max": [0.3, 0.1]})
    sim = build_simulation(validate_scene(raw))
    stress = sim.plan.find((stages.ElasticStress, stages.TaitPressure))
    assert [type(st) for st in stress] == [stages.ElasticStress, stages.TaitPressure]
    assert sum(st.index.size for st in stress) == sim.particles.n_real


def test_a_coupled_scene_orders_the_band_around_the_far_field_step():
    """The band's forces reach the far field before its step (to_fe, fe_step); the band
    particles follow it after the leap-frog they must not take; the far field's step
    limit joins the CFL one unless the far field is subcycled."""
    for subcycle in (False, True):
        sim = build_simulation(validate_scene(band_column_scene(
            0.08, 0.06, 0.5, 0.3, rollers=["sides"], subcycle=subcycle)))
        kinds = [type(st) for st in sim.plan.stages]
        assert (kinds.index(stages.CflTimeStep) < kinds.index(BandForcesToFarField)
                < kinds.index(FarFieldStep) < kinds.index(stages.LeapFrog)
                < kinds.index(BandKinematics) == len(kinds) - 1)
        assert (FarFieldTimeStep in kinds) == (not subcycle)
        assert sim.plan.first(FarFieldStep).subcycle == subcycle and sim.band_report is not None
