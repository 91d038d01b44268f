"""MAT_005 soil column at rest under gravity (scenes/soil_column.toml).

Reference: static equilibrium. A column started in the geostatic state (sigma_v = -rho g
depth, sigma_h = K0 sigma_v) between frictionless walls must stay at rest: the issue asks for
a settlement under 1% of a particle spacing over 1 s of simulated time. Measured since the
start became a discrete equilibrium (docs/sph.md, section 3): no settlement at all, peak
speed 1e-15 m/s, the energy budget closed to 1.1e-14 of its scale (the column's preload
strain energy), momentum to 8.4e-10 of gravity's impulse over a step (before: 7.6e-6 m at
the top, 1.3e-3).
"""
import os

import numpy as np

from coupling.build import build_simulation
from coupling.scene import load_scene

SCENE = os.path.join(os.path.dirname(__file__), "..", "..", "..", "scenes", "soil_column.toml")


def test_column_at_rest_settles_less_than_one_percent_of_a_spacing():
    sim = build_simulation(load_scene(SCENE))
    ps = sim.particles
    dx = sim.scene.sph.spacing
    top = ps.x[: ps.n_real, 1] > ps.x[: ps.n_real, 1].max() - 0.5 * dx
    y0 = ps.x[: ps.n_real, 1].copy()
    sim.run(None)
    assert sim.ctx.time == 1.0
    settlement = np.abs(ps.x[: ps.n_real, 1] - y0).max()
    assert settlement < 0.01 * dx, settlement
    assert np.abs(ps.x[: ps.n_real, 1][top] - y0[top]).max() < 0.01 * dx
    # at rest: kinetic energy negligible against the elastic energy of the geostatic state
    v = ps.v[: ps.n_real]
    assert np.abs(v).max() < 1e-3
    assert sim.budget.momentum_error < 1e-9
