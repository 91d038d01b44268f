"""The rigid pounder on SPH soil (plane strain, small): energy conservation -- the pounder's
lost kinetic and potential energy equals the energy that entered the soil (kinetic, internal,
potential, contact) within 2% (issue); momentum -- P(t) - P(0) equals the impulse of gravity,
the floor and walls, and the guide that keeps the pounder on its axis; contact -- no particle
centre ends inside the pounder deeper than half a spacing."""
import copy

import numpy as np

from tests.helpers import TABLE1_SOIL, simulation
from coupling.impactor import PounderMotion

SOIL = TABLE1_SOIL
SCENE = {
    "dimension": 2,
    "run": {"end_time": 0.12, "gravity": [0.0, -9.81]},
    "sph": {"spacing": 0.1},
    "materials": {"soil": SOIL},
    "bodies": [{"material": "soil", "shape": "box", "min": [0.0, -2.0], "max": [2.0, 0.0]}],
    "initial_stress": {"surface": 0.0},
    "boundaries": [{"kind": "symmetry", "point": [0.0, 0.0], "normal": [1.0, 0.0]},
                   {"kind": "symmetry", "point": [2.0, 0.0], "normal": [-1.0, 0.0]},
                   {"kind": "symmetry", "point": [0.0, -2.0], "normal": [0.0, 1.0]}],
    "impactor": {"velocity": 7.0},
}


def test_pounder_energy_enters_the_soil_and_momentum_is_booked():
    sim = simulation(copy.deepcopy(SCENE))
    rows = []
    sim.run(type("W", (), {"write_output": lambda self, s, row: rows.append(row)})())
    first, last = rows[0], rows[-1]
    pounder = sim.plan.first(PounderMotion).pounder
    lost = (first["impactor_kinetic_energy"] - last["impactor_kinetic_energy"]
            - pounder.mass * 9.81 * (pounder.z_bottom - pounder.z_bottom0))
    soil = (last["kinetic_energy"] + last["internal_energy"] + last["contact_energy"]
            + (last["potential_energy"] - pounder.mass * 9.81 * (pounder.z_bottom - pounder.z_bottom0)))
    assert lost > 0.5 * first["impactor_kinetic_energy"]      # it did hit and slow down
    assert abs(soil - lost) / lost < 0.02
    assert sim.budget.energy_error < 0.02
    assert sim.budget.momentum_error < 1e-10
    assert pounder.max_depth < 0.5 * SCENE["sph"]["spacing"]
    assert last["crater_depth"] > 0.1
    assert last["impactor_penetration"] > 0.1


def test_pounder_starts_above_the_ground_with_the_speed_at_contact():
    """It falls the gap under gravity: v^2 = v0^2 + 2 g gap, so 7 m/s at first contact."""
    sim = simulation(copy.deepcopy(SCENE))
    pounder = sim.plan.first(PounderMotion).pounder
    gap = pounder.z_bottom - pounder.contact_radius - pounder.ground
    assert gap > 0
    assert abs(np.sqrt(pounder.velocity ** 2 + 2 * 9.81 * gap) - 7.0) < 1e-12
