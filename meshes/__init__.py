"""gmsh geometry and meshio I/O for the far field: generators, named groups, quality, checks.

Knows nothing of the solvers (no fem, sph or coupling imports).
"""

from core.errors import MeshError
from meshes.crater import build_crater_mesh, check_crater_parameters
from meshes.io import read_mesh, write_mesh
from meshes.quality import check_mesh, compute_quality
from meshes.record import BAR_GROUPS, CRATER_GROUPS, LAMB_GROUPS, Group, MeshQuality, MeshRecord
from meshes.verification import build_bar_mesh, build_lamb_mesh

__all__ = ["BAR_GROUPS", "CRATER_GROUPS", "LAMB_GROUPS", "Group", "MeshError", "MeshQuality",
           "MeshRecord", "build_bar_mesh", "build_crater_mesh", "build_lamb_mesh",
           "check_crater_parameters", "check_mesh",
           "compute_quality", "read_mesh", "write_mesh"]
