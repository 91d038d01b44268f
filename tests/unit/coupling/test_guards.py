"""The guards that stop a run whose answer would be wrong (coupling/guards.py, issue 13,
section 1): each on a small built simulation, without the CLI (tests/stability/
test_run_guards.py runs the same through `crater run`)."""
import csv
import json
import math

import numpy as np
import pytest

from core.damping import rayleigh_coefficients
from core.errors import RunUnstable, SceneError
from coupling.build import build_simulation
from coupling.diagnostics import Budget
from coupling.guards import check_energy, check_fixed_time_step, check_row, stable_steps_at_start
from coupling.impactor import PounderMotion
from coupling.outputs import OutputWriter
from coupling.scene import load_scene, validate_scene
from tests.helpers import elastic_box, simulation


def _row(**energies):
    row = {"time": 0.0, "step": 0, "kinetic_energy": 0.0, "internal_energy": 0.0,
           "fem_kinetic_energy": 0.0, "fem_strain_energy": 0.0, "impactor_kinetic_energy": 0.0,
           "potential_energy": 0.0, "absorbed_energy": 0.0, "external_work": 0.0,
           "momentum_x": 0.0, "momentum_y": 0.0, "momentum_z": 0.0,
           "impulse_x": 0.0, "impulse_y": 0.0, "impulse_z": 0.0}
    row.update(energies)
    return row


def test_a_nan_the_budget_would_drop_stops_the_run():
    """Measured before: a pounder of density 1e300 (mm-s-tonne: infinite mass in SI) wrote
    NaN into history.csv with energy_error 0 and exit 0: Budget keeps max(|error|) and
    Python's max(x, nan) is x. check_row names every non-finite column instead."""
    budget = Budget()
    budget.record(_row(kinetic_energy=1.0), 0.0)
    budget.record(_row(kinetic_energy=1.0, potential_energy=math.nan), 0.0)
    assert budget.energy_error == 0.0   # the NaN balance was dropped
    with pytest.raises(RunUnstable, match=r"step 7, t = 0.5 s: history values not finite: "
                                          r"impactor_kinetic_energy = inf, potential_energy = nan"):
        check_row(_row(step=7, time=0.5, impactor_kinetic_energy=math.inf,
                       potential_energy=math.nan), 7, 0.5)
    check_row(_row(kinetic_energy=1.0), 1, 0.1)


def test_energy_guard_names_the_terms_and_keeps_its_floor():
    """Above run.energy_limit x scale the guard stops naming step, time, the share and the
    terms; a balance of round-off against a scale of round-off (a body at rest: 1e-16 J
    against 1e-16 J) stays under the floor (guards.ENERGY_ROUND_OFF)."""
    budget = Budget()
    start = _row(kinetic_energy=100.0)
    budget.record(start, 0.0)
    broken = _row(step=12, time=0.03, kinetic_energy=100.0, internal_energy=6.0)
    budget.record(broken, 0.0)
    with pytest.raises(RunUnstable, match=r"step 12, t = 0.03 s: energy balance E - E0 - W = 6 J "
                                          r"is 0.0566 of the energy scale 106 J, above "
                                          r"run.energy_limit = 0.05 .*SPH kinetic 100, SPH internal 6"):
        check_energy(broken, budget, 0.05, 0.0)
    check_energy(broken, budget, 0.06, 0.0)
    rest = Budget()
    rest.record(_row(potential_energy=1e-16), 0.0)
    noise = _row(potential_energy=2e-16)
    rest.record(noise, 0.0)
    with pytest.raises(RunUnstable):
        check_energy(noise, rest, 0.05, 0.0)
    check_energy(noise, rest, 0.05, 1e-10)
    check_energy(noise, rest, 0.05, shift=1e-16)   # within 4 start shifts


def test_a_box_falling_from_rest_has_no_false_alarm():
    """The early steps of a run from rest: an elastic box under gravity on a floor, no
    initial stress (no preload floor), a history row at every step. Measured: at step 1
    the balance is -2.0e-6 J against an energy scale of 5.8e-6 J (0.35: the leap-frog's
    start shift, -M g^2 dt0^2 / 8, a third of the energy at the first step), which tripped
    the guard before it tolerated START_SHIFT_SHARE x that shift (2.1e-6 J here); with it
    the run ends done."""
    from coupling.guards import START_SHIFT_SHARE, start_shift
    raw = elastic_box([0.0, 0.0], [0.2, 0.2], 0.02,
                      boundaries=[{"kind": "symmetry", "point": [0.0, 0.0], "normal": [0.0, 1.0]}])
    raw["run"].update(gravity=[0.0, -9.81], output_every=1e-12, end_time=0.01)
    sim = simulation(raw)
    sim.run(None)
    assert sim.ctx.time == pytest.approx(0.01) and len(sim.history) == sim.ctx.step + 1
    assert abs(sim.history[1]["energy_balance"]) > 0.3 * sim.history[1]["kinetic_energy"]
    shift = start_shift(sim)
    assert shift == pytest.approx(2.08e-6, rel=0.01)
    assert abs(sim.history[1]["energy_balance"]) < shift < START_SHIFT_SHARE * shift
    assert sim.budget.energy_error < 0.05


def _damped_box(time_step):
    raw = elastic_box([0.0, 0.0], [0.2, 0.2], 0.02)
    raw["run"]["cfl"] = 0.7
    if time_step is not None:
        raw["run"]["time_step"] = time_step
    raw["damping"] = {"ratio": 0.5, "frequencies": [0.0, 100.0]}
    return simulation(raw)


def test_a_fixed_step_above_the_damping_limit_is_refused():
    """With strong stiffness damping (50% at [0, 100] Hz) the Rayleigh limit C h^2 /
    (a1 c^2) at C_CFL 0.7 (sph/material_damping.py) is below eq. (19)'s: a fixed step 10%
    above it is refused naming it, 10% below it is not."""
    sim = _damped_box(None)
    ps = sim.particles
    c = math.sqrt(sim.materials["m"].p_wave_modulus / ps.rho[0])
    a1 = rayleigh_coefficients(0.5, 0.0, 100.0)[1]
    limit = 0.7 * ps.h[0] ** 2 / (a1 * c * c)
    limits = stable_steps_at_start(sim)
    assert min(lim for lim, _ in limits) == pytest.approx(limit, rel=1e-9)
    with pytest.raises(SceneError, match=r"run.time_step: .* above the stable step .*Rayleigh"):
        check_fixed_time_step(_damped_box(1.1 * limit))
    check_fixed_time_step(_damped_box(0.9 * limit))


def test_far_field_nan_stops_naming_the_node():
    """A far field alone (a bar, 130 nodes): a NaN in one displacement makes the energies
    NaN at the next step, and the run stops naming the node (its global id) and u."""
    raw = {"dimension": 2, "run": {"end_time": 0.01},
           "materials": {"g": {"model": "elastic", "density": 2000.0, "youngs_modulus": 5e7,
                               "poisson_ratio": 0.25}},
           "far_field": {"mesh": "bar", "length": 1.0, "width": 0.2, "material": "g",
                         "element_size": 0.05, "absorbing": False}}
    sim = build_simulation(validate_scene(raw))
    sim.step()
    ff = sim.far_field
    ff.u.x.array[2 * 7 + 1] = np.nan
    with pytest.raises(RunUnstable, match=r"step 2, t = .* s: far-field energy not finite "
                                          r"\(.*strain nan.*\); far-field node \d+ has "
                                          r"non-finite u") as err:
        sim.step()
    # the node named is one whose displacement is NaN (it has spread from node 7 by now)
    named = int(str(err.value).split("far-field node ")[1].split()[0])
    node = int(np.flatnonzero(ff.global_ids == named)[0])
    assert not np.isfinite(ff.u.x.array[2 * node: 2 * node + 2]).all()


def test_a_receiver_nan_stops_naming_the_receiver():
    raw = elastic_box([0.0, 0.0], [0.2, 0.2], 0.02)
    raw["receivers"] = {"top": [0.1, 0.19]}
    sim = simulation(raw)
    sim.step()
    sim.particles.v[sim.receivers["top"]] = np.nan
    with pytest.raises(RunUnstable, match=r"step 1, t = .* s: receiver top \(particle .*\) has a "
                                          r"non-finite velocity"):
        sim.update_ppv()


@pytest.fixture
def pounder_sim():
    """scenes/pounder_sph.toml at 300 mm (1,000 particles)."""
    def make():
        return build_simulation(load_scene(_scene("pounder_sph"), ["sph.spacing=300"]))
    return make


def _scene(name):
    from pathlib import Path
    return str(Path(__file__).resolve().parents[3] / "scenes" / f"{name}.toml")


def test_the_pounder_below_the_free_soil_stops_the_run(pounder_sim):
    """The pounder's bottom below the free SPH soil's bottom face (SPH alone: the soil
    body's, 3 m down here): it has passed through the soil; a non-finite pounder state
    stops the run too."""
    sim = pounder_sim()
    watch = sim.watchers[0]
    pounder = sim.plan.first(PounderMotion).pounder
    assert watch.bottom == pytest.approx(pounder.ground - 3.0, abs=1e-9)
    watch.check(sim.ctx)
    pounder.z_bottom = watch.bottom - 0.01
    with pytest.raises(RunUnstable, match=r"the pounder's bottom is 3.01 m below the ground, "
                                          r"below the free SPH soil \(its bottom 3 m down\)"):
        watch.check(sim.ctx)
    pounder.z_bottom, pounder.velocity = 0.0, math.nan
    with pytest.raises(RunUnstable, match=r"the pounder's state is not finite: velocity = nan"):
        watch.check(sim.ctx)


def test_crater_depth_is_never_less_than_the_pounder_s_depth_less_the_contact_radius(pounder_sim):
    """Measured before: at 300 m/s the pounder's bottom went 2.6 m (at the end 87.8 m) below
    the ground through particles that did not follow, and crater_depth read the surface
    particles: 0.68 m (0.015 m). Now the crater is at least the pounder's depth below the
    ground less r_c = dx/2 (coupling/crater.py)."""
    sim = pounder_sim()
    pounder = sim.plan.first(PounderMotion).pounder
    pounder.z_bottom = pounder.ground - 1.0   # 1 m down, the particles untouched
    row = {}
    sim.crater.record(sim.ctx, row)
    assert row["crater_depth"] == pytest.approx(1.0 - 0.15, rel=1e-12)
    pounder.z_bottom = pounder.ground + 0.5   # above the ground: the surface's own depth
    sim.crater.record(sim.ctx, row)
    assert row["crater_depth"] == 0.0


def test_an_unstable_run_writes_every_output_it_can(pounder_sim, tmp_path):
    """Measured before: an unstable pounder run (run.time_step=0.01) raised the unstable
    error, then OutputWriter.finish died in the crater profile on np.arange(NaN) (traceback,
    exit 1, plots missing). Now, with every particle NaN at the stop: history.csv,
    summary.json (status unstable, the message, what was skipped and why),
    crater_profile.csv from the last output whose surface was finite, energy.png and
    pounder.png are written; von_mises_section.png is skipped, saying so."""
    sim = pounder_sim()
    writer = OutputWriter(str(tmp_path / "out"), sim, field_output=False)
    sim.run(writer, max_steps=3)
    sim.particles.x[:] = np.nan
    sim.particles.v[:] = np.nan
    summary = writer.finish(sim, 1.0, status="unstable", message="step 3: boom")
    out = tmp_path / "out"
    assert json.load(open(out / "summary.json")) == json.loads(json.dumps(summary))
    assert summary["status"] == "unstable" and summary["message"] == "step 3: boom"
    assert set(summary["skipped_outputs"]) == {"von_mises_section.png"}
    assert "not finite" in summary["skipped_outputs"]["von_mises_section.png"]
    rows = list(csv.DictReader(open(out / "crater_profile.csv")))
    assert rows and all(math.isfinite(float(r["z_surface"])) for r in rows)
    assert summary["crater_profile_time"] == sim.history[-1]["time"]
    for name in ("history.csv", "energy.png", "pounder.png"):
        assert (out / name).exists(), name
    assert not (out / "von_mises_section.png").exists()
