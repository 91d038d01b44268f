"""The optional SPH effects each do their one thing (analytic expectations)."""
import numpy as np
import pytest

from sph.rates import (apply_kernel_gradient_correction, compute_shape_matrix,
                       compute_velocity_gradient_and_density_rate)
from sph.neighbours import build_neighbour_list, order_rows_upper_first
from tests.helpers import simulation
from sph.stages import TaitPressure, VariableSmoothingLength


def _block(dim, n, dx):
    axes = [np.arange(n) * dx + 0.5 * dx] * dim
    g = np.meshgrid(*axes, indexing="ij")
    return np.stack([a.ravel() for a in g], axis=1)


@pytest.mark.parametrize("dim", [2, 3])
def test_kernel_correction_differentiates_linear_velocity_exactly_at_the_surface(dim):
    """Bonet & Lok (1999): L B^-1 is exact for v = A x, even where the support is cut by a
    free surface (corner particle), where the raw SPH gradient is off by tens of percent."""
    dx, h = 0.1, 0.13
    x = _block(dim, 6, dx)
    A = np.arange(1, dim * dim + 1, dtype=float).reshape(dim, dim) / 10.0
    v = x @ A.T
    n = len(x)
    m = np.full(n, 1000.0 * dx ** dim)
    rho = np.full(n, 1000.0)
    hh = np.full(n, h)
    start, index = build_neighbour_list(x, hh, n, 2.0)
    L = np.zeros((n, 3, 3))
    B = np.zeros((n, 3, 3))
    drho = np.zeros(n)
    upper = order_rows_upper_first(start, index, n)
    compute_velocity_gradient_and_density_rate(0, x, v, m / rho, rho, hh, start, index, upper, n,
                                               np.zeros((1, n, 9)), L, drho)
    compute_shape_matrix(0, x, m, rho, hh, start, index, n, B)
    corner = 0
    raw_error = np.abs(L[corner, :dim, :dim] - A).max() / np.abs(A).max()
    assert raw_error > 0.1
    apply_kernel_gradient_correction(dim, B, L)
    assert np.allclose(L[:, :dim, :dim], A[None], rtol=0, atol=1e-12 * np.abs(A).max())


def _box_scene(**sph):
    return {
        "dimension": 2, "run": {"end_time": 1.0},
        "sph": {"spacing": 0.01, **sph},
        "materials": {"m": {"model": "elastic", "density": 1000.0, "youngs_modulus": 1e6,
                            "poisson_ratio": 0.3}},
        "bodies": [{"material": "m", "shape": "box", "min": [0.0, 0.0], "max": [0.1, 0.1]}],
    }


def test_variable_smoothing_length_follows_density_within_bounds():
    """h = h0 (rho0/rho)^(1/d) clamped to [h_min, h_max] h0 (LS-DYNA HMIN/HMAX)."""
    sim = simulation(_box_scene(smoothing_length="variable", h_min=0.9, h_max=1.05))
    ps, ctx = sim.particles, sim.ctx
    stage = sim.plan.first(VariableSmoothingLength)
    ps.rho[: ps.n_real] = 1000.0 * np.linspace(0.5, 2.0, ps.n_real)
    stage(ctx)
    expected = ps.h0 * np.clip((1000.0 / ps.rho[: ps.n_real]) ** 0.5, 0.9, 1.05)
    assert np.allclose(ps.h[: ps.n_real], expected, rtol=1e-14)
    assert ps.h.min() == pytest.approx(0.9 * ps.h0[0]) and ps.h.max() == pytest.approx(1.05 * ps.h0[0])


def test_tait_fluid_pressure_and_sound_speed():
    """Tait: p = rho0 c0^2/gamma ((rho/rho0)^gamma - 1), c = c0 (rho/rho0)^((gamma-1)/2)."""
    raw = _box_scene()
    raw["materials"]["m"] = {"model": "tait", "density": 1000.0, "sound_speed": 20.0}
    sim = simulation(raw)
    ps = sim.particles
    stage = sim.plan.first(TaitPressure)
    ps.rho[: ps.n_real] = 1010.0
    stage(sim.ctx)
    assert ps.p[0] == pytest.approx(1000.0 * 400.0 / 7.0 * (1.01 ** 7 - 1.0), rel=1e-12)
    assert ps.c[0] == pytest.approx(20.0 * 1.01 ** 3, rel=1e-12)
    assert np.all(ps.s[: ps.n_real] == 0.0)


def test_lennard_jones_wall_stops_a_block_and_its_impulse_is_booked():
    """A block thrown at a repulsive wall (Monaghan 1994) turns back before crossing it;
    momentum: P(t) - P(0) equals the wall's recorded impulse to round-off."""
    raw = _box_scene()
    raw["bodies"][0]["velocity"] = [-2.0, 0.0]
    raw["bodies"][0]["min"], raw["bodies"][0]["max"] = [0.02, 0.0], [0.12, 0.1]
    raw["boundaries"] = [{"kind": "lennard_jones", "point": [0.0, 0.0], "normal": [1.0, 0.0]}]
    sim = simulation(raw)
    ps = sim.particles
    sim.record()
    for _ in range(3000):
        sim.step()
        assert ps.x[: ps.n_real, 0].min() > 0.0
    row = sim.record()
    assert row["momentum_x"] > 0.0    # it bounced
    assert sim.budget.momentum_error < 1e-10
