"""The transition band's calibration pieces (coupling/calibration.py,
coupling/least_squares.py), each against its definition."""
import numpy as np
import pytest
from scipy import sparse

import meshes
from coupling.calibration import (boundary_equations, calibrate_band_weights,
                                  fe_unit_stress_matrix, unit_stress_forces)
from coupling.least_squares import min_norm_solution, spd_solver
from sph.stages import MomentumAndEnergy
from sph.stress_weights import lattice_traction_factor
from tests.helpers import elastic_column, simulation


def _mesh():
    return meshes.build_bar_mesh(length=1.0, width=0.2, size=0.05, structured=False)


def test_boundary_equations_keep_interior_interface_and_roller_tangents():
    rec = _mesh()
    keep = boundary_equations(rec.points, rec.cells, [(rec.facet_groups["sides"], 1)],
                              rec.facet_groups["right_end"])
    x, y = rec.points[:, 0], rec.points[:, 1]
    interior = (x > 1e-9) & (x < 1 - 1e-9) & (y > 1e-9) & (y < 0.2 - 1e-9)
    assert keep[interior].all()
    side = (x > 1e-9) & (x < 1 - 1e-9) & ((y < 1e-9) | (y > 0.2 - 1e-9))
    assert keep[side, 0].all() and not keep[side, 1].any()
    left = x < 1e-9
    assert not keep[left].any()
    right = (x > 1 - 1e-9) & (y > 1e-9) & (y < 0.2 - 1e-9)
    assert keep[right].all()


def test_fe_unit_stress_matrix_is_the_integral_of_alpha_grad_n():
    """A alpha = int alpha grad N_a: zero at interior nodes for alpha = 1, and its sum over
    all nodes vanishes for any alpha (sum_a grad N_a = 0)."""
    rec = _mesh()
    A = fe_unit_stress_matrix(rec.points, rec.cells)
    f = (A @ np.ones(rec.cells.shape[0])).reshape(-1, 2)
    keep = boundary_equations(rec.points, rec.cells, [])
    assert np.abs(f[keep.all(axis=1)]).max() < 1e-14
    alpha = np.random.default_rng(1).random(rec.cells.shape[0])
    assert np.abs((A @ alpha).reshape(-1, 2).sum(axis=0)).max() < 1e-14


def test_calibrate_band_weights_solves_a_feasible_system_within_bounds():
    """A small system with a known solution inside the bounds: the imbalance goes to
    round-off and the weights stay in [0, 1.5]."""
    rng = np.random.default_rng(2)
    A = sparse.csr_matrix(rng.random((6, 10)))
    B = sparse.csr_matrix(rng.random((6, 8)))
    alpha_true, w = rng.uniform(0.2, 0.8, 10), rng.uniform(0.2, 0.8, 8)
    target_alpha = alpha_true.copy()
    # make the system consistent at alpha_true: shift B w onto A alpha_true
    b_vec = A @ target_alpha
    B = sparse.csr_matrix(np.column_stack([B.toarray(), b_vec - B @ w]))
    w = np.append(w, 1.0)
    alpha0 = np.clip(alpha_true + rng.normal(0, 0.05, 10), 0, 1)
    keep = np.ones(6, dtype=bool)
    a, w_out, before, after = calibrate_band_weights(A, B, alpha0, w, keep,
                                                     np.ones(10, bool), np.zeros(9, bool))
    assert before > 1e-3 and after < 1e-12
    assert a.min() >= 0.0 and a.max() <= 1.5
    assert np.array_equal(w_out, w)


def test_spd_solver_solves_a_symmetric_positive_definite_system():
    """M x = b for a sparse SPD M (a 1-D Laplacian plus the identity): the residual is at
    round-off, the same solver answers several right-hand sides."""
    n = 200
    m = sparse.diags([-np.ones(n - 1), 3.0 * np.ones(n), -np.ones(n - 1)], [-1, 0, 1])
    solve = spd_solver(m)
    rng = np.random.default_rng(3)
    for _ in range(2):
        b = rng.normal(size=n)
        assert np.abs(m @ solve(b) - b).max() < 1e-13 * np.abs(b).max()


def test_min_norm_solution_is_the_pseudo_inverse_solution():
    """Against its definition, pinv(A) b, on a wide sparse matrix with dependent rows (A A^T
    singular): the same solution to 1e-10, and A d = b to round-off where b is in range."""
    rng = np.random.default_rng(5)
    dense = rng.random((40, 300)) * (rng.random((40, 300)) < 0.1)
    dense[30:] = dense[:10] + dense[10:20]          # ten dependent rows
    b = dense @ rng.normal(size=300)
    d = min_norm_solution(sparse.csr_matrix(dense), b)
    ref = np.linalg.pinv(dense) @ b
    assert np.abs(d - ref).max() < 1e-10 * np.abs(ref).max()
    assert np.abs(dense @ d - b).max() < 1e-12 * np.abs(b).max()


def test_calibrate_band_weights_holds_the_bounds_where_the_min_norm_leaves_them():
    """A wide system (far more weights than equations, as a 3-D band has) whose
    minimum-norm correction takes some weights below 0: the calibration still balances it
    to round-off with every weight in its bounds ([0, 1.5] cells, [0, 1.5 w_max] particles)."""
    rng = np.random.default_rng(7)
    rows, cells, parts = 30, 400, 300
    A = sparse.random(rows, cells, density=0.08, random_state=rng, format="csr")
    B = sparse.random(rows, parts, density=0.08, random_state=rng, format="csr")
    alpha, w = rng.uniform(0.0, 0.3, cells), rng.uniform(0.0, 0.3, parts)
    # a target that the nominal weights miss by a lot
    alpha0 = alpha.copy()
    alpha0[:40] += 1.0
    system = sparse.hstack([A, -B]).tocsr()
    step = min_norm_solution(system, (B @ w - A @ alpha0))
    lo = np.concatenate([-alpha0, -w])
    assert np.any(step < lo), "the test needs a minimum-norm step that leaves the bounds"
    a, w_out, before, after = calibrate_band_weights(A, B, alpha0, w, np.ones(rows, bool),
                                                     np.ones(cells, bool), np.ones(parts, bool),
                                                     w_max=1.0)
    assert before > 0.1 and after < 1e-12, (before, after)
    assert a.min() >= 0.0 and a.max() <= 1.5 and w_out.min() >= 0.0 and w_out.max() <= 1.5


def test_lattice_traction_factor_is_the_free_end_traction_of_a_unit_stress():
    """b from the shape matrix equals the force per unit stress and width that an SPH
    column's free end feels (the traction the lattice carries): the two are independent
    lattice sums of the same kernel."""
    sim = simulation(elastic_column(length=0.6, width=0.08, spacing=0.02))
    ps = sim.particles
    G = unit_stress_forces(sim.ctx, sim.plan.stages)
    kernel = sim.plan.first(MomentumAndEnergy).kernel
    b = lattice_traction_factor(kernel, ps)
    top = ps.x[:ps.n_real, 1] > 0.45
    assert 0.98 < b < 1.0
    assert -G[top, 1].sum() / 0.08 == pytest.approx(b, rel=1e-6)
