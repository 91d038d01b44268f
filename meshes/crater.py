"""gmsh generator of the crater far-field domain: the paper's soil quarter cylinder minus the
near-field (SPH) region around the impact axis.

3-D: quarter cylinder 0 <= theta <= pi/2 of radius R (4.8 m) and height H (6.8 m), ground at
z = 0, soil in -H <= z <= 0, impact axis x = y = 0 (Danilewicz & Sikora, Fig. 5). The
near-field region removed from it is a quarter cylinder (radius r, depth d) or a box
[0, r] x [0, r] x [-d, 0]. 2-D: the plane-strain section y >= 0 of the same, i.e. the
rectangle [0, R] x [-H, 0] minus [0, r] x [-d, 0] (both near-field shapes cut the section
in that rectangle).

Element size h(s) grows linearly with the distance s from the interface,
h = min(h_out, h_in + g s) with h_in = the SPH particle spacing (so interface nodes sit about
one spacing apart), h_out the outer size and g the growth rate (gmsh Threshold field on a
Distance field).
"""

from __future__ import annotations

import math
from pathlib import Path

from core.errors import MeshError
from meshes.gmsh_model import extract_record, gmsh_session
from meshes.quality import check_mesh, compute_quality
from meshes.record import CRATER_GROUPS, Group, MeshRecord

#: gmsh physical tags of the crater mesh's groups.
_TAGS = {Group.FAR_FIELD: 1, Group.INTERFACE: 2, Group.SYMMETRY_X0: 3, Group.SYMMETRY_Y0: 4,
         Group.GROUND_SURFACE: 5, Group.OUTER_BOUNDARY: 6}


def _positive(**kw) -> None:
    for k, v in kw.items():
        if not (isinstance(v, (int, float)) and math.isfinite(v) and v > 0):
            raise MeshError(f"mesh parameter '{k}' must be a positive number, got {v!r}")


def add_size_field(model, dim: int, entities: list[int], size_min: float, size_max: float,
                   growth: float, extent: float) -> None:
    """Background size h = min(size_max, size_min + growth * distance(entities)).

    Args:
        model: ``gmsh.model``.
        dim: dimension of ``entities`` (1: curves, 2: surfaces).
        entities: gmsh tags the distance is measured from.
        size_min, size_max: element sizes at and far from the entities [m].
        growth: dh/ds, the size growth per metre of distance [-].
        extent: largest extent of the entities [m], for the distance sampling.
    """
    import gmsh

    f = model.mesh.field
    dist = f.add("Distance")
    f.setNumbers(dist, "CurvesList" if dim == 1 else "SurfacesList", entities)
    # sample the entities at half the fine size (the Distance field is point-based)
    samples = int(min(2000, max(20, math.ceil(2 * extent / size_min))))
    f.setNumber(dist, "NumPointsPerCurve", samples)
    thr = f.add("Threshold")
    f.setNumber(thr, "InField", dist)
    f.setNumber(thr, "SizeMin", size_min)
    f.setNumber(thr, "SizeMax", size_max)
    f.setNumber(thr, "DistMin", 0.0)
    f.setNumber(thr, "DistMax", max((size_max - size_min) / growth, 1e-12))
    f.setAsBackgroundMesh(thr)
    for opt in ("Mesh.MeshSizeExtendFromBoundary", "Mesh.MeshSizeFromPoints",
                "Mesh.MeshSizeFromCurvature"):
        gmsh.option.setNumber(opt, 0)


def finish_mesh(model, dim: int, path, required, algorithm3d: int = 1) -> MeshRecord:
    """Generate, optionally write ``path`` (.msh natively, others via meshes.io), extract,
    validate and attach the quality report."""
    import gmsh
    from dataclasses import replace

    gmsh.option.setNumber("Mesh.Algorithm3D", algorithm3d)
    model.mesh.generate(dim)
    if dim == 3:
        model.mesh.optimize("")
    rec = extract_record(model, dim)
    if path is not None and Path(path).suffix == ".msh":
        gmsh.option.setNumber("Mesh.MshFileVersion", 4.1)
        gmsh.write(str(path))
    check_mesh(rec, required)
    rec = replace(rec, quality=compute_quality(rec))
    if path is not None and Path(path).suffix != ".msh":
        from meshes.io import write_mesh
        write_mesh(rec, path)
    return rec


def _classify_3d(model, R, H, r, d, tol) -> dict[Group, list[int]]:
    out = {k: [] for k in _TAGS if k != Group.FAR_FIELD}
    for _, s in model.getEntities(2):
        x0, y0, z0, x1, y1, z1 = model.getBoundingBox(2, s)
        if abs(x0) < tol and abs(x1) < tol:
            out[Group.SYMMETRY_X0].append(s)
        elif abs(y0) < tol and abs(y1) < tol:
            out[Group.SYMMETRY_Y0].append(s)
        elif abs(z0) < tol and abs(z1) < tol:
            out[Group.GROUND_SURFACE].append(s)
        elif x1 <= r + tol and y1 <= r + tol and z0 >= -d - tol:
            out[Group.INTERFACE].append(s)
        else:
            out[Group.OUTER_BOUNDARY].append(s)
    return out


def _classify_2d(model, R, H, r, d, tol) -> dict[Group, list[int]]:
    out = {k: [] for k in _TAGS if k not in (Group.FAR_FIELD, Group.SYMMETRY_Y0)}
    for _, c in model.getEntities(1):
        x0, y0, _, x1, y1, _ = model.getBoundingBox(1, c)
        if abs(x0) < tol and abs(x1) < tol:
            out[Group.SYMMETRY_X0].append(c)
        elif abs(y0) < tol and abs(y1) < tol:
            out[Group.GROUND_SURFACE].append(c)
        elif x1 <= r + tol and y0 >= -d - tol:
            out[Group.INTERFACE].append(c)
        else:
            out[Group.OUTER_BOUNDARY].append(c)
    return out


def check_crater_parameters(dim, radius, height, near_field, near_field_radius,
                            near_field_depth, interface_size, outer_size, size_growth):
    """Raise MeshError (naming the parameter) unless the crater mesh's parameters fit
    together (build_crater_mesh's arguments, SI); scene validation calls it too."""
    if dim not in (2, 3):
        raise MeshError(f"mesh parameter 'dim' must be 2 or 3, got {dim!r}")
    if near_field not in ("cylinder", "box"):
        raise MeshError(f"mesh parameter 'near_field' must be 'cylinder' or 'box', "
                        f"got {near_field!r}")
    _positive(radius=radius, height=height, near_field_radius=near_field_radius,
              near_field_depth=near_field_depth, interface_size=interface_size,
              outer_size=outer_size, size_growth=size_growth)
    R, H, r, d = float(radius), float(height), float(near_field_radius), float(near_field_depth)
    reach = r * math.sqrt(2.0) if (near_field == "box" and dim == 3) else r
    if reach >= R:
        raise MeshError(f"mesh parameter 'near_field_radius' ({r} m) leaves no far field "
                        f"inside radius {R} m")
    if d >= H:
        raise MeshError(f"mesh parameter 'near_field_depth' ({d} m) must be less than "
                        f"height {H} m")
    if interface_size > outer_size:
        raise MeshError(f"mesh parameter 'interface_size' ({interface_size} m) exceeds "
                        f"'outer_size' ({outer_size} m)")
    if interface_size > 0.5 * min(r, d):
        raise MeshError(f"mesh parameter 'interface_size' ({interface_size} m) is too coarse "
                        f"for a near field of {r} m x {d} m")


def build_crater_mesh(dim: int = 3, radius: float = 4.8, height: float = 6.8,
                      near_field: str = "cylinder", near_field_radius: float = 1.5,
                      near_field_depth: float = 2.0, interface_size: float = 0.1,
                      outer_size: float = 0.6, size_growth: float = 0.3,
                      path: str | Path | None = None, algorithm3d: int = 1) -> MeshRecord:
    """Mesh the far field of the crater domain with named groups.

    Groups: ``far_field`` (cells), ``interface`` (the surface shared with the SPH region),
    ``symmetry_x0``, ``symmetry_y0`` (3-D only), ``ground_surface`` (z = 0, or y = 0 in 2-D,
    outside the near field) and ``outer_boundary`` (outer cylinder surface and bottom).

    Args:
        dim: 3 (quarter cylinder, tetrahedra) or 2 (plane-strain section, triangles).
        radius: soil radius R [m] (paper 4.8 m).
        height: soil height H [m] (paper 6.8 m).
        near_field: "cylinder" (quarter cylinder of radius r) or "box" ([0, r]^2 x [-d, 0]).
        near_field_radius: r, radius or half-width of the SPH region [m].
        near_field_depth: d, depth of the SPH region below the ground [m].
        interface_size: element size on the interface, set to the SPH spacing [m].
        outer_size: element size far from the interface [m].
        size_growth: size increase per metre of distance from the interface [-].
        path: if given, also write the mesh there (.msh gmsh 4.1, or .xdmf via meshio).
        algorithm3d: gmsh Mesh.Algorithm3D (1 Delaunay, 10 HXT).

    Returns:
        The MeshRecord, validated, with its quality report.

    Raises:
        MeshError: invalid parameters (named) or an invalid generated mesh.
    """
    check_crater_parameters(dim, radius, height, near_field, near_field_radius, near_field_depth,
                            interface_size, outer_size, size_growth)
    R, H, r, d = float(radius), float(height), float(near_field_radius), float(near_field_depth)
    tol = 1e-7 * max(R, H)
    with gmsh_session("crater") as model:
        occ = model.occ
        if dim == 3:
            outer = occ.addCylinder(0, 0, -H, 0, 0, H, R, angle=math.pi / 2)
            if near_field == "cylinder":
                inner = occ.addCylinder(0, 0, -d, 0, 0, d, r, angle=math.pi / 2)
            else:
                inner = occ.addBox(0, 0, -d, r, r, d)
        else:
            outer = occ.addRectangle(0, -H, 0, R, H)
            inner = occ.addRectangle(0, -d, 0, r, d)
        out, _ = occ.cut([(dim, outer)], [(dim, inner)])
        occ.synchronize()
        parts = (_classify_3d if dim == 3 else _classify_2d)(model, R, H, r, d, tol)
        model.addPhysicalGroup(dim, [t for _, t in out], _TAGS[Group.FAR_FIELD])
        model.setPhysicalName(dim, _TAGS[Group.FAR_FIELD], Group.FAR_FIELD)
        for name, ents in parts.items():
            if not ents:
                raise MeshError(f"geometry produced no '{name}' boundary")
            model.addPhysicalGroup(dim - 1, ents, _TAGS[name])
            model.setPhysicalName(dim - 1, _TAGS[name], name)
        add_size_field(model, dim - 1, parts[Group.INTERFACE], interface_size, outer_size,
                       size_growth, extent=max(r, d) * (math.pi / 2 if dim == 3 else 1.0))
        return finish_mesh(model, dim, path, CRATER_GROUPS[dim], algorithm3d)
