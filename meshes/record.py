"""Plain-array mesh record shared by the generators, the readers and the far-field solver.

A mesh is P1 simplices (triangles in 2-D, tetrahedra in 3-D) with named physical groups.
Groups are looked up by name (never by gmsh integer tag):

- cell groups (dimension ``dim``): e.g. ``far_field``;
- facet groups (dimension ``dim - 1``): ``interface``, ``symmetry_x0``, ``symmetry_y0``,
  ``ground_surface``, ``outer_boundary``, ``load``, ...; a facet may sit in several groups;
- node groups (dimension 0): e.g. a ``load`` point at the source of Lamb's problem.

Coordinates in metres. Axes: x, y horizontal and z vertical (up) in 3-D; x horizontal and
y vertical (up) in 2-D (plane strain). The ground surface is at vertical coordinate 0 and the
soil below it. The node order of ``points`` is the *original input index* that the solver
reports as the global node id, on any number of MPI ranks.
"""

from __future__ import annotations

import enum
from dataclasses import dataclass, field
from typing import Mapping

import numpy as np

from core.errors import MeshError


class Group(enum.StrEnum):
    """Physical-group names that the solvers look up.

    A str: a member equals (and hashes as) its name and formats as it (f-strings, str(),
    gmsh's physical names), so records and dicts keyed by plain names work with it."""

    FAR_FIELD = "far_field"
    INTERFACE = "interface"
    SYMMETRY_X0 = "symmetry_x0"
    SYMMETRY_Y0 = "symmetry_y0"
    GROUND_SURFACE = "ground_surface"
    OUTER_BOUNDARY = "outer_boundary"
    LOAD = "load"
    LEFT_END = "left_end"
    RIGHT_END = "right_end"
    SIDES = "sides"


#: The axis normal to each axis-aligned plane group, where rollers (u_axis = 0) may act.
ROLLER_AXIS: Mapping[str, int] = {Group.SYMMETRY_X0: 0, Group.SYMMETRY_Y0: 1, Group.SIDES: 1}

#: Groups that a crater far-field mesh must carry, by dimension.
CRATER_GROUPS: Mapping[int, tuple[str, ...]] = {
    2: (Group.FAR_FIELD, Group.INTERFACE, Group.SYMMETRY_X0, Group.GROUND_SURFACE,
        Group.OUTER_BOUNDARY),
    3: (Group.FAR_FIELD, Group.INTERFACE, Group.SYMMETRY_X0, Group.SYMMETRY_Y0,
        Group.GROUND_SURFACE, Group.OUTER_BOUNDARY),
}

#: Groups of the Lamb half-space mesh (``load`` is a node or facet group).
LAMB_GROUPS: tuple[str, ...] = (Group.FAR_FIELD, Group.LOAD, Group.GROUND_SURFACE,
                                Group.OUTER_BOUNDARY)

#: Groups of the 1-D bar (2-D strip) mesh.
BAR_GROUPS: tuple[str, ...] = (Group.FAR_FIELD, Group.LEFT_END, Group.RIGHT_END, Group.SIDES)


@dataclass(frozen=True)
class MeshQuality:
    """Quality report of a simplex mesh (what ``crater check`` prints).

    Attributes:
        dim: spatial dimension.
        nodes, cells: counts.
        group_sizes: entities per named group (cells, facets or nodes).
        min_edge, max_edge, mean_edge: edge lengths over all cells [m].
        interface_edge_min, interface_edge_mean, interface_edge_max: edge lengths on the
            ``interface`` facets [m] (nan without that group); the node spacing the SPH
            particles meet.
        min_quality, mean_quality: shape quality q in (0, 1], 1 for the regular simplex:
            triangles q = 4 sqrt(3) A / sum(l_i^2); tetrahedra q = 12 (3 V)^(2/3) / sum(l_i^2)
            (mean-ratio measure).
        poor_cells: cells with q < 0.1.
        min_altitude: smallest cell altitude (d V / largest facet measure) [m]; the length
            in the explicit critical time step.
        volume: total measure (area in 2-D) [m^2 or m^3].
    """

    dim: int
    nodes: int
    cells: int
    group_sizes: Mapping[str, int]
    min_edge: float
    max_edge: float
    mean_edge: float
    interface_edge_min: float
    interface_edge_mean: float
    interface_edge_max: float
    min_quality: float
    mean_quality: float
    poor_cells: int
    min_altitude: float
    volume: float

    def lines(self) -> list[str]:
        """Human-readable report, one fact a line."""
        kind = "triangles" if self.dim == 2 else "tetrahedra"
        out = [
            f"{self.dim}-D mesh: {self.nodes} nodes, {self.cells} {kind}, "
            f"{'area' if self.dim == 2 else 'volume'} {self.volume:.6g}",
            f"edge length min/mean/max: {self.min_edge:.4g} / {self.mean_edge:.4g} / "
            f"{self.max_edge:.4g} m; smallest altitude {self.min_altitude:.4g} m",
            f"shape quality min/mean: {self.min_quality:.3f} / {self.mean_quality:.3f}; "
            f"{self.poor_cells} cells below 0.1",
        ]
        if np.isfinite(self.interface_edge_mean):
            out.append(f"interface edge min/mean/max: {self.interface_edge_min:.4g} / "
                       f"{self.interface_edge_mean:.4g} / {self.interface_edge_max:.4g} m")
        out.append("groups: " + ", ".join(f"{k} ({v})" for k, v in self.group_sizes.items()))
        return out


@dataclass(frozen=True)
class MeshRecord:
    """A P1 simplex mesh with named groups, as plain numpy arrays.

    Attributes:
        dim: 2 (plane strain, triangles) or 3 (tetrahedra).
        points: (n_nodes, dim) float64 node coordinates [m].
        cells: (n_cells, dim + 1) int64 node indices of every cell of the domain.
        cell_groups: name -> int64 indices into ``cells``.
        facet_groups: name -> (k, dim) int64 node indices of the group's facets.
        node_groups: name -> int64 node indices.
        quality: the quality report (filled by the generators and readers).
    """

    dim: int
    points: np.ndarray
    cells: np.ndarray
    cell_groups: Mapping[str, np.ndarray] = field(default_factory=dict)
    facet_groups: Mapping[str, np.ndarray] = field(default_factory=dict)
    node_groups: Mapping[str, np.ndarray] = field(default_factory=dict)
    quality: MeshQuality | None = None

    @property
    def group_names(self) -> tuple[str, ...]:
        """All group names (cells, facets, nodes)."""
        return tuple(self.cell_groups) + tuple(self.facet_groups) + tuple(self.node_groups)

    def group_dim(self, name: str) -> int:
        """Topological dimension of group ``name`` (dim, dim - 1 or 0)."""
        if name in self.cell_groups:
            return self.dim
        if name in self.facet_groups:
            return self.dim - 1
        if name in self.node_groups:
            return 0
        raise MeshError(f"mesh has no group named '{name}' (it has: {', '.join(self.group_names)})")

    def group_nodes(self, name: str) -> np.ndarray:
        """Sorted unique node indices of group ``name`` (any dimension)."""
        d = self.group_dim(name)
        if d == self.dim:
            return np.unique(self.cells[self.cell_groups[name]])
        if d == 0:
            return np.unique(self.node_groups[name])
        return np.unique(self.facet_groups[name])

    def require(self, names) -> None:
        """Raise MeshError naming the first of ``names`` that the mesh lacks."""
        missing = [n for n in names if n not in self.group_names]
        if missing:
            have = ", ".join(self.group_names) or "none"
            raise MeshError(f"mesh lacks the physical group '{missing[0]}'"
                            + (f" (and {', '.join(missing[1:])})" if len(missing) > 1 else "")
                            + f"; it has: {have}")
