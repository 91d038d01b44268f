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
