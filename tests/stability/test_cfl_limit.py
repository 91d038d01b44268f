"""The largest C_CFL of eq. (19) that the scene accepts, 0.7 (run.cfl in (0, 0.7],
coupling/scene.py CFL_LIMIT), on the paper's pounder at 7 m/s, SPH only
(scenes/pounder_sph.toml).

References and bounds (tests/stability/cases.py): energy conservation, budget closed to 2%;
mass conservation, rho / rho0 in (1/e, 2); contact, no particle centre deeper in the
pounder than half a spacing; no centre beyond a wall; every output finite; a crater.
Measured at 200 mm, energy_error against C_CFL: 0.3: 2.8e-3, 0.5: 5.8e-3, 0.6: 7.3e-3,
0.7: 9.3e-3, 0.8: 2.6e-2, 0.9: 5.0e-2, 1.0: 0.155 (at 1.0 15.6 kJ of the pounder's 73.7 kJ
were created in the first 20 ms of contact, much of it by the penalty contact's leap-frog,
omega dt = 1.2; the run exited 0). So the range ends at 0.7.
"""
import pytest

from tests.helpers import crater
from tests.stability.cases import assert_stable, run_scene


def test_largest_accepted_cfl(tmp_path):
    """C_CFL = 0.7 at 200 mm: 523 steps (1,221 at the scene's 0.3); budget 9.3e-3,
    rho/rho0 0.55-1.10, crater 0.47 m."""
    assert_stable(run_scene("pounder_sph", tmp_path / "run", ["sph.spacing=200", "run.cfl=0.7"]),
                  crater=0.1)


def test_a_larger_cfl_is_refused(tmp_path, scene_path):
    """Above the limit the scene is refused (exit 2, one line naming the key), nothing run."""
    r = crater("run", scene_path("pounder_sph"), "-o", str(tmp_path / "never"),
               "--set", "run.cfl=0.8", cwd=tmp_path)
    assert r.returncode == 2 and "run.cfl" in r.stderr and "0.7" in r.stderr, r.stderr
    assert not (tmp_path / "never").exists()


@pytest.mark.long
def test_largest_accepted_cfl_at_100_mm(tmp_path):
    assert_stable(run_scene("pounder_sph", tmp_path / "run", ["run.cfl=0.7"]), crater=0.1)
