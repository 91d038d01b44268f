"""Energy and momentum budgets of a run, and the instability guard.

E = kinetic + internal (SPH) + FE kinetic + FE strain + impactor kinetic + contact
(penalty) + potential + absorbed (dashpots) + damped (what the Rayleigh damping took out
that no other part holds: the particles' mass part and the far field's damping; the
particles' stiffness part is heat in the internal energy, docs/damping.md), the potential
measured from the initial configuration (so E(0) has no arbitrary datum). The work of
walls and supports is accounted so that E(t) - E(0) - W_ext(t) is zero for an exact
scheme. energy_error is its largest magnitude over the run divided by the energy scale
max(|E(0)|, largest KE + |internal| + |potential|); the scale has a floor, the preload
strain energy of the far field and of the particles (preload_strain_energy), so that a run
at rest under gravity is not measured against round-off. momentum_error is the largest
|P(t) - P(0) - impulse(t)| divided by the largest of the sum of |m v| over the run (the net
momentum of two colliding bodies can be zero) and gravity's impulse on the particles over
one step, M |g| dt (a body at rest on a floor).
"""
import numpy as np
from numba import njit, prange

from core.errors import RunUnstable
from sph.integrate import REDUCTION_CHUNKS


def preload_strain_energy(ps, materials, index):
    """The particles' elastic strain energy at the start [J]: sum of V (p^2 / (2 K) +
    s:s / (4 G)), V = m / rho, K and G of each particle's material (a fluid, G = 0, has no
    deviator); 0 without particles."""
    if ps is None:
        return 0.0
    total = 0.0
    for name, idx in index.items():
        mat = materials[name]
        density = ps.p[idx] ** 2 / (2.0 * mat.bulk_modulus)
        if mat.shear_modulus > 0.0:
            density = density + np.einsum("kab,kab->k", ps.s[idx], ps.s[idx]) / (4.0 * mat.shear_modulus)
        total += float(np.sum(ps.m[idx] / ps.rho[idx] * density))
    return total


def particles_outside(x, lo, hi):
    """(count, farthest distance [m]) of the particles x (k, dim) farther from the box
    [lo, hi] (the particles' initial bounding box) than its largest side: thrown far from
    the domain."""
    size = float(np.max(hi - lo)) if x.size else 0.0
    gap = np.linalg.norm(np.maximum(lo - x, 0.0) + np.maximum(x - hi, 0.0), axis=1)
    out = gap > size
    return int(out.sum()), float(gap.max(initial=0.0)) if out.any() else 0.0


class Budget:
    def __init__(self, energy_floor=0.0):
        """energy_floor [J]: the least energy scale (module docstring), so that a run at
        rest is not measured against round-off."""
        self.e0 = None
        self.p0 = None
        self.energy_scale = energy_floor
        self.momentum_scale = 0.0
        self.energy_error_abs = 0.0
        self.momentum_error_abs = 0.0

    def record(self, row, momentum_magnitude):
        e_parts = (row["kinetic_energy"] + row["internal_energy"] + row["fem_kinetic_energy"]
                   + row["fem_strain_energy"] + row["impactor_kinetic_energy"] + row["potential_energy"]
                   + row.get("contact_energy", 0.0) + row["absorbed_energy"]
                   + row.get("damped_energy", 0.0))
        p = np.array([row["momentum_x"], row["momentum_y"], row["momentum_z"]])
        if self.e0 is None:
            self.e0, self.p0 = e_parts, p
        self.energy_scale = max(self.energy_scale, abs(self.e0),
                                row["kinetic_energy"] + abs(row["internal_energy"])
                                + abs(row["potential_energy"]) + row["fem_kinetic_energy"]
                                + row["fem_strain_energy"] + row["impactor_kinetic_energy"])
        self.momentum_scale = max(self.momentum_scale, momentum_magnitude)
        err_e = e_parts - self.e0 - row["external_work"]
        row["total_energy"] = e_parts
        row["energy_balance"] = err_e
        impulse = np.array([row["impulse_x"], row["impulse_y"], row["impulse_z"]])
        err_p = float(np.linalg.norm(p - self.p0 - impulse))
        self.energy_error_abs = max(self.energy_error_abs, abs(err_e))
        self.momentum_error_abs = max(self.momentum_error_abs, err_p)

    @property
    def energy_error(self):
        return self.energy_error_abs / self.energy_scale if self.energy_scale > 0 else 0.0

    @property
    def momentum_error(self):
        return self.momentum_error_abs / self.momentum_scale if self.momentum_scale > 0 else 0.0


@njit(cache=True, parallel=True)
def first_unphysical_particle(n, v, x, rho, p):
    """(i, what) of the first real particle with a non-finite v (what 0), x (1), rho (2) or
    p (3), or a density <= 0 (4); (-1, -1) when all are sound. One parallel pass."""
    chunk = (n + REDUCTION_CHUNKS - 1) // REDUCTION_CHUNKS
    found = np.full(REDUCTION_CHUNKS, -1)
    kind = np.full(REDUCTION_CHUNKS, -1)
    for b in prange(REDUCTION_CHUNKS):
        for i in range(b * chunk, min((b + 1) * chunk, n)):
            what = -1
            for d in range(v.shape[1]):
                if not np.isfinite(x[i, d]):
                    what = 1
            for d in range(v.shape[1]):
                if not np.isfinite(v[i, d]):
                    what = 0
            if what < 0:
                if not np.isfinite(rho[i]):
                    what = 2
                elif not np.isfinite(p[i]):
                    what = 3
                elif rho[i] <= 0.0:
                    what = 4
            if what >= 0:
                found[b] = i
                kind[b] = what
                break
    for b in range(REDUCTION_CHUNKS):
        if found[b] >= 0:
            return found[b], kind[b]
    return -1, -1


def check_finite(ps, step, time, dt, dt0):
    """Raise RunUnstable naming the first bad particle and quantity."""
    n = ps.n_real
    i, what = first_unphysical_particle(n, ps.v, ps.x, ps.rho, ps.p)
    if what in (0, 1, 2, 3):
        name = ("v", "x", "rho", "p")[what]
        raise RunUnstable(f"step {step}, t = {time:.6g} s: particle {int(ps.pid[i])} has "
                          f"non-finite {name} ({getattr(ps, name)[i]})")
    if what == 4:
        raise RunUnstable(f"step {step}, t = {time:.6g} s: particle {int(ps.pid[i])} has "
                          f"density {ps.rho[i]:.3g} <= 0")
    if not np.isfinite(dt) or dt < 1e-6 * dt0:
        i = int(np.argmax(np.abs(ps.v[:n]).max(axis=1)))
        raise RunUnstable(f"step {step}, t = {time:.6g} s: time step collapsed to {dt:.3g} s "
                          f"(initial {dt0:.3g} s); fastest particle {int(ps.pid[i])} at "
                          f"|v| = {np.linalg.norm(ps.v[i]):.3g} m/s")
