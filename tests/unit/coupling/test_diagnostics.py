"""The instability guard names the first unsound particle and what is wrong with it."""
import numpy as np
import pytest

from core.errors import RunUnstable
from coupling.diagnostics import check_finite, first_unphysical_particle
from tests.helpers import simulation


def _state(n=500):
    rng = np.random.default_rng(0)
    return rng.random((n, 3)), rng.random((n, 3)), 1000.0 + rng.random(n), rng.random(n)


def test_first_unphysical_particle_takes_the_lowest_index_and_names_the_quantity():
    v, x, rho, p = _state()
    assert first_unphysical_particle(len(rho), v, x, rho, p) == (-1, -1)
    rho[350] = -1.0
    v[420, 2] = np.nan
    assert first_unphysical_particle(len(rho), v, x, rho, p) == (350, 4)
    x[40, 1] = np.inf
    assert first_unphysical_particle(len(rho), v, x, rho, p) == (40, 1)
    p[7] = np.nan
    assert first_unphysical_particle(len(rho), v, x, rho, p) == (7, 3)
    # only the first n rows are looked at
    assert first_unphysical_particle(5, v, x, rho, p) == (-1, -1)


def test_check_finite_raises_with_the_particle_id():
    sim = simulation({
        "dimension": 2, "run": {"end_time": 1.0},
        "sph": {"spacing": 0.01},
        "materials": {"m": {"model": "elastic", "density": 1000.0, "youngs_modulus": 1e6,
                            "poisson_ratio": 0.3}},
        "bodies": [{"material": "m", "shape": "box", "min": [0.0, 0.0], "max": [0.1, 0.1]}],
    })
    ps = sim.particles
    check_finite(ps, 1, 0.0, 1e-5, 1e-5)
    ps.v[12, 0] = np.nan
    with pytest.raises(RunUnstable, match=f"particle {ps.pid[12]} has non-finite v"):
        check_finite(ps, 1, 0.0, 1e-5, 1e-5)
