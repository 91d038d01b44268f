"""Verification of the far field's Rayleigh material damping C_R = a0 M + a1 K.

References: the damping ratio of a Rayleigh-damped mode, zeta(omega) = a0 / (2 omega) +
a1 omega / 2 (Chopra, Dynamics of Structures, sec. 11.4; core/damping.py); central
differences with damping, their characteristic equation, discrete energy identity and
stability limit dt <= (2 / omega)(sqrt(1 + zeta^2) - zeta) (Hughes 1987, The Finite Element
Method, sec. 9.1). The scheme (mass part centred, stiffness part lagged) is in fem/kernels.py
and docs/far_field.md, "Material damping (Rayleigh)".

Run as a script (``[mpirun -n N] python THIS_FILE OUT.npz``) it writes the history that
test_serial_equals_two_ranks compares.
"""

import math
import shutil
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest
from mpi4py import MPI
from scipy.sparse import csr_matrix

import meshes
from core.damping import rayleigh_coefficients, rayleigh_ratio
from core.errors import FarFieldError
from fem import ElasticMaterial, FarField, FarFieldOptions, gather_by_global_id, kernels
from fem.far_field import OMEGA_MAX_MARGIN
from fem.options import DEFAULT_RAYLEIGH_STEP_SAFETY

MAT = ElasticMaterial.from_young(2000.0, 5.0e7, 0.3)
ROLLERS = (("sides", 1), ("left_end", 0))  # the strip as a bar held at x = 0
ZETA = 0.05


def _csr(ff):
    ai, aj, av = ff.K.copy().convert("aij").getValuesCSR()
    return csr_matrix((av, aj, ai))


@pytest.fixture(scope="module")
def bar():
    """A 2 m x 0.5 m strip of 16 x 4 squares (170 dofs, 131 free): small enough for a dense
    eigen-solve of its lumped system."""
    return meshes.build_bar_mesh(length=2.0, width=0.5, size=0.125, structured=True)


@pytest.fixture(scope="module")
def bar_modes(bar):
    """(omega (k,), phi (n_dofs, k)): the eigenpairs of K phi = omega^2 M phi on the free
    dofs, phi M-orthonormal and zero on the held dofs."""
    ff = FarField(bar, MAT, FarFieldOptions(rollers=ROLLERS, absorbing=()))
    K = _csr(ff).toarray()
    free = ff._inv_m > 0.0
    s = 1.0 / np.sqrt(ff.ops.m_dof[free])
    lam, X = np.linalg.eigh(K[np.ix_(free, free)] * s[:, None] * s[None, :])
    phi = np.zeros((free.size, lam.size))
    phi[free] = X * s[:, None]
    return np.sqrt(np.maximum(lam, 0.0)), phi


@pytest.fixture(scope="module")
def rec3():
    return meshes.build_crater_mesh(dim=3, radius=3.0, height=3.0, near_field_radius=1.0,
                                    near_field_depth=1.0, interface_size=0.3, outer_size=0.8)


def _lumped_eigenvalues(ff):
    """All eigenvalues of M^-1 K on the dofs the step moves with their mass (free
    components with m > 0, dashpot nodes included), dense (scipy-free numpy eigvalsh)."""
    moving = (ff._free.ravel() > 0) & (ff.ops.m_dof > 0)
    s = 1.0 / np.sqrt(ff.ops.m_dof[moving])
    K = _csr(ff).toarray()[np.ix_(moving, moving)]
    return np.linalg.eigvalsh(K * s[:, None] * s[None, :])


def _damped_limit(a1, omega):
    """(2 / omega)(sqrt(1 + zeta^2) - zeta), zeta = a1 omega / 2 (Hughes 1987, sec. 9.1)."""
    z = 0.5 * a1 * omega
    return 2.0 / (omega * (math.sqrt(1.0 + z * z) + z))


def _bar_field(bar, a0=0.0, a1=0.0):
    return FarField(bar, MAT, FarFieldOptions(rollers=ROLLERS, absorbing=(), rayleigh_mass=a0,
                                              rayleigh_stiffness=a1))


def _modal_history(ff, shape, dt, steps):
    """Start from u = shape (v = 0); the modal amplitude q^n = shape . M u^n, n = 0..steps."""
    ff.set_state(displacement=lambda x: shape.reshape(-1, ff.dim))
    nd, m = ff.ops.n_owned_dofs, ff.ops.m_dof
    w = shape / np.dot(shape, m * shape)
    q = [np.dot(w, m * ff.u.x.array[:nd])]
    for _ in range(steps):
        ff.step(dt)
        q.append(np.dot(w, m * ff.u.x.array[:nd]))
    return np.array(q)


def _log_decrement(q):
    """(delta, zeta, -ln r, residual) of a damped oscillation sampled at constant dt: a
    single damped mode obeys q^{n+1} = b q^n + c q^{n-1} exactly (Prony's method), with the
    step's root z = r e^{i theta}, r^2 = -c; delta = ln(q(t) / q(t + T_d)) = -2 pi ln r / theta,
    zeta = delta / sqrt(4 pi^2 + delta^2), and the envelope decays by r a step. q[0] is
    skipped: the first step is a half step."""
    X = np.column_stack([q[2:-1], q[1:-2]])
    (b, c), *_ = np.linalg.lstsq(X, q[3:], rcond=None)
    residual = np.abs(X @ [b, c] - q[3:]).max() / np.abs(q).max()
    r = math.sqrt(-c)
    theta = math.acos(b / (2.0 * r))
    delta = -2.0 * math.pi * math.log(r) / theta
    return delta, delta / math.sqrt(4.0 * math.pi ** 2 + delta ** 2), -math.log(r), residual


def _discrete_ratio(a0, a1, omega, dt):
    """zeta of the scheme's root for one mode: (1 + al) z^2 + (Om^2 + be - 2) z + 1 - al - be
    = 0, al = a0 dt / 2 (centred mass part), be = a1 omega^2 dt (lagged stiffness part)."""
    al, be = 0.5 * a0 * dt, a1 * omega ** 2 * dt
    z = np.roots([1.0 + al, (omega * dt) ** 2 + be - 2.0, 1.0 - al - be])[0]
    return -np.log(z).real / abs(np.log(z))


def _coefficients(case, omega):
    """(a0, a1) giving ZETA at omega: mass only, stiffness only, or both (core.damping with
    the band f/2 .. 2f around f = omega / 2 pi, ratio 0.04 at f)."""
    if case == "mass":
        return 2.0 * ZETA * omega, 0.0
    if case == "stiffness":
        return 0.0, 2.0 * ZETA / omega
    f = omega / (2.0 * math.pi)
    return rayleigh_coefficients(ZETA, 0.5 * f, 2.0 * f)


@pytest.mark.parametrize("case", ["mass", "stiffness", "both"])
def test_free_vibration_decays_at_the_rayleigh_ratio(case, bar, bar_modes):
    """A mode of the bar's lumped system (the one nearest 0.5 omega_max, omega = 1785 rad/s,
    so that T / 10 is a stable step) started from its shape decays as exp(-zeta omega t)
    with the log decrement of zeta(omega) = a0 / (2 omega) + a1 omega / 2
    (core.damping.rayleigh_ratio), 8 periods; zeta = 0.05 (0.04 for "both", the band
    f/2 .. 2f). So does the fundamental (the quarter wave pi c_p / (2 L) of the held bar, to
    0.1%) at the damped critical_time_step (Omega <= 0.035): zeta within 0.1% (measured
    -0.005%, +0.060%, +0.030%).

    It stays a single mode (Prony residual ~1e-15: C_R keeps the modes uncoupled, so K v is
    formed right) and its zeta equals the root of the scheme's characteristic equation to
    1e-9. Against the exact values the time discretisation leaves, Omega = omega dt:
    - zeta from the log decrement: -Omega^2 / 24 (the central-difference frequency error)
      + zeta_K Omega / 2 (the lagged stiffness term, zeta_K = a1 omega / 2): within 2% at
      dt = T / 10 (measured -1.68% mass, -0.15% stiffness, -1.08% both) and 0.5% at T / 40
      (-0.10%, +0.29%, +0.05%);
    - the envelope's decay rate -ln r / dt against zeta omega: + zeta_K Omega (the centred
      mass part is exact to O(Omega^3)): within 4% at T / 10 (+0.03%, +3.28%, +1.29%) and
      1% at T / 40 (+0.002%, +0.79%, +0.32%).
    """
    omega_all, phi = bar_modes
    k = int(np.argmin(np.abs(omega_all / omega_all[-1] - 0.5)))
    omega = omega_all[k]
    a0, a1 = _coefficients(case, omega)
    zeta = rayleigh_ratio(a0, a1, omega)
    assert zeta == pytest.approx(ZETA if case != "both" else 0.04, rel=1e-12)
    period = 2.0 * math.pi / omega
    zk = 0.5 * a1 * omega_all[-1]
    limit = 2.0 / omega_all[-1] * (math.sqrt(1.0 + zk * zk) - zk)  # the step test's formula
    for per_period, tol, tol_rate in ((10, 0.02, 0.04), (40, 0.005, 0.01)):
        dt = period / per_period
        assert dt < 0.7 * limit
        q = _modal_history(_bar_field(bar, a0, a1), 1e-4 * phi[:, k], dt, 8 * per_period)
        delta, measured, log_r, residual = _log_decrement(q)
        assert residual < 1e-12
        assert measured == pytest.approx(_discrete_ratio(a0, a1, omega, dt), rel=1e-9)
        assert measured == pytest.approx(zeta, rel=tol)
        assert log_r / dt == pytest.approx(zeta * omega, rel=tol_rate)
    omega0 = omega_all[0]
    assert omega0 == pytest.approx(math.pi * MAT.p_wave_speed / 4.0, rel=1e-3)  # L = 2 m
    a0, a1 = _coefficients(case, omega0)
    ff = _bar_field(bar, a0, a1)
    dt = ff.critical_time_step()
    steps = int(8 * 2.0 * math.pi / omega0 / dt)
    _, measured, _, residual = _log_decrement(_modal_history(ff, 1e-4 * phi[:, 0], dt, steps))
    assert residual < 1e-12
    assert measured == pytest.approx(rayleigh_ratio(a0, a1, omega0), rel=1e-3)


@pytest.mark.parametrize("massless_band", [False, True])
def test_energy_balance_with_damping_dashpots_and_force(massless_band, rec3):
    """Discrete energy identity (Hughes 1987, sec. 9.1) with Rayleigh damping, dashpots,
    rollers and a force on the ground surface, from rest: E(t) - E(0) + absorbed + damped -
    W_ext = 0 to 1e-12 of W_ext every step (measured 5e-15; 300 steps). With a band of
    massless nodes (mass and stiffness weight 0 within r < 1.4 m, as before a transition
    band adds its mass) the same: those nodes get no force, so no damping work.

    The damped energy is the work h vbar . (a0 M vbar + a1 K v^{n-1/2}) of the forces the
    scheme applies; D = damped + (dt a1 / 4) v K v (v = v^{n+1/2}) is the sum of
    h vbar . C_R vbar >= 0 and must not decrease at constant dt (checked to 1e-12 W_ext).
    """
    a0, a1 = rayleigh_coefficients(ZETA, 5.0, 80.0)
    weight = ((lambda x: np.where(np.hypot(x[:, 0], x[:, 1]) < 1.4, 0.0, 1.0))
              if massless_band else None)
    ff = FarField(rec3, MAT, FarFieldOptions(rayleigh_mass=a0, rayleigh_stiffness=a1,
                                             cell_weight=weight))
    assert ff.options.absorbing == ("outer_boundary",) and ff._dashpots.nodes.size > 0
    massless = ff.ops.m_dof == 0.0
    assert massless.any() == massless_band
    K = _csr(ff)
    load = ff.nodes("ground_surface")
    dt = ff.critical_time_step()
    nd = ff.ops.n_owned_dofs
    worst, d_prev, d_drop = 0.0, None, 0.0
    for n in range(300):
        amp = 2.0e3 * math.sin(math.pi * n / 40) ** 2 if n < 40 else 0.0
        ff.add_nodal_forces(load, np.tile([[300.0, 0.0, -amp]], (load.local.size, 1)))
        e = ff.step(dt)
        worst = max(worst, abs(e.mechanical + e.absorbed + e.damped - e.external_work)
                    / e.external_work)
        v = ff.v.x.array[:nd]
        d = e.damped + 0.25 * dt * a1 * np.dot(v, K @ v)
        if d_prev is not None:
            d_drop = max(d_drop, (d_prev - d) / e.external_work)
        d_prev = d
    assert worst < 1e-12
    assert d_drop < 1e-12
    assert e.damped > 0.2 * e.external_work and e.absorbed > 0.2 * e.external_work
    if massless_band:
        assert np.all(ff.v.x.array[:nd][massless] == 0.0)


def _todays_step(ff, K, u, v, f_ext, dt_prev, dt):
    """Oracle: the undamped step without dashpots as fem/kernels.advance_free_dofs writes it
    (same operations in the same order, Python floats), K u by the same PETSc mat-vec."""
    h = 0.5 * (dt_prev + dt)
    uv = ff.u.vector.duplicate()
    uv.array[:] = u
    kuv = uv.duplicate()
    K.mult(uv, kuv)
    ku = kuv.array_r.copy()
    inv_m, m, fc = ff._inv_m, ff.ops.m_dof, ff._f_const
    ke = se = work = 0.0
    for i in range(u.size):
        if inv_m[i] > 0.0:
            v_old = v[i]
            v[i] = v_old + h * inv_m[i] * (fc[i] + f_ext[i] - ku[i])
            work += h * 0.5 * (v_old + v[i]) * f_ext[i]
        u[i] += dt * v[i]
        ke += 0.5 * m[i] * v[i] * v[i]
        se += 0.5 * (u[i] - 0.0) * (ku[i] - 0.0)
    return ke, se, work


def test_no_damping_is_todays_step_bitwise(bar, rec3, monkeypatch):
    """a0 = a1 = 0 (given or default) is today's step bit for bit: u, v and the energies of
    40 steps of the bar (rollers, initial state, a force each step, a change of dt) equal an
    oracle of the undamped scheme exactly, and no damping kernel runs (3-D crater with
    dashpots); the critical step is the undamped one and no omega_max is estimated (nor
    with a0 alone)."""
    def forbidden(*args):
        raise AssertionError("a damping kernel ran with a0 = a1 = 0")

    for name in ("compute_stiffness_rate", "advance_free_dofs_damped",
                 "advance_dashpot_nodes_damped"):
        monkeypatch.setattr(kernels, name, forbidden)
    monkeypatch.setattr(FarField, "_estimate_omega_max", forbidden)
    ff = FarField(bar, MAT, FarFieldOptions(rollers=ROLLERS, absorbing=(), rayleigh_mass=0.0,
                                            rayleigh_stiffness=0.0))
    assert ff.critical_time_step() == FarField(bar, MAT, FarFieldOptions(
        rollers=ROLLERS, absorbing=())).critical_time_step()
    ff.set_state(displacement=lambda x: 1e-4 * np.sin(3.0 * x),
                 velocity=lambda x: 1e-3 * np.cos(2.0 * x))
    nd = ff.ops.n_owned_dofs
    u, v = ff.u.x.array[:nd].copy(), ff.v.x.array[:nd].copy()
    right = ff.nodes("right_end")
    dt, dt_prev, work = ff.critical_time_step(), 0.0, 0.0
    for n in range(40):
        f = np.tile([[50.0 * math.sin(0.3 * n), -20.0]], (right.local.size, 1))
        ff.add_nodal_forces(right, f)
        f_ext = np.zeros(nd)
        kernels.add_nodal_forces(right.local.astype(np.int64), f, 2, f_ext)
        step_dt = 0.8 * dt if n == 20 else dt
        ke, se, w = _todays_step(ff, ff.K, u, v, f_ext, dt_prev, step_dt)
        work += w
        dt_prev = step_dt
        e = ff.step(step_dt)
        assert np.array_equal(ff.u.x.array[:nd], u) and np.array_equal(ff.v.x.array[:nd], v)
        assert (e.kinetic, e.strain, e.external_work, e.damped) == (ke, se, work, 0.0)
    mass_only = _bar_field(bar, a0=50.0)
    assert mass_only.critical_time_step() == ff.critical_time_step()
    crater = FarField(rec3, MAT, FarFieldOptions(rayleigh_mass=0.0))
    itf = crater.interface
    for _ in range(5):
        crater.add_nodal_forces(itf, np.tile([[0.0, 0.0, -1e3]], (itf.local.size, 1)))
        e = crater.step(crater.critical_time_step())
    assert e.absorbed > 0.0 and e.damped == 0.0


def test_damped_step_limit(bar, bar_modes):
    """Hughes 1987, sec. 9.1: with the lagged stiffness term the mode omega is stable for
    omega dt <= 2 (sqrt(1 + zeta_K^2) - zeta_K), zeta_K = a1 omega / 2; the centred mass part
    does not lower it. For the bar's highest mode (omega_max from the eigen-solve) at
    zeta_K = 0.5 the limit is 0.618 x 2 / omega_max: 400 steps from that mode's shape decay
    at 0.95 x the limit and blow up (x 1e6 and more; measured 1e113) at 1.2 x, where the same
    step without damping is stable. There the damped limit, at the estimated omega_max, is
    above dt_0, so critical_time_step() is the undamped step; a0 alone leaves it unchanged
    and 0.95 x 2 / omega_max stays stable with zeta_M(omega_max) = 0.5."""
    omega_all, phi = bar_modes
    wmax = omega_all[-1]
    top = 1e-6 * phi[:, -1]
    zk = 0.5
    a1 = 2.0 * zk / wmax
    a0 = 2.0 * 0.1 * omega_all[0]
    limit = (2.0 / wmax) * (math.sqrt(1.0 + zk * zk) - zk)

    def growth(ff, dt):
        q = _modal_history(ff, top, dt, steps=400)
        return np.abs(q[-50:]).max() / abs(q[0])

    undamped = _bar_field(bar)
    damped = _bar_field(bar, a0, a1)
    dt0 = undamped.critical_time_step()
    assert DEFAULT_RAYLEIGH_STEP_SAFETY * _damped_limit(a1, wmax) > dt0
    assert damped.critical_time_step() == dt0
    assert growth(damped, 0.95 * limit) < 1.0
    assert growth(_bar_field(bar, a0, a1), 1.2 * limit) > 1e6
    assert growth(_bar_field(bar), 1.2 * limit) < 2.0
    mass_only = _bar_field(bar, a0=2.0 * 0.5 * wmax)
    assert mass_only.critical_time_step() == dt0
    assert growth(mass_only, 0.95 * 2.0 / wmax) < 1.0


@pytest.mark.parametrize("case", ["bar", "crater", "band"])
def test_omega_max_estimate_bounds_the_lumped_spectrum(case, bar, rec3):
    """FarField.omega_max_estimate against a dense eigen-solve of the lumped system on the
    dofs the step moves (free components with mass, dashpot nodes included): the top Ritz
    value is lambda_max to 1e-10 (measured 2e-15; Lanczos in 23-55 mat-vecs), the
    bound lies in [omega_max, sqrt(1.05) omega_max], never below, the Gershgorin bound above
    omega_max. Cases: the structured bar (rollers, a clustered top spectrum,
    lambda_2 / lambda_1 = 0.987); the 3-D crater with dashpots; the crater with a band of
    nodes that have stiffness but no mass (mass weight 0 within r < 1.4 m), which the step
    holds and the estimate leaves out, then after add_lumped_mass puts a small mass on them
    (0.05 x the mean nodal mass: omega_max x 1.34): the estimate is made again, for the new
    M, at the next critical_time_step. critical_time_step() is min(dt_0, 0.9 x the damped
    limit at the bound)."""
    a0, a1 = rayleigh_coefficients(ZETA, 5.0, 80.0)
    if case == "bar":
        ff = _bar_field(bar, a0, a1)
    else:
        band = ((lambda x: np.where(np.hypot(x[:, 0], x[:, 1]) < 1.4, 0.0, 1.0))
                if case == "band" else None)
        ff = FarField(rec3, MAT, FarFieldOptions(
            rayleigh_mass=a0, rayleigh_stiffness=a1, cell_weight=band,
            stiffness_weight=(lambda x: np.ones(x.shape[0])) if band else None))
        assert ff._dashpots.nodes.size > 0
    if case == "band":
        m = ff.masses(np.arange(ff.num_local_nodes))
        massless = np.flatnonzero(m == 0.0)
        assert massless.size > 0
        ff.critical_time_step()
        before = ff.omega_max_estimate()
        lam_before = _lumped_eigenvalues(ff)[-1]
        assert lam_before <= before.omega_max ** 2 <= OMEGA_MAX_MARGIN * lam_before * (1 + 1e-9)
        ff.add_lumped_mass(massless, np.full(massless.size, 0.05 * m[m > 0].mean()))
        assert ff._omega is None
    dt = ff.critical_time_step()
    est = ff.omega_max_estimate()
    lam = _lumped_eigenvalues(ff)
    assert est.converged and 10 < est.iterations < 100
    assert est.ritz ** 2 == pytest.approx(lam[-1], rel=1e-10)
    assert lam[-1] <= est.omega_max ** 2 <= OMEGA_MAX_MARGIN * lam[-1] * (1.0 + 1e-9)
    assert est.gershgorin ** 2 >= lam[-1] and est.omega_max <= est.gershgorin
    dt0 = ff.critical_time_step(ff.options.cfl_safety)
    assert dt == min(dt0, DEFAULT_RAYLEIGH_STEP_SAFETY * _damped_limit(a1, est.omega_max))
    if case == "band":
        assert est.omega_max > 1.2 * before.omega_max


def _energy_run(ff, dt, steps, u0):
    """From u = u0 (v = 0), ``steps`` steps of dt without force: (the largest
    G / G(first step), G = E - (dt a1 / 4) v K v, E = kinetic + strain, which never grows
    where the step is stable (docs/far_field.md, "Material damping"); the largest kinetic
    energy / the strain energy at the start)."""
    ff.set_state(displacement=lambda x: u0.reshape(-1, ff.dim))
    e0 = ff.energies.strain
    K, a1 = _csr(ff), ff.options.rayleigh_stiffness
    nd = ff.ops.n_owned_dofs
    first, worst, kinetic = None, 0.0, 0.0
    for _ in range(steps):
        e = ff.step(dt)
        v = ff.v.x.array[:nd]
        g = e.mechanical - 0.25 * dt * a1 * np.dot(v, K @ v)
        first = g if first is None else first
        worst = max(worst, g / first)
        kinetic = max(kinetic, e.kinetic / e0)
    return worst, kinetic


@pytest.mark.parametrize("case", ["bar", "crater"])
def test_strong_stiffness_damping_runs_at_the_estimated_limit(case, bar, rec3):
    """Strong stiffness damping, zeta_K(omega_max) = 2 (a1 = 4 / omega_max, omega_max from the
    dense eigen-solve): the limit (2 / omega_max)(sqrt(5) - 2) = 0.236 x 2 / omega_max is
    below dt_0, so critical_time_step() is 0.9 x the limit at the estimated omega_max:
    0.85-0.9 x the true limit (measured 0.859 both: the margin 1.05 on omega^2 costs 4.5%
    here), where the formula at omega = 2 / dt_0 gave 0.19 x (bar) and 0.12 x (crater).
    From a pseudo-random displacement (every mode), 400 steps at it keep
    E - (dt a1/4) v K v from growing and the kinetic energy below the initial strain energy
    (the bar on rollers; the 3-D crater with dashpots and rollers); at 1.3 x the true limit
    the kinetic energy grows past 1e6 x (measured 1e176)."""
    if case == "bar":
        ff0 = _bar_field(bar)
    else:
        ff0 = FarField(rec3, MAT)
    wmax = math.sqrt(_lumped_eigenvalues(ff0)[-1])
    a1 = 4.0 / wmax
    limit = _damped_limit(a1, wmax)
    assert limit == pytest.approx((2.0 / wmax) * (math.sqrt(5.0) - 2.0), rel=1e-12)

    def field():
        if case == "bar":
            return _bar_field(bar, 0.0, a1)
        return FarField(rec3, MAT, FarFieldOptions(rayleigh_stiffness=a1))

    ff = field()
    dt = ff.critical_time_step()
    dt0 = ff0.critical_time_step()
    z_old = a1 / dt0
    old = dt0 * (math.sqrt(1.0 + z_old * z_old) - z_old)
    assert dt < dt0
    assert 0.85 * limit < dt < DEFAULT_RAYLEIGH_STEP_SAFETY * limit
    assert dt > 2.5 * old
    u0 = 1e-4 * np.random.default_rng(3).uniform(-1.0, 1.0, ff.ops.n_owned_dofs)
    growth, kinetic = _energy_run(ff, dt, 400, u0)
    assert growth <= 1.0 + 1e-12 and kinetic < 1.0
    growth, kinetic = _energy_run(field(), 1.3 * limit, 400, u0)
    assert kinetic > 1e6


def test_preloaded_state_stays_at_rest_with_damping():
    """Damping acts on the velocity only: after a gravity preload (u0 ~ 4 mm, so K v from
    K u^n - K u^{n-1} cancels large numbers) 300 damped steps move no node,
    |v| < 1e-9 g D / c_p (as the undamped run in test_fem_gravity.py)."""
    rec = meshes.build_crater_mesh(dim=2, interface_size=0.2, outer_size=0.6)
    a0, a1 = rayleigh_coefficients(ZETA, 2.0, 50.0)
    ff = FarField(rec, MAT, FarFieldOptions(rayleigh_mass=a0, rayleigh_stiffness=a1))
    rep = ff.apply_gravity_preload(9.81)
    nodes = ff.nodes("far_field")
    dt = ff.critical_time_step()
    vmax = 0.0
    for _ in range(300):
        ff.step(dt)
        vmax = max(vmax, np.abs(ff.velocities(nodes)).max())
    assert vmax < 1e-9 * 9.81 * 6.8 / MAT.p_wave_speed
    assert abs(ff.energies.damped) < 1e-12 * rep.weight * rep.max_settlement


@pytest.mark.parametrize("name", ["rayleigh_mass", "rayleigh_stiffness"])
@pytest.mark.parametrize("bad", [-1e-3, float("nan"), float("inf"), True, "0.1", None])
def test_options_refuse_bad_coefficients(name, bad):
    with pytest.raises(FarFieldError, match=name):
        FarFieldOptions(**{name: bad}).check()


@pytest.mark.parametrize("bad", [0.0, -0.5, 1.5, float("nan"), True, "0.9", None])
def test_options_refuse_bad_step_safety(bad):
    with pytest.raises(FarFieldError, match="rayleigh_step_safety"):
        FarFieldOptions(rayleigh_step_safety=bad).check()


def _history(out, steps=60):
    """Damped 3-D crater run (preload, dashpots, rollers, interface force pulse); rank 0
    saves the interface u, v by global id and the energies."""
    comm = MPI.COMM_WORLD
    rec = (meshes.build_crater_mesh(dim=3, radius=3.0, height=3.0, near_field_radius=1.0,
                                    near_field_depth=1.0, interface_size=0.25, outer_size=0.8)
           if comm.rank == 0 else None)
    a0, a1 = rayleigh_coefficients(ZETA, 5.0, 80.0)
    ff = FarField(rec, MAT, FarFieldOptions(rayleigh_mass=a0, rayleigh_stiffness=a1),
                  comm=comm)
    ff.apply_gravity_preload(9.81)
    itf = ff.interface
    dt = ff.critical_time_step()
    hist, energies = [], []
    for n in range(steps):
        amp = 1.0e4 * math.sin(math.pi * n / 30) ** 2 if n < 30 else 0.0
        f = np.zeros((itf.local.size, 3))
        f[:, 2] = -amp * (1.0 + itf.reference_positions[:, 0])
        ff.add_nodal_forces(itf, f)
        e = ff.step(dt)
        hist.append(np.hstack([ff.displacements(itf), ff.velocities(itf)]))
        energies.append([e.kinetic, e.strain, e.absorbed, e.external_work, e.damped])
    ids, uv = gather_by_global_id(comm, itf.global_ids, np.stack(hist, axis=1))
    if comm.rank == 0:
        est = ff.omega_max_estimate()
        np.savez(out, ids=ids, uv=uv, energies=np.array(energies), ranks=comm.size,
                 omega=[est.omega_max, est.ritz, est.gershgorin, est.iterations])


@pytest.mark.mpi
def test_serial_equals_two_ranks(tmp_path, mpi_env):
    """Partition independence of the damped step (same K, M, C, C_R, only the summation
    order differs): 60 steps serial and under mpirun -n 2 give the same interface u, v and
    energies (damped included) to 1e-10 relative, and the same omega_max estimate (the
    collective Lanczos from a start vector of the global ids) to 1e-12."""
    if shutil.which("mpirun") is None:
        pytest.skip("mpirun not found")
    root = Path(__file__).resolve().parents[3]
    outs = {}
    for ranks in (1, 2):
        out = tmp_path / f"r{ranks}.npz"
        cmd = [sys.executable, __file__, str(out)]
        if ranks > 1:
            cmd = ["mpirun", "-n", str(ranks)] + cmd
        res = subprocess.run(cmd, env=mpi_env, capture_output=True, text=True, timeout=300,
                             cwd=root)
        assert res.returncode == 0, res.stderr[-3000:]
        outs[ranks] = np.load(out)
    a, b = outs[1], outs[2]
    assert int(a["ranks"]) == 1 and int(b["ranks"]) == 2
    assert np.array_equal(a["ids"], b["ids"])
    assert a["energies"][-1, 4] > 0.0
    assert a["omega"][3] == b["omega"][3]
    assert np.abs(a["omega"] - b["omega"]).max() <= 1e-12 * a["omega"][2]
    for key in ("uv", "energies"):
        scale = np.abs(a[key]).max()
        assert np.abs(a[key] - b[key]).max() <= 1e-10 * scale, key


if __name__ == "__main__":
    _history(sys.argv[1])
