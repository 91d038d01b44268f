"""The far field's options and the plain records that its calls return (no dolfinx here)."""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import Callable

import numpy as np

from core.errors import FarFieldError

#: Safety factor on the element CFL step min_e(h_e) / c_p (h_e: smallest altitude).
#: Element eigenvalue bound (omega_max <= max_e omega_e, Hughes 1987 sec. 9.1): for P1 with
#: lumped mass, 2 / omega_e >= 0.505 h_e / c_p over 56 000 random triangles and tetrahedra
#: with -0.9 <= nu <= 0.49 (so 0.5 was stable for every shape tried); the measured global limit
#: 2 / omega_max is 1.03-1.95 times min_e(h_e) / c_p on gmsh meshes (docs/far_field.md).
DEFAULT_CFL_SAFETY = 0.5

#: Safety factor on the stiffness-damped limit (2 / omega)(sqrt(1 + zeta^2) - zeta) in
#: ``critical_time_step`` (a1 > 0), omega an upper bound of omega_max from a Lanczos
#: estimate of the lumped system (FarField.omega_max_estimate). The estimate is the
#: eigenvalue itself, not an element bound, so the factor only has to cover a step that
#: changes from step to step (subcycling, the coupled step): for a single mode with
#: zeta_K >= 0.2, steps at 0.9 x the limit that jitter by -30% or alternate 1 : 0.7 decay
#: (20 000 steps; docs/far_field.md, "Material damping (Rayleigh)").
DEFAULT_RAYLEIGH_STEP_SAFETY = 0.9


@dataclass(frozen=True)
class FarFieldOptions:
    """Boundary conditions and numerics of the far field.

    Attributes:
        rollers: (group, axis) pairs with u_axis = 0 on that group (planes normal to the axis);
            None: ("symmetry_x0", 0) and ("symmetry_y0", 1) for those present in the mesh.
        absorbing: groups carrying Lysmer-Kuhlemeyer dashpots; None: ("outer_boundary",)
            if present; () for none (free boundary).
        fixed: clamped groups (u = v = 0).
        cfl_safety: factor on min_e(h_e) / c_p in ``critical_time_step``.
        static_solver: for the preload: "direct" (MUMPS LU), "cg" (CG + GAMG, rtol 1e-12) or
            "auto" (direct below 20 000 dofs, else cg; MUMPS took 109 s against 5.6 s for CG
            on 90k dofs, 3-D).
        cell_weight: fn(points (k, dim)) -> (k,), a weight per cell (taken at its midpoint)
            on mass and stiffness: the far field's share alpha of a transition band.
        stiffness_weight: the same for the stiffness alone (default: cell_weight); the
            coupling calibrates it so that a uniform stress is an equilibrium.
        rayleigh_mass: a0 [1/s] of the Rayleigh damping C_R = a0 M + a1 K (damping ratio
            a0 / (2 omega) + a1 omega / 2 at angular frequency omega; core.damping gives
            a0, a1 from a ratio over a frequency band). 0: none.
        rayleigh_stiffness: a1 [s] of C_R; it lowers ``critical_time_step``. 0: none.
        rayleigh_step_safety: factor on the stiffness-damped step limit at the estimated
            omega_max in ``critical_time_step`` (a1 > 0 only), in (0, 1].
    """

    rollers: tuple[tuple[str, int], ...] | None = None
    absorbing: tuple[str, ...] | None = None
    fixed: tuple[str, ...] = ()
    cfl_safety: float = DEFAULT_CFL_SAFETY
    static_solver: str = "auto"
    cell_weight: Callable | None = None
    stiffness_weight: Callable | None = None
    rayleigh_mass: float = 0.0
    rayleigh_stiffness: float = 0.0
    rayleigh_step_safety: float = DEFAULT_RAYLEIGH_STEP_SAFETY

    def check(self) -> None:
        """Raise FarFieldError for a numerical option out of range (the groups are checked
        against the mesh in ``fem.boundary_conditions.resolve``)."""
        if not (isinstance(self.cfl_safety, (int, float)) and 0 < self.cfl_safety <= 1):
            raise FarFieldError(f"option 'cfl_safety' must be in (0, 1], got {self.cfl_safety!r}")
        if self.static_solver not in ("auto", "direct", "cg"):
            raise FarFieldError(f"option 'static_solver' must be 'auto', 'direct' or 'cg', "
                                f"got {self.static_solver!r}")
        for name in ("rayleigh_mass", "rayleigh_stiffness"):
            val = getattr(self, name)
            if not (isinstance(val, (int, float)) and not isinstance(val, bool)
                    and math.isfinite(val) and val >= 0.0):
                raise FarFieldError(f"option '{name}' must be a finite number >= 0, "
                                    f"got {val!r}")
        val = self.rayleigh_step_safety
        if not (isinstance(val, (int, float)) and not isinstance(val, bool) and 0 < val <= 1):
            raise FarFieldError(f"option 'rayleigh_step_safety' must be in (0, 1], got {val!r}")


@dataclass(frozen=True)
class NodeSet:
    """Owned nodes of a group on this rank.

    Attributes:
        name: group name.
        local: (k,) int32 local node indices (pass these to the FarField accessors).
        global_ids: (k,) int64 original input node indices (partition-independent).
        reference_positions: (k, dim) node coordinates of the undeformed mesh [m].
    """

    name: str
    local: np.ndarray
    global_ids: np.ndarray
    reference_positions: np.ndarray


@dataclass(frozen=True)
class FarFieldEnergies:
    """Energy budget of the far field, summed over ranks [J].

    After a step to t^{n+1}: kinetic = 1/2 v^{n+1/2} M v^{n+1/2}; strain =
    1/2 w^{n+1} K w^n (w = u - u_ref), both at t^{n+1/2}; absorbed: accumulated dashpot
    dissipation; external_work: accumulated work of ``add_nodal_forces``; damped:
    accumulated work of the Rayleigh damping forces (0 without them).
    kinetic + strain + absorbed + damped - external_work is constant for constant dt
    (round-off): E(t) - E(0) = W_ext - absorbed - damped.
    """

    kinetic: float
    strain: float
    absorbed: float
    external_work: float
    damped: float = 0.0

    @property
    def mechanical(self) -> float:
        """kinetic + strain [J]."""
        return self.kinetic + self.strain


@dataclass(frozen=True)
class OmegaMaxEstimate:
    """The highest angular frequency of the lumped system M^-1 K on the free dofs
    (``FarField.omega_max_estimate``), same on all ranks.

    Attributes:
        omega_max: the upper bound used [rad/s]: sqrt(min(gershgorin^2, margin ritz^2)) when
            the Lanczos iteration converged, else gershgorin.
        ritz: the largest Ritz value's root [rad/s], a lower bound of omega_max.
        gershgorin: the Gershgorin bound sqrt(max_i sum_j |K_ij| / m_i) [rad/s], >= omega_max.
        margin: the factor on ritz^2 [-].
        iterations: Lanczos iterations (K mat-vecs) done.
        converged: the Ritz residual fell below the tolerance (or the Krylov space closed).
        seconds: wall time of the estimate on this rank [s].
    """

    omega_max: float
    ritz: float
    gershgorin: float
    margin: float
    iterations: int
    converged: bool
    seconds: float


@dataclass(frozen=True)
class PreloadReport:
    """Result of ``apply_gravity_preload``.

    Attributes:
        gravity: g [m/s^2].
        k0: lateral earth-pressure coefficient used in the geostatic traction [-].
        weight: total weight of the far field, rho g V [N].
        bottom_reaction: vertical reaction of the held bottom [N] (upward positive).
        max_settlement: largest downward displacement [m].
        residual: ||f - K u0|| / ||f|| over the unconstrained dofs, f = f_g + f_t [-].
        solver_iterations: KSP iterations.
    """

    gravity: float
    k0: float
    weight: float
    bottom_reaction: float
    max_settlement: float
    residual: float
    solver_iterations: int
