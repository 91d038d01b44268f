"""Least-squares solvers: for the band calibration (coupling/calibration.py) a sparse
symmetric positive definite solve, the minimum-norm least-squares solution of a wide
sparse system and a least change within bounds; for the coupled geostatic start
(coupling/coupled_geostatic.py) the least change that solves a consistent wide system by
preconditioned conjugate gradients, with an additive Schwarz preconditioner over
overlapping boxes.
"""
import numpy as np
from scipy import sparse
from scipy.optimize import lsq_linear


def spd_solver(matrix):
    """fn(b) -> x solving M x = b for a sparse symmetric positive definite M: a Cholesky
    factorisation (PETSc with MUMPS, on this rank alone)."""
    from petsc4py import PETSc
    m = matrix.tocsr()
    mat = PETSc.Mat().createAIJ(size=m.shape, csr=(m.indptr.astype(PETSc.IntType),
                                                   m.indices.astype(PETSc.IntType), m.data),
                                comm=PETSc.COMM_SELF)
    mat.setOption(PETSc.Mat.Option.SYMMETRIC, True)
    ksp = PETSc.KSP().create(comm=PETSc.COMM_SELF)
    ksp.setOperators(mat)
    ksp.setType("preonly")
    ksp.getPC().setType("cholesky")
    ksp.getPC().setFactorSolverType("mumps")
    ksp.setUp()
    b, x = mat.createVecLeft(), mat.createVecRight()

    def solve(rhs):
        b.setArray(rhs)
        ksp.solve(b, x)
        return x.getArray().copy()
    return solve


def min_norm_solution(matrix, rhs, scale=None, refinements=10, tol=0.0, ridge=1e-14):
    """The least-squares solution of A d = rhs (A sparse; the normal equations are rows x
    rows, so it suits wide systems) of least norm |d / scale| (scale (n,) > 0, default 1;
    a zero scale holds that entry at 0): d = D A^T y, D = diag(scale^2), y from
    (A D A^T + eps I) y = r, eps = ridge max diag,
    refined on the residual r = rhs - A d (iterated Tikhonov: it tends to the minimum-norm
    solution also where A D A^T is singular) while max |r| falls and exceeds tol."""
    dd = np.ones(matrix.shape[1]) if scale is None else np.asarray(scale, dtype=float) ** 2
    scaled = (matrix @ sparse.diags(dd)).tocsr()
    gram = (scaled @ matrix.T).tocsr()
    eps = ridge * max(float(gram.diagonal().max(initial=0.0)), 1e-300)
    solve = spd_solver(gram + eps * sparse.identity(gram.shape[0], format="csr"))
    d = np.zeros(matrix.shape[1])
    r = np.asarray(rhs, dtype=float)
    worst = float(np.abs(r).max(initial=0.0))
    for _ in range(refinements):
        if worst <= tol:
            break
        trial = d + scaled.T @ solve(r)
        r_trial = rhs - matrix @ trial
        w_trial = float(np.abs(r_trial).max(initial=0.0))
        if not w_trial < worst:
            break
        d, r, worst = trial, r_trial, w_trial
    return d


def bounded_least_change(system, r0, lo, hi, nominal, tol):
    """x, lo <= x <= hi, for min |r0 - system x| (the weights' changes; nominal: the
    weights as fractions of their upper bounds).

    First the correction of least relative change |x / nominal| (a weight at 0 stays
    there), the few weights it takes out of their bounds held there and the rest solved
    again: in 3-D bands (far more weights than equations) one to three factorisations, to
    an imbalance of 1e-8 or less. Small systems (2-D bands, whose equations outnumber
    their weights) also get bounded least squares (trust-region reflective, 300
    iterations); each candidate is polished by minimum-norm steps on its entries off the
    bounds, shortened to stay within them, and the best wins."""
    def worst(x):
        return float(np.abs(r0 - system @ x).max(initial=0.0))

    def polish(x):
        x_best, best = x, worst(x)
        last = best
        stalled = 0
        for _ in range(30):
            cols = np.flatnonzero((x > lo + 1e-12) & (x < hi - 1e-12))
            if not cols.size or best < tol or stalled == 10:
                break
            step = min_norm_solution(system[:, cols], r0 - system @ x, tol=tol)
            with np.errstate(divide="ignore", invalid="ignore"):
                room = np.where(step > 0, (hi[cols] - x[cols]) / step,
                                np.where(step < 0, (lo[cols] - x[cols]) / step, np.inf))
            x = x.copy()
            x[cols] += min(1.0, float(room.min())) * step
            x = np.clip(x, lo, hi)
            now = worst(x)
            # ten rounds in a row that gain little: the bounds leave no better solution
            stalled = stalled + 1 if now > 0.9 * last else 0
            last = min(last, now)
            if now < best:
                best, x_best = now, x
        return x_best

    x, scale = np.zeros(system.shape[1]), np.asarray(nominal, dtype=float).copy()
    for _ in range(10):   # the few weights that leave their bounds are held there
        x = x + min_norm_solution(system, r0 - system @ x, scale=scale, tol=tol)
        out = (x < lo) | (x > hi)
        x = np.clip(x, lo, hi)
        if not out.any():
            break
        scale[out] = 0.0
    found = [x]
    if worst(found[0]) > tol and system.shape[1] <= 5000:
        x = lsq_linear(system, r0, bounds=(lo, hi), method="trf", tol=1e-12,
                       lsmr_tol="auto", max_iter=300).x
        found = [polish(found[0]), polish(np.clip(x, lo, hi))]
    return min(found, key=worst)


def block_preconditioner(J, groups):
    """fn(r) -> sum_I R_I^T (J_I J_I^T)^-1 R_I r over the row groups I (which may overlap:
    additive Schwarz), each block factorised once (Cholesky, a ridge of 1e-13 of its largest
    diagonal entry); rows in no group are left at zero."""
    from scipy.linalg import cho_factor
    from scipy.linalg.lapack import dpotrs
    factors = []
    for idx in groups:
        rows = J[idx]
        block = (rows @ rows.T).toarray()
        top = float(np.diag(block).max(initial=0.0))
        if top <= 0.0:
            continue
        factors.append((idx, cho_factor(block + 1e-13 * top * np.eye(idx.size))[0]))

    def apply(r):
        out = np.zeros_like(r)
        for idx, c in factors:   # LAPACK's triangular solves: cho_solve's checks cost more
            out[idx] += dpotrs(c, r[idx], lower=0)[0]
        return out
    return apply


def overlapping_boxes(positions, size, overlap):
    """Groups of row indices: for each box of the given size [m] (a grid from the origin)
    that holds a position (k, dim), the rows within it widened by overlap (< size) on
    every side."""
    dim = positions.shape[1]
    home = np.floor(positions / size).astype(np.int64)
    # a row lies in the widened boxes home - 1, home, home + 1 along each axis where it is
    # within overlap of that side
    keys, rows = [], []
    for offset in np.array(np.meshgrid(*[np.array([-1, 0, 1])] * dim, indexing="ij")).reshape(dim, -1).T:
        box = home + offset
        lo = box * size - overlap
        inside = np.all((positions >= lo) & (positions < lo + size + 2.0 * overlap), axis=1)
        keys.append(box[inside])
        rows.append(np.flatnonzero(inside))
    keys, rows = np.concatenate(keys), np.concatenate(rows)
    owned = {tuple(k) for k in np.unique(home, axis=0)}
    unique, group = np.unique(keys, axis=0, return_inverse=True)
    group = np.ravel(group)
    order = np.argsort(group, kind="stable")
    split = np.split(rows[order], np.flatnonzero(np.diff(group[order])) + 1)
    return [np.sort(g) for g, k in zip(split, unique) if tuple(k) in owned]


def least_change_cg(J, b, precondition, tol, max_iterations):
    """(x, iterations): x = J^T y of least norm with J x = b (consistent), y by
    preconditioned conjugate gradients on J J^T y = b, stopped when max |b - J x| < tol or
    after max_iterations; the iterate of least max |b - J x| is returned (round-off can
    make the residual grow again once it is near its floor)."""
    JT = J.T.tocsr()
    y = np.zeros_like(b)
    r = b.copy()
    best, best_y = float(np.abs(r).max(initial=0.0)), y.copy()
    if best < tol:
        return np.zeros(J.shape[1]), 0
    z = precondition(r)
    p = z.copy()
    rz = float(r @ z)
    it = 0
    for it in range(1, max_iterations + 1):
        q = J @ (JT @ p)
        pq = float(p @ q)
        if not pq > 0.0:
            break
        a = rz / pq
        y += a * p
        r -= a * q
        worst = float(np.abs(r).max())
        if worst < best:
            best, best_y = worst, y.copy()
        if worst < tol:
            break
        z = precondition(r)
        rz_new = float(r @ z)
        p = z + (rz_new / rz) * p
        rz = rz_new
    return JT @ best_y, it
