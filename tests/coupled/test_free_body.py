"""A free-floating 2-D body, half FE half SPH, overlapping in a transition band: no gravity,
no boundary, no dissipation, set moving and spinning.

References: conservation of linear momentum (Newton's third law holds pair by pair and the
shape functions are a partition of unity: total momentum of particles plus nodes constant
to 1e-12 relative over 2000 steps) and of energy (no dissipation: drift below 0.5%), with
the far field on the common step and subcycled (2 substeps of 0.35 of its stable one)."""
import numpy as np
import pytest

from tests.helpers import band_column_scene, simulation

DX = 0.02
L_FE, WIDTH, L = 0.5, 0.2, 1.0
BAND, ZONE = 6 * DX, 3 * DX
RHO, E, NU = 2000.0, 5.0e7, 0.25
V, OMEGA, CENTRE = np.array([0.5, 0.2]), 0.2, np.array([0.5, 0.1])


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
    # 2000 steps of either side: the far field's own round-off (a spinning body's K u)
    # is the floor, 1.2e-12 over 4000 steps of it alone
    k = 0
    while sim.ctx.step < 2000 and ff.step_count < 2000:
        sim.step()
        k += 1
        if k % 20 == 0:
            row = sim.record()
            dp = max(dp, np.linalg.norm([row["momentum_x"], row["momentum_y"]] - p0))
            drift = max(drift, abs(row["total_energy"] - e0))
    assert np.linalg.norm(p0) > 0 and e0 > 0
    assert dp < 1e-12 * np.linalg.norm(p0), dp / np.linalg.norm(p0)
    assert drift < 0.005 * e0, drift / e0
