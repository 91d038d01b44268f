"""Cell-linked-list neighbour search against the brute-force oracle (same pairs)."""
import numpy as np
import pytest

from sph.neighbours import (build_neighbour_list, build_neighbour_list_brute_force,
                            order_rows_upper_first)


@pytest.mark.parametrize("dim", [1, 2, 3])
def test_cell_list_finds_exactly_the_brute_force_pairs(dim):
    rng = np.random.default_rng(dim)
    n = 1200
    x = rng.random((n, dim)) * np.array([1.0, 0.5, 0.3][:dim])
    h = rng.uniform(0.02, 0.05, n)
    n_rows = 900   # the rest act as ghosts: columns only
    start, index = build_neighbour_list(x, h, n_rows, 2.0)
    start_b, index_b = build_neighbour_list_brute_force(x, h, n_rows, 2.0)
    assert np.array_equal(start, start_b)
    for i in range(n_rows):
        assert sorted(index[start[i]:start[i + 1]]) == sorted(index_b[start_b[i]:start_b[i + 1]])
    assert start[-1] > 10 * n_rows * 0.1   # the test is not vacuous


def test_a_dense_clump_beyond_the_sampled_density_is_still_listed_exactly():
    """The single-pass search sizes each chunk's region from every 64th row; rows 6400 on
    sit in a clump 50x denser than the sample saw, so their chunks outgrow the regions and
    are searched again: the pairs must still be exactly the brute-force ones."""
    rng = np.random.default_rng(7)
    sparse = rng.random((6400, 2)) * 4.0
    clump = 2.0 + rng.random((1000, 2)) * 0.08
    x = np.vstack([sparse, clump])
    h = np.full(len(x), 0.02)
    start, index = build_neighbour_list(x, h, len(x), 2.0)
    start_b, index_b = build_neighbour_list_brute_force(x, h, len(x), 2.0)
    assert np.array_equal(start, start_b)
    for i in range(len(x)):
        assert sorted(index[start[i]:start[i + 1]]) == sorted(index_b[start_b[i]:start_b[i + 1]])
    assert np.diff(start)[6400:].mean() > 20 * np.diff(start)[:6400].mean()


def test_rows_put_the_higher_columns_first_and_keep_their_pairs():
    """order_rows_upper_first: every row keeps its set of columns, those j > i lead (in
    their cell order) and upper counts them; the sweeps read only that part."""
    rng = np.random.default_rng(3)
    x = rng.random((1500, 3))
    h = np.full(len(x), 0.06)
    n_rows = 1200
    start, index = build_neighbour_list(x, h, n_rows, 2.0)
    before = index.copy()
    upper = order_rows_upper_first(start, index, n_rows)
    for i in range(n_rows):
        row, old = index[start[i]:start[i + 1]], before[start[i]:start[i + 1]]
        assert sorted(row) == sorted(old)
        assert np.all(row[:upper[i]] > i) and np.all(row[upper[i]:] < i)
        assert list(row[:upper[i]]) == [j for j in old if j > i]
    assert 0 < upper.sum() < index.size


def test_single_point_and_far_apart_points_have_no_neighbours():
    x = np.array([[0.0, 0.0], [10.0, 0.0]])
    start, index = build_neighbour_list(x, np.array([0.1, 0.1]), 2, 2.0)
    assert start.tolist() == [0, 0, 0] and index.size == 0


def test_verlet_skin_gives_the_same_run_as_rebuilding_every_step():
    """The skin list holds every pair the every-step list holds (plus pairs beyond the
    support, which add zero), so two runs agree to round-off; and it is rebuilt rarely."""
    from tests.helpers import simulation
    raw = {
        "dimension": 2, "run": {"end_time": 1.0, "gravity": [0.0, -9.81]},
        "sph": {"spacing": 0.02, "neighbour_skin": 0.0},
        "materials": {"m": {"model": "elastic", "density": 2000.0, "youngs_modulus": 5e6,
                            "poisson_ratio": 0.3}},
        "bodies": [{"material": "m", "shape": "box", "min": [0.0, 0.0], "max": [0.2, 0.3],
                    "velocity": [0.3, -2.0]}],
        "boundaries": [{"kind": "symmetry", "point": [0.0, 0.0], "normal": [0.0, 1.0]},
                       {"kind": "no_slip", "point": [0.0, 0.0], "normal": [1.0, 0.0]}],
    }
    every = simulation(raw)
    raw["sph"]["neighbour_skin"] = 0.3
    skin = simulation(raw)
    for _ in range(300):
        every.step()
        skin.step()
    n = every.particles.n_real
    a, b = every.particles, skin.particles
    scale = np.abs(a.v[:n]).max()
    assert np.abs(a.v[:n] - b.v[:n]).max() < 1e-9 * scale
    assert np.abs(a.x[:n] - b.x[:n]).max() < 1e-12
    assert skin.ctx.stats["neighbour_builds"] < 100


@pytest.mark.parametrize("dim", [1, 2, 3])
def test_points_thrown_far_off_keep_the_grid_small_and_the_pairs_exact(dim):
    """A few points 1e6 m off (pairs of them close to each other, so that they are each
    other's neighbours) no longer stretch the grid over the space between (1e6 / 0.03
    cells a side): it spans the bulk, the far points in its border cells, and the pairs
    are still exactly the brute-force ones."""
    from sph.neighbours import MAX_CELLS_PER_POINT, MIN_CELLS, build_cell_list
    rng = np.random.default_rng(11 + dim)
    bulk = rng.random((1500, dim))
    far = 1e6 * rng.standard_normal((20, dim))
    x = np.vstack([bulk, far, far + 0.003 * rng.standard_normal((20, dim))])
    h = np.full(len(x), 0.015)
    start, index = build_neighbour_list(x, h, len(x) - 5, 2.0)
    start_b, index_b = build_neighbour_list_brute_force(x, h, len(x) - 5, 2.0)
    assert np.array_equal(start, start_b)
    for i in range(len(x) - 5):
        assert sorted(index[start[i]:start[i + 1]]) == sorted(index_b[start_b[i]:start_b[i + 1]])
    assert all(start[i + 1] > start[i] for i in range(1500, 1520))   # the far pairs found
    _, ncell, _, _ = build_cell_list(x, 0.03)
    assert np.prod(ncell) <= max(MIN_CELLS, MAX_CELLS_PER_POINT * len(x))
    assert np.all(ncell <= 40)                                        # the bulk's 1 / 0.03


def test_half_the_points_far_off_still_bound_the_grid():
    """Past a quarter of the points set aside the grid is cut to cap^(1/dim) cells a side;
    the search is still exact."""
    from sph.neighbours import MIN_CELLS, build_cell_list
    rng = np.random.default_rng(5)
    x = np.vstack([rng.random((500, 3)), 1e5 * rng.random((500, 3))])
    h = np.full(len(x), 0.025)
    start, index = build_neighbour_list(x, h, len(x), 2.0)
    start_b, index_b = build_neighbour_list_brute_force(x, h, len(x), 2.0)
    assert np.array_equal(start, start_b)
    for i in range(len(x)):
        assert sorted(index[start[i]:start[i + 1]]) == sorted(index_b[start_b[i]:start_b[i + 1]])
    assert np.prod(build_cell_list(x, 0.05)[1]) <= MIN_CELLS
