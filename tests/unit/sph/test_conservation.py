"""Conservation laws of the SPH discretisation.

- Closed system (no walls, no gravity): total linear momentum is conserved to round-off,
  since every pair force of eq. (18) is antisymmetric (issue: 1e-12 relative, 1000 steps).
- Total energy KE + sum m e is conserved by eq. (11) + (18) up to the time discretisation.
- A mirror (symmetry) plane parallel to gravity does no work: the mirrored system conserves
  energy and is twice the real one, so the ghost pairs' energy input sums to zero. A floor
  (a plane gravity crosses) gives its ghosts the hydrostatic lift of their pressure
  (sph/boundaries.py), so its pairs are no longer mirror images: a floor at rest does no
  work in the continuum, and the discrete work it books converges to zero with the spacing.
"""
import numpy as np

from tests.helpers import simulation

RINGS = {
    "dimension": 2,
    "run": {"end_time": 1.0, "cfl": 0.3},
    "sph": {"spacing": 0.002, "smoothing_ratio": 1.3, "artificial_stress": {"epsilon": 0.3}},
    "materials": {"rubber": {"model": "elastic", "density": 1.0, "youngs_modulus": 1e7,
                             "poisson_ratio": 0.3975}},
    "bodies": [
        {"material": "rubber", "shape": "annulus", "center": [-0.041, 0.003],
         "inner_radius": 0.03, "outer_radius": 0.04, "velocity": [237.9, 10.0],
         "angular_velocity": 2000.0},
        {"material": "rubber", "shape": "annulus", "center": [0.041, 0.0],
         "inner_radius": 0.03, "outer_radius": 0.04, "velocity": [-237.9, 0.0]},
    ],
}


def test_closed_system_conserves_momentum_to_round_off():
    """Conservation law: sum_i m_i v_i constant; 1000 steps through the rings' impact."""
    sim = simulation(RINGS)
    ps = sim.particles
    p0 = (ps.m[:, None] * ps.v).sum(axis=0)
    scale = np.sum(ps.m * np.linalg.norm(ps.v, axis=1))
    e0 = 0.5 * np.sum(ps.m * np.sum(ps.v ** 2, axis=1))
    for _ in range(1000):
        sim.step()
    p1 = (ps.m[:, None] * ps.v).sum(axis=0)
    assert np.linalg.norm(p1 - p0) / scale < 1e-12
    # the rings did collide: a good part of the kinetic energy is now internal energy
    ke = 0.5 * np.sum(ps.m * np.sum(ps.v ** 2, axis=1))
    ie = np.sum(ps.m * ps.e)
    assert ie > 0.05 * e0
    assert abs(ke + ie - e0) / e0 < 1e-3   # energy: KE + internal, eq. (11)


def _column_on_a_floor(spacing, gravity):
    return {
        "dimension": 2,
        "run": {"end_time": 1.0, "cfl": 0.3, "gravity": [0.0, gravity]},
        "sph": {"spacing": spacing},
        "materials": {"m": {"model": "elastic", "density": 2000.0, "youngs_modulus": 5e6,
                            "poisson_ratio": 0.3}},
        "bodies": [{"material": "m", "shape": "box", "min": [0.0, 0.0], "max": [0.2, 0.4],
                    "velocity": [0.0, -0.5]}],
        "boundaries": [{"kind": "symmetry", "point": [0.0, 0.0], "normal": [0.0, 1.0]}],
    }


def _run_to(raw, t_end):
    sim = simulation(raw)
    first = sim.record()
    while sim.ctx.time < t_end:
        sim.step()
    return sim, first, sim.record()


def test_mirror_plane_does_no_work_and_takes_the_reaction():
    """A column falling onto a symmetry floor: without gravity (no lift) the floor's work
    (the ghost pairs' energy input) is zero to round-off while its impulse stops the
    column. Under gravity the lift makes that work a discretisation error. Reference: a
    wall at rest does no work. So the booked work must not be what sets the budget's
    error: under a fifth of the time integration's drift of the balance (measured at
    0.1 s: 7% at 40 mm, 8% at 20 mm, 4% at 10 mm), and it must fall with the spacing
    (3.3e-4 -> 9.4e-5 J from 20 to 10 mm). The budget (KE + internal + potential - work)
    closes to 2e-3 and momentum to 1e-12."""
    sim, first, row = _run_to(_column_on_a_floor(0.02, 0.0), 0.1)
    assert abs(row["external_work"]) < 1e-12 * row["kinetic_energy"] + 1e-15
    assert row["impulse_y"] > 0.0   # the floor pushed back
    work = {}
    for dx in (0.02, 0.01):
        sim, first, row = _run_to(_column_on_a_floor(dx, -9.81), 0.1)
        assert row["impulse_y"] > 0.0
        assert sim.budget.energy_error < 2e-3 and sim.budget.momentum_error < 1e-12
        work[dx] = abs(row["external_work"])
        drift = abs(row["energy_balance"] - first["energy_balance"])
        assert work[dx] < 0.2 * drift, (dx, work[dx], drift)
    assert work[0.01] < 0.5 * work[0.02], work
