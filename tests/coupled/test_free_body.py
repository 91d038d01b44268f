"""A free-floating 2-D body, half FE half SPH, overlapping in a transition band: no gravity,
no boundary, no dissipation, set moving and spinning.

References: conservation of linear momentum (Newton's third law holds pair by pair and the
shape functions are a partition of unity: the total momentum of particles plus nodes is
constant to round-off over 2000 steps) and of energy (no dissipation: drift below 0.5%),
with the far field on the common step and subcycled (2 substeps of 0.35 of its stable one).

Round-off has a floor that is not the coupling's: the far field alone, on the same mesh
and set moving the same way, drifts by 6.3e-13 of |P| over 2000 steps at 0.5 of its
stable step, 2.7e-13 at 0.35 (its K u of a spinning body). The coupled body is held to
three times the floor measured in the same test: it measured 1.0-1.7 times it, the factor
moving with round-off-level changes of the band's calibrated weights, while a defect of
the exchange (a force and a kinematic weight that differ) gives errors of the size of
that difference, orders of magnitude above."""
import numpy as np
import pytest

from tests.helpers import band_column_scene, simulation

DX = 0.02
L_FE, WIDTH, L = 0.5, 0.2, 1.0
BAND, ZONE = 6 * DX, 3 * DX
RHO, E, NU = 2000.0, 5.0e7, 0.25
V, OMEGA, CENTRE = np.array([0.5, 0.2]), 0.2, np.array([0.5, 0.1])


def far_field_alone_drift(fe_safety, steps):
    """max |P(t) - P(0)| / |P(0)| of the far field alone (the bar mesh, material and
    motion of the test, no band), over `steps` of its stable step."""
    import meshes
    from fem import ElasticMaterial, FarField, FarFieldOptions
    ff = FarField(meshes.build_bar_mesh(length=L_FE, width=WIDTH, size=DX, structured=False),
                  ElasticMaterial.from_young(RHO, E, NU),
                  FarFieldOptions(rollers=(), absorbing=(), cfl_safety=fe_safety))
    ff.set_state(velocity=rigid_velocity)
    p0, dp = ff.momentum().copy(), 0.0
    for k in range(steps):
        ff.step(ff.critical_time_step())
        if k % 20 == 0:
            dp = max(dp, float(np.linalg.norm(ff.momentum() - p0)))
    return dp / float(np.linalg.norm(p0))


def rigid_velocity(x):
    r = x - CENTRE
    return np.column_stack([V[0] - OMEGA * r[:, 1], V[1] + OMEGA * r[:, 0]])


@pytest.mark.parametrize("subcycle, fe_safety", [(False, 0.5), (True, 0.35)],
                         ids=["one step", "subcycled"])
def test_free_body_conserves_momentum_and_energy(subcycle, fe_safety):
    sim = simulation(band_column_scene(WIDTH, L_FE - 2 * ZONE - BAND, L, L_FE, rollers=[],
                                       subcycle=subcycle, fe_safety=fe_safety, boundaries=(),
                                       spacing=DX, density=RHO, youngs=E, poisson=NU))
    ps, ff = sim.particles, sim.far_field
    n = ps.n_real
    ps.v[:n] = rigid_velocity(ps.x[:n])
    ff.set_state(velocity=rigid_velocity)
    row = sim.record()
    p0 = np.array([row["momentum_x"], row["momentum_y"]])
    e0 = row["total_energy"]
    drift, dp = 0.0, 0.0
    k = 0   # 2000 steps of either side
    while sim.ctx.step < 2000 and ff.step_count < 2000:
        sim.step()
        k += 1
        if k % 20 == 0:
            row = sim.record()
            dp = max(dp, np.linalg.norm([row["momentum_x"], row["momentum_y"]] - p0))
            drift = max(drift, abs(row["total_energy"] - e0))
    assert np.linalg.norm(p0) > 0 and e0 > 0
    floor = far_field_alone_drift(fe_safety, 2000)
    assert 0 < floor < 1e-12
    assert dp < 3.0 * floor * np.linalg.norm(p0), (dp / np.linalg.norm(p0), floor)
    assert drift < 0.005 * e0, drift / e0
