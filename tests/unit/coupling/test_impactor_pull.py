"""The pounder pulled out of its crater ([impactor] pull_time, pull_velocity): the keys, and the
kinematic constraint against its definition. Reference: the leap-frog of a body held at a
velocity (coupling/impactor.py): from pull_time on its velocity is pull_velocity exactly; the
crane's work is what the budget's external work books, so that the energy and momentum
budgets close to round-off in free flight and as without the pull in contact."""
import copy

import pytest

from core.errors import SceneError
from coupling.impactor import PounderMotion
from coupling.scene import validate_scene
from tests.helpers import TABLE1_SOIL, simulation

SOIL = TABLE1_SOIL
SCENE = {
    "dimension": 2,
    "run": {"end_time": 0.2, "gravity": [0.0, -9.81]},
    "sph": {"spacing": 0.1},
    "materials": {"soil": SOIL},
    "bodies": [{"material": "soil", "shape": "box", "min": [0.0, -1.0], "max": [1.5, 0.0]}],
    "initial_stress": {"surface": 0.0},
    "boundaries": [{"kind": "symmetry", "point": [0.0, 0.0], "normal": [1.0, 0.0]},
                   {"kind": "symmetry", "point": [1.5, 0.0], "normal": [-1.0, 0.0]},
                   {"kind": "symmetry", "point": [0.0, -1.0], "normal": [0.0, 1.0]}],
    "impactor": {"velocity": 3.0},
}


def _run(sim, t_end, probe=lambda s: None):
    """Step sim to t_end, recording the budgets (sim.record) at the start and after each
    step; returns probe(sim) after each step."""
    sim.record()
    out = []
    while sim.ctx.time < t_end:
        sim.step()
        sim.record()
        out.append(probe(sim))
    return out


def _scene(**impactor):
    raw = copy.deepcopy(SCENE)
    raw["impactor"].update(impactor)
    return raw


def test_pull_keys_are_read_in_the_scene_units():
    raw = _scene(pull_time=250.0e-3, pull_velocity=500.0)
    raw["units"] = "mm-s-tonne"
    raw["sph"]["spacing"] = 100.0
    raw["run"]["gravity"] = [0.0, -9810.0]
    raw["bodies"][0].update(min=[0.0, -1000.0], max=[1500.0, 0.0])
    raw["initial_stress"]["surface"] = 0.0
    raw["boundaries"] = [{"kind": "symmetry", "point": [0.0, 0.0], "normal": [1.0, 0.0]}]
    raw["materials"]["soil"] = {"model": "elastic", "density": 2.35e-9, "youngs_modulus": 50.0,
                                "poisson_ratio": 0.3}
    raw["impactor"]["velocity"] = 3000.0
    imp = validate_scene(raw).impactor
    assert imp.pull_time == 0.25 and imp.pull_velocity == pytest.approx(0.5, rel=1e-15)


def test_no_pull_unless_asked():
    imp = validate_scene(_scene()).impactor
    assert imp.pull_time is None and imp.pull_velocity is None
    assert "pulled" not in simulation(_scene()).plan.first(PounderMotion).describe()


@pytest.mark.parametrize("keys, message", [
    ({"pull_time": 0.1}, "impactor.pull_time: needs impactor.pull_velocity"),
    ({"pull_velocity": 1.0}, "impactor.pull_velocity: needs impactor.pull_time"),
    ({"pull_time": -0.1, "pull_velocity": 1.0}, "impactor.pull_time: must not be negative"),
    ({"pull_time": 0.1, "pull_velocity": 0.0}, "impactor.pull_velocity: must be positive"),
    ({"pull_time": 0.1, "pull_velocity": -1.0}, "impactor.pull_velocity: must be positive"),
])
def test_a_pull_needs_both_keys_and_an_upward_speed(keys, message):
    with pytest.raises(SceneError, match=message):
        validate_scene(_scene(**keys))


def test_a_speed_at_contact_below_the_fall_over_the_gap_is_refused():
    """The pounder starts the gap (default half a spacing, 0.05 m here) above the ground and
    falls it: below sqrt(2 g gap) = 0.99 m/s it cannot arrive at the speed asked for (it
    used to start at rest and arrive faster); a smaller gap makes it possible."""
    with pytest.raises(SceneError, match=r"impactor.velocity: 0.5 m/s .* \(0.99 m/s\); give a "
                                         r"smaller impactor.gap \(now 0.05 m\)"):
        validate_scene(_scene(velocity=0.5))
    assert validate_scene(_scene(velocity=0.5, gap=0.01)).impactor.gap == 0.01


def test_pulled_before_contact_the_crane_does_the_work_of_lifting_it():
    """Pulled at 2 ms, before the pounder reaches the ground (at about 15 ms unpulled): it
    rises at pull_velocity from then on, and the crane's work, booked as external work, is
    the pounder's gain in kinetic and potential energy, so E - E0 - W is the same as in the
    run without the pull (the soil settling, the first half kick) to round-off: 1e-9 of the
    pounder's kinetic energy, at the same constant step. Momentum: the crane's impulse is
    booked, so |P - P0 - impulse| stays at round-off: 1e-12 of the pounder's momentum
    (measured 5e-15; the same without the pull)."""
    runs = []
    for pull in ({"pull_time": 0.002, "pull_velocity": 0.5}, {}):
        raw = _scene(**pull)
        raw["run"]["time_step"] = 2.0e-4
        sim = simulation(raw)
        pounder = sim.plan.first(PounderMotion).pounder
        runs.append((sim, pounder, _run(sim, 0.014, lambda s, p=pounder: (
            s.ctx.time, s.ctx.dt_prev, p.z_bottom, p.velocity, s.history[-1]["energy_balance"]))))
    (sim, pounder, samples), (_, free_pounder, free) = runs
    ke0 = 0.5 * pounder.mass * free[0][3] ** 2
    pulled = [(t, z, v) for t, dt, z, v, _ in samples if t - dt >= 0.002]   # steps begun after
    assert pulled and all(v == 0.5 for _, _, v in pulled)
    (t0, z0, _), (t1, z1, _) = pulled[0], pulled[-1]
    assert z1 - z0 == pytest.approx(0.5 * (t1 - t0), rel=1e-12)
    assert pounder.max_depth == 0.0 and free_pounder.max_depth == 0.0
    assert max(abs(a[4] - b[4]) for a, b in zip(samples, free)) < 1e-9 * ke0
    assert sim.history[-1]["external_work"] < -0.9 * ke0   # the crane took its fall
    assert sim.budget.momentum_error_abs < 1e-12 * pounder.mass * abs(free[0][3])
    assert "pulled up at 0.5 m/s from t = 0.002 s" in sim.plan.first(PounderMotion).describe()


def test_pulled_out_after_the_impact_the_budgets_close_as_without_the_pull():
    """Pulled at 2 m/s from 0.11 s, when the pounder has come to rest in its crater
    (0.12 m deep at 0.1 s): its velocity is 2 m/s from then on, it leaves the crater, and
    the energy budget closes as well as in the same run without the pull (a few 1e-3 at
    this resolution; the bound, twice that or 1e-3, and 2% at most, the pounder tests'
    own), momentum to round-off (1e-12 of the pounder's momentum at contact)."""
    free = simulation(_scene())
    _run(free, 0.2)
    sim = simulation(_scene(pull_time=0.11, pull_velocity=2.0))
    pounder = sim.plan.first(PounderMotion).pounder
    samples = _run(sim, 0.2, lambda s: (s.ctx.time, s.ctx.dt_prev, pounder.velocity,
                                        pounder.z_bottom))
    after = [(t, v, z) for t, dt, v, z in samples if t - dt >= 0.11]   # steps begun after
    assert after and all(v == 2.0 for _, v, _ in after)
    assert after[-1][2] - after[0][2] == pytest.approx(2.0 * (after[-1][0] - after[0][0]),
                                                       rel=1e-9)
    assert after[-1][2] > pounder.ground + pounder.contact_radius   # out of its crater
    assert sim.history[-1]["external_work"] > 0.0
    assert sim.budget.energy_error < max(2.0 * free.budget.energy_error, 1e-3)
    assert sim.budget.energy_error < 0.02
    assert sim.budget.momentum_error_abs < 1e-12 * pounder.mass * 3.0
