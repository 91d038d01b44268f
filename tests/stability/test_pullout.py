"""The pounder pulled back out of its crater after the impact ([impactor] pull_time,
pull_velocity; coupling/impactor.py): the paper's pounder at 7 m/s on Table 1's soil, SPH
only (scenes/pounder_sph.toml), at rest in a 0.45 m crater by 0.25 s, then lifted at 2 m/s
to 0.6 s, its bottom 0.18 m above the ground at the end.

References and bounds: energy conservation, budget closed to 2%, the crane's work booked as
external work (the same bound as without the pull; measured 2.8e-3 with and without);
mass conservation, rho / rho0 in (1/e, 2); contact, no particle centre deeper in the
pounder than half a spacing; no centre beyond a wall; every output finite
(tests/stability/cases.py). And what a pull-out could break:
- tension: the soil has no tensile strength (Table 1, tensile cutoff 0), so no particle's
  pressure may fall below -cutoff (the cutoff is exact: measured min p = 0);
- cutoff, no suction: the contact only pushes, so the soil must not follow the pounder up:
  the crater keeps 90% of its depth at pull_time (measured 100%: 0.448 -> 0.450 m);
- no clumping: a tensile instability would draw pairs of particles together, to a fraction
  of a spacing, as the pounder leaves; after pull_time the nearest two centres stay at
  least 0.9 times as far apart as at pull_time (measured at 200 mm: 0.60 -> 0.58 spacing;
  at 100 mm: 0.40 -> 0.39). The impact itself brings pairs closer before the pull (at
  100 mm, 0.23 spacing at 0.13 s on the x = y diagonal under the pounder, at zero
  pressure, where the cohesionless soil carries no stress to keep them apart): not
  checked here, recorded.
"""
import numpy as np
import pytest

from tests.stability.cases import assert_stable, least_neighbour_distance, run_scene, spacing

PULL_TIME = 0.25
PULL = ["impactor.pull_time=0.25", "impactor.pull_velocity=2000.0", "run.end_time=0.6"]


def _check_pullout(run):
    got = assert_stable(run, crater=0.1)
    h = run.history
    pulled = h["time"] > PULL_TIME + 2.0 * h["dt"].max()
    assert np.all(h["impactor_vz"][pulled] == 2.0)
    assert h["impactor_penetration"][-1] < 0.0               # out of its crater
    at_pull = h["crater_depth"][np.searchsorted(h["time"], PULL_TIME)]
    assert h["crater_depth"][-1] > 0.9 * at_pull, (at_pull, h["crater_depth"][-1])
    cutoff = run.scene["materials"]["soil"]["tensile_cutoff"]
    nearest = []
    for points, fields in run.frames():
        assert fields["pressure"].min() >= -cutoff
        nearest.append(least_neighbour_distance(points))
    start = np.searchsorted(h["time"], PULL_TIME)       # the output at pull_time
    assert min(nearest[start:]) > 0.9 * nearest[start], (nearest[start], min(nearest[start:]))
    got["nearest"] = (nearest[start] / spacing(run), min(nearest[start:]) / spacing(run))
    return got


def test_pounder_pulled_out_of_its_crater(tmp_path):
    _check_pullout(run_scene("pounder_sph", tmp_path / "run", ["sph.spacing=200"] + PULL))


@pytest.mark.long
def test_pounder_pulled_out_of_its_crater_at_100_mm(tmp_path):
    _check_pullout(run_scene("pounder_sph", tmp_path / "run", PULL))
