"""Oscillating cantilever plate: Gray, Monaghan & Swift (2001), "SPH elastic dynamics", Comput.
Methods Appl. Mech. Engrg. 190:6641-6662, section 6.1 (scenes/oscillating_plate.toml).

A plate L = 0.2 m long and H = 0.02 m thick (rho = 1000 kg/m^3, E = 2e6 Pa, nu = 0.3975,
plane strain), clamped at x = 0 (four particle layers behind x = 0 held at zero velocity), is
started with the first bending mode, tip speed 0.57 m/s (V_f = 0.01 of c0 = sqrt(K/rho)).

Reference: Euler-Bernoulli, omega^2 = E' H^2 k^4 / (12 rho), E' = E/(1 - nu^2) (plane strain),
kL = 1.8751: T = 0.2541 s (computed below). Shear deformation and rotary inertia lengthen the
period of this L/H = 10 plate by about 0.7% (Timoshenko), inside the 5% the issue asks for.

Measured quantities:
- period: twice the time from the first maximum to the first minimum of the mean vertical
  displacement of the tip column, each refined by a parabola through the three samples around
  it (the run needs 3/4 of a period; at H/5 the first two maxima give the same period to
  0.5%);
- energy drift over two periods: max_t |E(t) - E(0) - W_supports(t)| / E(0) with E = kinetic +
  internal energy (internal = elastic + the heat of the artificial viscosity + the work of the
  artificial stress, all in sum m e) and W_supports the work of the clamp (the PrescribedVelocity
  support's force times the mid-kick velocity of its particles, zero to round-off since they do
  not move), from the Simulation.record() rows.

Measured (the shipped scene: kernel-gradient correction of L and of the momentum equation,
artificial stress epsilon = 0.3, n = 4):

    H/dx   particles   T / T_EB   energy drift   wall
    5        260        1.229        1.2e-5       50-82 s (0.6 s); 15 s since the shape
                                                   matrices' inverses are closed-form
    10      1040        1.086        4.0e-6       150 s (0.26 s), 336 s (0.6 s)
    20      4160        1.045        1.1e-6       927-949 s (0.26 s)

The period converges at about first order in dx towards T_EB (plus Timoshenko's 0.7%); the 5%
holds from H/20. The error is the free surface's: its rows carry half the bending stiffness at
H/10 and see only part of a kernel support. Measured at H/10, other choices: without the
momentum correction 1.131 (H/20: 1.074), without either correction 1.20; epsilon = 0.1 1.072
but 1.34 at H/20 (not examined further; the jump points to the tensile instability); epsilon =
0 clumps at H/10 (1.25); h = 1.0 dx with epsilon = 0.1 1.33; h = 1.2 dx 1.138 and Wendland C2
1.156 (both without the momentum correction); the amplitude does not matter (tip speed 0.057
m/s: 1.087). A linearised model of the same lattice (a throwaway script: the eigen-period of
the discrete operator, no artificial stress or viscosity) gives 1.090 without and 1.046 with
the momentum correction. So of the 8.6% at H/10, 4.6% is the discrete operator's, the corrected
gradient's error on the surface rows (their bending strain is read 7% short, as if they sat 0.3
dx nearer the neutral axis), and 3.8% comes from the dynamics, at least 1.4 points of it the
artificial stress (epsilon 0.3 -> 0.1).
"""
import functools
import math
import os

import numpy as np
import pytest

from coupling.build import build_simulation
from coupling.scene import load_scene

SCENE = os.path.join(os.path.dirname(__file__), "..", "..", "..", "scenes", "oscillating_plate.toml")


def euler_bernoulli_period(length, thickness, density, youngs, poisson, kl=1.875104068711961):
    """First-mode period [s] of a clamped-free plate in plane strain."""
    e_plane = youngs / (1.0 - poisson ** 2)
    k = kl / length
    return 2.0 * math.pi / math.sqrt(e_plane * thickness ** 2 * k ** 4 / (12.0 * density))


def _refined_maxima(t, y):
    """Times of the interior local maxima of y(t), refined by a parabola through 3 samples."""
    out = []
    for i in range(1, len(y) - 1):
        if y[i] > y[i - 1] and y[i] >= y[i + 1]:
            a, b, _ = np.polyfit(t[i - 1:i + 2] - t[i], y[i - 1:i + 2], 2)
            out.append(t[i] - b / (2.0 * a))
    return np.array(out)


@functools.lru_cache(maxsize=None)
def oscillate(overrides=()):
    """Run the scene (with overrides); returns (period [s], amplitude [m], energy drift [-],
    T_EB [s]), the period from the first maximum and minimum (module docstring)."""
    sim = build_simulation(load_scene(SCENE, list(overrides)))
    ps, dx = sim.particles, sim.scene.sph.spacing
    mat = sim.materials["plate"]
    t_eb = euler_bernoulli_period(0.2, 0.02, mat.density, 9.0 * mat.bulk_modulus * mat.shear_modulus
                                  / (3.0 * mat.bulk_modulus + mat.shear_modulus), mat.poisson_ratio)
    tip = np.flatnonzero(ps.x[: ps.n_real, 0] > 0.2 - dx)
    y0 = ps.x[tip, 1].mean()
    e0 = sim.record()["kinetic_energy"]
    times, deflection, drift = [], [], 0.0
    step = 0
    while sim.ctx.time < sim.scene.run.end_time * (1 - 1e-12):
        sim.step()
        step += 1
        times.append(sim.ctx.time)
        deflection.append(ps.x[tip, 1].mean() - y0)
        if step % 50 == 0:
            row = sim.record()
            balance = row["kinetic_energy"] + row["internal_energy"] - e0 - row["external_work"]
            drift = max(drift, abs(balance) / e0)
    t, y = np.array(times), np.array(deflection)
    first_max, first_min = _refined_maxima(t, y)[0], _refined_maxima(t, -y)[0]
    return 2.0 * float(first_min - first_max), float(y.max()), drift, t_eb


def test_euler_bernoulli_period_of_the_plate():
    """The reference number the issue quotes, 0.2541 s (0.25403 s with kL = 1.87510)."""
    assert abs(euler_bernoulli_period(0.2, 0.02, 1000.0, 2.0e6, 0.3975) / 0.2541 - 1.0) < 1e-3


COARSE = ("sph.spacing=0.004",)


def test_plate_energy_drift_below_one_percent_over_two_periods_coarse():
    period, amplitude, drift, t_eb = oscillate(COARSE)
    assert drift < 0.01, drift


@pytest.mark.xfail(strict=True, reason="T/T_EB = 1.229 at H/dx = 5: the free surface's stiffness "
                   "deficit, first order in dx; within 5% from H/20 (module docstring)")
def test_plate_period_within_5_percent_of_euler_bernoulli_coarse():
    period, amplitude, drift, t_eb = oscillate(COARSE)
    assert abs(period / t_eb - 1.0) < 0.05, (period, t_eb)


@pytest.mark.long
def test_plate_energy_drift_below_one_percent_over_two_periods():
    period, amplitude, drift, t_eb = oscillate()
    assert drift < 0.01, drift


@pytest.mark.long
@pytest.mark.xfail(strict=True, reason="T/T_EB = 1.086 at H/dx = 10; within 5% from H/20 "
                   "(module docstring)")
def test_plate_period_within_5_percent_of_euler_bernoulli_h10():
    """The energy test's run read for its period: the convergence's middle point."""
    period, amplitude, drift, t_eb = oscillate()
    assert abs(period / t_eb - 1.0) < 0.05, (period, t_eb)


FINE = ("sph.spacing=0.001", "run.end_time=0.26")


@pytest.mark.long
def test_plate_period_within_5_percent_of_euler_bernoulli():
    """H/dx = 20 (4160 particles, 0.26 s = 0.93 of a period): T/T_EB = 1.045."""
    period, amplitude, drift, t_eb = oscillate(FINE)
    assert abs(period / t_eb - 1.0) < 0.05, (period, t_eb)
