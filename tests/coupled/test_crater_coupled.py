"""The pounder on the coupled model (SPH near field in the elastic far field).

References: conservation of energy -- the pounder's lost kinetic and potential energy
equals the energy that entered the soil, SPH and far field (kinetic, internal, strain,
potential, contact, absorbed by the dashpots), within 2% (the issue); contact -- no particle
centre ends inside the pounder deeper than half a spacing; the crater scene at a test
resolution finishes with a positive, finite crater depth and a closed budget.
"""
import copy
import json
import math

import pytest

from tests.coupled.test_coupled_section import SECTION
from tests.helpers import crater, set_args, simulation
from coupling.impactor import PounderMotion


def soil_and_pounder_energies(sim, first, last):
    """(energy the pounder lost, energy the soil gained) [J, per metre in 2-D]."""
    pounder = sim.plan.first(PounderMotion).pounder
    g = -sim.scene.run.gravity[-1]
    pe_pounder = pounder.mass * g * (pounder.z_bottom - pounder.z_bottom0)
    lost = first["impactor_kinetic_energy"] - last["impactor_kinetic_energy"] - pe_pounder
    soil = sum(last[k] - first[k] for k in ("kinetic_energy", "internal_energy",
                                            "fem_kinetic_energy", "fem_strain_energy",
                                            "absorbed_energy"))
    soil += last["contact_energy"] + (last["potential_energy"] - pe_pounder - first["potential_energy"])
    return lost, soil, pounder


def test_coupled_pounder_energy_enters_the_soil():
    raw = copy.deepcopy(SECTION)
    raw["run"]["end_time"] = 0.15
    raw["impactor"] = {"velocity": 7.0}
    sim = simulation(raw)
    rows = []
    sim.run(type("W", (), {"write_output": lambda self, s, row: rows.append(row)})())
    lost, soil, pounder = soil_and_pounder_energies(sim, rows[0], rows[-1])
    assert lost > 0.5 * rows[0]["impactor_kinetic_energy"]     # it hit and slowed down
    assert rows[-1]["fem_kinetic_energy"] + rows[-1]["absorbed_energy"] > 0.0  # it reached the far field
    assert abs(soil - lost) / lost < 0.02, (soil, lost)
    assert pounder.max_depth < 0.5 * raw["sph"]["spacing"]
    assert rows[-1]["crater_depth"] > 0.1


def test_crater_scene_at_test_resolution(tmp_path, scene_path):
    """scenes/dr_crater.toml at 250 mm spacing to 0.1 s through `crater run`: it finishes,
    the crater depth is positive and finite, the budget closes within 2%, the receivers
    report peak velocities; `crater check` reports the 3-D band calibrated: a uniform
    stress, out of balance by about 0.1 of the band force before, is an equilibrium to
    1e-7 of it after (1.1e-8 measured). The bound is what the rest state can bear: a band
    node carries a few times its weight in band force, so 1e-7 of it accelerates the node
    by under 1e-6 g, 4e-6 m/s over the run, 0.1% of the 3 mm/s vibration limit."""
    args = [scene_path("dr_crater"),
            *set_args(["sph.spacing=250"] + ["run.end_time=0.1"])]
    r = crater("check", *args, cwd=tmp_path)
    assert r.returncode == 0, r.stderr[-2000:]
    line = next(x for x in r.stdout.splitlines() if "uniform-stress imbalance" in x)
    before, after = (float(v) for v in
                     line.split("imbalance ")[1].split(";")[0].split(" -> "))
    assert before > 0.05 and after < 1e-7, line
    r = crater("run", *args, "-o", str(tmp_path / "out"), cwd=tmp_path)
    assert r.returncode == 0, r.stderr[-2000:]
    summary = json.load(open(tmp_path / "out" / "summary.json"))
    assert summary["status"] == "done"
    assert 0.0 < summary["crater_depth"] < 1.8 and math.isfinite(summary["crater_depth"])
    assert summary["energy_error"] < 0.02
    assert set(summary["ppv"]) == {"r2", "r3", "r4"} and summary["ppv"]["r2"] > 0.0
    assert summary["fem_nodes"] > 0


@pytest.mark.parametrize("override, words", [
    ("impactor.gap=-100", "impactor.gap"),                         # pounder inside the ground
    ('far_field.material="soil"', "the far field is linear elastic"),  # MAT_005 in the FE
    ('far_field.material="steel"', "unknown material 'steel'"),
    ("far_field.element_size=400", "within a factor of two"),       # mesh vs spacing
])
def test_crater_scene_bad_input_exits_2_with_one_line(tmp_path, scene_path, override, words):
    """The issue's bad input on the crater scene: exit code 2, one line naming the
    problem, nothing written."""
    out = tmp_path / "never"
    r = crater("run", scene_path("dr_crater"), "-o", str(out), "--set", override,
               cwd=tmp_path)
    assert r.returncode == 2, r.stderr[-2000:]
    lines = r.stderr.strip().splitlines()
    assert len(lines) == 1 and words in lines[0], lines
    assert not out.exists()


def test_receivers_read_the_same_ground_across_the_band(scene_path):
    """Surface receivers every spacing from the near field's edge through the band's
    alpha = 0 zone and the band into the far field (the crater scene at 250 mm, near field
    1.5 m, to 0.25 s). Reference: on the surface of a half-space the peak velocity from a
    surface impact falls monotonically with the distance (geometric spreading of the body
    and Rayleigh waves, Lamb 1904); a reading that dips where the far field's cells carry
    no soil (their massless nodes are held) breaks it. Those in the alpha = 0 zone read
    the particles, the rest the far field."""
    from coupling.scene import load_scene
    from coupling.build import build_simulation
    radii = [1.625, 1.875, 2.125, 2.375, 2.625, 2.875]        # m; the zone ends at 2.25 m
    overrides = ["sph.spacing=250", "run.end_time=0.25", "far_field.near_field_radius=1500",
                 "far_field.near_field_depth=1750"]
    overrides += [f"receivers.q{k}=[{1000 * r}, 0.0, 0.0]" for k, r in enumerate(radii)]
    sim = build_simulation(load_scene(scene_path("dr_crater"), overrides))
    names = [f"q{k}" for k in range(len(radii))]
    assert [sim.receiver_source[n] == "far field" for n in names] == [r > 2.25 for r in radii]
    sim.run()
    ppv = [sim.ppv[n] for n in names]
    assert all(a > b > 0.0 for a, b in zip(ppv, ppv[1:])), ppv
