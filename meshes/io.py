"""Read and write MeshRecords: gmsh .msh (any version gmsh reads) and XDMF (via meshio).

A user may bring an own gmsh mesh: linear triangles or tetrahedra with physical groups named
as the solvers expect (``meshes.record.CRATER_GROUPS``). XDMF files written here store one
integer flag array per group, named after the group: cell data on the cell and facet blocks,
point data for node groups, so that names survive (meshio's XDMF writer drops gmsh's field
data).
"""

from __future__ import annotations

from dataclasses import replace
from pathlib import Path

import numpy as np

from core.errors import MeshError
from meshes.gmsh_model import extract_record, gmsh_session
from meshes.quality import _facet_keys, check_mesh, compute_quality
from meshes.record import Group, MeshRecord

_CELL = {2: "triangle", 3: "tetra"}
_FACET = {2: "line", 3: "triangle"}


def read_mesh(path: str | Path, required_groups=(), dim: int | None = None) -> MeshRecord:
    """Read, validate and report on a mesh file.

    Args:
        path: .msh (gmsh, read by the gmsh API) or .xdmf (meshio).
        required_groups: group names that must be present (e.g. CRATER_GROUPS[3]).
        dim: expected dimension; None takes the highest dimension with a physical group.

    Returns:
        The validated MeshRecord with its quality report.

    Raises:
        MeshError: missing file, unreadable file, missing group, bad elements (one line).
    """
    path = Path(path)
    if not path.is_file():
        raise MeshError(f"mesh file '{path}' not found")
    suffix = path.suffix.lower()
    if suffix == ".msh":
        with gmsh_session("read") as model:
            import gmsh
            try:
                gmsh.merge(str(path))
            except Exception as exc:  # gmsh raises bare Exception
                raise MeshError(f"cannot read mesh file '{path}': {exc}") from None
            rec = extract_record(model, dim)
    elif suffix in (".xdmf", ".xmf"):
        rec = _read_meshio(path, dim)
    else:
        raise MeshError(f"mesh file '{path}' has unknown type '{suffix}' (use .msh or .xdmf)")
    check_mesh(rec, required_groups)
    return replace(rec, quality=compute_quality(rec))


def _read_meshio(path: Path, dim: int | None) -> MeshRecord:
    import meshio

    try:
        m = meshio.read(str(path))
    except Exception as exc:
        raise MeshError(f"cannot read mesh file '{path}': {exc}") from None
    types = {b.type for b in m.cells}
    tdim = dim if dim is not None else (3 if "tetra" in types else 2 if "triangle" in types else 0)
    if tdim not in (2, 3) or _CELL[tdim] not in types:
        raise MeshError(f"mesh file '{path}' has no triangles or tetrahedra")
    bad = types - {"vertex", "line", "triangle", "tetra"}
    if bad:
        raise MeshError(f"mesh file '{path}' has unsupported element type '{sorted(bad)[0]}'")
    pts = np.asarray(m.points, dtype=np.float64)
    if tdim == 2:
        if pts.shape[1] == 3 and np.any(np.abs(pts[:, 2]) > 0):
            raise MeshError("2-D mesh does not lie in the plane z = 0")
        pts = pts[:, :2]
    names = [k for k in m.cell_data if not k.startswith("gmsh:")]
    phys = m.cell_data.get("gmsh:physical")
    tag_name = {int(v[0]): (k, int(v[1])) for k, v in m.field_data.items()}
    cells_l, cg, fg, ng = [], {}, {}, {}
    n_cells = 0

    def add(store, name, value):
        store.setdefault(name, []).append(value)

    for ib, blk in enumerate(m.cells):
        bdim = {"vertex": 0, "line": 1, "triangle": 2, "tetra": 3}[blk.type]
        data = np.asarray(blk.data, dtype=np.int64)
        flags = {k: np.asarray(m.cell_data[k][ib]) != 0 for k in names}
        if not names and phys is not None:
            tags = np.asarray(phys[ib])
            flags = {tag_name.get(int(t), (str(int(t)), bdim))[0]: tags == t
                     for t in np.unique(tags)}
        if bdim == tdim:
            cells_l.append(data)
            for k, f in flags.items():
                if np.any(f):
                    add(cg, k, n_cells + np.flatnonzero(f))
            n_cells += data.shape[0]
        elif bdim == tdim - 1:
            for k, f in flags.items():
                if np.any(f):
                    add(fg, k, data[f])
        elif bdim == 0:
            for k, f in flags.items():
                if np.any(f):
                    add(ng, k, data[f].ravel())
    cells = np.concatenate(cells_l)
    if not cg:
        cg = {Group.FAR_FIELD.value: [np.arange(cells.shape[0])]}
    used = np.unique(cells)
    renum = -np.ones(pts.shape[0], dtype=np.int64)
    renum[used] = np.arange(used.size)
    fgroups = {k: renum[np.concatenate(v)] for k, v in fg.items()}
    ngroups = {k: np.unique(renum[np.concatenate(v)]) for k, v in ng.items()}
    for k, v in m.point_data.items():
        if not k.startswith("gmsh:") and np.asarray(v).ndim == 1 and np.any(np.asarray(v) != 0):
            ngroups[k] = np.unique(renum[np.flatnonzero(np.asarray(v) != 0)])
    for k, v in list(fgroups.items()) + list(ngroups.items()):
        if np.any(v < 0):
            raise MeshError(f"group '{k}' has nodes that no cell uses")
    return MeshRecord(dim=tdim, points=np.ascontiguousarray(pts[used]), cells=renum[cells],
                      cell_groups={k: np.unique(np.concatenate(v)) for k, v in cg.items()},
                      facet_groups=fgroups, node_groups=ngroups)


def write_mesh(record: MeshRecord, path: str | Path) -> Path:
    """Write ``record`` as .msh (gmsh 2.2 ASCII, physical names kept) or .xdmf (+ .h5).

    Returns:
        The path written.
    """
    import meshio

    path = Path(path)
    dim = record.dim
    pts = record.points if dim == 3 else np.column_stack([record.points,
                                                          np.zeros(len(record.points))])
    suffix = path.suffix.lower()
    if suffix == ".msh":
        blocks, phys, geom, field = [], [], [], {}
        tag = 0
        cg = dict(record.cell_groups) or {Group.FAR_FIELD.value: np.arange(record.cells.shape[0])}
        groups = ([(k, dim, record.cells[v]) for k, v in cg.items()]
                  + [(k, dim - 1, v) for k, v in record.facet_groups.items()]
                  + [(k, 0, v.reshape(-1, 1)) for k, v in record.node_groups.items()])
        for name, gdim, conn in groups:
            tag += 1
            blocks.append(({0: "vertex", 1: "line", 2: "triangle", 3: "tetra"}[gdim], conn))
            phys.append(np.full(len(conn), tag, dtype=np.int32))
            geom.append(np.full(len(conn), tag, dtype=np.int32))
            field[name] = np.array([tag, gdim])
        m = meshio.Mesh(pts, blocks, cell_data={"gmsh:physical": phys, "gmsh:geometrical": geom},
                        field_data=field)
        meshio.write(str(path), m, file_format="gmsh22", binary=False)
        return path
    if suffix not in (".xdmf", ".xmf"):
        raise MeshError(f"mesh file '{path}' has unknown type '{suffix}' (use .msh or .xdmf)")
    n = record.points.shape[0]
    blocks = [(_CELL[dim], record.cells)]
    facets = (np.unique(np.sort(np.concatenate(list(record.facet_groups.values())), axis=1),
                        axis=0) if record.facet_groups else None)
    if facets is not None:
        blocks.append((_FACET[dim], facets))
    data = {}

    def fkey(f):
        return _facet_keys(f, n)

    fk = fkey(facets) if facets is not None else None
    for name in record.group_names:
        arrs = []
        fl = np.zeros(record.cells.shape[0], dtype=np.int32)
        if name in record.cell_groups:
            fl[record.cell_groups[name]] = 1
        arrs.append(fl)
        if facets is not None:
            fl = np.zeros(facets.shape[0], dtype=np.int32)
            if name in record.facet_groups:
                fl[np.isin(fk, fkey(record.facet_groups[name]))] = 1
            arrs.append(fl)
        if name not in record.node_groups:
            data[name] = arrs
    # node groups as point data (meshio cannot read back mixed blocks with vertices)
    pdata = {}
    for name, idx in record.node_groups.items():
        fl = np.zeros(n, dtype=np.int32)
        fl[idx] = 1
        pdata[name] = fl
    meshio.write(str(path), meshio.Mesh(pts, blocks, cell_data=data, point_data=pdata),
                 file_format="xdmf")
    return path
