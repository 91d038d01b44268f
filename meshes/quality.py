"""Element geometry, shape quality and validity checks for P1 simplex meshes.

Signed measure: triangle A = ((p1 - p0) x (p2 - p0)) / 2, tetrahedron
V = det[p1 - p0, p2 - p0, p3 - p0] / 6 (gmsh's positive orientation).
Shape quality (mean ratio), 1 for the regular simplex and 0 for a flat one:
triangle q = 4 sqrt(3) |A| / sum(l_i^2), tetrahedron q = 12 (3 |V|)^(2/3) / sum(l_i^2).

Validity (``check_mesh``): a cell is *degenerate* if q < DEGENERATE_QUALITY (its measure is
numerically zero against its edges) or it repeats a node; a cell is *inverted* if its signed
measure has the sign opposite to the majority of the mesh (a fold: a consistently
clockwise-ordered mesh is fine, dolfinx does not care about orientation).
"""

from __future__ import annotations

import numpy as np

from core.errors import MeshError
from meshes.record import Group, MeshQuality, MeshRecord

#: Cells with mean-ratio quality below this are degenerate (zero measure to round-off).
DEGENERATE_QUALITY = 1e-6

_EDGES = {2: np.array([[0, 1], [1, 2], [2, 0]]),
          3: np.array([[0, 1], [0, 2], [0, 3], [1, 2], [1, 3], [2, 3]])}
_FACETS = {2: np.array([[1, 2], [0, 2], [0, 1]]),
           3: np.array([[1, 2, 3], [0, 2, 3], [0, 1, 3], [0, 1, 2]])}


def compute_signed_measures(points: np.ndarray, cells: np.ndarray) -> np.ndarray:
    """Signed area (2-D) or volume (3-D) of each cell [m^2 or m^3], shape (n_cells,)."""
    p = points[cells]
    e = p[:, 1:, :] - p[:, :1, :]
    if points.shape[1] == 2:
        return 0.5 * (e[:, 0, 0] * e[:, 1, 1] - e[:, 0, 1] * e[:, 1, 0])
    return np.linalg.det(e) / 6.0


def compute_edge_lengths(points: np.ndarray, cells: np.ndarray) -> np.ndarray:
    """Edge lengths of each cell [m], shape (n_cells, 3) in 2-D or (n_cells, 6) in 3-D."""
    ed = _EDGES[points.shape[1]]
    return np.linalg.norm(points[cells[:, ed[:, 1]]] - points[cells[:, ed[:, 0]]], axis=2)


def compute_facet_measures(points: np.ndarray, facets: np.ndarray) -> np.ndarray:
    """Length (2-D) or area (3-D) of facets given as (k, dim) node indices [m or m^2]."""
    p = points[facets]
    if points.shape[1] == 2:
        return np.linalg.norm(p[:, 1] - p[:, 0], axis=1)
    return 0.5 * np.linalg.norm(np.cross(p[:, 1] - p[:, 0], p[:, 2] - p[:, 0]), axis=1)


def compute_shape_quality(measure: np.ndarray, edges: np.ndarray, dim: int) -> np.ndarray:
    """Mean-ratio quality from |measure| and edge lengths (module docstring), shape (n,)."""
    s = np.sum(edges**2, axis=1)
    a = np.abs(measure)
    if dim == 2:
        return 4.0 * np.sqrt(3.0) * a / s
    return 12.0 * np.cbrt(3.0 * a) ** 2 / s


def compute_min_altitudes(points: np.ndarray, cells: np.ndarray,
                          measure: np.ndarray) -> np.ndarray:
    """Smallest altitude of each cell, h = d |V| / max facet measure [m], shape (n_cells,)."""
    dim = points.shape[1]
    fac = _FACETS[dim]
    fm = np.stack([compute_facet_measures(points, cells[:, f]) for f in fac], axis=1)
    return dim * np.abs(measure) / np.max(fm, axis=1)


def _facet_keys(facets: np.ndarray, n_nodes: int) -> np.ndarray:
    """Order-independent int64 (or void) key per facet row."""
    f = np.sort(facets, axis=1).astype(np.int64)
    if float(n_nodes) ** f.shape[1] < 2.0**62:
        key = np.zeros(f.shape[0], dtype=np.int64)
        for j in range(f.shape[1]):
            key = key * n_nodes + f[:, j]
        return key
    f = np.ascontiguousarray(f)
    return f.view(np.dtype((np.void, f.dtype.itemsize * f.shape[1]))).ravel()


def compute_boundary_facets(record: MeshRecord) -> np.ndarray:
    """Facets (k, dim) that belong to exactly one cell, i.e. the domain boundary."""
    fac = _FACETS[record.dim]
    allf = record.cells[:, fac].reshape(-1, record.dim)
    keys = _facet_keys(allf, record.points.shape[0])
    _, first, counts = np.unique(keys, return_index=True, return_counts=True)
    return allf[first[counts == 1]]


def compute_quality(record: MeshRecord) -> MeshQuality:
    """Quality report of ``record`` (see MeshQuality); does not validate."""
    pts, cells, dim = record.points, record.cells, record.dim
    meas = compute_signed_measures(pts, cells)
    edges = compute_edge_lengths(pts, cells)
    q = compute_shape_quality(meas, edges, dim)
    alt = compute_min_altitudes(pts, cells, meas)
    sizes = {k: int(len(v)) for k, v in record.cell_groups.items()}
    sizes.update({k: int(len(v)) for k, v in record.facet_groups.items()})
    sizes.update({k: int(len(v)) for k, v in record.node_groups.items()})
    imin = imean = imax = float("nan")
    if Group.INTERFACE in record.facet_groups and len(record.facet_groups[Group.INTERFACE]):
        f = record.facet_groups[Group.INTERFACE]
        if dim == 2:
            le = np.linalg.norm(pts[f[:, 1]] - pts[f[:, 0]], axis=1)
        else:
            le = np.concatenate([np.linalg.norm(pts[f[:, b]] - pts[f[:, a]], axis=1)
                                 for a, b in ((0, 1), (1, 2), (2, 0))])
        imin, imean, imax = float(le.min()), float(le.mean()), float(le.max())
    return MeshQuality(
        dim=dim, nodes=int(pts.shape[0]), cells=int(cells.shape[0]), group_sizes=sizes,
        min_edge=float(edges.min()), max_edge=float(edges.max()), mean_edge=float(edges.mean()),
        interface_edge_min=imin, interface_edge_mean=imean, interface_edge_max=imax,
        min_quality=float(q.min()), mean_quality=float(q.mean()), poor_cells=int(np.sum(q < 0.1)),
        min_altitude=float(alt.min()), volume=float(np.abs(meas).sum()))


def _where(points: np.ndarray, cells: np.ndarray, i: int) -> str:
    c = points[cells[i]].mean(axis=0)
    return "(" + ", ".join(f"{v:.4g}" for v in c) + ")"


def check_mesh(record: MeshRecord, required_groups=()) -> None:
    """Raise MeshError (one line) if the mesh is unusable.

    Checks, in order: dimension and array shapes, the ``required_groups`` names, node indices
    in range, repeated nodes in a cell, degenerate cells (q < DEGENERATE_QUALITY), inverted
    cells (signed measure against the majority), and that every facet of every facet group
    is a boundary facet of the mesh.
    """
    dim = record.dim
    if dim not in (2, 3):
        raise MeshError(f"mesh dimension must be 2 or 3, got {dim}")
    pts, cells = record.points, record.cells
    if pts.ndim != 2 or pts.shape[1] != dim:
        raise MeshError(f"points must have shape (n, {dim}), got {pts.shape}")
    if cells.ndim != 2 or cells.shape[1] != dim + 1 or cells.shape[0] == 0:
        raise MeshError(f"cells must be a non-empty (n, {dim + 1}) array of "
                        f"{'triangles' if dim == 2 else 'tetrahedra'}, got {cells.shape}")
    if not np.all(np.isfinite(pts)):
        raise MeshError("mesh has non-finite node coordinates")
    record.require(required_groups)
    n = pts.shape[0]
    if cells.min() < 0 or cells.max() >= n:
        raise MeshError(f"cells refer to nodes outside 0..{n - 1}")
    srt = np.sort(cells, axis=1)
    rep = np.flatnonzero(np.any(srt[:, 1:] == srt[:, :-1], axis=1))
    if rep.size:
        raise MeshError(f"mesh has {rep.size} degenerate cells (repeated node), "
                        f"first: cell {rep[0]} at {_where(pts, cells, rep[0])}")
    meas = compute_signed_measures(pts, cells)
    q = compute_shape_quality(meas, compute_edge_lengths(pts, cells), dim)
    bad = np.flatnonzero(~(q >= DEGENERATE_QUALITY))
    if bad.size:
        raise MeshError(f"mesh has {bad.size} degenerate cells (quality < "
                        f"{DEGENERATE_QUALITY:g}), first: cell {bad[0]} at "
                        f"{_where(pts, cells, bad[0])}")
    sign = 1.0 if np.sum(meas > 0) >= np.sum(meas < 0) else -1.0
    inv = np.flatnonzero(sign * meas < 0)
    if inv.size:
        raise MeshError(f"mesh has {inv.size} inverted cells (negative Jacobian), first: "
                        f"cell {inv[0]} at {_where(pts, cells, inv[0])}")
    for name, fac in record.facet_groups.items():
        if fac.ndim != 2 or fac.shape[1] != dim:
            raise MeshError(f"facet group '{name}' must have shape (k, {dim}), got {fac.shape}")
    if record.facet_groups:
        bkeys = np.sort(_facet_keys(compute_boundary_facets(record), n))
        for name, fac in record.facet_groups.items():
            if fac.shape[0] == 0:
                raise MeshError(f"facet group '{name}' is empty")
            k = _facet_keys(fac, n)
            pos = np.clip(np.searchsorted(bkeys, k), 0, len(bkeys) - 1)
            off = np.flatnonzero(bkeys[pos] != k)
            if off.size:
                raise MeshError(f"facet group '{name}' has {off.size} facets that are not on "
                                f"the mesh boundary")
    for name, idx in record.cell_groups.items():
        if idx.size == 0 or idx.min() < 0 or idx.max() >= cells.shape[0]:
            raise MeshError(f"cell group '{name}' is empty or refers to missing cells")
    for name, idx in record.node_groups.items():
        if idx.size == 0 or idx.min() < 0 or idx.max() >= n:
            raise MeshError(f"node group '{name}' is empty or refers to missing nodes")
