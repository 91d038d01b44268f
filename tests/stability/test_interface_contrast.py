"""A far field 100 times stiffer than the near field: the crater scene
(scenes/dr_crater.toml) with the far field's shear and bulk moduli times 100, an impedance
ten times the soil's at the interface (sqrt(rho M) with M times 100): nine elevenths of a
wave's amplitude comes back at it. The far field's stable step is then 34 times shorter than
the SPH step (2.5e-5 s against 8.4e-4 s at 250 mm), its substeps as many.

References and bounds (tests/stability/cases.py): energy conservation, budget closed to 2%
(the coupled budget of docs/coupling.md, section 2: band forces internal, the dashpots' work
absorbed); mass conservation, rho / rho0 in (1/e, 2); contact, no particle centre deeper in
the pounder than half a spacing; no free particle more than half a spacing into the far
field; no centre beyond a symmetry plane; every output finite; a crater.
"""
import pytest

from tests.stability.cases import assert_stable, run_scene

STIFF_FAR_FIELD = ["materials.far_soil.shear_modulus=3447.4",
                   "materials.far_soil.bulk_modulus=1502.4"]


def test_far_field_100_times_stiffer(tmp_path):
    """The scene as shipped but for the far field's moduli, at 250 mm to 0.42 s, 34
    far-field substeps per SPH step. The pounder's contact stiffness is the soil's
    (Model.pounder takes the P-wave modulus of the materials with particles; it took the
    far field's, a spring 100 times too stiff for the step, omega dt = 5.4, and the budget
    broke to 0.92 with exit 0)."""
    assert_stable(run_scene("dr_crater", tmp_path / "run", ["sph.spacing=250"] + STIFF_FAR_FIELD),
                  crater=0.1)


@pytest.mark.long
def test_far_field_100_times_stiffer_at_150_mm(tmp_path):
    assert_stable(run_scene("dr_crater", tmp_path / "run", STIFF_FAR_FIELD), crater=0.1)
