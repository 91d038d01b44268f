"""Every shipped scene, 40 steps with a history row each step, against the histories the
scenes gave before the architecture was redesigned (tests/scenes/reference/*.csv, written
at commit 839d759 by `crater run SCENE --max-steps 40 --set run.output_every=1e-12
--set run.field_output=false`, 2 numba threads). Recorded again since: dr_crater when its
near field grew to 2.4 x 2.7 m and its soil cylinder to 6 m (docs/accuracy.md);
soil_column, pounder_sph and column_collapse when the geostatic start became an
equilibrium of the discrete equations and floor ghosts got the hydrostatic lift (docs/sph.md,
section 3: soil_column's kinetic energy at step 40 fell from 1.7e-4 J to 1e-28 J,
pounder_sph's from 0.063 J to 4e-27 J; column_collapse moved by the lift alone); dr_crater
again when its geostatic start became an equilibrium of the coupled discrete equations
(docs/coupling.md, section 3: its soil's kinetic energy at step 40 fell from 0.016 J to
1e-18 J).

Reference: those recorded histories. The redesign left the arithmetic of four scenes
unchanged (bitwise) and moved three by round-off: dr_crater by 1e-11 of a column's scale
(the band calibration's point location now uses the one barycentric formula of
meshes/simplex.py, and its weight sensitivity the shared pair helpers of sph/pairs.py),
elastic_rings and oscillating_plate by 1e-16 (the artificial stress forms its pair
gradient the shared way). Each column must agree to 1e-9 of its scale, enough for summation-order round-off
and nothing more: an energy's scale is the run's largest total or kinetic energy, a
momentum's or impulse's the run's largest sum of |m v| or the largest momentum or impulse
component (a component that stays zero by symmetry is round-off of that), any other
column's its own largest magnitude.
"""
import csv
import os

import numpy as np
import pytest

from coupling.build import build_simulation
from coupling.scene import load_scene

REFERENCE = os.path.join(os.path.dirname(__file__), "reference")
STEPS = 40


def _reference(name):
    with open(os.path.join(REFERENCE, f"{name}.csv")) as f:
        rows = list(csv.DictReader(f))
    return {c: np.array([float(r[c]) for r in rows]) for c in rows[0]}


def test_every_shipped_scene_has_a_reference(shipped_scene):
    name = os.path.splitext(os.path.basename(shipped_scene))[0]
    assert os.path.exists(os.path.join(REFERENCE, f"{name}.csv")), name


@pytest.mark.parametrize("name", sorted(os.path.splitext(f)[0] for f in os.listdir(REFERENCE)))
def test_history_equals_the_reference(name, scene_path):
    ref = _reference(name)
    sim = build_simulation(load_scene(scene_path(name), ["run.output_every=1e-12",
                                                         "run.field_output=false"]))
    sim.run(None, max_steps=STEPS)
    rows = sim.history
    assert len(rows) == STEPS + 1 == len(ref["time"])
    energy = max(np.abs(ref["total_energy"]).max(), np.abs(ref["kinetic_energy"]).max())
    momentum = max(sim.budget.momentum_scale,
                   *(np.abs(v).max() for c, v in ref.items() if c.startswith(("momentum", "impulse"))))
    for col, expected in ref.items():
        got = np.array([r[col] for r in rows], dtype=float)
        if col.endswith(("energy", "work", "balance")):
            scale = energy
        elif col.startswith(("momentum", "impulse")):
            scale = momentum
        else:
            scale = np.abs(expected).max()
        err = np.abs(got - expected).max() / max(scale, 1e-300)
        assert err <= 1e-9, (col, err)
