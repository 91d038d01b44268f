"""The crater scene with Rayleigh material damping on both sides of the band ([damping],
docs/damping.md): the particles and the far field take the same a0, a1, and the run's
budget still closes.

References: energy conservation, the budget E(t) - E(0) - W_ext = 0 with the damping's
dissipation as a term of it (damped_energy: the particles' mass part and the far field's
damping; the particles' stiffness part, damping_heat, is in their internal energy); the
budget's bound is the coupled crater's (tests/stability/cases.py, 2%). The damping only
takes energy out: what it dissipates is positive and below the pounder's impact energy.
"""
import numpy as np

from core.damping import rayleigh_coefficients
from coupling.far_field import far_field_options
from coupling.scene import load_scene
from tests.stability.cases import ROOT, assert_stable, run_scene

DAMPING = ["damping.ratio=0.05", "damping.frequencies=[2.0, 40.0]"]


def test_far_field_takes_the_scenes_damping():
    """The far field's Rayleigh coefficients are those of the scene's [damping], the same
    the particles' stages take; without the section they are zero."""
    scene = load_scene(str(ROOT / "scenes" / "dr_crater.toml"), DAMPING)
    a0, a1 = rayleigh_coefficients(0.05, 2.0, 40.0)
    opts = far_field_options(scene)
    assert (opts.rayleigh_mass, opts.rayleigh_stiffness) == (a0, a1)
    bare = far_field_options(load_scene(str(ROOT / "scenes" / "dr_crater.toml")))
    assert (bare.rayleigh_mass, bare.rayleigh_stiffness) == (0.0, 0.0)


def test_damped_crater_closes_its_budget(tmp_path):
    """dr_crater at 250 mm to 0.42 s with 5% damping over 2-40 Hz. Measured: budget
    5.96e-3 (undamped 5.95e-3), damped_energy 1.1 kJ and damping_heat 1.0 kJ of the 73 kJ
    impact; crater 0.437 m (undamped 0.444), PPV at 2 m 0.111 m/s (0.116)."""
    run = run_scene("dr_crater", tmp_path / "run", ["sph.spacing=250"] + DAMPING)
    assert_stable(run, crater=0.1)
    h = run.history
    impact = h["impactor_kinetic_energy"][0]
    damped, heat = h["damped_energy"], h["damping_heat"]
    assert damped[-1] > 0.0 and heat[-1] > 0.0
    assert damped[-1] + heat[-1] < impact
    # dissipation never runs backwards by more than round-off of a step's energy
    assert np.all(np.diff(damped + heat) > -1e-9 * impact)
