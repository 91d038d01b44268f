"""Unit tests of meshes/simplex.py: P1 shape-function gradients, barycentric coordinates and
the cell holding a point, against hand values."""

import itertools

import numpy as np
import pytest

import meshes
from meshes.simplex import (barycentric_coordinates, first_holding_cell, locate_in_mesh,
                            simplex_gradients)

# the unit square as two triangles, split along the diagonal (0,0)-(1,1)
SQUARE = np.array([[0.0, 0.0], [1.0, 0.0], [1.0, 1.0], [0.0, 1.0]])
SQUARE_CELLS = np.array([[0, 1, 2], [0, 2, 3]])


def _unit_cube():
    """The unit cube as the six Kuhn tetrahedra x_p0 <= x_p1 <= x_p2 (one per permutation)."""
    pts = np.array(list(itertools.product([0.0, 1.0], repeat=3)))
    index = {tuple(p): i for i, p in enumerate(pts)}
    cells = []
    for perm in itertools.permutations(range(3)):
        corner = np.zeros(3)
        tet = [index[tuple(corner)]]
        for axis in perm[::-1]:   # walk from the origin to (1, 1, 1), one axis at a time
            corner[axis] = 1.0
            tet.append(index[tuple(corner)])
        cells.append(tet)
    return pts, np.array(cells)


def test_barycentric_triangle_hand_values():
    """lambda_1,2 = J^-1 (p - x_0): axis-aligned legs 2 and 1, then a general triangle with the
    point built from known weights."""
    tri = np.array([[[0.0, 0.0], [2.0, 0.0], [0.0, 1.0]]])
    lam = barycentric_coordinates(np.array([[0.5, 0.25]]), tri)
    assert np.allclose(lam, [[0.5, 0.25, 0.25]], rtol=0, atol=1e-15)
    tri = np.array([[[1.0, 1.0], [3.0, 2.0], [2.0, 4.0]]])
    p = 0.2 * tri[0, 0] + 0.3 * tri[0, 1] + 0.5 * tri[0, 2]   # (2.1, 2.8)
    assert np.allclose(barycentric_coordinates(p[None], tri), [[0.2, 0.3, 0.5]],
                       rtol=0, atol=1e-14)
    # a vertex has the unit coordinate; a point outside has a negative one
    assert np.allclose(barycentric_coordinates(tri[:, 2], tri), [[0.0, 0.0, 1.0]], atol=1e-15)
    out = barycentric_coordinates(np.array([[0.0, 0.0]]), tri)
    assert out.min() < 0.0 and out.sum() == pytest.approx(1.0)


def test_barycentric_tetrahedron_hand_values():
    """Legs 1, 2, 4 along the axes: lambda_k = x_k / leg_k; one point per simplex, batched."""
    tet = np.array([[0.0, 0.0, 0.0], [1.0, 0.0, 0.0], [0.0, 2.0, 0.0], [0.0, 0.0, 4.0]])
    verts = np.stack([tet, tet + 1.0])
    pts = np.array([[0.25, 0.5, 1.0], [1.1, 1.4, 1.0]])
    lam = barycentric_coordinates(pts, verts)
    assert np.allclose(lam, [[0.25, 0.25, 0.25, 0.25], [0.7, 0.1, 0.2, 0.0]],
                       rtol=0, atol=1e-14)


def test_simplex_gradients_of_the_reference_simplices():
    """grad N_0 = -(1, ..., 1), grad N_k = e_k; measures 2 (interval [0, 2]: grads -/+ 1/2),
    1/2 and 1/6."""
    measure, grad = simplex_gradients(np.array([[0.0], [2.0]]), np.array([[0, 1]]))
    assert np.allclose(measure, [2.0]) and np.allclose(grad, [[[-0.5], [0.5]]])
    for d, volume in ((2, 0.5), (3, 1.0 / 6.0)):
        pts = np.vstack([np.zeros(d), np.eye(d)])
        measure, grad = simplex_gradients(pts, np.arange(d + 1)[None])
        assert measure == pytest.approx([volume], rel=1e-15)
        assert np.allclose(grad[0], np.vstack([-np.ones(d), np.eye(d)]), rtol=0, atol=1e-15)
    # the gradients of a partition of unity sum to zero; a clockwise cell has the same measure
    measure, grad = simplex_gradients(SQUARE, SQUARE_CELLS[:, ::-1])
    assert np.allclose(measure, 0.5) and np.allclose(grad.sum(axis=1), 0.0, atol=1e-15)


def test_first_holding_cell_takes_the_first_candidate_that_holds():
    """Candidates grouped by point, in order: the first holding cell is kept (even when a
    later one holds too), a point without one is left out."""
    pts = np.array([[0.75, 0.25], [0.5, 0.5], [2.0, 2.0]])
    point_of_pair = np.array([0, 0, 1, 1, 2, 2])
    cell_of_pair = np.array([1, 0, 1, 0, 0, 1])   # point 0: cell 1 misses, cell 0 holds
    found, cell, lam = first_holding_cell(point_of_pair, cell_of_pair, pts, SQUARE,
                                          SQUARE_CELLS, 1e-12)
    assert found.tolist() == [0, 1] and cell.tolist() == [0, 1]
    assert np.allclose(lam[0], [0.25, 0.5, 0.25])   # x = 0.25 x_0 + 0.5 x_1 + 0.25 x_2
    assert np.allclose(lam[1], [0.5, 0.5, 0.0])     # on the diagonal: 1/2 (0, 0) + 1/2 (1, 1)


def test_locate_in_mesh_square_and_cube():
    """The right cell for points inside, -1 and zero weights outside; the weights rebuild
    the point (P1 interpolation of x is exact)."""
    pts = np.array([[0.75, 0.25], [0.25, 0.75], [1.5, 0.5], [1.0 + 1e-13, 0.5]])
    cell, w = locate_in_mesh(pts, SQUARE, SQUARE_CELLS)
    assert cell.tolist()[:3] == [0, 1, -1]
    assert cell[3] == 0           # within the tolerance of the edge x = 1
    assert np.all(w[2] == 0.0)
    assert np.allclose(np.einsum("ka,kad->kd", w[[0, 1]], SQUARE[SQUARE_CELLS[cell[[0, 1]]]]),
                       pts[[0, 1]], rtol=0, atol=1e-15)

    cube, tets = _unit_cube()
    _, grad = simplex_gradients(cube, tets)   # all six are proper (non-degenerate) tetrahedra
    assert np.all(np.isfinite(grad))
    rng = np.random.default_rng(1)
    inside = rng.uniform(0.05, 0.95, size=(40, 3))
    probe = np.vstack([inside, [[1.2, 0.5, 0.5], [-0.1, 0.2, 0.3]]])
    cell, w = locate_in_mesh(probe, cube, tets, candidates=2)
    assert np.all(cell[:40] >= 0) and cell[40:].tolist() == [-1, -1]
    # the Kuhn cell of perm holds x_perm[2] >= x_perm[1] >= x_perm[0] (its walk order)
    order = np.argsort(-inside, axis=1)          # axes by decreasing coordinate
    perms = list(itertools.permutations(range(3)))
    expect = [perms.index(tuple(o[::-1])) for o in order]
    assert cell[:40].tolist() == expect
    rebuilt = np.einsum("ka,kad->kd", w[:40], cube[tets[cell[:40]]])
    assert np.allclose(rebuilt, inside, rtol=0, atol=1e-14)
    assert np.allclose(w.sum(axis=1)[:40], 1.0) and np.all(w[40:] == 0.0)


def test_simplex_gradients_sum_to_zero_and_measures_add_up():
    """sum_a grad N_a = 0 (partition of unity); the cell measures add up to the area; the
    gradients differentiate a linear field exactly."""
    rec = meshes.build_bar_mesh(length=1.0, width=0.2, size=0.05, structured=False)
    measure, grad = simplex_gradients(rec.points, rec.cells)
    assert np.abs(grad.sum(axis=1)).max() < 1e-10
    assert measure.sum() == pytest.approx(0.2, rel=1e-12)
    f = 3.0 * rec.points[:, 0] - 2.0 * rec.points[:, 1]
    g = np.einsum("ca,cad->cd", f[rec.cells], grad)
    assert np.allclose(g, [3.0, -2.0], atol=1e-10)


def test_locate_in_mesh_reproduces_linear_fields_and_flags_outside():
    rec = meshes.build_bar_mesh(length=1.0, width=0.2, size=0.05, structured=False)
    pts = np.array([[0.123, 0.05], [0.5, 0.17], [0.97, 0.01], [1.5, 0.1]])
    cell, w = locate_in_mesh(pts, rec.points, rec.cells)
    assert list(cell[:3] >= 0) == [True] * 3 and cell[3] == -1
    x = np.einsum("pa,pad->pd", w[:3], rec.points[rec.cells[cell[:3]]])
    assert np.allclose(x, pts[:3], atol=1e-12)
