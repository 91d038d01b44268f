"""Output of the far field: the XDMF time series for ParaView, and the gather of per-node
values to one rank in global-id order."""

from __future__ import annotations

from pathlib import Path
from typing import TYPE_CHECKING

import numpy as np
from dolfinx import fem

if TYPE_CHECKING:
    from fem.far_field import FarField


def open_xdmf(ff: FarField, path: str | Path) -> FarFieldWriter:
    """Open an XDMF time series of u, v and von Mises stress at ``path`` (collective)."""
    return FarFieldWriter(ff, path)


class FarFieldWriter:
    """XDMF (+ HDF5) time series of displacement, velocity (P1) and von Mises stress (DG0),
    for ParaView. Use as a context manager or call close()."""

    def __init__(self, far_field: FarField, path: str | Path):
        from dolfinx.io import XDMFFile

        self.ff = far_field
        self.path = Path(path)
        self.path.parent.mkdir(parents=True, exist_ok=True)
        self._file = XDMFFile(far_field.comm, str(self.path), "w")
        self._file.write_mesh(far_field.mesh)
        W = fem.FunctionSpace(far_field.mesh, ("DG", 0))
        self._vm = fem.Function(W, name="von_mises")
        self._vm_expr = fem.Expression(far_field.von_mises_expression(),
                                       W.element.interpolation_points())

    def write(self, t: float | None = None) -> None:
        """Append the current u, v and von Mises stress at time t (default far_field.time)."""
        ff = self.ff
        t = ff.time if t is None else float(t)
        ff.sync_ghosts()
        self._vm.interpolate(self._vm_expr)
        self._file.write_function(ff.u, t)
        self._file.write_function(ff.v, t)
        self._file.write_function(self._vm, t)

    def close(self) -> None:
        """Close the file."""
        if self._file is not None:
            self._file.close()
            self._file = None

    def __enter__(self):
        return self

    def __exit__(self, *exc):
        self.close()


def gather_by_global_id(comm, global_ids: np.ndarray, values: np.ndarray, root: int = 0):
    """Gather per-node values from all ranks to ``root``, sorted by global id.

    Args:
        comm: MPI communicator.
        global_ids: (k,) ids of this rank's rows (e.g. NodeSet.global_ids).
        values: (k, ...) values.

    Returns:
        (ids, values) sorted by id on ``root``; (None, None) elsewhere.
    """
    ids = comm.gather(np.asarray(global_ids), root=root)
    vals = comm.gather(np.asarray(values), root=root)
    if comm.rank != root:
        return None, None
    ids = np.concatenate(ids)
    vals = np.concatenate(vals)
    order = np.argsort(ids, kind="stable")
    return ids[order], vals[order]
