"""Soil ten times softer and ten times stiffer than Table 1 (shear modulus, unloading bulk
modulus and the loading curve scaled; density and yield surface kept) under the paper's
pounder at 7 m/s, SPH only (scenes/pounder_sph.toml). The soft soil's step is 3.2 times
longer, the stiff soil's 3.2 times shorter (eq. 19: c scales with the square root of the
moduli).

References and bounds (tests/stability/cases.py): energy conservation, budget closed to 2%;
mass conservation, rho / rho0 in (1/e, 2); contact, no particle centre deeper in the
pounder than half a spacing; no centre beyond a wall; every output finite; a crater.
Small runs at 200 mm in `make test` (the stiff one to 0.2 s: 1,850 steps), 100 mm in the
long ones.
"""
import pytest

from tests.stability.cases import assert_stable, run_scene, soil_scaled

SMALL = ["sph.spacing=200"]


def _soft(tmp_path, spacing):
    return run_scene("pounder_sph", tmp_path / "soft", spacing + soil_scaled(0.1))


def _stiff(tmp_path, spacing, end_time=0.2):
    return run_scene("pounder_sph", tmp_path / "stiff",
                     spacing + soil_scaled(10.0) + [f"run.end_time={end_time}"])


def test_soil_ten_times_softer(tmp_path):
    """Measured at 200 mm: budget 2.1e-3, rho/rho0 0.55-1.62 (the largest under the
    pounder, 1.1 m down), crater 1.0 m. Not checked, recorded: two particles on the axis
    under the pounder close to 0.01 spacing by 0.4 s (pairing in compression)."""
    assert_stable(_soft(tmp_path, SMALL), crater=0.5)


def test_soil_ten_times_stiffer(tmp_path):
    """Measured at 200 mm (1,727 steps to 0.2 s): budget 2.5e-3, rho/rho0 0.54-1.03,
    crater 0.23 m (the same at 0.42 s)."""
    assert_stable(_stiff(tmp_path, SMALL), crater=0.1)


@pytest.mark.long
def test_soil_ten_times_softer_at_100_mm(tmp_path):
    assert_stable(_soft(tmp_path, []), crater=0.5)


@pytest.mark.long
def test_soil_ten_times_stiffer_at_100_mm(tmp_path):
    assert_stable(_stiff(tmp_path, [], end_time=0.42), crater=0.1)
