"""Receivers of the far field: points located once in the mesh, then the P1 interpolation
of u and v at them on demand.

Each point is evaluated by one rank, the lowest with an owned cell holding it; the cells
tried are dolfinx's bounding-box candidates, the holding one found by its barycentric
coordinates (``meshes.simplex.first_holding_cell``), which are then clipped at 0 and
renormalised into the interpolation weights.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import TYPE_CHECKING

import numpy as np
from dolfinx import geometry as dgeom
from mpi4py import MPI

from core.errors import FarFieldError
from fem import kernels
from meshes.simplex import first_holding_cell

if TYPE_CHECKING:
    from fem.far_field import FarField


@dataclass(frozen=True)
class Probe:
    """Receiver points located in the far-field mesh (``FarField.create_probe``).

    Attributes:
        points: (k, dim) receiver coordinates [m].
        inside: (k,) bool, True where a rank holds the point (same on all ranks).
    """

    points: np.ndarray
    inside: np.ndarray
    _rows: np.ndarray
    _nodes: np.ndarray
    _weights: np.ndarray


@dataclass(frozen=True)
class ProbeValues:
    """Displacement and velocity at the probe points (NaN outside the mesh), on all ranks.

    Attributes:
        displacement: (k, dim) [m] at t^{n+1}.
        velocity: (k, dim) [m/s] at t^{n+1/2}.
    """

    displacement: np.ndarray
    velocity: np.ndarray


def create_probe(ff: FarField, points) -> Probe:
    """Locate receiver points (k, dim) [m] in the mesh (collective; module docstring)."""
    d, msh = ff.dim, ff.mesh
    pts = np.atleast_2d(np.asarray(points, dtype=np.float64))
    if pts.shape[1] != d:
        raise FarFieldError(f"receiver points must have {d} coordinates, got {pts.shape[1]}")
    k = pts.shape[0]
    nc = msh.topology.index_map(d).size_local
    tree = dgeom.BoundingBoxTree(msh, d, entities=np.arange(nc, dtype=np.int32), padding=1e-10)
    p3 = np.zeros((k, 3))
    p3[:, :d] = pts
    cand = dgeom.compute_collisions(tree, p3)
    gdofs = msh.geometry.dofmap.array.reshape(-1, d + 1)
    vdofs = ff.V.dofmap.list.array.reshape(-1, d + 1)
    x = msh.geometry.x[:, :d]
    found = np.zeros(k, dtype=bool)
    nodes = np.zeros((k, d + 1), dtype=np.int64)
    weights = np.zeros((k, d + 1))
    scale = float(np.ptp(x, axis=0).max()) if x.size else 1.0
    # every (point, candidate cell) pair at once (a Python loop of small solves took 4.4 s
    # for the 48 mm band)
    point = np.repeat(np.arange(k), np.diff(cand.offsets))
    if cand.array.size:
        hit_points, hit_cells, bary = first_holding_cell(point, cand.array, pts, x, gdofs,
                                                         1e-9 * max(1.0, scale))
        found[hit_points] = True
        nodes[hit_points] = vdofs[hit_cells]
        w = np.clip(bary, 0.0, None)
        weights[hit_points] = w / w.sum(axis=1, keepdims=True)
    owner = np.where(found, ff.comm.rank, ff.comm.size)
    gowner = np.empty_like(owner)
    ff.comm.Allreduce(owner, gowner, op=MPI.MIN)
    mine = np.flatnonzero(gowner == ff.comm.rank)
    return Probe(points=pts, inside=gowner < ff.comm.size, _rows=mine,
                 _nodes=np.ascontiguousarray(nodes[mine]),
                 _weights=np.ascontiguousarray(weights[mine]))


def locate(ff: FarField, points) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """The P1 interpolation at ``points`` (k, dim) [m] of the reference mesh, for the points
    this rank holds: (rows into points, local nodes (r, dim+1), weights (r, dim+1)).
    Collective."""
    probe = create_probe(ff, np.asarray(points, dtype=np.float64))
    return probe._rows, probe._nodes, probe._weights


def evaluate(ff: FarField, probe: Probe) -> ProbeValues:
    """Displacement (t^{n+1}) and velocity (t^{n+1/2}) at the probe points (collective)."""
    ff.sync_ghosts()
    d, k = ff.dim, probe.points.shape[0]
    loc = np.zeros((2, k, d))
    tmp = np.empty((probe._rows.size, d))
    kernels.interpolate_points(ff.u.x.array, d, probe._nodes, probe._weights, tmp)
    loc[0, probe._rows] = tmp
    kernels.interpolate_points(ff.v.x.array, d, probe._nodes, probe._weights, tmp)
    loc[1, probe._rows] = tmp
    glob = np.empty_like(loc)
    ff.comm.Allreduce(loc, glob, op=MPI.SUM)
    glob[:, ~probe.inside] = np.nan
    return ProbeValues(displacement=glob[0], velocity=glob[1])
