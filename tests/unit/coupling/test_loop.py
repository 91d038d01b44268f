"""The explicit loop (coupling/loop.py): step sizes, output times, the records it writes."""
import pytest

from coupling.outputs import HISTORY_COLUMNS
from tests.helpers import elastic_box, simulation


def _sim(**run):
    raw = elastic_box([0.0, 0.0], [0.1, 0.1], 0.02)
    raw["run"].update(run)
    return simulation(raw)


class Rows:
    """A writer that keeps the rows it is given."""

    def __init__(self):
        self.rows = []

    def write_output(self, sim, row):
        self.rows.append(row)


def test_the_step_is_the_cfl_limit_and_kick_time_trails_by_half_a_step():
    """Eq. (19) for a body at rest: dt = C_cfl h / c, c = sqrt(M / rho0) (M the P-wave
    modulus, E = 1e7 Pa, nu = 0.25, rho0 = 1000 kg/m^3); the leap-frog's kick time and
    interval follow."""
    sim = _sim()
    assert sim.ctx.kick_time == 0.0
    sim.step()
    dt = sim.ctx.dt
    e, nu, rho = 1.0e7, 0.25, 1000.0
    c = (e * (1 - nu) / ((1 + nu) * (1 - 2 * nu)) / rho) ** 0.5
    assert dt == pytest.approx(0.3 * 1.2 * 0.02 / c, rel=1e-12)
    sim.step()
    assert sim.ctx.time == pytest.approx(dt + sim.ctx.dt, rel=1e-14)
    assert sim.ctx.kick_time == pytest.approx(sim.ctx.time - 0.5 * sim.ctx.dt, rel=1e-14)
    assert sim.ctx.dt_kick == pytest.approx(0.5 * (dt + sim.ctx.dt), rel=1e-14)


def test_a_fixed_time_step_replaces_the_cfl_limit():
    sim = _sim(time_step=1e-6)
    sim.step()
    assert sim.ctx.dt == 1e-6 and sim.ctx.dt_limits["sph_cfl"] > 1e-6


def test_the_run_ends_on_end_time_and_writes_a_row_at_every_output_time():
    sim = _sim(time_step=1e-4, end_time=1.05e-3, output_every=2e-4)
    rows = Rows()
    sim.run(rows)
    assert sim.ctx.time == pytest.approx(1.05e-3, rel=1e-12)   # the last step is shortened
    times = [r["time"] for r in rows.rows]
    assert times[0] == 0.0 and times[-1] == sim.ctx.time
    assert [round(t / 2e-4, 6) for t in times[1:-1]] == [1.0, 2.0, 3.0, 4.0, 5.0]
    assert set(HISTORY_COLUMNS) <= set(rows.rows[-1])
    assert rows.rows[-1] is sim.history[-1]


def test_max_steps_stops_early():
    sim = _sim()
    sim.run(None, max_steps=4)
    assert sim.ctx.step == 4 and sim.history[-1]["step"] == 4


def test_a_body_at_rest_keeps_its_budget():
    """Conservation: nothing moves, so energy and momentum stay at their initial values."""
    sim = _sim()
    sim.run(None, max_steps=5)
    assert sim.budget.energy_error == 0.0 and sim.budget.momentum_error == 0.0
