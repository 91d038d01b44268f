"""Rayleigh material damping (sph/material_damping.py, docs/damping.md): the scene keys and
their validation, the plan it adds, its kernels against their definitions, and a scene
without it left as it was.

References: the definitions of the module docstring (sigma_d = a1 dsigma/dt with the
objective rate, a body force -a0 v), core/damping.py's coefficients, and exactness
statements (a ratio of zero changes no bit; a rigid body's mass damping closes the budget
to round-off).
"""
import copy
import math

import numpy as np
import pytest

from core.damping import rayleigh_coefficients
from core.stages import StepContext
from coupling.effects import rayleigh_damping
from coupling.scene import SceneError, validate_scene
from sph import material_damping as md
from sph import stages
from sph.stress import update_stress_elastic
from tests.helpers import crater, elastic_box, simulation

DAMPING = {"ratio": 0.05, "frequencies": [20.0, 100.0]}
TAIT = {"model": "tait", "density": 1000.0, "sound_speed": 20.0}


def box(damping=DAMPING, **sph):
    """A 2-D elastic box on a mirror floor, 0.1 m wide (100 particles)."""
    raw = elastic_box([0.0, 0.0], [0.1, 0.1], 0.01,
                      boundaries=[{"kind": "symmetry", "point": [0.0, 0.0], "normal": [0.0, 1.0]}],
                      **sph)
    raw["run"]["gravity"] = [0.0, -9.81]
    if damping is not None:
        raw["damping"] = copy.deepcopy(damping)
    return raw


# ------------------------------------------------------------------ scene keys
def test_the_keys_are_read_and_the_coefficients_are_core_damping_s():
    scene = validate_scene(box())
    assert scene.damping.ratio == 0.05 and scene.damping.frequencies == (20.0, 100.0)
    assert rayleigh_damping(scene) == rayleigh_coefficients(0.05, 20.0, 100.0)
    assert validate_scene(box(None)).damping is None
    assert rayleigh_damping(validate_scene(box(None))) == (0.0, 0.0)
    # Hz are Hz in LS-DYNA's units too
    raw = box()
    raw["units"] = "mm-s-tonne"
    raw["materials"]["m"].update(density=1e-9, youngs_modulus=10.0)
    raw["sph"]["spacing"] = 10.0
    raw["run"]["gravity"] = [0.0, -9810.0]
    raw["bodies"][0].update(min=[0.0, 0.0], max=[100.0, 100.0])
    raw["boundaries"][0]["point"] = [0.0, 0.0]
    assert validate_scene(raw).damping.frequencies == (20.0, 100.0)


@pytest.mark.parametrize("damping, words", [
    ({"ratio": -0.01, "frequencies": [1.0, 10.0]}, ["damping.ratio", "[0, 1)"]),
    ({"ratio": 1.0, "frequencies": [1.0, 10.0]}, ["damping.ratio", "[0, 1)"]),
    ({"ratio": "5%", "frequencies": [1.0, 10.0]}, ["damping.ratio", "expected a number"]),
    ({"ratio": True, "frequencies": [1.0, 10.0]}, ["damping.ratio", "expected a number"]),
    ({"ratio": 0.05, "frequencies": [10.0, 10.0]}, ["damping.frequencies", "0 <= f1 < f2"]),
    ({"ratio": 0.05, "frequencies": [20.0, 10.0]}, ["damping.frequencies", "0 <= f1 < f2"]),
    ({"ratio": 0.05, "frequencies": [-1.0, 10.0]}, ["damping.frequencies", "0 <= f1 < f2"]),
    ({"ratio": 0.05, "frequencies": [10.0]}, ["damping.frequencies", "two frequencies"]),
    ({"ratio": 0.05, "frequencies": [1.0, 5.0, 10.0]}, ["damping.frequencies", "two frequencies"]),
    ({"ratio": 0.05, "frequencies": 10.0}, ["damping.frequencies", "list of numbers"]),
    ({"ratio": 0.05, "frequencies": ["low", "high"]}, ["damping.frequencies", "list of numbers"]),
    ({"ratio": 0.05}, ["damping.frequencies", "required"]),
    ({"frequencies": [1.0, 10.0]}, ["damping.ratio", "required"]),
    ({"ratoi": 0.05, "frequencies": [1.0, 10.0]}, ["damping.ratoi", "did you mean 'ratio'"]),
    ({"ratio": 0.05, "frequency": [1.0, 10.0]}, ["damping.frequency", "did you mean 'frequencies'"]),
    (0.05, ["damping", "expected a table"]),
])
def test_bad_damping_keys_give_one_line_naming_the_key(damping, words):
    with pytest.raises(SceneError) as err:
        validate_scene(box(damping))
    msg = str(err.value)
    assert "\n" not in msg
    for w in words:
        assert w in msg, msg


def test_a_scene_with_nothing_to_damp_is_refused():
    raw = box()
    raw["materials"]["m"] = dict(TAIT)
    with pytest.raises(SceneError, match="damping: the scene has no elastic or soil_and_foam body"):
        validate_scene(raw)


def test_a_bad_damping_key_exits_2_with_one_line(tmp_path):
    """As every invalid scene does (DESIGN.md: exit 2, one line naming the key, nothing
    written)."""
    path = tmp_path / "box.toml"
    path.write_text('dimension = 2\n[run]\nend_time = 0.001\n[sph]\nspacing = 0.02\n'
                    '[materials.m]\nmodel = "elastic"\ndensity = 2000.0\nyoungs_modulus = 1.0e7\n'
                    'poisson_ratio = 0.3\n[[bodies]]\nmaterial = "m"\nshape = "box"\n'
                    'min = [0.0, 0.0]\nmax = [0.2, 0.2]\n[damping]\nratio = 0.05\n'
                    'frequencies = [5.0, 50.0]\n')
    out = tmp_path / "never"
    r = crater("run", str(path), "-o", str(out), "--set", "damping.frequencies=[50.0, 5.0]",
               cwd=tmp_path)
    assert r.returncode == 2, r.stderr
    assert "damping.frequencies" in r.stderr and len(r.stderr.strip().splitlines()) == 1
    assert "Traceback" not in r.stderr and not out.exists()


# ------------------------------------------------------------------ the plan
DAMPING_STAGES = (md.RestoreMaterialStress, md.RayleighViscousStress, md.RayleighTimeStep,
                  md.RayleighMassDamping, md.RayleighMassWork)


def _kinds(sim):
    return [type(st) for st in sim.plan.stages]


def test_without_damping_the_plan_has_no_damping_stage():
    for raw in (box(None), box({"ratio": 0.0, "frequencies": [1.0, 10.0]})):
        sim = simulation(raw)
        assert not any(isinstance(st, DAMPING_STAGES) for st in sim.plan.stages)
        assert not any(e.startswith("material_damping") for e in sim.effects)


def test_the_damping_stages_run_where_their_terms_belong():
    """Restore before the material stress, the viscous stress after it and before the
    ghosts take it, the step limit, the mass part after eq. (18) and before the supports
    that override it, its work after the leap-frog."""
    raw = box()
    raw["supports"] = [{"min": [0.0, 0.0], "max": [0.1, 0.01]}]
    kinds = _kinds(simulation(raw))
    order = [md.RestoreMaterialStress, stages.ElasticStress, md.RayleighViscousStress,
             stages.RefreshGhosts, stages.CflTimeStep, md.RayleighTimeStep,
             stages.MomentumAndEnergy, md.RayleighMassDamping, stages.Gravity,
             stages.PrescribedVelocity, stages.LeapFrog, md.RayleighMassWork]
    assert [k for k in kinds if k in order] == order
    # f1 = 0: stiffness-proportional alone (a0 = 0), no mass stage
    stiff = _kinds(simulation(box({"ratio": 0.05, "frequencies": [0.0, 100.0]})))
    assert md.RayleighViscousStress in stiff and md.RayleighMassDamping not in stiff
    assert md.RayleighMassWork not in stiff


def test_only_the_solids_are_damped():
    """A Tait fluid beside an elastic body: the damping's index holds the elastic
    particles alone."""
    raw = box()
    raw["materials"]["w"] = dict(TAIT)
    raw["bodies"].append({"material": "w", "shape": "box", "min": [0.2, 0.0], "max": [0.25, 0.05]})
    sim = simulation(raw)
    elastic = sim.index["m"]
    for st in sim.plan.find(DAMPING_STAGES):
        assert np.array_equal(st.index, np.sort(elastic)), type(st).__name__


def _history(sim, steps):
    sim.record()
    for _ in range(steps):
        sim.step()
        sim.record()
    return sim.history


def _shaken(raw):
    sim = simulation(raw)
    ps = sim.particles
    n = ps.n_real
    ps.v[:n, 1] = 0.05 * np.sin(40.0 * ps.x[:n, 0]) * np.cos(30.0 * ps.x[:n, 1])
    return sim


def test_zero_coefficients_change_no_bit():
    """The stages with a0 = a1 = 0 (save, add 0, restore) leave every history column and
    every particle field bit for bit as without them: the restore puts back exactly what
    the material computed."""
    plain = _shaken(box(None))
    damped = _shaken(box())
    for st in damped.plan.find(DAMPING_STAGES):
        for coefficient in ("a0", "a1"):
            if hasattr(st, coefficient):
                setattr(st, coefficient, 0.0)
    a, b = _history(plain, 30), _history(damped, 30)
    for ra, rb in zip(a, b):
        for col, value in ra.items():
            assert rb[col] == value, col
    pa, pb = plain.particles, damped.particles
    for name in ("x", "v", "rho", "p", "s", "e"):
        assert np.array_equal(getattr(pa, name), getattr(pb, name)), name


# ------------------------------------------------------------------ kernels
def test_the_viscous_stress_is_a1_times_the_elastic_stress_rate():
    """For an elastic particle sigma_d = a1 (sigma_n - Q sigma_{n-1} Q^T) / dt = a1 C:D
    (D' deviatoric part, K ln(rho) the pressure's rate), the viscous power V sigma_d : D;
    the material's stress is saved, the total returned."""
    rng = np.random.default_rng(3)
    k, dt, a1 = 5, 1e-4, 2e-3
    G, K, rho0 = 3e6, 5e6, 1000.0
    L = 20.0 * rng.normal(size=(k, 3, 3))
    s0 = 1e3 * rng.normal(size=(k, 3, 3))
    s0 = 0.5 * (s0 + s0.transpose(0, 2, 1))
    s0 -= np.trace(s0, axis1=1, axis2=2)[:, None, None] * np.eye(3) / 3
    rho_old = rho0 * (1 + 1e-3 * rng.random(k))
    rho = rho_old * (1 - dt * np.trace(L, axis1=1, axis2=2))
    p_old = K * np.log(rho_old / rho0)
    idx = np.arange(k, dtype=np.int64)
    s, p = s0.copy(), np.zeros(k)
    update_stress_elastic(idx, dt, L, rho, rho0, G, K, s, p)
    s_mat_expected, p_mat_expected = s.copy(), p.copy()
    m = np.full(k, 0.1)
    p_mat, s_mat, power = p_old.copy(), s0.copy(), np.zeros(k)
    md.add_viscous_stress(idx, a1, dt, L, m, rho, np.ones(k), p, s, p_mat, s_mat, power)
    assert np.array_equal(p_mat, p_mat_expected) and np.array_equal(s_mat, s_mat_expected)
    D = 0.5 * (L + L.transpose(0, 2, 1))
    dev = D - np.trace(D, axis1=1, axis2=2)[:, None, None] * np.eye(3) / 3
    s_d = s - s_mat
    assert np.abs(s_d - a1 * 2 * G * dev).max() < 1e-9 * np.abs(s_d).max()
    p_d = p - p_mat
    assert np.allclose(p_d, a1 * K * np.log(rho / rho_old) / dt, rtol=1e-12)
    sigma_d = s_d - p_d[:, None, None] * np.eye(3)
    assert np.allclose(power, m / rho * np.einsum("kab,kab->k", sigma_d, D), rtol=1e-12)


def test_a_stressed_particle_turning_rigidly_gets_no_viscous_stress():
    """The objective rate: a spin W alone rotates s by the material update's own Q, so the
    rate, and the viscous stress, is zero (a plain difference s_n - s_{n-1} would give
    a1 (W s - s W))."""
    dt, a1 = 1e-3, 5e-3
    L = np.zeros((1, 3, 3))
    L[0, 0, 1], L[0, 1, 0] = 50.0, -50.0
    s = np.zeros((1, 3, 3))
    s[0, 0, 0], s[0, 1, 1] = 2e4, -2e4
    s_old = s.copy()
    p = np.zeros(1)
    idx = np.zeros(1, dtype=np.int64)
    update_stress_elastic(idx, dt, L, np.full(1, 1000.0), 1000.0, 1e6, 1e6, s, p)
    assert np.abs(s - s_old).max() > 1e3          # it did turn
    s_mat, p_mat = s_old.copy(), p.copy()
    total = s.copy()
    md.add_viscous_stress(idx, a1, dt, L, np.ones(1), np.full(1, 1000.0), np.ones(1), p, total,
                          p_mat, s_mat, np.zeros(1))
    assert np.abs(total - s).max() < 1e-10 * 2e4


def test_a_mat005_particle_flowing_on_its_yield_surface_is_barely_damped():
    """Simple shear of a MAT_005 particle (J2 <= a0, sqrt(a0) = 10 kPa) past yield: on the
    surface its stress rate, and so the viscous stress, is under 1% of the elastic a1 2 G D'
    that the same shear gives before yield: the damping acts on the elastic response, not on
    the plastic flow (measured: 2.9e-4 of it from the second step past yield on)."""
    from sph.soil_and_foam import update_stress_soil_and_foam
    dt, a1, G = 1e-4, 3e-4, 34.474e6
    L = np.zeros((1, 3, 3))
    L[0, 0, 1] = 1.0   # 1/s
    idx = np.zeros(1, dtype=np.int64)
    rho = np.full(1, 2350.0)
    curve_e, curve_p = np.array([0.0, 0.1]), np.array([0.0, 1.5e6])
    s, p, eps_max = np.zeros((1, 3, 3)), np.zeros(1), np.zeros(1)
    p_mat, s_mat = np.zeros(1), np.zeros((1, 3, 3))
    elastic = a1 * 2 * G * 0.5   # |s_d_xy| before yield
    ratios = []
    for step in range(60):
        update_stress_soil_and_foam(idx, dt, L, rho, 2350.0, G, 15e6, 1e8, 0.0, 0.0, 0.0,
                                    curve_e, curve_p, s, p, eps_max)
        total = s.copy()
        md.add_viscous_stress(idx, a1, dt, L, np.ones(1), rho, np.ones(1), p.copy(), total,
                              p_mat, s_mat, np.zeros(1))
        ratios.append(abs(total[0, 0, 1] - s[0, 0, 1]) / elastic)
    assert ratios[1] == pytest.approx(1.0, rel=1e-3)      # elastic: a1 2 G D'
    assert 0.5 * np.sum(s[0] ** 2) == pytest.approx(1e8, rel=1e-9)   # on the surface
    assert max(ratios[-40:]) < 0.01


def test_the_damped_step_limit():
    """C h^2 / (a1 c^2) over the damped particles, and C / a0 (the stage's limit)."""
    idx = np.array([0, 2], dtype=np.int64)
    h, c = np.array([0.1, 0.01, 0.1]), np.array([100.0, 100.0, 50.0])
    assert md.compute_viscous_time_step(idx, 2e-3, 0.3, h, c) == pytest.approx(
        0.3 * 0.1 ** 2 / (2e-3 * 100 ** 2), rel=1e-15)

    class Ps:
        pass
    ps = Ps()
    ps.h, ps.c = h, c
    ctx = StepContext(particles=ps)
    md.RayleighTimeStep(idx, 100.0, 1e-6, 0.3)(ctx)   # 0.3 / a0 below 0.3 h^2 / (a1 c^2)
    assert ctx.dt_limits["rayleigh_damping"] == pytest.approx(0.3 / 100.0)
    md.RayleighTimeStep(idx, 0.0, 0.0, 0.3)(ctx)   # the coefficients at zero: no limit
    assert ctx.dt_limits["rayleigh_damping"] == math.inf


def test_mass_damping_of_a_rigid_translation_closes_the_budget_to_round_off():
    """A free elastic block moving uniformly (no walls, no stress: L = 0 exactly): the mass
    part alone acts, v decays as exp(-a0 t) (to O((a0 dt)^2) per unit time), the damped
    energy is the kinetic energy lost and the impulse the momentum lost, both to round-off
    (the work is booked with the kick's own mid-interval velocity)."""
    raw = elastic_box([0.0, 0.0], [0.1, 0.1], 0.01)
    raw["damping"] = dict(DAMPING)
    sim = simulation(raw)
    ps = sim.particles
    n = ps.n_real
    ps.v[:n] = [1.0, -0.5]
    a0 = rayleigh_coefficients(DAMPING["ratio"], *DAMPING["frequencies"])[0]
    rows = _history(sim, 200)
    last = rows[-1]
    t_half = sim.ctx.time - 0.5 * sim.ctx.dt_prev
    assert ps.v[0, 0] == pytest.approx(math.exp(-a0 * t_half), rel=1e-4)
    ke0 = rows[0]["kinetic_energy"]
    assert last["damped_energy"] == pytest.approx(ke0 - last["kinetic_energy"], rel=1e-12)
    assert sim.budget.energy_error < 1e-13 and sim.budget.momentum_error < 1e-13
    assert last["damping_heat"] == 0.0   # no stress rate, no heat


def test_the_history_has_the_damping_columns():
    rows = _history(_shaken(box()), 20)
    assert {"damped_energy", "damping_heat"} <= set(rows[-1])
    assert rows[-1]["damped_energy"] > 0.0 and rows[-1]["damping_heat"] > 0.0
    # without damping the budget's column is there and zero
    assert _history(simulation(box(None)), 1)[-1]["damped_energy"] == 0.0
