"""The pounder at 30 m/s and at 1 m/s at first contact (the paper's is 7 m/s: Danilewicz &
Sikora, section 5) on Table 1's soil, SPH only: scenes/pounder_sph.toml, a quarter model in
a walled 3 m box, to the scene's 0.42 s.

References and bounds (tests/stability/cases.py): energy conservation, the budget closed to
2% (the pounder tests' bound); mass conservation, rho / rho0 in (1/e, 2) (the least a
particle leaving the soil keeps by eq. (9); compaction to the grains); the contact, no
particle centre deeper in the pounder than half a spacing (the issue); no centre beyond a
wall; every output finite; a crater. Small runs at 200 mm (3,375 particles) in
`make test`, the scene's own 100 mm (27,000) in the long ones.
"""
import pytest

from tests.stability.cases import assert_stable, run_scene

SMALL = ["sph.spacing=200"]


def _fast(tmp_path, spacing):
    return run_scene("pounder_sph", tmp_path / "v30", spacing + ["impactor.velocity=30000.0"])


def _slow(tmp_path, spacing):
    # a fall from rest over the default gap, half a spacing (100 mm), alone gives 1.4 m/s
    return run_scene("pounder_sph", tmp_path / "v1",
                     spacing + ["impactor.velocity=1000.0", "impactor.gap=20.0"])


def test_pounder_at_30_m_per_s(tmp_path):
    """18 times the paper's impact energy. Measured at 200 mm: budget 4.4e-3; rho/rho0
    0.52-1.38 (the least in ejecta thrown 2 m up, the largest under the pounder); no
    particle centre inside the pounder; none nearer a wall than 0.23 spacing; crater
    1.75 m, the pounder's bottom 1.85 m down (its height is 1.8 m)."""
    assert_stable(_fast(tmp_path, SMALL), crater=0.5)


def test_pounder_at_1_m_per_s(tmp_path):
    """A 49th of the paper's impact energy. Measured at 200 mm: budget 1.3e-3, rho/rho0
    0.57-1.05, crater 0.12 m."""
    assert_stable(_slow(tmp_path, SMALL), crater=0.05)


@pytest.mark.long
def test_pounder_at_30_m_per_s_at_100_mm(tmp_path):
    assert_stable(_fast(tmp_path, []), crater=0.5)


@pytest.mark.long
def test_pounder_at_1_m_per_s_at_100_mm(tmp_path):
    assert_stable(_slow(tmp_path, []), crater=0.05)
