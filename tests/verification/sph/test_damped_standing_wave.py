"""Rayleigh material damping of the particles (sph/material_damping.py, docs/damping.md)
against the damped oscillator.

Reference: a linear mode of angular frequency omega under C = a0 M + a1 K decays as
exp(-zeta omega t), zeta = a0 / (2 omega) + a1 omega / 2 (core/damping.py; Chopra, Dynamics
of Structures, sec. 11.4). The case: the fundamental standing P wave of a 2-D elastic bar
between mirror planes, 1 m long (40 spacings) and 4 spacings wide, rollers on its sides
and at its ends (v_y = 0 there): v_y = V sin(pi y / L) cos(omega t), omega = pi c_p / L
(344 rad/s; the SPH lattice's own mode is 1.1% lower, 340.5 rad/s, and that is the omega
the damping sees: zeta is evaluated at the measured frequency). The artificial viscosity is
off, so the undamped bar decays at 1.1e-6 1/s (measured), 1e-7 of the damped rates; it is
measured and subtracted all the same.

Decay rates measured (the peaks of the modal velocity over 3 periods, a log-linear fit),
less the undamped one, against zeta omega: stiffness-only (5% at [0, 100] Hz: zeta = 2.7%
at the mode) 1.0007, mass-only (the a0 of 5% at [20, 100] Hz: 1.5%) 1.0004, both (3.8%)
1.0008. What is left is the time discretisation of the damping term (the stress rate of
v_{n-1/2}: a relative error of order c dt / 2 = 1e-3, c = a0 + a1 omega^2) and the fit;
the tolerance, 1%, is ten times that. The frequency stays the undamped mode's within 4e-4
(the damped oscillator's sqrt(1 - zeta^2) is 0.9993 at 3.8%).
"""
import functools
import math

import numpy as np
import pytest

from core.damping import rayleigh_coefficients, rayleigh_ratio
from core.errors import RunUnstable
from coupling.build import build_simulation
from coupling.scene import load_scene
from sph import material_damping as md
from tests.helpers import elastic_box, simulation

BOTH = {"ratio": 0.05, "frequencies": [20.0, 100.0]}
STIFFNESS = {"ratio": 0.05, "frequencies": [0.0, 100.0]}
G = 9.81


def bar(n=40, width=4, damping=None, alpha=0.0, skin=0.2):
    """The bar of the module docstring: [0, width dx] x [0, 1] m, mirror planes all round."""
    dx = 1.0 / n
    planes = [([0.0, 0.0], [1.0, 0.0]), ([width * dx, 0.0], [-1.0, 0.0]),
              ([0.0, 0.0], [0.0, 1.0]), ([0.0, 1.0], [0.0, -1.0])]
    raw = elastic_box([0.0, 0.0], [width * dx, 1.0], dx,
                      boundaries=[{"kind": "symmetry", "point": p, "normal": q} for p, q in planes],
                      artificial_viscosity={"alpha": alpha, "beta": 0.0}, neighbour_skin=skin)
    if damping is not None:
        raw["damping"] = dict(damping)
    return raw


def _mass_only(sim):
    """The stiffness part switched off (a1 = 0): the scene's keys always give a1 > 0."""
    for st in sim.plan.find((md.RayleighViscousStress, md.RayleighTimeStep)):
        st.a1 = 0.0


CASES = {"none": None, "stiffness": STIFFNESS, "both": BOTH}


@functools.lru_cache(maxsize=None)
def ring(case="none", mass_only=False, periods=3.0, v0=0.01):
    """Start the bar's fundamental mode, damped as CASES[case], and run `periods` periods;
    returns (decay rate [1/s], omega [rad/s], the Simulation)."""
    sim = simulation(bar(damping=CASES[case]))
    if mass_only:
        _mass_only(sim)
    ps = sim.particles
    n = ps.n_real
    shape = np.sin(np.pi * ps.x[:n, 1])
    ps.v[:n, 1] = v0 * shape
    mat = sim.materials["m"]
    t_end = periods * 2.0 * math.sqrt(mat.density / mat.p_wave_modulus)   # 2 L / c_p a period
    t, q = [], []
    sim.record()
    while sim.ctx.time < t_end:
        sim.step()
        t.append(sim.ctx.time - 0.5 * sim.ctx.dt)   # the leap-frog velocity's time
        q.append(float(np.sum(ps.m[:n] * ps.v[:n, 1] * shape) / np.sum(ps.m[:n] * shape ** 2)))
    sim.record()
    t, a = np.array(t), np.abs(np.array(q))
    peaks = []
    for i in range(1, len(a) - 1):
        if a[i] > a[i - 1] and a[i] >= a[i + 1]:   # refined by a parabola through 3 samples
            c2, c1, c0 = np.polyfit(t[i - 1:i + 2] - t[i], a[i - 1:i + 2], 2)
            tp = -c1 / (2.0 * c2)
            peaks.append((t[i] + tp, c2 * tp * tp + c1 * tp + c0))
    peaks = np.array(peaks)
    rate = -np.polyfit(peaks[:, 0], np.log(peaks[:, 1]), 1)[0]
    omega = math.pi / np.mean(np.diff(peaks[:, 0]))   # |q| peaks twice a period
    return rate, omega, sim


@pytest.mark.parametrize("case, mass_only, a0_on, a1_on", [
    ("stiffness", False, False, True), ("both", True, True, False), ("both", False, True, True)],
    ids=["stiffness", "mass", "both"])
def test_the_standing_wave_decays_at_the_rayleigh_rate(case, mass_only, a0_on, a1_on):
    rate0, omega0, _ = ring()
    rate, omega, _ = ring(case, mass_only)
    damping = CASES[case]
    a0, a1 = rayleigh_coefficients(damping["ratio"], *damping["frequencies"])
    expected = rayleigh_ratio(a0 * a0_on, a1 * a1_on, omega0) * omega0
    assert abs(rate0) < 1e-4 * expected            # SPH's own decay: negligible
    assert rate - rate0 == pytest.approx(expected, rel=0.01)
    assert omega == pytest.approx(omega0, rel=2e-3)


def test_the_energy_budget_closes_with_the_damping_in_it():
    """E = kinetic + internal + damped_energy (the mass part's work) stays E(0): the
    stiffness part's heat is in the internal energy through eq. (11). Measured
    energy_error: 6.2e-5 damped against 1.2e-4 undamped (the leap-frog's own, the kinetic
    energy taken at half steps). The dissipation columns account for the mechanical energy
    the mode lost (kinetic + the elastic strain energy of the material's stress), 75% of
    its 2.5e-3 J over the 3 periods, to 1% (measured 0.3%; the heat column, a trapezoidal
    sum of V sigma_d : D, is informational: the heat eq. (11) put into the internal energy
    differs from it by 0.5%)."""
    _, _, plain = ring()
    _, _, damped = ring("both")
    assert damped.budget.energy_error < 2e-4
    assert damped.budget.energy_error < 2.0 * plain.budget.energy_error
    first, last = damped.history[0], damped.history[-1]
    ps = damped.particles
    n = ps.n_real
    mat = damped.materials["m"]
    p = ps.extra[md.MATERIAL_PRESSURE][:n]
    s = ps.extra[md.MATERIAL_DEVIATOR][:n]
    density = p ** 2 / (2 * mat.bulk_modulus) + np.einsum("kab,kab->k", s, s) / (4 * mat.shear_modulus)
    strain = float(np.sum(ps.m[:n] / ps.rho[:n] * density))
    lost = first["kinetic_energy"] - (last["kinetic_energy"] + strain)
    assert lost > 0.5 * first["kinetic_energy"]
    assert last["damped_energy"] + last["damping_heat"] == pytest.approx(lost, rel=0.01)
    assert last["damped_energy"] > 0.0 and last["damping_heat"] > 0.0


def _noise_grows(dt, damping, steps=1500):
    """A bar 8 spacings wide at 20 spacings, v random at 1e-6 m/s, stepped at the fixed dt:
    does its kinetic energy grow tenfold (or the run stop as unstable)?"""
    raw = bar(n=20, width=8, damping=damping, skin=0.0)
    raw["run"]["time_step"] = dt
    sim = simulation(raw)
    ps = sim.particles
    n = ps.n_real
    ps.v[:n] = 1e-6 * np.random.default_rng(0).normal(size=(n, 2))
    ke0 = float(np.sum(ps.m[:n, None] * ps.v[:n] ** 2))
    try:
        for _ in range(steps):
            sim.step()
            ke = float(np.sum(ps.m[:n, None] * ps.v[:n] ** 2))
            if not ke < 10.0 * ke0:
                return True
    except RunUnstable:
        return True
    return False


def test_the_viscous_step_limit_keeps_the_run_stable():
    """Strong stiffness damping (50% at [0, 100] Hz: a1 = 1.6e-3 s, a1 c / h = 2.9, the
    lattice's top modes overdamped), C_cfl at its largest, 0.7: the limit C h^2 / (a1 c^2)
    is 0.24 h / c, 0.34 of the CFL step. Noise stays put at it and at 1.5 times it, and
    grows at 3 times it (bisected: the critical step is 2.28 times the limit, 0.55 h / c;
    without damping it is 1.22 h / c)."""
    damping = {"ratio": 0.5, "frequencies": [0.0, 100.0]}
    raw = bar(n=20, width=8, damping=damping, skin=0.0)
    raw["run"]["cfl"] = 0.7
    sim = simulation(raw)
    sim.step()
    limit = sim.ctx.dt_limits["rayleigh_damping"]
    ps = sim.particles
    h, c = ps.h[0], ps.c[0]
    a1 = rayleigh_coefficients(0.5, 0.0, 100.0)[1]
    assert limit == pytest.approx(0.7 * h * h / (a1 * c * c), rel=1e-9)
    assert limit < 0.4 * sim.ctx.dt_limits["sph_cfl"] and sim.ctx.dt == limit
    assert not _noise_grows(limit, damping)
    assert not _noise_grows(1.5 * limit, damping)
    assert _noise_grows(3.0 * limit, damping)


#: round-off bounds of tests/stability/test_geostatic_equilibrium.py
ROUND_OFF_ACCELERATION = 1e-10
ROUND_OFF_SPEED = 1e-12


def test_a_soil_at_rest_under_gravity_stays_at_rest_with_damping(scene_path):
    """scenes/soil_column.toml (MAT_005, geostatic start, a discrete equilibrium) with 5%
    damping at [5, 50] Hz: the first step's accelerations stay round-off (under 1e-10 g)
    and over 300 steps no particle moves faster than 1e-12 m/s or farther than 1e-12 m;
    the viscous stress stays round-off (the material's stress does not change)."""
    sim = build_simulation(load_scene(scene_path("soil_column"),
                                      ["damping.ratio=0.05", "damping.frequencies=[5.0, 50.0]"]))
    assert sim.plan.first(md.RayleighViscousStress) is not None
    assert sim.plan.first(md.RayleighMassDamping) is not None
    ps = sim.particles
    n = ps.n_real
    x0 = ps.x[:n].copy()
    sim.step()
    assert np.all(np.linalg.norm(ps.dv_dt[:n], axis=1) / G < ROUND_OFF_ACCELERATION)
    peak = 0.0
    for _ in range(300):
        sim.step()
        peak = max(peak, float(np.abs(ps.v[:n]).max()))
    assert peak < ROUND_OFF_SPEED, peak
    assert np.abs(ps.x[:n] - x0).max() < 1e-12
    viscous = np.abs(ps.p[:n] - ps.extra[md.MATERIAL_PRESSURE][:n]).max()
    assert viscous < 1e-9 * np.abs(ps.p[:n]).max(), viscous
