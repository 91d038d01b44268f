"""Rayleigh material damping of the SPH solids: C = a0 M + a1 K (docs/damping.md).

A mode of angular frequency omega is damped at the ratio zeta = a0 / (2 omega) + a1 omega / 2
(core/damping.py; Chopra, Dynamics of Structures, sec. 11.4). For a continuum the two parts
are

    stiffness:  sigma_d = a1 dsigma/dt        (a viscous stress; a1 C:D for an elastic solid,
                                               the Kelvin-Voigt continuum of a1 K)
    mass:       dv/dt += -a0 v                (a body force -a0 rho v)

Stiffness part. The material stage leaves sigma_n = -p_n I + s_n; the viscous stress is its
objective rate over the step it was advanced by, times a1:

    p_d = a1 (p_n - p_{n-1}) / dt_{n-1},   s_d = a1 (s_n - Q s_{n-1} Q^T) / dt_{n-1}

with Q the material update's own incremental rotation (Hughes & Winget, sph/stress.py), so
that s_d = a1 2 G D' exactly for an elastic particle, a stressed body turning rigidly gets
none, and a MAT_005 particle flowing on its yield surface (s_n on the surface, its rate
small) is damped in its elastic response only. RayleighViscousStress adds sigma_d to p, s
right after the material stages (before the ghosts are refreshed), so eq. (18) and (11) see
the total stress without a change of their kernel: the viscous work enters the internal
energy through eq. (11), as the artificial viscosity's does, and the energy budget closes by
itself. RestoreMaterialStress puts the material's own stress back at the start of the next
state phase, so every constitutive update starts from the material's state; between steps
p and s hold the total (the physical stress, what the outputs show).

Mass part. RayleighMassDamping adds -a0 v_pred to dv/dt of the free particles (the band's
slaved ones are the far field's inertia, which its own Rayleigh mass term damps);
RayleighMassWork, after the leap-frog, books its impulse and its work over the kick, with
the kick's mid-interval velocity as the walls' work is (sph/integrate.py), so the budget's
damped_energy closes to round-off.

Time step (RayleighTimeStep). The stress rate is that of v_{n-1/2}, a damping force that
lags half a step: for a mode u'' + (a0 + a1 w^2) u' + w^2 u = 0 the leap-frog is stable for
(w dt)^2 + 2 (a0 + a1 w^2) dt <= 4 (its characteristic polynomial
lambda^2 - (2 - c dt - w^2 dt^2) lambda + 1 - c dt, c = a0 + a1 w^2, has its roots in the
unit circle; Belytschko, Liu & Moran, Nonlinear Finite Elements, sec. 6.3:
w dt <= 2 (sqrt(1 + xi^2) - xi), xi = c / 2w). The viscous term's own part is a diffusion
limit; with the lattice's highest frequency w = kappa c / h,

    dt <= C_cfl h^2 / (a1 c^2)   beside the CFL step C_cfl h / c, and a0 dt <= C_cfl,

keeps (w dt)^2 + 2 a1 w^2 dt <= kappa^2 (C_cfl^2 + 2 C_cfl) <= 4 for kappa up to 1.45 at
C_cfl = 0.7 (2.4 at 0.3). Measured kappa (the bisected critical step of a noisy elastic
lattice with strong stiffness damping, docs/damping.md): 1.06-1.10 for the cubic spline,
Wendland C2 and the kernel-gradient correction, 2-D and 3-D, h = 1.0-1.5 dx; 0.86 for the
Gaussian. The mass part is taken at v_pred (v_{n-1/2} + dt a_{n-1} / 2), for which a pure
decay v' = -a0 v is stable for a0 dt <= 1.
"""
import math
from dataclasses import dataclass, field

import numpy as np
from numba import njit, prange

from core.stages import Stage

from .integrate import REDUCTION_CHUNKS
from .stress import jaumann_trial_deviator

#: the material's own stress of the damped particles between steps (Particles.extra)
MATERIAL_PRESSURE = "rayleigh_material_pressure"
MATERIAL_DEVIATOR = "rayleigh_material_deviator"


# ---------------------------------------------------------------- kernels
@njit(cache=True, parallel=True)
def add_viscous_stress(index, a1, dt, velocity_gradient, m, rho, stress_weight, inout_p, inout_s,
                       inout_p_material, inout_s_material, out_power):
    """Add the stiffness part's viscous stress to the material's stress (module docstring).

    index (k,) the damped particles; a1 [s]; dt [s] > 0 the interval the material stages
    just advanced over; velocity_gradient (n, 3, 3) [1/s] the one they used; m, rho (n,)
    [kg, kg/m^3]; stress_weight (n,) [-]. inout_p (n,) [Pa], inout_s (n, 3, 3) [Pa]: the
    material's stress at t_n on entry, plus the viscous stress on exit. inout_p_material,
    inout_s_material (n_real, ...) [Pa]: the material's stress at t_{n-1} on entry, at t_n
    on exit. out_power (k,) [W] overwritten: the viscous power w V sigma_d : D.
    """
    rate = a1 / dt
    for k in prange(index.shape[0]):
        i = index[k]
        L = velocity_gradient[i]
        s_old = inout_s_material[i]
        # Q s_{n-1} Q^T: the last deviator turned by this step's rotation (G = 0: no increment)
        jaumann_trial_deviator(s_old, L, 0.0, dt, s_old)
        p_d = rate * (inout_p[i] - inout_p_material[i])
        inout_p_material[i] = inout_p[i]
        inout_p[i] += p_d
        power = -p_d * (L[0, 0] + L[1, 1] + L[2, 2])
        for a in range(3):
            for b in range(3):
                s_d = rate * (inout_s[i, a, b] - s_old[a, b])
                s_old[a, b] = inout_s[i, a, b]
                inout_s[i, a, b] += s_d
                power += s_d * 0.5 * (L[a, b] + L[b, a])
        out_power[k] = stress_weight[i] * m[i] / rho[i] * power


@njit(cache=True, parallel=True)
def copy_material_stress(index, p, s, out_p_material, out_s_material):
    """out_*_material[i] = the stress of particle i, for i in index (overwritten) [Pa]."""
    for k in prange(index.shape[0]):
        i = index[k]
        out_p_material[i] = p[i]
        for a in range(3):
            for b in range(3):
                out_s_material[i, a, b] = s[i, a, b]


@njit(cache=True, parallel=True)
def add_mass_damping(index, a0, v_pred, inout_dv_dt):
    """dv/dt += -a0 v_pred for the particles index; a0 [1/s], v_pred (n, dim) [m/s]."""
    dim = inout_dv_dt.shape[1]
    for k in prange(index.shape[0]):
        i = index[k]
        for d in range(dim):
            inout_dv_dt[i, d] -= a0 * v_pred[i, d]


@njit(cache=True, parallel=True)
def mass_damping_impulse_and_work(index, a0, dt_kick, m, v_pred, v, dv_dt):
    """(impulse (3,) [N s], work [J]) of the force -a0 m v_pred on the particles index over
    the kick that just ended: dt_k f and dt_k f . (v_old + v_new) / 2, with v_new = v and
    v_old = v - dt_k dv_dt (the leap-frog's kick). Fixed chunks: the same sums on any number
    of threads."""
    dim = v.shape[1]
    n = index.shape[0]
    chunk = (n + REDUCTION_CHUNKS - 1) // REDUCTION_CHUNKS
    partial = np.zeros((REDUCTION_CHUNKS, 4))
    for b in prange(REDUCTION_CHUNKS):
        for k in range(b * chunk, min((b + 1) * chunk, n)):
            i = index[k]
            for d in range(dim):
                f = -a0 * m[i] * v_pred[i, d]
                partial[b, d] += dt_kick * f
                partial[b, 3] += dt_kick * f * (v[i, d] - 0.5 * dt_kick * dv_dt[i, d])
    impulse = np.zeros(3)
    work = 0.0
    for b in range(REDUCTION_CHUNKS):
        for d in range(3):
            impulse[d] += partial[b, d]
        work += partial[b, 3]
    return impulse, work


@njit(cache=True, parallel=True)
def compute_viscous_time_step(index, a1, cfl, h, c):
    """min over index of C_cfl h^2 / (a1 c^2) [s] (module docstring); a1 [s] > 0, h [m],
    c [m/s] (n,)."""
    n = index.shape[0]
    chunk = (n + REDUCTION_CHUNKS - 1) // REDUCTION_CHUNKS
    dt_chunk = np.full(REDUCTION_CHUNKS, np.inf)
    for b in prange(REDUCTION_CHUNKS):
        for k in range(b * chunk, min((b + 1) * chunk, n)):
            i = index[k]
            dt_chunk[b] = min(dt_chunk[b], cfl * h[i] * h[i] / (a1 * c[i] * c[i]))
    return dt_chunk.min()


# ---------------------------------------------------------------- stages
@dataclass
class RestoreMaterialStress(Stage):
    """p, s of the damped particles <- the material's own stress (the total's viscous part
    taken off), before the material stages advance it. Nothing to restore before the first
    step."""
    index: np.ndarray
    phase = "state"
    own_rows_only = True
    reads = ("p", "s")
    writes = ("p", "s")

    def describe(self):
        return f"RestoreMaterialStress: {self.index.size} particles start from their material's stress"

    def __call__(self, ctx):
        ps = ctx.particles
        if MATERIAL_PRESSURE in ps.extra:
            copy_material_stress(self.index, ps.extra[MATERIAL_PRESSURE],
                                 ps.extra[MATERIAL_DEVIATOR], ps.p, ps.s)


@dataclass
class RayleighViscousStress(Stage):
    """Stiffness part: sigma_d = a1 dsigma/dt added to the material's stress (module
    docstring); the viscous power's work, part of the internal energy through eq. (11), is
    summed (trapezoidal) into `heat` [J], the history's damping_heat."""
    index: np.ndarray
    a1: float              # [s]
    phase = "state"
    own_rows_only = True
    reads = ("velocity_gradient", "m", "rho", "p", "s")
    writes = ("p", "s")
    heat: float = field(default=0.0, init=False)    # [J]
    power: float = field(default=0.0, init=False)   # [W] at the last step

    def describe(self):
        return (f"RayleighViscousStress: {self.index.size} particles, sigma_d = a1 dsigma/dt, "
                f"a1 = {self.a1:.4g} s")

    def __call__(self, ctx):
        ps = ctx.particles
        p_mat = ps.require(MATERIAL_PRESSURE)
        s_mat = ps.require(MATERIAL_DEVIATOR, (3, 3))
        if ctx.dt_prev <= 0.0:   # the first step: no rate yet, only the material's stress
            copy_material_stress(self.index, ps.p, ps.s, p_mat, s_mat)
            return
        power = ps.scratch("rayleigh_power")
        add_viscous_stress(self.index, self.a1, ctx.dt_prev, ps.velocity_gradient, ps.m, ps.rho,
                           ps.stress_weight, ps.p, ps.s, p_mat, s_mat, power)
        last, self.power = self.power, float(np.sum(power[: self.index.size]))
        self.heat += 0.5 * ctx.dt_prev * (last + self.power)

    def record(self, ctx, row):
        # the sum of the kicks so far: the last power over half the last step is still to
        # come; with the particles spread, every rank's (the sums are linear)
        row["damping_heat"] = float(ctx.ranks.sum(self.heat + 0.5 * ctx.dt_prev * self.power))


@dataclass
class RayleighTimeStep(Stage):
    """dt <= C_cfl h^2 / (a1 c^2) and dt <= C_cfl / a0 (module docstring)."""
    index: np.ndarray
    a0: float              # [1/s]
    a1: float              # [s]
    cfl: float
    phase = "timestep"
    own_rows_only = True   # this rank's limit; the loop takes the ranks' smallest
    reads = ("h", "c")
    writes = ("dt",)

    def describe(self):
        return (f"RayleighTimeStep: dt <= {self.cfl:g} h^2 / (a1 c^2)"
                + (f", {self.cfl:g} / a0 = {self.cfl / self.a0:.3g} s" if self.a0 > 0 else ""))

    def __call__(self, ctx):
        ps = ctx.particles
        dt = math.inf
        if self.a1 > 0.0:
            dt = compute_viscous_time_step(self.index, self.a1, self.cfl, ps.h, ps.c)
        if self.a0 > 0.0:
            dt = min(dt, self.cfl / self.a0)
        ctx.dt_limits["rayleigh_damping"] = dt


@dataclass
class _MassPart:
    """The mass part's particles and coefficient."""
    index: np.ndarray      # the damped particles
    a0: float              # [1/s]
    _free: np.ndarray = field(default=None, init=False, repr=False)
    _free_of: np.ndarray = field(default=None, init=False, repr=False)
    own_rows_only = True
    checkpoint_skip = ("_free", "_free_of")

    def free_index(self, ps):
        """The damped particles the leap-frog moves, not those the far field carries (the
        band's, fixed when the model is built), made again when `index` is replaced (as
        particles move between ranks)."""
        if self._free_of is not self.index:
            self._free = np.ascontiguousarray(self.index[ps.free[self.index]])
            self._free_of = self.index
        return self._free


@dataclass
class RayleighMassDamping(_MassPart, Stage):
    """Mass part: dv/dt += -a0 v_pred on the free damped particles (module docstring)."""
    phase = "rates"
    reads = ("v_pred", "dv_dt")
    writes = ("dv_dt",)

    def describe(self):
        return f"RayleighMassDamping: {self.index.size} particles, dv/dt += -a0 v, a0 = {self.a0:.4g} 1/s"

    def __call__(self, ctx):
        ps = ctx.particles
        add_mass_damping(self.free_index(ps), self.a0, ps.v_pred, ps.dv_dt)


@dataclass
class RayleighMassWork(_MassPart, Stage):
    """After the leap-frog: the mass part's impulse (into the external impulse, as a
    dashpot's) and the energy it took out, `dissipated` [J], the history's damped_energy."""
    phase = "integrate"
    reads = ("v", "v_pred", "dv_dt", "dt")
    writes = ()
    dissipated: float = field(default=0.0, init=False)   # [J]

    def describe(self):
        return "RayleighMassWork: the mass part's work and impulse over the kick"

    def __call__(self, ctx):
        ps = ctx.particles
        impulse, work = mass_damping_impulse_and_work(self.free_index(ps), self.a0, ctx.dt_kick,
                                                      ps.m, ps.v_pred, ps.v, ps.dv_dt)
        # the impulse of every rank's particles (core.stages.OneRank: this one's)
        ctx.impulse_external += ctx.ranks.sum(impulse)
        self.dissipated -= work   # this rank's; record sums the ranks'

    def record(self, ctx, row):
        row["damped_energy"] += float(ctx.ranks.sum(self.dissipated))
