"""dolfinx linear-elastic far field: explicit central differences, lumped mass, rollers,
Lysmer-Kuhlemeyer dashpots, gravity preload, receivers and XDMF output.

Modules: far_field (the FarField: state, stepping, energies), assembly (spaces, forms, K and
the lumped mass), boundary_conditions (rollers, clamps, dashpots), initial_state (gravity
preload, initial stress, prescribed u and v), stress (nodal stress, von Mises), probes
(receivers), output (XDMF, gather), options (options and result records), material,
distribute (the mesh over the ranks), kernels (the numba step).

Knows nothing of sph or coupling. Importing this package imports dolfinx.
"""

from core.errors import FarFieldError, MaterialError
from fem.far_field import FarField
from fem.material import ElasticMaterial
from fem.options import (DEFAULT_CFL_SAFETY, FarFieldEnergies, FarFieldOptions, NodeSet,
                         PreloadReport)
from fem.output import FarFieldWriter, gather_by_global_id
from fem.probes import Probe, ProbeValues

__all__ = ["DEFAULT_CFL_SAFETY", "ElasticMaterial", "FarField", "FarFieldEnergies",
           "FarFieldError", "FarFieldOptions", "FarFieldWriter", "MaterialError", "NodeSet",
           "PreloadReport", "Probe", "ProbeValues", "gather_by_global_id"]
