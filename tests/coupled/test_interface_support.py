"""The interface is not a free surface: across the transition band every particle keeps a
full kernel support, its Shepard sum S_i = sum_j V_j W_ij (eq. 2, the kernel's partition
of unity) within 5% of 1 (the issue's criterion), band and far-field-side particles
included. Reference: eq. (2), S = 1 for a full support; the outer row of a free surface,
half a spacing inside it (the column's free end), has S = 0.78, which the criterion tells
apart. Measured: |S - 1| at most 2.4e-4 across the column's band, 8.1e-4 across the
crater scene's."""

import numpy as np

from coupling.band import near_field_distance
from coupling.build import build_simulation
from coupling.scene import load_scene
from coupling.calibration import build_neighbours
from sph.rates import compute_shepard_sum
from sph.stages import MomentumAndEnergy
from tests.coupled.test_band_column import DX, L, SPH_START, coupled_column


def shepard(sim):
    ps = sim.particles
    build_neighbours(sim.ctx, sim.plan.stages)
    kernel = next(st for st in sim.plan.stages if isinstance(st, MomentumAndEnergy)).kernel
    n = ps.n_total
    out = np.zeros(ps.n_real)
    compute_shepard_sum(kernel, ps.x[:n], ps.m[:n], ps.rho[:n], ps.h[:n], ps.nbr_start,
                        ps.nbr_index, ps.n_real, out)
    return out


def test_column_interface_keeps_a_full_support():
    """2-D column (tests/coupled/test_band_column.py): every particle a kernel support
    (2.4 dx) or more from the column's two ends, the band's and the free ones at the
    interface alike, has S within 5% of 1; the free end's particles do not."""
    sim = coupled_column()[0]
    s = shepard(sim)
    x = sim.particles.x[:sim.particles.n_real, 0]
    reach = 2.4 * DX + 1e-9
    inner = (x > SPH_START + reach) & (x < L - reach)
    band = ~sim.particles.free[:sim.particles.n_real]
    assert np.any(inner & band) and np.any(inner & ~band)
    assert np.abs(s[inner] - 1.0).max() < 0.05, np.abs(s[inner] - 1.0).max()
    assert s[x > L - 0.5 * DX].max() < 0.8   # the free end's outer row


def test_crater_scene_interface_keeps_a_full_support(scene_path):
    """dr_crater at 250 mm: every particle within a kernel support of the far field's
    interface (the near-field hole) or inside the band, and a support or more below the
    ground and from the SPH block's outer faces, has S within 5% of 1."""
    scene = load_scene(scene_path("dr_crater"), ["sph.spacing=250"])
    radius, depth = scene.bodies[0].radius, scene.bodies[0].length   # [m]
    sim = build_simulation(scene)
    s = shepard(sim)
    ps = sim.particles
    x = ps.x[:ps.n_real]
    dx = scene.sph.spacing
    reach = 2.4 * dx + 1e-9
    d = near_field_distance(scene.far_field, 3)(x)
    zone = 3 * dx
    near_interface = (d > -reach) & (d < zone + 6 * dx)
    away = ((x[:, 2] < -reach) & (np.linalg.norm(x[:, :2], axis=1) < radius - reach)
            & (x[:, 2] > -depth + reach))
    pick = near_interface & away
    assert pick.sum() > 100
    assert np.abs(s[pick] - 1.0).max() < 0.05, np.abs(s[pick] - 1.0).max()
