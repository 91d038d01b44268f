"""A long run: the crater scene (scenes/dr_crater.toml, SPH near field, elastic far field
with absorbing boundaries, the paper's pounder at 7 m/s) to 2 s, five times the scene's end:
the pounder comes to rest, the motion dies out, nothing drifts, the budget stays closed.

References and bounds: energy conservation, budget closed to 2% over the whole 2 s (measured
3.1e-3 at 250 mm); mass conservation, rho / rho0 in (1/e, 2); contact, no particle centre
deeper in the pounder than half a spacing; no free particle more than half a spacing into
the far field; no centre beyond a symmetry plane; every output finite
(tests/stability/cases.py). And:
- at rest: the kinetic energy of the particles, the far field and the pounder falls, after
  1 s to under 1e-4 of the pounder's at impact (measured at 250 mm: 4.2 J at 1 s, 1.1 J at
  2 s, of 73 kJ), its mean over the last half second below that over [0.5 s, 1 s] (1.4 J
  against 16 J);
- no drift: the pounder moves less than 1 cm over the last second, under 1e-2 m/s at the
  end (measured: 3.9 mm, 3.1e-3 m/s at 250 mm; 1.5 mm, 1.5e-3 m/s at 150 mm, budget
  9.3e-4). That is not nothing: the whole far field sinks at a steady 1.5 mm/s (250 mm)
  and 1.3 mm/s (150 mm) (receivers r3, r4, 1-2 s), the soil under the pounder 2.4 and
  0.2 mm/s more. Likely, not measured apart: the absorbing boundary is dashpots alone, which
  carry the pounder's added weight (30.8 kN on the quarter) only by moving, at W / sum(rho
  c A) = 1.1 mm/s over the sides (S) and bottom (P), 2.9 mm/s over the bottom alone; and
  the walled box of scenes/pounder_sph.toml (no dashpots) creeps 1.4 mm/s under the
  pounder at 200 mm over 1.4-2 s.
"""
import numpy as np
import pytest

from tests.stability.cases import assert_stable, run_scene

LONG = ["run.end_time=2.0", "run.output_every=0.05"]


def _check_at_rest(run):
    got = assert_stable(run, crater=0.1)
    h = run.history
    t = h["time"]
    ke = h["kinetic_energy"] + h["fem_kinetic_energy"] + h["impactor_kinetic_energy"]
    impact = h["impactor_kinetic_energy"][0]
    assert ke[t >= 1.0].max() < 1e-4 * impact, ke[t >= 1.0].max()
    assert ke[t >= 1.5].mean() < ke[(t >= 0.5) & (t <= 1.0)].mean()
    z = h["impactor_z"]
    assert abs(z[-1] - z[np.searchsorted(t, 1.0)]) < 0.01
    assert abs(h["impactor_vz"][-1]) < 0.01
    return got


def test_crater_scene_to_2_s(tmp_path):
    _check_at_rest(run_scene("dr_crater", tmp_path / "run", ["sph.spacing=250"] + LONG))


@pytest.mark.long
def test_crater_scene_to_2_s_at_150_mm(tmp_path):
    _check_at_rest(run_scene("dr_crater", tmp_path / "run", LONG))
