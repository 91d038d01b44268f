"""Every shipped scene validates, builds its plan and runs a few steps (smoke test)."""
import numpy as np

from coupling.build import build_simulation
from coupling.scene import load_scene


def test_scene_runs_a_few_steps(shipped_scene):
    sim = build_simulation(load_scene(shipped_scene))
    assert sim.plan.describe()
    sim.run(None, max_steps=3)
    assert sim.ctx.step == 3
    if sim.particles is not None:
        n = sim.particles.n_real
        assert np.isfinite(sim.particles.x[:n]).all() and np.isfinite(sim.particles.v[:n]).all()
    if sim.far_field is not None:
        assert np.isfinite(sim.far_field.energies.kinetic)


def test_scene_file_documents_itself(shipped_scene):
    first = open(shipped_scene).read().lstrip()
    assert first.startswith("#"), f"{shipped_scene} has no comment at its top"


def test_a_scene_has_the_stages_of_the_effects_it_calls_for_and_no_others(shipped_scene):
    """No stage without the key that calls for it: gravity, a pounder, mirror planes, walls,
    supports, corrections, artificial stress, a far field, a band (read off the scene here,
    not from coupling/effects.py's conditions)."""
    from coupling.band import BandForcesToFarField, BandKinematics
    from coupling.far_field import FarFieldStep, SurfaceLoad
    from coupling.impactor import PounderContact, PounderMotion
    from sph import stages
    from sph.artificial_stress import ArtificialStress
    from sph.corrected_momentum import CorrectedMomentum
    scene = load_scene(shipped_scene)
    sim = build_simulation(scene)
    kinds = {type(st) for st in sim.plan.stages}
    sph = scene.sph is not None and bool(scene.bodies)
    walls = {bd.kind for bd in scene.boundaries}
    called = {
        stages.Gravity: sph and scene.run.gravity is not None,
        PounderContact: scene.impactor is not None, PounderMotion: scene.impactor is not None,
        stages.MirrorGhosts: bool(walls & {"symmetry", "no_slip"}),
        stages.RefreshGhosts: bool(walls & {"symmetry", "no_slip"}),
        stages.LennardJonesWalls: "lennard_jones" in walls,
        stages.PrescribedVelocity: bool(scene.supports),
        stages.KernelGradientCorrection: sph and scene.sph.kernel_correction,
        CorrectedMomentum: sph and scene.sph.momentum_correction,
        ArtificialStress: sph and scene.sph.artificial_stress is not None,
        stages.VariableSmoothingLength: sph and scene.sph.smoothing_length == "variable",
        stages.MomentumAndEnergy: sph, stages.LeapFrog: sph,
        FarFieldStep: scene.far_field is not None,
        SurfaceLoad: scene.far_field is not None and scene.far_field.load is not None,
        BandForcesToFarField: sph and scene.far_field is not None,
        BandKinematics: sph and scene.far_field is not None,
    }
    for kind, wanted in called.items():
        assert (kind in kinds) == wanted, (kind.__name__, wanted)
