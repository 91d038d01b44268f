"""gmsh generators for the far-field verification problems.

- Lamb's problem (Lamb 1904): 2-D plane-strain half space, ground at y = 0, soil y < 0, a
  line load at the origin. Symmetric version: the half [0, W] x [-D, 0] with the roller
  plane x = 0. Size grades from ``size`` at the ground surface to ``outer_size`` at depth.
- 1-D bar: a 2-D strip [0, L] x [0, B] whose long sides carry rollers (u_y = 0), so that a
  P wave travels at sqrt((lambda + 2 mu) / rho) as in d'Alembert's solution.
"""

from __future__ import annotations

from pathlib import Path

from meshes.crater import _positive, add_size_field, finish_mesh
from core.errors import MeshError
from meshes.gmsh_model import gmsh_session
from meshes.record import BAR_GROUPS, LAMB_GROUPS, Group, MeshRecord


def _name(model, dim: int, ents: list[int], tag: int, name: str) -> None:
    model.addPhysicalGroup(dim, ents, tag)
    model.setPhysicalName(dim, tag, name)


def build_lamb_mesh(half_width: float = 10.0, depth: float = 8.0, size: float = 0.1,
                    outer_size: float | None = None, size_growth: float = 0.2,
                    symmetric: bool = True, load_width: float = 0.0,
                    path: str | Path | None = None) -> MeshRecord:
    """Mesh the half space of Lamb's problem.

    Groups: ``far_field``; ``ground_surface`` (y = 0); ``outer_boundary`` (sides x = +-W and
    bottom y = -D, or only x = W and the bottom when symmetric); ``symmetry_x0`` (x = 0, when
    symmetric); ``load``: the node at the origin (a node group) if ``load_width`` is 0, else
    the surface segment |x| <= load_width / 2 (a facet group, also part of the ground).

    Args:
        half_width: W [m].
        depth: D [m].
        size: element size at the ground surface [m].
        outer_size: element size at depth [m] (default: ``size``, uniform).
        size_growth: size increase per metre of depth [-].
        symmetric: mesh only x >= 0 with rollers on x = 0 (exact for a vertical load at 0).
        load_width: width of the loaded surface segment [m]; 0 for a point (line) load.
        path: optional output file (.msh or .xdmf).
    """
    outer = size if outer_size is None else outer_size
    _positive(half_width=half_width, depth=depth, size=size, outer_size=outer,
              size_growth=size_growth)
    if load_width < 0 or load_width >= half_width:
        raise MeshError(f"mesh parameter 'load_width' must be in [0, half_width), "
                        f"got {load_width!r}")
    W, D, a = float(half_width), float(depth), 0.5 * float(load_width)
    tol = 1e-7 * max(W, D)
    with gmsh_session("lamb") as model:
        occ = model.occ
        x0 = 0.0 if symmetric else -W
        rect = occ.addRectangle(x0, -D, 0, W - x0, D)
        tools = []
        if a > 0:
            tools = [(0, occ.addPoint(a, 0, 0))]
            if not symmetric:
                tools.append((0, occ.addPoint(-a, 0, 0)))
        elif not symmetric:
            tools = [(0, occ.addPoint(0, 0, 0))]
        if tools:
            occ.fragment([(2, rect)], tools)
        occ.synchronize()
        surf = [t for _, t in model.getEntities(2)]
        ground, load, outer_b, sym = [], [], [], []
        for _, c in model.getEntities(1):
            bx0, by0, _, bx1, by1, _ = model.getBoundingBox(1, c)
            if abs(by0) < tol and abs(by1) < tol:
                (load if (a > 0 and bx0 >= -a - tol and bx1 <= a + tol) else ground).append(c)
            elif symmetric and bx1 < tol:
                sym.append(c)
            else:
                outer_b.append(c)
        _name(model, 2, surf, 1, Group.FAR_FIELD)
        _name(model, 1, ground + load, 5, Group.GROUND_SURFACE)
        _name(model, 1, outer_b, 6, Group.OUTER_BOUNDARY)
        if symmetric:
            _name(model, 1, sym, 3, Group.SYMMETRY_X0)
        if a > 0:
            _name(model, 1, load, 7, Group.LOAD)
        else:
            origin = [p for _, p in model.getEntities(0)
                      if max(abs(v) for v in model.getValue(0, p, [])) < tol]
            if len(origin) != 1:
                raise MeshError("could not place the load point at the origin")
            _name(model, 0, origin, 7, Group.LOAD)
        if outer > size:
            add_size_field(model, 1, ground + load, size, outer, size_growth, extent=W)
        else:
            import gmsh
            gmsh.option.setNumber("Mesh.MeshSizeMin", size)
            gmsh.option.setNumber("Mesh.MeshSizeMax", size)
        required = LAMB_GROUPS + ((Group.SYMMETRY_X0,) if symmetric else ())
        return finish_mesh(model, 2, path, required)


def build_bar_mesh(length: float = 20.0, width: float = 0.5, size: float = 0.05,
                   structured: bool = True, path: str | Path | None = None) -> MeshRecord:
    """Mesh the 2-D strip [0, L] x [0, B] of the 1-D bar test.

    Groups: ``far_field``, ``left_end`` (x = 0), ``right_end`` (x = L), ``sides`` (y = 0 and
    y = B, where the solver puts rollers u_y = 0).

    Args:
        length: L [m].
        width: B [m].
        size: element size [m].
        structured: transfinite grid of right triangles (alternating diagonals) if True,
            else an unstructured Delaunay mesh.
        path: optional output file (.msh or .xdmf).
    """
    _positive(length=length, width=width, size=size)
    L, B = float(length), float(width)
    # gmsh pads bounding boxes by about 1e-7 m: the tolerance must exceed that, whatever L
    tol = max(1e-6, 1e-4 * min(L, B))
    with gmsh_session("bar") as model:
        rect = model.occ.addRectangle(0, 0, 0, L, B)
        model.occ.synchronize()
        left, right, sides = [], [], []
        for _, c in model.getEntities(1):
            bx0, _, _, bx1, _, _ = model.getBoundingBox(1, c)
            (left if bx1 < tol else right if bx0 > L - tol else sides).append(c)
        if structured:
            nx, ny = max(1, round(L / size)), max(1, round(B / size))
            for c in sides:
                model.mesh.setTransfiniteCurve(c, nx + 1)
            for c in left + right:
                model.mesh.setTransfiniteCurve(c, ny + 1)
            model.mesh.setTransfiniteSurface(rect, "Alternate")
        else:
            import gmsh
            gmsh.option.setNumber("Mesh.MeshSizeMin", size)
            gmsh.option.setNumber("Mesh.MeshSizeMax", size)
        _name(model, 2, [rect], 1, Group.FAR_FIELD)
        _name(model, 1, left, 8, Group.LEFT_END)
        _name(model, 1, right, 9, Group.RIGHT_END)
        _name(model, 1, sides, 10, Group.SIDES)
        return finish_mesh(model, 2, path, BAR_GROUPS)
