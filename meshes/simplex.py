"""P1 simplex geometry shared by the far field and the coupling: shape-function gradients,
barycentric coordinates, and the cell holding a point (the one copy of each).

For a simplex with vertices x_0..x_d the barycentric coordinates of p are
lambda_1..d = J^-1 (p - x_0), J = [x_1 - x_0, ..., x_d - x_0], lambda_0 = 1 - sum lambda_k;
they are the P1 shape functions N_a(p), and grad lambda_1..d are the rows of J^-1.
"""
import numpy as np
from scipy.spatial import cKDTree


def simplex_gradients(points, cells):
    """P1 shape-function gradients and cell measures of a simplex mesh.

    points (n, d) [m], cells (c, d + 1) -> (measure (c,) [m^d], grad (c, d + 1, d) [1/m])."""
    x = points[cells]                                   # (c, d+1, d)
    jac = np.transpose(x[:, 1:] - x[:, :1], (0, 2, 1))  # columns x_k - x_0
    inv = np.linalg.inv(jac)                             # rows: grad of lambda_1..d
    d = points.shape[1]
    grad = np.concatenate([-inv.sum(axis=1, keepdims=True), inv], axis=1)
    measure = np.abs(np.linalg.det(jac)) / (1.0 if d == 1 else 2.0 if d == 2 else 6.0)
    return measure, grad


def barycentric_coordinates(points, vertices):
    """lambda (m, d + 1) of points (m, d) in the simplices vertices (m, d + 1, d), one
    point per simplex (module docstring); one batched solve."""
    jac = np.transpose(vertices[:, 1:] - vertices[:, :1], (0, 2, 1))   # columns: the edges
    lam = np.linalg.solve(jac, (points - vertices[:, 0])[..., None])[..., 0]
    return np.concatenate([1.0 - lam.sum(axis=1, keepdims=True), lam], axis=1)


def first_holding_cell(point_of_pair, cell_of_pair, points, mesh_points, cells, tol):
    """Among candidate (point, cell) pairs, the first cell holding each point.

    point_of_pair, cell_of_pair (m,): the pairs, grouped by point in the order to try;
    a cell holds a point if its barycentric coordinates are all >= -tol.
    Returns (points found (f,), their cells (f,), their coordinates (f, d + 1))."""
    bary = barycentric_coordinates(points[point_of_pair], mesh_points[cells[cell_of_pair]])
    inside = np.flatnonzero(bary.min(axis=1) >= -tol)
    found, first = np.unique(point_of_pair[inside], return_index=True)
    hit = inside[first]
    return found, cell_of_pair[hit], bary[hit]


def locate_in_mesh(points, mesh_points, cells, candidates=24, tol=1e-10):
    """The cell holding each point and its barycentric coordinates (P1 shape functions).

    The cells tried are those with the nearest centroids, nearest first, ``candidates``
    of them, then four times as many (up to 64 times) for the points not found yet; tol is
    relative to the mesh's extent (at least 1 m).

    Returns (cell (k,) int64, -1 outside; weights (k, d + 1), clipped to [0, 1])."""
    pts = np.asarray(points, dtype=float)
    tree = cKDTree(mesh_points[cells].mean(axis=1))
    slack = tol * max(float(np.ptp(mesh_points, axis=0).max()), 1.0)
    cell = np.full(pts.shape[0], -1, dtype=np.int64)
    weights = np.zeros((pts.shape[0], mesh_points.shape[1] + 1))
    todo = np.arange(pts.shape[0])
    k = candidates
    while todo.size:
        k = min(k, cells.shape[0])
        _, cand = tree.query(pts[todo], k=k)
        cand = cand.reshape(todo.size, k)
        rows = np.repeat(np.arange(todo.size), k)
        found, hit, bary = first_holding_cell(rows, cand.ravel(), pts[todo], mesh_points,
                                              cells, slack)
        cell[todo[found]] = hit
        weights[todo[found]] = bary
        left = np.ones(todo.size, dtype=bool)
        left[found] = False
        todo = todo[left]
        if k >= min(64 * candidates, cells.shape[0]):
            break
        k *= 4
    return cell, np.clip(weights, 0.0, 1.0)
